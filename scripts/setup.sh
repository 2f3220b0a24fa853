#!/usr/bin/env bash
# Installs what the full test run needs on a fresh Debian machine; skips what is there.
set -euo pipefail

rustup target add thumbv7em-none-eabihf
rustup component add clippy rustfmt llvm-tools

need_apt=()
command -v qemu-system-arm    >/dev/null 2>&1 || need_apt+=(qemu-system-arm)
command -v qemu-system-x86_64 >/dev/null 2>&1 || need_apt+=(qemu-system-x86)
command -v candump            >/dev/null 2>&1 || need_apt+=(can-utils)
[ -x /bin/busybox ] && /bin/busybox --list 2>/dev/null | grep -q '^ip$' || need_apt+=(busybox-static)
command -v cpio               >/dev/null 2>&1 || need_apt+=(cpio)
command -v readelf            >/dev/null 2>&1 || need_apt+=(binutils)   # VM test: strip, readelf
command -v xz                 >/dev/null 2>&1 || need_apt+=(xz-utils)   # VM test: .ko.xz modules
command -v chromium-headless-shell >/dev/null 2>&1 || need_apt+=(chromium-headless-shell)   # the station page's browser test
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: need Debian packages ${need_apt[*]} (run as root or install them)" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi

python3 -c 'import cantools, can' 2>/dev/null || python3 -m pip install -q cantools python-can
