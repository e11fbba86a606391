#!/usr/bin/env bash
# The vcan closed-loop test over real SocketCAN, inside a QEMU guest (the host kernel of the
# development and CI machines has no AF_CAN). See scripts/vcan-guest/README.md.
#
#   scripts/vcan-guest/run.sh [--no-build] [--smoke]
#
# 1. builds host-sim + maglev-ctl (the workspace's dev build, normally already there);
# 2. fetches the Debian kernel package with `apt-get download` (cached in .guest/cache),
#    extracts the uncompressed vmlinux and the four CAN modules;
# 3. packs an initramfs: busybox-static, can-utils' candump/cansend with their shared libs,
#    the binaries with their shared libraries, a short scenario, /init and guest-test.sh;
# 4. boots qemu-system-x86_64 (TCG, recipe flags) under `timeout`; /init runs guest-test.sh
#    (the same script a desktop with vcan runs natively), prints a result line and exits QEMU
#    through isa-debug-exit;
# 5. requires BOTH the QEMU exit status 1 (= guest rc 0) and the line `VCAN-GUEST-RESULT: PASS`,
#    copies the candump -L log out of the console (gzip + base64 between markers) and decodes it
#    on the host with `scripts/dbc_crosscheck.py --candump`.
# --smoke: only the can-utils FD/classic round trip (no maglev binaries, no build).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
HERE="$ROOT/scripts/vcan-guest"
GUEST_DIR="${MAGLEV_GUEST_DIR:-$ROOT/.guest}"
TIMEOUT_S="${MAGLEV_GUEST_TIMEOUT_S:-240}"
BUILD=1
MODE=full
for arg in "$@"; do
  case "$arg" in
    --no-build) BUILD=0 ;;
    --smoke) MODE=smoke; BUILD=0 ;;
    *) echo "vcan-guest: unknown argument '$arg' (use --no-build, --smoke)" >&2; exit 2 ;;
  esac
done
log() { echo "vcan-guest: $*"; }
die() { echo "vcan-guest: FAIL: $*" >&2; exit 1; }
t0=$(date +%s)

for tool in qemu-system-x86_64 busybox candump cansend gzip xz dpkg-deb apt-cache base64; do
  command -v "$tool" >/dev/null 2>&1 || die "'$tool' not found: run scripts/setup.sh (qemu-system-x86, busybox-static, can-utils)"
done
ldd "$(command -v busybox)" >/dev/null 2>&1 && die "busybox is dynamic: install busybox-static"

# ---- 1. binaries ----------------------------------------------------------------------------
# The workspace's own host-sim and maglev-ctl (the test stage before this one has built them,
# so this is normally a no-op), copied into the guest with the shared libraries they load.
# (A crt-static build as in the recipe needs a second full build of the dependency tree and,
# with the plots' freetype/fontconfig archives, segfaulted at start; see README.md.)
# Profile `test` by default: the one `cargo test --workspace` (stage 10) built them with, so
# this build is a no-op in the test command (it lands in target/debug like the dev profile).
PROFILE="${MAGLEV_GUEST_PROFILE:-test}"
case "$PROFILE" in test|dev) BIN_DIR="$ROOT/target/debug" ;; *) BIN_DIR="$ROOT/target/$PROFILE" ;; esac
if [ "$BUILD" = 1 ]; then
  log "building host-sim + maglev-ctl (profile $PROFILE)"
  b0=$(date +%s)
  (cd "$ROOT" && cargo build --locked --profile "$PROFILE" -p maglev-host-sim --bins) || die "build failed"
  log "build took $(( $(date +%s) - b0 )) s"
fi
if [ "$MODE" = full ]; then
  for b in host-sim maglev-ctl; do
    [ -x "$BIN_DIR/$b" ] || die "$BIN_DIR/$b missing (run without --no-build)"
  done
fi

# ---- 2. kernel + CAN modules -----------------------------------------------------------------
mkdir -p "$GUEST_DIR/cache"
resolve_kpkg() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-/ {print $2; exit}'; }
KPKG="$(resolve_kpkg)"
if [ -z "$KPKG" ] && ! ls "$GUEST_DIR"/cache/linux-image-*-amd64_*.deb >/dev/null 2>&1; then
  log "apt lists are empty: apt-get update"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq >/dev/null 2>&1 || true
  KPKG="$(resolve_kpkg)"
fi
if [ -z "$KPKG" ]; then
  KPKG="$(ls "$GUEST_DIR"/cache/linux-image-*-amd64_*.deb 2>/dev/null | head -1 | xargs -r basename | cut -d_ -f1)"
  [ -n "$KPKG" ] || die "cannot resolve the kernel package: run 'apt-get update' first"
fi
DEB="$(ls "$GUEST_DIR"/cache/"$KPKG"_*.deb 2>/dev/null | head -1 || true)"
if [ -z "$DEB" ]; then
  log "downloading $KPKG (apt-get download, ~70 MB, cached in $GUEST_DIR/cache)"
  (cd "$GUEST_DIR/cache" && apt-get download "$KPKG" >/dev/null 2>&1) || die "apt-get download $KPKG failed"
  DEB="$(ls "$GUEST_DIR"/cache/"$KPKG"_*.deb | head -1)"
fi
KDIR="$GUEST_DIR/kernel-$KPKG"
if [ ! -s "$KDIR/vmlinux" ] || [ ! -s "$KDIR/can-raw.ko" ]; then
  log "extracting vmlinux and CAN modules from $(basename "$DEB")"
  rm -rf "$KDIR.tmp" && mkdir -p "$KDIR.tmp"
  dpkg-deb --fsys-tarfile "$DEB" | tar -x -C "$KDIR.tmp" --wildcards './boot/vmlinuz-*' \
    '*/net/can/can.ko' '*/net/can/can-raw.ko' '*/drivers/net/can/dev/can-dev.ko' '*/drivers/net/can/vcan.ko'
  vmlinuz="$(ls "$KDIR.tmp"/boot/vmlinuz-* | head -1)"
  # The uncompressed kernel boots ~2 s faster under TCG: it is the xz stream inside vmlinuz.
  off="$(LC_ALL=C grep -obUaP '\xFD7zXZ\x00' "$vmlinuz" | head -1 | cut -d: -f1)"
  [ -n "$off" ] || die "no xz stream in $vmlinuz"
  tail -c +$((off + 1)) "$vmlinuz" | xz -dc --single-stream > "$KDIR.tmp/vmlinux" 2>/dev/null || true
  [ -s "$KDIR.tmp/vmlinux" ] || die "could not decompress vmlinux from $vmlinuz"
  for m in can-dev vcan can can-raw; do
    find "$KDIR.tmp/lib" -name "$m.ko" -exec cp {} "$KDIR.tmp/$m.ko" \;
    [ -s "$KDIR.tmp/$m.ko" ] || die "module $m.ko not in $KPKG"
  done
  rm -rf "$KDIR" && mkdir -p "$KDIR"
  mv "$KDIR.tmp"/vmlinux "$KDIR.tmp"/*.ko "$KDIR/" && rm -rf "$KDIR.tmp"
fi

# ---- 3. initramfs ----------------------------------------------------------------------------
RD="$GUEST_DIR/initramfs"
rm -rf "$RD" && mkdir -p "$RD"/{bin,sbin,usr/bin,lib/modules,lib64,lib/x86_64-linux-gnu,proc,sys,dev,tmp,run,opt/maglev}
cp "$(command -v busybox)" "$RD/bin/busybox"
cp "$KDIR"/*.ko "$RD/lib/modules/"
# Copy an executable and every shared library it loads (ldd) into the initramfs.
copy_libs() {
  ldd "$1" | awk '/=>/ {print $3} /^\t\/lib/ {print $1}' | while read -r lib; do
    [ -n "$lib" ] && [ -e "$lib" ] || continue
    [ -e "$RD$lib" ] || { mkdir -p "$RD$(dirname "$lib")" && cp -L "$lib" "$RD$lib"; }
  done
}
for tool in candump cansend; do
  cp "$(command -v "$tool")" "$RD/usr/bin/$tool"
  copy_libs "$(command -v "$tool")"
done
cp "$HERE/init.sh" "$RD/init" && chmod +x "$RD/init"
cp "$HERE/guest-test.sh" "$HERE/inject.awk" "$RD/opt/maglev/"
if [ "$MODE" = full ]; then
  for b in host-sim maglev-ctl; do
    strip -o "$RD/opt/maglev/$b" "$BIN_DIR/$b" 2>/dev/null || cp "$BIN_DIR/$b" "$RD/opt/maglev/$b"
    copy_libs "$BIN_DIR/$b"
  done
  # host-sim run draws PNG plots: fontconfig needs its configuration and a sans-serif font.
  if [ -d /etc/fonts ]; then
    mkdir -p "$RD/etc" && cp -rL /etc/fonts "$RD/etc/fonts"
  fi
  font="$(fc-match sans-serif --format='%{file}' 2>/dev/null || true)"
  [ -n "$font" ] && [ -f "$font" ] || die "no sans-serif font for the plots (apt-get install fonts-dejavu-core fontconfig)"
  mkdir -p "$RD$(dirname "$font")" && cp -L "$font" "$RD$font"
  SCEN="${MAGLEV_GUEST_SCENARIO:-$ROOT/hil-configs/rig-vcan.toml}"
  [ -f "$SCEN" ] || die "scenario $SCEN missing (set MAGLEV_GUEST_SCENARIO)"
  cp "$SCEN" "$RD/opt/maglev/scenario.toml"
fi
(cd "$RD" && find . | sort | busybox cpio -o -H newc 2>/dev/null | gzip -1) > "$GUEST_DIR/initramfs.cpio.gz"
log "initramfs $(du -h "$GUEST_DIR/initramfs.cpio.gz" | cut -f1)"

# ---- 4. boot ---------------------------------------------------------------------------------
# The recipe's machine, plus SSSE3/SSE4.x on the qemu64 model: the plots' font rasteriser
# (pathfinder_simd via font-kit) uses SSE4.1 unconditionally and trapped (invalid opcode) on
# plain qemu64.
CONSOLE="$GUEST_DIR/console.log"
log "booting the guest (TCG, timeout ${TIMEOUT_S} s); console in $CONSOLE"
b0=$(date +%s)
set +e
timeout "$TIMEOUT_S" qemu-system-x86_64 -accel tcg -M pc -cpu qemu64,+ssse3,+sse4.1,+sse4.2,+popcnt -m 512 -smp 1 \
  -nographic -nodefaults -no-user-config -no-reboot -serial stdio \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 \
  -kernel "$KDIR/vmlinux" -initrd "$GUEST_DIR/initramfs.cpio.gz" \
  -append "console=ttyS0 loglevel=3 panic=-1 mitigations=off MAGLEV_MODE=$MODE${MAGLEV_GUEST_TIMING:+ MAGLEV_TIMING=$MAGLEV_GUEST_TIMING}" \
  < /dev/null > "$CONSOLE" 2>&1
qrc=$?
set -e
log "guest ran $(( $(date +%s) - b0 )) s, qemu exit $qrc"
# Everything the guest printed outside the log blob, for the CI log.
sed -e '/^=== CANDUMP-BEGIN/,/^=== CANDUMP-END/d' -e 's/\r$//' "$CONSOLE" | grep -v '^$' | sed 's/^/  guest| /' || true

# ---- 5. verdict ------------------------------------------------------------------------------
result_line="$(tr -d '\r' < "$CONSOLE" | grep -a '^VCAN-GUEST-RESULT:' | tail -1 || true)"
case "$qrc" in
  1) ;;
  124) die "guest timed out after ${TIMEOUT_S} s (no result)" ;;
  0) die "guest powered off or panicked without a result (qemu exit 0)" ;;
  *) [ $(( qrc & 1 )) = 1 ] && die "guest tests failed: rc $(( qrc >> 1 )), ${result_line:-no result line}"
     die "qemu failed (exit $qrc)" ;;
esac
[ "$result_line" = "VCAN-GUEST-RESULT: PASS" ] || die "QEMU reported success but the result line is '${result_line:-missing}'"

OUT="$GUEST_DIR/out"
rm -rf "$OUT" && mkdir -p "$OUT"
tr -d '\r' < "$CONSOLE" | grep -a '^VCAN-GUEST-FIGURE:' | sed 's/^VCAN-GUEST-FIGURE: //' > "$OUT/figures.txt" || true
for name in $(tr -d '\r' < "$CONSOLE" | sed -n 's/^=== CANDUMP-BEGIN \([a-z0-9_.-]*\) ===$/\1/p'); do
  tr -d '\r' < "$CONSOLE" | sed -n "/^=== CANDUMP-BEGIN $name ===\$/,/^=== CANDUMP-END $name ===\$/p" |
    sed '1d;$d' | base64 -d | gzip -dc > "$OUT/$name" || die "could not decode log $name from the console"
  log "copied $name out of the guest: $(wc -l < "$OUT/$name") frames"
done
if [ "$MODE" = full ]; then
  bash "$HERE/dbc-check.sh" "$OUT" || die "the guest's candump logs do not decode as they must with hil-configs/maglev.dbc"
fi
[ -s "$OUT/figures.txt" ] && sed 's/^/vcan-guest: figure: /' "$OUT/figures.txt"
log "PASS ($MODE) in $(( $(date +%s) - t0 )) s"
count="$(tr -d '\r' < "$CONSOLE" | grep -a '^VCAN-GUEST-COUNT:' | tail -1 | sed 's/^VCAN-GUEST-COUNT: //')"
echo "vcan-guest: ${count:-1 passed, 0 failed}"
