#!/usr/bin/env python3
"""Cross-check the Rust CAN encoder (maglev_shared::can) against hil-configs/maglev.dbc with an
independent decoder, cantools.

Modes:
  dbc_crosscheck.py                      run `cargo run -p maglev-shared --example dump_frames`
                                         and check its frames
  dbc_crosscheck.py --frames FILE.jsonl  check a dump written by that example (--json FILE)
  dbc_crosscheck.py --candump FILE       decode every frame of a candump -L log with the DBC and
                                         verify its CRC, length and counter continuity

Frame checks (dump mode): the identifier is a DBC message; the payload length is the DBC's for
classic messages and 12+5K / 8+2K padded to a CAN FD length for the FD messages; the CRC signal
equals CRC-8 SAE J1850 computed here over [id_lo, id_hi, data[1:]]; every signal the encoder
reports decodes (cantools) to the physical value it encoded within one quantisation step
(`null` = NaN must decode to the "Invalid" value); every DBC message and signal is exercised.
Exit status non-zero on any failure; the last line is `N passed, M failed`.
"""
import argparse
import json
import math
import os
import subprocess
import sys

try:
    import cantools
except ImportError:  # scripts/setup.sh installs it
    sys.exit("dbc_crosscheck: cantools is not installed (python3 -m pip install cantools)")

from checklib import Tally, parse_candump

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DBC = os.path.join(ROOT, "hil-configs", "maglev.dbc")
FD_LENGTHS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
ID_FD_SENSOR, ID_FD_COMMAND = 0x170, 0x0F0


def crc8_j1850(data):
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, no reflection, xorout 0xFF (bitwise, independent
    of the Rust table implementation)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


assert crc8_j1850(b"123456789") == 0x4B


def frame_crc(frame_id, data):
    return crc8_j1850(bytes([frame_id & 0xFF, frame_id >> 8]) + bytes(data[1:]))


def fd_len(n):
    return next((l for l in FD_LENGTHS if l >= n), None)


def expected_len(msg, data):
    """Payload length the layout requires for this frame (FD: from its magnet count)."""
    if msg.frame_id == ID_FD_SENSOR and len(data) > 2:
        return fd_len(12 + 5 * data[2])
    if msg.frame_id == ID_FD_COMMAND and len(data) > 7:
        return fd_len(8 + 2 * data[7])
    if msg.name.startswith("CMD_VOLTAGE_"):
        return len(data) if len(data) in (4, 6, 8) and len(data) <= msg.length else msg.length
    return msg.length


def decode(db, frame_id, data):
    return db.decode_message(frame_id, bytes(data), decode_choices=True, scaling=True,
                             allow_truncated=True)


def check_dump(db, records, t):
    seen_msgs, seen_sigs = set(), set()
    for r in records:
        fid, data = r["id"], bytes.fromhex(r["data"])
        where = f"frame 0x{fid:03X} tick {r['tick']} [{r['data']}]"
        try:
            msg = db.get_message_by_frame_id(fid)
        except KeyError:
            t.check(False, f"{where}: id not in the DBC")
            continue
        seen_msgs.add(msg.name)
        t.check(len(data) == expected_len(msg, data),
                f"{where}: length {len(data)}, layout/DBC wants {expected_len(msg, data)}")
        try:
            dec = decode(db, fid, data)
        except Exception as e:  # cantools raises various decode errors
            t.check(False, f"{where}: cantools cannot decode: {e}")
            continue
        t.check(dec.get("CRC") == frame_crc(fid, data),
                f"{where}: CRC signal {dec.get('CRC')} != computed {frame_crc(fid, data)}")
        names = {s.name for s in msg.signals}
        for name, want in r["signals"].items():
            sig = f"{msg.name}.{name}"
            if not t.check(name in names, f"{where}: encoder signal {name} not in DBC message {msg.name}"):
                continue
            if not t.check(name in dec, f"{where}: {sig} not decoded (frame too short?)"):
                continue
            got = dec[name]
            seen_sigs.add(sig)
            step = r["steps"].get(name)
            if want is None:
                t.check(str(got) == "Invalid", f"{where}: {sig} = {got}, expected the Invalid marker (NaN)")
            elif step is None:
                t.check(not isinstance(got, str) and got == want, f"{where}: {sig} = {got}, expected {want}")
            else:
                ok = not isinstance(got, str) and math.isfinite(float(got)) and abs(float(got) - want) <= step * 1.0000001
                t.check(ok, f"{where}: {sig} = {got}, encoded {want} (step {step})")
        seen_sigs.add(f"{msg.name}.CRC")
    for m in db.messages:
        t.check(m.name in seen_msgs, f"DBC message {m.name} never produced by the encoder")
        for s in m.signals:
            if m.name in seen_msgs:
                t.check(f"{m.name}.{s.name}" in seen_sigs,
                        f"DBC signal {m.name}.{s.name} never checked (encoder does not report it)")


def check_candump(db, path, t, ignore_unknown=False):
    last_counter = {}
    gaps = unknown = 0
    for no, _, fid, _, data in parse_candump(path):
        where = f"{os.path.basename(path)}:{no} 0x{fid:03X}"
        if data is None:
            t.check(False, f"{where}: remote frame")
            continue
        try:
            msg = db.get_message_by_frame_id(fid)
        except KeyError:
            unknown += 1
            if not ignore_unknown:
                t.check(False, f"{where}: id not in the DBC")
            continue
        if not t.check(len(data) == expected_len(msg, data), f"{where}: length {len(data)}"):
            continue
        try:
            dec = decode(db, fid, data)
        except Exception as e:
            t.check(False, f"{where}: cantools cannot decode: {e}")
            continue
        t.check(dec.get("CRC") == frame_crc(fid, data),
                f"{where}: CRC 0x{data[0]:02X}, computed 0x{frame_crc(fid, data):02X}")
        for s in msg.signals:
            v = dec.get(s.name)
            if v is None or isinstance(v, str) or str(v) == "Invalid":
                continue
            half = 0.5 * abs(s.scale)
            if s.minimum is not None and s.maximum is not None:
                t.check(s.minimum - half <= float(v) <= s.maximum + half,
                        f"{where}: {msg.name}.{s.name} = {v} outside [{s.minimum}, {s.maximum}]")
        c = dec.get("Counter")
        if c is None:  # frames without a rolling counter (the configuration handshake)
            continue
        if fid in last_counter and c != (last_counter[fid] + 1) & 0xFF:
            gaps += 1
        last_counter[fid] = c
    print(f"candump: {len(last_counter)} frame ids, {gaps} counter discontinuities (lost/repeated frames)"
          + (f", {unknown} frames with ids outside the DBC" if unknown else ""))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dbc", default=DBC)
    ap.add_argument("--frames", help="JSON-lines dump from the dump_frames example")
    ap.add_argument("--candump", help="candump -L log to decode and CRC-check")
    ap.add_argument("--ignore-unknown", action="store_true",
                    help="candump mode: count frames with ids outside the DBC instead of failing")
    a = ap.parse_args()
    db = cantools.database.load_file(a.dbc)  # strict: overlapping / out-of-frame signals fail
    t = Tally(shown_max=40)
    if a.candump:
        check_candump(db, a.candump, t, a.ignore_unknown)
    else:
        if a.frames:
            with open(a.frames) as f:
                text = f.read()
        else:
            text = subprocess.run(
                ["cargo", "run", "-q", "-p", "maglev-shared", "--example", "dump_frames"],
                cwd=ROOT, check=True, stdout=subprocess.PIPE, text=True).stdout
        records = [json.loads(l) for l in text.splitlines() if l.strip()]
        t.check(len(records) > 100, f"only {len(records)} frames in the dump")
        check_dump(db, records, t)
    print(f"{t.passed} passed, {t.failed} failed")
    return 1 if t.failed else 0


if __name__ == "__main__":
    sys.exit(main())
