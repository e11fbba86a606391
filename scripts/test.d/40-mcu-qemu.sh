#!/usr/bin/env bash
# The firmware image in closed loop on the emulated MCU (QEMU mps2-an386, Cortex-M4F):
# 1. regenerate the vectors from the current host controller and plant (mcu_vectors);
# 2. build the image with them and run it under QEMU with semihosting: every command the image's
#    Controller produces must equal the host build's within f32 round-off (exit status 0 AND the
#    MCU_RESULT PASS marker; a timeout or a missing marker fails);
#    a negative control (one expected voltage perturbed) must make the image report FAIL;
# 3. the instruction budget per control tick for K = 2, 4, 8 (scripts/mcu/budget.sh --check).
set -euo pipefail
cd "$(dirname "$0")/../.."
source scripts/mcu/env.sh
mcu_need
vec="target/mcu-vectors"
t0=$(date +%s)
echo "40-mcu-qemu: vectors from the host closed loop -> $vec"
bash scripts/mcu/vectors.sh "$vec"
if ! cmp -s "$vec/k4.bin" tests/vectors/k4.bin || ! cmp -s "$vec/k4_params.rs" tests/vectors/k4_params.rs; then
  echo "40-mcu-qemu: note: tests/vectors/ is an older snapshot than the current controller/plant" \
       "(refresh: cargo run -p maglev-tests --bin mcu_vectors)"
fi
t1=$(date +%s)
echo "40-mcu-qemu: negative control: one expected voltage off by 0.05 V must fail the run"
bad="target/mcu-vectors-bad"
rm -rf "$bad"; cp -r "$vec" "$bad"
python3 - "$bad/k4.bin" <<'PY'
import struct, sys
path = sys.argv[1]
b = bytearray(open(path, 'rb').read())
header, sample, command = 11 * 4, 96, 64   # vectors FORMAT_VERSION 3
off = header + 100 * (sample + command) + sample + 16   # tick 100, command.voltage_v[0]
v = struct.unpack_from('<f', b, off)[0]
struct.pack_into('<f', b, off, v + 0.05)
open(path, 'wb').write(bytes(b))
PY
log="$(bash scripts/mcu/build.sh "$bad" 2>&1)" || { echo "$log"; echo "40-mcu-qemu: image build failed" >&2; exit 1; }
set +e; neg="$(bash scripts/mcu/run.sh 0 2>&1)"; rc=$?; set -e
if [ $rc -ne 1 ] || ! grep -q "^first mismatch K=4 tick=100:" <<<"$neg" || ! grep -q "^MCU_RESULT FAIL" <<<"$neg"; then
  echo "$neg"; echo "40-mcu-qemu: the negative control did not fail as it must (exit $rc)" >&2; exit 1
fi
echo "40-mcu-qemu: negative control failed as it must: $(grep '^case K=4' <<<"$neg" | cut -d' ' -f1-6)"
log="$(bash scripts/mcu/build.sh "$vec" 2>&1)" || { echo "$log"; echo "40-mcu-qemu: image build failed" >&2; exit 1; }
grep -E 'text|maglev-mcu$' <<<"$log" || true
t2=$(date +%s)
echo "40-mcu-qemu: closed loop on QEMU mps2-an386 (-icount shift=0)"
bash scripts/mcu/run.sh 0
t3=$(date +%s)
echo "40-mcu-qemu: instruction budget"
bash scripts/mcu/budget.sh --check --no-build
t4=$(date +%s)
echo "40-mcu-qemu: vectors $((t1 - t0)) s, image $((t2 - t1)) s, QEMU run $((t3 - t2)) s, budget $((t4 - t3)) s"
