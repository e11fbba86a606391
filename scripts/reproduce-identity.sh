#!/usr/bin/env bash
# Compare two `host-sim reproduce` output directories: REPORT.md byte for byte (after masking the
# two wall-clock times, which differ from run to run), every PNG byte for byte (or, failing that,
# pixel for pixel: the decompressed image data), every CSV without its wall_s column.
# Usage: scripts/reproduce-identity.sh BASELINE_DIR NEW_DIR   (exit 0 when identical)
set -euo pipefail
base=${1:?baseline dir}; new=${2:?new dir}
fail=0
mask() { sed -E 's/([0-9]+ jobs, )[0-9.]+ s wall/\1<wall> s wall/; s/^Total wall time [0-9.]+ s\./Total wall time <wall> s./' "$1"; }
if cmp -s <(mask "$base/REPORT.md") <(mask "$new/REPORT.md"); then
  n=$(diff "$base/REPORT.md" "$new/REPORT.md" | grep -c '^<' || true)
  echo "REPORT.md: identical ($(wc -c <"$new/REPORT.md") bytes; $n line(s) differ only in the masked wall times)"
else
  echo "REPORT.md: DIFFERS"; diff <(mask "$base/REPORT.md") <(mask "$new/REPORT.md") | head -40; fail=1
fi
png_pixels() { # the concatenated, decompressed IDAT data of a PNG (its filtered scanlines) + IHDR
  python3 - "$1" <<'EOF'
import sys, zlib, struct, hashlib
d = open(sys.argv[1], 'rb').read(); i = 8; idat = b''; ihdr = b''
while i < len(d):
    n, t = struct.unpack('>I4s', d[i:i + 8]); c = d[i + 8:i + 8 + n]; i += 12 + n
    if t == b'IHDR': ihdr = c
    if t == b'IDAT': idat += c
print(hashlib.sha256(ihdr + zlib.decompress(idat)).hexdigest())
EOF
}
same=0; pix=0
for f in "$base"/*.png; do
  g="$new/$(basename "$f")"
  if [ ! -f "$g" ]; then echo "$(basename "$f"): MISSING in $new"; fail=1
  elif cmp -s "$f" "$g"; then same=$((same + 1))
  elif [ "$(png_pixels "$f")" = "$(png_pixels "$g")" ]; then pix=$((pix + 1)); echo "$(basename "$f"): pixel-identical (bytes differ)"
  else echo "$(basename "$f"): DIFFERS"; fail=1; fi
done
extra=$(comm -13 <(cd "$base" && ls *.png | sort) <(cd "$new" && ls *.png | sort) | tr '\n' ' ')
echo "PNG: $same byte-identical, $pix pixel-identical, of $(ls "$base"/*.png | wc -l)${extra:+; new only: $extra}"
for f in "$base"/*.csv; do
  g="$new/$(basename "$f")"
  col=$(head -1 "$f" | tr ',' '\n' | grep -nx wall_s | cut -d: -f1)
  if cmp -s <(cut -d, -f"$col" --complement "$f") <(cut -d, -f"$col" --complement "$g"); then
    echo "$(basename "$f"): identical except wall_s"
  else echo "$(basename "$f"): DIFFERS"; fail=1; fi
done
[ "$fail" -eq 0 ] && echo "IDENTICAL" || echo "NOT IDENTICAL"
exit "$fail"
