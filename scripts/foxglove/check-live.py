#!/usr/bin/env python3
"""Check what a real Foxglove client received from `host-sim run --live` against the run's own
files.

  check-live.py CLIENT.json RUN_DIR [--min N] [--set magnets.voltage_max_v=V --bad NAME=VALUE]

CLIENT.json is what scripts/foxglove/live-client.mjs wrote. Checks:
- at least N (default 1000) /sensor messages decoded, each one's gaps equal to timeseries.csv's
  gap columns at the same tick (as f32), its log time t = tick x dt;
- the advertised channels are samples.mcap's channels (PyPI `mcap` reader), each with the same
  schema name, encoding and schema text;
- time messages arrived (Time capability), and summary.json carries the live counters;
- with --set/--bad (live parameters): the bad value was refused with an error status naming
  the field and the parameter read back unchanged; the good one read back as set, recorded
  once on samples.mcap's /parameter_changes at tick T, and the recorded commands obey the new
  voltage limit from tick T on while some command before T exceeded it.
The last line is `N passed, M failed`; exit status non-zero on any failure.
"""
import csv
import json
import pathlib
import struct
import sys

from mcap.reader import make_reader


def f32(x):
    return struct.unpack("f", struct.pack("f", float(x)))[0]


def arg_pair(flag):
    name, value = sys.argv[sys.argv.index(flag) + 1].split("=")
    return name, float(value)


def check_params(client, run, check):
    good, value = arg_pair("--set")
    bad, bad_value = arg_pair("--bad")
    reads = {p["id"]: {q["name"]: q.get("value") for q in p["parameters"]} for p in client["parameters"]}
    before = reads.get("all", {})
    check(good in before and bad in before, f"parameters listed: {sorted(before)[:5]}...")
    errors = [s["message"] for s in client["statuses"] if s["level"] == 2]
    check(any(bad in m and "refused" in m for m in errors), f"no error status naming {bad}: {client['statuses']}")
    check(reads.get("after-bad", {}).get(bad) == before.get(bad),
          f"{bad} after the refused set: {reads.get('after-bad')} (was {before.get(bad)})")
    check(reads.get("after-good", {}).get(good) == value, f"{good} read back {reads.get('after-good')}")
    changes, cmds = [], {}
    with open(run / "samples.mcap", "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages():
            if channel.topic == "/parameter_changes":
                changes.append(json.loads(msg.data))
            elif channel.topic == "/command":
                m = json.loads(msg.data)
                cmds[m["tick"]] = max(m["voltage_v"])
    if not check(len(changes) == 1 and changes[0]["name"] == good and changes[0]["new"] == value,
                 f"/parameter_changes: {changes}"):
        return
    tick = changes[0]["tick"]
    after = [t for t in cmds if t >= tick]
    over = [t for t in after if cmds[t] > f32(value)]
    check(after and not over, f"commands from tick {tick} above {value} V: {over[:5]}")
    check(any(cmds[t] > f32(value) for t in cmds if t < tick), f"no command before tick {tick} exceeded {value} V")
    print(f"params: {bad}={bad_value} refused; {good}={value} from tick {tick}; "
          f"max voltage before {max(cmds[t] for t in cmds if t < tick):.2f} V, after {max(cmds[t] for t in after):.2f} V")


def main():
    client = json.loads(pathlib.Path(sys.argv[1]).read_text())
    run = pathlib.Path(sys.argv[2])
    want = int(sys.argv[sys.argv.index("--min") + 1]) if "--min" in sys.argv else 1000
    passed = failed = shown = 0

    def check(ok, what):
        nonlocal passed, failed, shown
        if ok:
            passed += 1
        else:
            failed += 1
            if shown < 20:
                print("FAIL:", what)
                shown += 1
        return ok

    with open(run / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    summary = json.loads((run / "summary.json").read_text())
    dt = (float(rows[1]["t_s"]) - float(rows[0]["t_s"])) if len(rows) > 1 else 1e-3
    msgs = client["messages"]
    check(len(msgs) >= want, f"{len(msgs)} /sensor messages received, want >= {want}")
    for m in msgs:
        tick = m["tick"]
        if not check(tick < len(rows), f"tick {tick}: no CSV row"):
            continue
        row = rows[tick]
        check(int(m["__log_time_ns"]) == round(tick * dt * 1e9), f"tick {tick}: log time {m['__log_time_ns']}")
        for i, g in enumerate(m["gap_m"]):
            check(f32(g) == f32(row[f"gap{i + 1}_m"]), f"tick {tick} gap_m[{i}] {g} != CSV {row[f'gap{i + 1}_m']}")
    with open(run / "samples.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    mcap_topics = {}
    for ch in s.channels.values():
        sc = s.schemas[ch.schema_id]
        mcap_topics[ch.topic] = (sc.name, ch.message_encoding, sc.data.decode())
    live = client["schemas"]
    check(sorted(live) == sorted(mcap_topics), f"live channels {sorted(live)} != samples.mcap {sorted(mcap_topics)}")
    for topic, (name, enc, text) in mcap_topics.items():
        l = live.get(topic)
        if check(l is not None, f"{topic}: not advertised live"):
            check((l["schemaName"], l["encoding"], l["schema"]) == (name, enc, text),
                  f"{topic}: live schema differs from samples.mcap's")
    check(client["times"] > 0, "no time message (Time capability)")
    lv = summary.get("live")
    if check(lv is not None, "summary.json has no `live`"):
        check(lv["ticks_published"] >= len(msgs), f"summary live.ticks_published {lv['ticks_published']} < {len(msgs)} received")
        check("ticks_dropped" in lv, "summary live.ticks_dropped missing")
        print(f"live: {len(msgs)} /sensor messages checked; summary: published {lv['ticks_published']}, "
              f"dropped {lv['ticks_dropped']}, time broadcasts {lv['time_broadcasts']}, clients {lv['max_clients']}")
    if "--set" in sys.argv:
        check_params(client, run, check)
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
