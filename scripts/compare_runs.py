#!/usr/bin/env python3
"""Compare two `host-sim run` output directories figure by figure (issue 16).

usage: compare_runs.py BEFORE_DIR AFTER_DIR [--tol 1e-12]

Every numeric field of summary.json (except wall time and real-time factor) and every value of
timeseries.csv are compared; prints the largest relative difference of each and exits 1 if any
summary figure differs by more than --tol (relative to max(|before|, tiny)).
"""
import csv
import json
import sys

SKIP = {"wall_s", "realtime_factor", "files_after_s", "service"}


def flat(prefix, v, out):
    if isinstance(v, dict):
        for k, x in v.items():
            flat(f"{prefix}.{k}" if prefix else k, x, out)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            flat(f"{prefix}[{i}]", x, out)
    elif isinstance(v, bool) or v is None or isinstance(v, str):
        out[prefix] = v
    elif isinstance(v, (int, float)):
        out[prefix] = float(v)


def rel(a, b):
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def main():
    args = sys.argv[1:]
    tol = 1e-12
    if "--tol" in args:
        i = args.index("--tol")
        tol = float(args[i + 1])
        del args[i : i + 2]
    before, after = args
    sa, sb = {}, {}
    flat("", json.load(open(f"{before}/summary.json")), sa)
    flat("", json.load(open(f"{after}/summary.json")), sb)
    worst = 0.0
    bad = []
    for k in sorted(set(sa) | set(sb)):
        if k.split(".")[0] in SKIP or k.split("[")[0] in SKIP:
            continue
        a, b = sa.get(k), sb.get(k)
        if isinstance(a, float) and isinstance(b, float):
            r = rel(a, b)
            worst = max(worst, r)
            if r > tol:
                bad.append((k, a, b, r))
        elif a != b:
            bad.append((k, a, b, float("inf")))
    ts_worst = 0.0
    ts_col = ""
    with open(f"{before}/timeseries.csv") as fa, open(f"{after}/timeseries.csv") as fb:
        ra, rb = csv.reader(fa), csv.reader(fb)
        ha, hb = next(ra), next(rb)
        if ha != hb:
            print("timeseries headers differ")
            sys.exit(1)
        rows = 0
        for xa, xb in zip(ra, rb):
            rows += 1
            for name, a, b in zip(ha, xa, xb):
                if a == b:
                    continue
                r = rel(float(a), float(b))
                # deviation relative to the column's scale is what matters for tiny values
                if r > ts_worst:
                    ts_worst, ts_col = r, name
    print(f"summary: largest relative difference {worst:.3e} over {len(sa)} fields")
    print(f"timeseries: {rows} rows, largest relative difference {ts_worst:.3e} ({ts_col or '-'})")
    for k, a, b, r in bad:
        print(f"  DIFF {k}: {a} -> {b} (rel {r:.3e})")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
