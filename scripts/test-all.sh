#!/usr/bin/env bash
# The whole test run (README command 2, and what CI runs): installs what is missing, then
# format, lints for host and target, all tests, the target builds and the ecosystem checks.
#
# Each crate is compiled once per target and profile: clippy lints the workspace's crates
# while they are built for the tests (clippy-driver as the workspace's rustc wrapper), so
# lints and tests share one host build in the test profile, and a new host dependency adds
# its build once. The thumbv7em crates are checked by clippy and built by rustc itself,
# all in release: the board image and the QEMU bins must be the compiler's own code
# (clippy-driver turns MIR optimisations off), their sizes and instruction counts are
# pinned. The SocketCAN VM boots while the workspace tests run (it compiles nothing).
# Step times are printed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"

step_names=()
step_secs=()
step_t0=$(date +%s)
run_t0=$step_t0
end_step() {
  local now
  now=$(date +%s)
  if [ ${#step_names[@]} -gt 0 ]; then
    step_secs+=($((now - step_t0)))
  fi
  step_t0=$now
}
step() {
  end_step
  step_names+=("$*")
  printf '\n=== %s\n' "$*"
}
report() {
  local rc=$?
  end_step
  printf '\n=== step times (s)%s\n' "$([ $rc -eq 0 ] || echo ", failed with status $rc")"
  local i
  for i in "${!step_secs[@]}"; do
    printf '%6d  %s\n' "${step_secs[$i]}" "${step_names[$i]}"
  done
  printf '%6d  total\n' $(($(date +%s) - run_t0))
}
trap report EXIT

step "setup (installs only what is missing)"
bash scripts/setup.sh

target_dir=$(realpath -m "${CARGO_TARGET_DIR:-target}")
thumb=thumbv7em-none-eabihf

# Host builds lint the workspace's crates as they compile them, warnings as errors: what
# `cargo clippy --workspace --all-targets -- -D warnings` checks, in the tests' own build.
lint() {
  RUSTC_WORKSPACE_WRAPPER=$(rustup which clippy-driver) \
    CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__" "$@"
}

# --- workspace ---
step "cargo fmt --check"
cargo fmt --all --check
step "build + clippy, host: every target of the workspace (test profile)"
artifacts=$(mktemp)
lint cargo test --workspace --all-targets --no-run --locked --message-format=json-render-diagnostics >"$artifacts"

# --- the thumbv7em tree, release only ---
step "clippy, thumbv7em-none-eabihf: model-core, protocol, firmware and the board, without and with defmt"
cargo clippy -p model-core -p protocol -p firmware --target "$thumb" --release --locked -- -D warnings
cargo clippy -p firmware --target "$thumb" --release --features defmt --locked -- -D warnings
step "model-core builds for the Cortex-M4F (proves no_std)"
cargo build -p model-core --target "$thumb" --release --locked
step "firmware: board image with defmt, size (flash <= 128 KiB, static RAM <= 32 KiB)"
bash firmware/check-size.sh
step "hil-tests-qemu: the Cortex-M4F bins (model, controller) for the QEMU test"
cargo build -p hil-tests-qemu --target "$thumb" --release --bins --locked

# --- all tests; the VM test in parallel ---
step "cargo test --workspace (with QEMU M4F and doc tests), SocketCAN VM test alongside"
found=$(python3 scripts/cargo-artifacts.py host-bridge:bin socketcan:test bus_load:test <"$artifacts")
rm -f "$artifacts"
exe() { sed -n "s/^$1=//p" <<<"$found"; }
vm_log=$(mktemp)
VM_BRIDGE_BIN=$(exe host-bridge:bin) VM_SOCKETCAN_TEST_BIN=$(exe socketcan:test) \
  bash host-bridge/vm/run-vm-test.sh >"$vm_log" 2>&1 &
vm_pid=$!
# In CI the station's browser test and the QEMU run must run, not skip.
set +e
HIL_BROWSER_REQUIRED="${CI:+1}" HIL_QEMU_REQUIRED="${CI:+1}" HIL_QEMU_BIN_DIR="$target_dir/$thumb/release" \
  lint cargo test --workspace --all-targets --locked
tests=$?
[ $tests -ne 0 ] || lint cargo test --workspace --doc --locked
tests=$((tests + $?))
wait $vm_pid
vm=$?
set -e
step "host-bridge: real SocketCAN in a qemu VM (Debian kernel, vcan, candump/cansend), its log"
cat "$vm_log"
rm -f "$vm_log"
[ $tests -eq 0 ] || { echo "test-all: cargo test failed" >&2; exit 1; }
[ $vm -eq 0 ] || { echo "test-all: the VM test failed" >&2; exit 1; }

# --- figures the tests computed ---
step "QEMU M4F instruction counts (hil-tests-qemu, asserted against the budgets above)"
grep -h -e "insns:" -e "stack high water" target/qemu-out/*.txt
step "protocol: worst-case bus load from the DBC (<= 30 % at 500 kbit/s)"
# The test binary of the build above, run again to show its figure: another cargo
# selection would resolve features anew and rebuild part of the tree.
(cd protocol && "$(exe bus_load:test)" --nocapture)
