#!/usr/bin/env bash
# The whole test run (README command 2, and what CI runs): installs what is missing, then
# format, lints for host and target, all tests, the target builds and the ecosystem checks.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
step() { printf '\n=== %s\n' "$*"; }

step "setup (installs only what is missing)"
bash scripts/setup.sh

# --- workspace ---
step "cargo fmt --check"
cargo fmt --all --check
step "clippy, host, all targets"
cargo clippy --workspace --all-targets --locked -- -D warnings
step "clippy, thumbv7em-none-eabihf (no_std crates)"
cargo clippy -p model-core -p protocol --target thumbv7em-none-eabihf --locked -- -D warnings
step "model-core builds for the Cortex-M4F (proves no_std)"
cargo build -p model-core --target thumbv7em-none-eabihf --release --locked
step "cargo test --workspace"
# In CI the station's browser test must run, not skip (chromium-headless-shell from setup).
HIL_BROWSER_REQUIRED="${CI:+1}" cargo test --workspace --locked

# --- firmware ---
step "firmware: clippy for the board target"
cargo clippy -p firmware --target thumbv7em-none-eabihf --release --locked -- -D warnings
cargo clippy -p firmware --target thumbv7em-none-eabihf --release --features defmt --locked -- -D warnings
step "firmware: board image size (flash <= 128 KiB, static RAM <= 32 KiB)"
bash firmware/check-size.sh

# --- qemu ---
step "hil-tests-qemu: model on the Cortex-M4F under QEMU, bit-compared with the host, instruction budget"
HIL_QEMU_REQUIRED="${CI:+1}" cargo test -p hil-tests-qemu --locked -- --nocapture

# --- protocol/host-bridge ---
step "protocol: worst-case bus load from the DBC (<= 30 % at 500 kbit/s)"
cargo test -p protocol --test bus_load --locked -- --nocapture
step "host-bridge: real SocketCAN in a qemu VM (Debian kernel, vcan, candump/cansend)"
bash host-bridge/vm/run-vm-test.sh
