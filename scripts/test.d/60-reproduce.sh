#!/usr/bin/env bash
# End to end through the CLI: `host-sim reproduce --quick` (all the paper's studies on a coarse
# grid) and a short `host-sim sweep`, with the binaries stage 10 built (profile test, optimised).
# The physics behind the report's findings is asserted in tests/tests/studies.rs; here the report
# must be complete: every section and figure present, no failed run.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --locked --profile test -p maglev-host-sim --bins
B=target/debug/host-sim
out=target/ci-reproduce
rm -rf "$out" target/ci-sweep
$B reproduce --quick --out "$out" >"$out.log" 2>&1 || { cat "$out.log"; echo "reproduce failed"; exit 1; }
tail -n 1 "$out.log"
pass=0; fail=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }
for sec in "TR06 verification" "Ziegler–Nichols tuning" "No wind, 150–600" "Transition length" "Mean wind speed" \
           "with and without the LQR" "Time histories at 350" "Stability of the literal model" "claims and this run" \
           "Gap-holding law beside the paper's law: a_v,max" "Gap-holding law: the force beyond the weight" \
           "Gap-holding law: the EMS-MG's gap half-band against the rigid-car bound" \
           "Gap-holding law beside the paper's law: gap histories"; do
  check "REPORT.md section '$sec'" "grep -q \"$sec\" $out/REPORT.md"
done
for png in fig07-tr06-midspan fig08-tr06-accel fig10-ems-mg-zn fig11-av-v-nowind fig12-amid-v-nowind fig14-transition \
           fig16-wind-speed fig17-av-v-wind fig18-amid-v-wind fig19-gmax fig20-eds-mg-accel fig21-ems-mg-accel gaps-ems-mg extra-chi \
           gaplaw-av-v-ems-mg gaplaw-av-v-ems-mg-gap gaplaw-av-v-eds-mg gaplaw-av-v-eds-mg-gap gaplaw-effort gaplaw-bound-ems-mg \
           gaplaw-gaps-ems-mg-350 gaplaw-gaps-ems-mg-600 gaplaw-gaps-eds-mg-350 gaplaw-gaps-eds-mg-600; do
  check "$png.png is a PNG" "head -c 8 $out/$png.png | od -An -tx1 | grep -q '89 50 4e 47'"
  check "report.html embeds $png.png" "grep -q 'data-file=\"$png.png\"><img' $out/report.html"
done
check "no failed runs" "! grep -q 'runs failed' $out/REPORT.md"
# The gap-law section: its findings rows (computed verdicts, some of which differ today), the
# 600 km/h table of both laws and the bound's table with its LP cost.
for row in "Gap law: safety" "Gap law: ride" "Gap law: EDS-MG" "Gap law: EMS-MG" "Gap law: EDS-MG stabilised" \
           "Gap law: effort (cf. Fig. 19)" "Gap law: bound" "Gap law: histories"; do
  check "findings row '$row'" "grep -q \"^| $row |\" $out/REPORT.md"
done
check "600 km/h table: paper law and gap law rows" "grep -q '| EMS-MG | paper law (PID, Eq. 5) |' $out/REPORT.md && grep -q '| EDS-MG | gap law |' $out/REPORT.md"
check "bound table with its LP cost" "grep -q '| law / bound |' $out/REPORT.md && grep -q 'LPs took' $out/REPORT.md"
# report.html read with Python's own HTML parser: every figure of REPORT.md embedded (decoding to
# the PNG's bytes), the same sections, every verdict.
check "report.html embeds every figure" "python3 scripts/check-report-html.py $out"
$B sweep hil-configs/ems-mg.toml --speeds 150:600:150 --set guideway.spans=4 --jobs 2 --out target/ci-sweep >/dev/null 2>&1
check "sweep.csv has a header and 4 rows" "[ \$(wc -l < target/ci-sweep/sweep.csv) -eq 5 ]"
check "sweep plots" "[ -s target/ci-sweep/a_v_max-v.png ] && [ -s target/ci-sweep/a_max-v.png ]"
# The sweep's report.html rendered by headless Chromium: every figure of its REPORT.md decoded on
# the page; the screenshot stays in target/ci-sweep/report.png.
python3 scripts/check-report-chromium.py target/ci-sweep --screenshot target/ci-sweep/report.png >target/ci-sweep/chromium.txt 2>&1 || true
cat target/ci-sweep/chromium.txt
check "sweep report.html renders in Chromium with every figure" "tail -n 1 target/ci-sweep/chromium.txt | grep -q ' 0 failed$'"
check "sweep report.html embeds every figure (HTML parser)" "python3 scripts/check-report-html.py target/ci-sweep"
# host-sim faults (two cases on inproc): faults.md beside a report.html checked the same two ways.
$B faults hil-configs/ems-mg.toml --cases gap_dropout,amplifier_dead --links inproc --out target/ci-faults --force >target/ci-faults.log 2>&1 || { cat target/ci-faults.log; }
check "faults wrote faults.md, faults.xml and report.html" "[ -s target/ci-faults/faults.md ] && [ -s target/ci-faults/faults.xml ] && [ -s target/ci-faults/report.html ]"
check "faults report.html has every table row of faults.md (HTML parser)" "python3 scripts/check-report-html.py target/ci-faults --md faults.md"
python3 scripts/check-report-chromium.py target/ci-faults --md faults.md --screenshot target/ci-faults/report.png >target/ci-faults/chromium.txt 2>&1 || true
cat target/ci-faults/chromium.txt
check "faults report.html renders in Chromium" "tail -n 1 target/ci-faults/chromium.txt | grep -q ' 0 failed$'"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
