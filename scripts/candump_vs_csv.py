#!/usr/bin/env python3
"""Decode every frame of a run's candump -L log with plain cantools and the bus's DBC, and check
the values against the same run's timeseries.csv.

  candump_vs_csv.py --dbc hil-configs/maglev-k4.dbc --log can.log --csv RUN/timeseries.csv

1. `python3 -m cantools decode --single-line DBC < LOG` (the command a user types; no
   allow_truncated anywhere) must decode every line: no "Wrong data size", no unknown id.
2. Each frame again through the cantools API, strict (no truncated, no excess data): its length
   is the DBC's exactly, and its format (classic `#` / FD `##`) is the one the DBC declares.
3. Values against the CSV of the run (can-loopback time stamps are tick x 1 ms): the sensor
   frame of tick n carries the state at t = n dt (gaps, currents, car acceleration, the front
   accelerometer's = the car's acceleration at the leading magnet, a_magnet1), the command
   frame of tick n the voltages and LQR force held over step n (CSV row t = (n+1) dt); each must
   match within one quantisation step of its signal.
The last line is `N passed, M failed`; exit status non-zero on any failure.
"""
import argparse
import csv
import math
import re
import subprocess
import sys

import cantools

from checklib import Tally, parse_candump

SENSOR_IDS = {0x170} | set(range(0x180, 0x188)) | {0x190, 0x191}
COMMAND_IDS = {0x0F0, 0x100, 0x101, 0x102, 0x103}


def parse_log(path):
    """(line_no, time_s, frame_id, is_fd, data) of every data frame of a candump -L log."""
    return [r for r in parse_candump(path) if r[4] is not None]

def check_cli(dbc, log, t, n_frames):
    """Plain `cantools decode`: one decoded line per frame, none an error."""
    with open(log) as f:
        res = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", dbc],
                             stdin=f, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t.check(res.returncode == 0, f"cantools decode exited {res.returncode}: {res.stderr[-300:]}")
    lines = [l for l in res.stdout.splitlines() if l.strip()]
    decoded = [l for l in lines if re.search(r" :: [A-Z][A-Z0-9_]*\(", l)]
    for l in lines:
        if l not in decoded:
            t.check(False, f"cantools decode: {l[:160]}")
    t.check(len(decoded) == n_frames, f"cantools decode: {len(decoded)} frames decoded of {n_frames}")
    print(f"cantools decode: {len(decoded)} of {n_frames} frames decoded")


def load_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {round(float(r["t_s"]) * 1000): r for r in rows}


def step_of(msg, name):
    return abs(msg.get_signal_by_name(name).scale)


def expected(dec, msg, row_now, row_next):
    """(signal, csv value) pairs a frame must match (a classic amplifier frame 0x180 + k names
    its signals Gap / Current without the index)."""
    pairs = []
    amp = msg.frame_id - 0x180 if 0x180 <= msg.frame_id < 0x188 else None
    for s in msg.signals:
        name = f"{s.name}{amp}" if amp is not None and s.name in ("Gap", "Current") else s.name
        m = re.fullmatch(r"(Gap|Current|Voltage)(\d+)", name)
        if m:
            col = {"Gap": "gap{}_m", "Current": "current{}_a", "Voltage": "voltage{}_v"}[m[1]]
            row = row_next if m[1] == "Voltage" else row_now
            if row is not None:
                pairs.append((s.name, float(row[col.format(int(m[2]) + 1)])))
        elif s.name == "Accel" and row_now is not None:
            pairs.append((s.name, float(row_now["ddu_v_mps2"])))
        elif s.name == "AccelFront" and row_now is not None:
            # The front accelerometer sits at the leading magnet: the car's acceleration there.
            pairs.append((s.name, float(row_now["a_magnet1_mps2"])))
        elif s.name == "LqrForce" and row_next is not None:
            pairs.append((s.name, float(row_next["lqr_force_n"])))
    return pairs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--csv", required=True)
    ap.add_argument("--period-ms", type=float, default=1.0)
    a = ap.parse_args()
    db = cantools.database.load_file(a.dbc)
    rows = load_csv(a.csv)
    frames = parse_log(a.log)
    t = Tally()
    t.check(len(frames) > 0, f"{a.log}: no frames")
    check_cli(a.dbc, a.log, t, len(frames))
    values = 0
    for no, ts, fid, fd, data in frames:
        where = f"{a.log}:{no} 0x{fid:03X}"
        try:
            msg = db.get_message_by_frame_id(fid)
        except KeyError:
            t.check(False, f"{where}: id not in {a.dbc}")
            continue
        t.check(len(data) == msg.length, f"{where}: {len(data)} bytes, DBC {msg.name} has {msg.length}")
        t.check(fd == msg.is_fd, f"{where}: sent {'FD' if fd else 'classic'}, DBC declares "
                f"{'FD' if msg.is_fd else 'classic'}")
        try:
            dec = msg.decode(data, decode_choices=True, scaling=True, allow_truncated=False,
                             allow_excess=False)
        except Exception as e:
            t.check(False, f"{where}: cantools cannot decode: {e}")
            continue
        if fid not in SENSOR_IDS | COMMAND_IDS:
            continue
        tick = round(ts * 1000 / a.period_ms)
        t.check(dec["Counter"] == tick & 0xFF, f"{where}: counter {dec['Counter']}, tick {tick}")
        for name, want in expected(dec, msg, rows.get(tick), rows.get(tick + 1)):
            got = dec[name]
            ok = not isinstance(got, str) and math.isfinite(float(got)) and \
                abs(float(got) - want) <= step_of(msg, name) * 1.0001
            t.check(ok, f"{where} tick {tick}: {msg.name}.{name} = {got}, CSV {want} (step {step_of(msg, name)})")
            values += 1
    print(f"{len(frames)} frames, {values} values compared with {a.csv}")
    print(f"{t.passed} passed, {t.failed} failed")
    return 1 if t.failed else 0


if __name__ == "__main__":
    sys.exit(main())
