#!/usr/bin/env bash
# Real SocketCAN test for kernels without CAN (like CI's): boots a Debian kernel under
# qemu (TCG, no KVM) with a busybox initramfs, loads can/can-raw/can-dev/vcan, creates
# vcan0 and runs host-bridge's SocketCAN integration tests there, with candump/cansend: the
# bridge (`run`, `send`) and the station (`serve --can vcan0 --http 127.0.0.1:0`: its state
# from cansend's frames over HTTP, a POSTed command as sealed InstructorCmd frames in candump).
# Prints the VM console; exits 0 only if the VM printed the PASS marker in time.
#
# Env: VM_TIMEOUT (s, default 300), CARGO_TARGET_DIR (cache lives in $CARGO_TARGET_DIR/vm-cache),
# VM_BRIDGE_BIN and VM_SOCKETCAN_TEST_BIN (binaries built already; else built here).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
target_dir=${CARGO_TARGET_DIR:-$root/target}
cache=$target_dir/vm-cache
timeout_s=${VM_TIMEOUT:-300}
t_start=$(date +%s)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$cache"

need() { command -v "$1" >/dev/null 2>&1 || { echo "vm-test: missing $1 (run scripts/setup.sh)" >&2; exit 1; }; }
for t in qemu-system-x86_64 cpio gzip dpkg-deb apt-get candump cansend python3 ldd strip; do need "$t"; done
[ -x /bin/busybox ] || { echo "vm-test: missing /bin/busybox (busybox-static)" >&2; exit 1; }

# 1. The bridge and its SocketCAN test, host builds (their shared libraries go into the
#    initramfs with them): from VM_BRIDGE_BIN and VM_SOCKETCAN_TEST_BIN when the caller
#    built them already (scripts/test-all.sh, from its one workspace build), else built
#    here, as `cargo test` builds them.
bridge_bin=${VM_BRIDGE_BIN:-}
test_bin=${VM_SOCKETCAN_TEST_BIN:-}
if [ -z "$bridge_bin" ] || [ -z "$test_bin" ]; then
  echo "vm-test: building host-bridge and its socketcan test"
  found=$(cd "$root" && cargo test -q -p host-bridge --test socketcan --no-run --locked --message-format=json \
    | python3 "$root/scripts/cargo-artifacts.py" host-bridge:bin socketcan:test)
  bridge_bin=$(sed -n 's/^host-bridge:bin=//p' <<<"$found")
  test_bin=$(sed -n 's/^socketcan:test=//p' <<<"$found")
fi
[ -x "$bridge_bin" ] && [ -x "$test_bin" ] || { echo "vm-test: no binaries (bridge '$bridge_bin', test '$test_bin')" >&2; exit 1; }

# 2. Debian kernel + modules, unpacked into the cache, never installed.
kdir=$cache/kernel
if ! ls "$kdir"/boot/vmlinuz-* >/dev/null 2>&1; then
  pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  if [ -z "$pkg" ] && [ "$(id -u)" -eq 0 ]; then
    apt-get update -qq
    pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  fi
  [ -n "$pkg" ] || { echo "vm-test: cannot resolve linux-image-amd64 (apt-get update?)" >&2; exit 1; }
  echo "vm-test: downloading $pkg (cached in $cache)"
  rm -rf "$cache/deb" && mkdir -p "$cache/deb"
  (cd "$cache/deb" && apt-get download -q "$pkg" >/dev/null)
  rm -rf "$kdir.tmp" "$kdir" && mkdir -p "$kdir.tmp"
  dpkg-deb -x "$cache"/deb/*.deb "$kdir.tmp"
  # Keep only what the VM needs (the package unpacks to ~400 MB).
  mkdir -p "$kdir/boot" && cp "$kdir.tmp"/boot/vmlinuz-* "$kdir/boot/"
  (cd "$kdir.tmp" && find lib/modules \( -path '*/net/can/*' -o -path '*/drivers/net/can/*' \) -name '*.ko*' \
     | cpio -pdm --quiet "$kdir")
  rm -rf "$kdir.tmp" "$cache/deb"
fi
vmlinuz=$(ls "$kdir"/boot/vmlinuz-* | head -1)
kver=${vmlinuz##*/vmlinuz-}
mods=$kdir/lib/modules/$kver/kernel
can_modules="net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan" # load order

# 3. Initramfs: busybox, modules (decompressed: busybox insmod may not read .xz), can-utils,
#    the bridge and its test, all with their shared libraries, and /init.
rd=$work/rd
mkdir -p "$rd"/{bin,sbin,proc,sys,dev,tmp,modules,usr/bin}
cp /bin/busybox "$rd/bin/busybox"
for m in $can_modules; do
  name=${m##*/}
  if [ -f "$mods/$m.ko" ]; then cp "$mods/$m.ko" "$rd/modules/$name.ko"
  elif [ -f "$mods/$m.ko.xz" ]; then xz -dc "$mods/$m.ko.xz" >"$rd/modules/$name.ko"
  elif [ -f "$mods/$m.ko.zst" ]; then zstd -qdc "$mods/$m.ko.zst" >"$rd/modules/$name.ko"
  else echo "vm-test: module $m not in $kver" >&2; exit 1; fi
done
libs() { # the shared libraries of $1, the loader included, into the initramfs
  for lib in $(ldd "$1" | grep -o '/[^ ]*\.so[^ ]*'); do
    mkdir -p "$rd$(dirname "$lib")" && cp -L "$lib" "$rd$lib"
  done
}
for t in candump cansend; do
  cp "$(command -v $t)" "$rd/bin/$t"
  libs "$(command -v $t)"
done
libs "$bridge_bin"
libs "$test_bin"
strip -o "$rd/bin/host-bridge" "$bridge_bin" 2>/dev/null || cp "$bridge_bin" "$rd/bin/host-bridge"
strip -o "$rd/bin/socketcan-test" "$test_bin" 2>/dev/null || cp "$test_bin" "$rd/bin/socketcan-test"
cat >"$rd/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin:/usr/bin HOME=/tmp
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev; mount -t tmpfs tmp /tmp
ok=1
for m in can can-raw can-dev vcan; do insmod /modules/$m.ko || { echo "insmod $m failed"; ok=0; }; done
ip link set up lo
ip link add dev vcan0 type vcan && ip link set up vcan0 || { echo "cannot create vcan0"; ok=0; }
if [ $ok = 1 ]; then
  # Heartbeats only, and exit after 5 so the log is flushed before the test reads it.
  candump -L -n 5 vcan0,010:7FF >/tmp/candump.log 2>&1 &
  { CANDUMP_LOG=/tmp/candump.log HOST_BRIDGE_BIN=/bin/host-bridge \
      /bin/socketcan-test --nocapture --test-threads=1; echo "socketcan-test exit $?"; } 2>&1 | tee /tmp/test.out
  grep -q '^socketcan-test exit 0$' /tmp/test.out || ok=0
  grep -q ' 010#' /tmp/candump.log || { echo "candump saw no heartbeat"; ok=0; }
  # Both tests ran for real (a test that skips passes too).
  grep -q 'station on vcan0: PASS' /tmp/test.out || { echo "the station test did not run"; ok=0; }
  grep -q "candump saw the station's InstructorCmd: 3 sealed frames" /tmp/test.out || { echo "candump saw no station command"; ok=0; }
  echo "--- candump -L (heartbeats):"; cat /tmp/candump.log
fi
if [ $ok = 1 ]; then echo "VM-SOCKETCAN-TEST: PASS"; else echo "VM-SOCKETCAN-TEST: FAIL"; fi
poweroff -f
EOF
chmod +x "$rd/init"
(cd "$rd" && find . | cpio -o -H newc --quiet | gzip -1) >"$work/initrd.gz"

# 4. Boot. TCG only: CI has no KVM. Console on ttyS0 (stdio), panic=-1 + -no-reboot: a
#    crash ends qemu instead of hanging; `timeout` bounds everything else.
echo "vm-test: booting $kver under qemu (TCG), timeout ${timeout_s}s"
log=$work/console.log
set +e
timeout "$timeout_s" qemu-system-x86_64 -accel tcg -m 512 -smp 1 -nographic -no-reboot \
  -kernel "$vmlinuz" -initrd "$work/initrd.gz" \
  -append "console=ttyS0 panic=-1 quiet loglevel=3 rdinit=/init" </dev/null 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
set -e
elapsed=$(( $(date +%s) - t_start ))
if grep -q 'VM-SOCKETCAN-TEST: PASS' "$log"; then
  echo "vm-test: PASS in ${elapsed}s"
  exit 0
fi
[ "$status" -eq 124 ] && echo "vm-test: TIMEOUT after ${timeout_s}s" >&2
echo "vm-test: FAIL (qemu status $status, ${elapsed}s)" >&2
exit 1
