#!/bin/busybox sh
# /init of the vcan test guest (packed by scripts/vcan-guest/run.sh). Mounts the basics, loads the
# CAN modules (plain .ko, no modules.dep: order can-dev, vcan, can, can-raw), creates vcan0, runs
# /opt/maglev/guest-test.sh, prints `VCAN-GUEST-RESULT: PASS|FAIL rc=N` and leaves QEMU through
# isa-debug-exit (QEMU exit status = rc*2+1, so 1 = pass).
/bin/busybox mkdir -p /bin /sbin /usr/bin /usr/sbin
/bin/busybox --install -s
export PATH=/usr/bin:/bin:/sbin:/usr/sbin HOME=/tmp XDG_CACHE_HOME=/tmp/cache RUST_BACKTRACE=1
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
mount -t tmpfs tmpfs /tmp
ip link set lo up

finish() {
  rc=$1
  echo "VCAN-GUEST-RESULT: $([ "$rc" = 0 ] && echo PASS || echo "FAIL rc=$rc")"
  sync
  printf "\\$(printf %o "$rc")" | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null
  # Not reached when isa-debug-exit is present; a plain poweroff means "no result" to run.sh.
  poweroff -f
}

for m in can-dev vcan can can-raw; do
  insmod /lib/modules/$m.ko || { echo "init: insmod $m.ko failed"; finish 3; }
done
ip link add dev vcan0 type vcan && ip link set vcan0 up || { echo "init: cannot create vcan0"; finish 4; }
echo "init: vcan0 up, mtu $(cat /sys/class/net/vcan0/mtu), $(uname -r), $(grep -c ^processor /proc/cpuinfo) cpu"

cd /tmp
sh /opt/maglev/guest-test.sh --guest --mode "${MAGLEV_MODE:-full}" --iface vcan0 --bin /opt/maglev \
  --scenario /opt/maglev/scenario.toml --out /tmp/out ${MAGLEV_TIMING:+--timing "$MAGLEV_TIMING"}
finish $?
