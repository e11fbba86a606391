#!/usr/bin/env python3
"""Open RUN_DIR/samples.mcap with the PyPI `mcap` reader (a third-party implementation, not the
Rust crate that wrote it) and check it against RUN_DIR/timeseries.csv.

  check-mcap.py RUN_DIR

- every channel has a schema (jsonschema, parseable JSON) and JSON message encoding;
- message counts: /sensor, /command, /sensor_raw, /command_raw one per tick (the CSV's rows
  minus row 0), /plant one per CSV row; log times t = tick x dt;
- values: every /plant field equals the CSV column (same decimal), /sensor's gaps and currents
  are the CSV's at t = n dt as f32, /command's LQR force is the CSV's cmd_lqr_force_n, and the
  raw words of /sensor_raw and /command_raw are the bits of the /sensor and /command numbers;
- the effective scenario is recorded (metadata `maglev.scenario`, key `toml`).
The last line is `N passed, M failed`; exit status non-zero on any failure.
"""
import csv
import json
import pathlib
import struct
import sys

from mcap.reader import make_reader

from checklib import Tally

K_MAX = 8


def f32(x):
    """x rounded to the nearest f32 (as Python float); None stays None (NaN in the JSON)."""
    return None if x is None else struct.unpack("<f", struct.pack("<f", x))[0]


def bits_f32(w):
    return struct.unpack("<f", struct.pack("<I", w))[0]


def same_f32(json_value, word):
    v = bits_f32(word)
    if json_value is None:
        return v != v  # NaN is written as null
    return f32(json_value) == v


def check_schemas(reader, t):
    summary = reader.get_summary()
    t.check(summary is not None, "no summary section")
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        if not t.check(schema is not None and ch.schema_id != 0, f"channel {ch.topic} has no schema"):
            continue
        t.check(schema.encoding == "jsonschema", f"{ch.topic}: schema encoding {schema.encoding}")
        t.check(ch.message_encoding == "json", f"{ch.topic}: message encoding {ch.message_encoding}")
        try:
            json.loads(schema.data)
            t.check(True, "")
        except ValueError as e:
            t.check(False, f"{ch.topic}: schema is not JSON: {e}")
    return summary


def check_sensor(m, rows, t):
    row = rows[m["tick"]] if m["tick"] < len(rows) else None
    if not t.check(row is not None, f"/sensor tick {m['tick']} has no CSV row"):
        return
    k = len(m["gap_m"])
    for i in range(k):
        t.check(f32(m["gap_m"][i]) == f32(float(row[f"gap{i + 1}_m"])),
                f"/sensor tick {m['tick']} gap_m[{i}] {m['gap_m'][i]} != CSV {row[f'gap{i + 1}_m']}")
        t.check(f32(m["current_a"][i]) == f32(float(row[f"current{i + 1}_a"])),
                f"/sensor tick {m['tick']} current_a[{i}] != CSV")


def main():
    run = pathlib.Path(sys.argv[1])
    with open(run / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    ticks = len(rows) - 1
    t = Tally()
    counts, raw, scenario = {}, {}, None
    dt = float(rows[1]["t_s"]) - float(rows[0]["t_s"])
    with open(run / "samples.mcap", "rb") as f:
        reader = make_reader(f)
        summary = check_schemas(reader, t)
        for rec in reader.iter_metadata():
            if rec.name == "maglev.scenario":
                scenario = rec.metadata.get("toml")
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            m = json.loads(msg.data)
            if topic == "/plant":
                n = counts[topic] - 1
                if n < len(rows):
                    bad = [c for c, v in m.items() if v is not None and float(rows[n][c]) != float(v)]
                    t.check(not bad, f"/plant row {n}: {bad[:3]} differ from the CSV")
                continue
            tick = m["tick"]
            t.check(msg.log_time == round(tick * dt * 1e9), f"{topic} tick {tick}: log time {msg.log_time}")
            if topic == "/sensor":
                check_sensor(m, rows, t)
                raw.setdefault(tick, {})["s"] = m
            elif topic == "/command":
                row = rows[tick + 1] if tick + 1 < len(rows) else None
                if row is not None:
                    t.check(f32(m["lqr_force_n"]) == f32(float(row["cmd_lqr_force_n"])),
                            f"/command tick {tick} lqr_force_n != CSV cmd_lqr_force_n")
                raw.setdefault(tick, {})["c"] = m
            elif topic in ("/sensor_raw", "/command_raw"):
                raw.setdefault(tick, {})[topic] = m["words"]
    for topic in ("/sensor", "/command", "/sensor_raw", "/command_raw"):
        t.check(counts.get(topic) == ticks, f"{topic}: {counts.get(topic)} messages, {ticks} ticks")
    t.check(counts.get("/plant") == len(rows), f"/plant: {counts.get('/plant')} messages, {len(rows)} CSV rows")
    for tick, d in raw.items():
        s, w = d.get("s"), d.get("/sensor_raw")
        if s and w:
            k = len(s["gap_m"])
            ok = w[1] == tick and w[2] == k and w[3] == s["status"] and \
                all(same_f32(s["gap_m"][i], w[4 + i]) and same_f32(s["current_a"][i], w[4 + K_MAX + i])
                    for i in range(k)) and same_f32(s["accel_mps2"], w[4 + 2 * K_MAX]) and \
                same_f32(s["accel_front_mps2"], w[4 + 2 * K_MAX + 3])
            t.check(ok, f"/sensor_raw tick {tick} is not the bits of /sensor")
        c, w = d.get("c"), d.get("/command_raw")
        if c and w:
            k = len(c["voltage_v"])
            ok = w[1] == c["tick"] and w[3] == c["status"] and \
                all(same_f32(c["voltage_v"][i], w[4 + i]) for i in range(k)) and \
                same_f32(c["lqr_force_n"], w[4 + K_MAX])
            t.check(ok, f"/command_raw tick {tick} is not the bits of /command")
    t.check(scenario is not None and "speed_kmh" in scenario, "no maglev.scenario metadata with the TOML")
    print(f"samples.mcap: {len(summary.channels) if summary else 0} channels, " +
          ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + f"; {ticks} ticks")
    print(f"{t.passed} passed, {t.failed} failed")
    return 1 if t.failed else 0


if __name__ == "__main__":
    sys.exit(main())
