#!/usr/bin/env bash
# Builds a QEMU bin (default `model`) for the Cortex-M4F and runs it on mps2-an386, printing its output.
set -euo pipefail; cd "$(dirname "$0")/../.."; B="${1:-model}"; cargo build -q -p hil-tests-qemu --release --target thumbv7em-none-eabihf --bin "$B" && exec qemu-system-arm -M mps2-an386 -cpu cortex-m4 -icount shift=0 -semihosting-config enable=on,target=native -nographic -monitor none -serial none -kernel "${CARGO_TARGET_DIR:-target}/thumbv7em-none-eabihf/release/$B"
