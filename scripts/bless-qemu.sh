#!/usr/bin/env bash
# Runs the on-target QEMU tests, shows how each run's output differs from its expected file
# in hil-tests/qemu/expected/, and replaces the expected file with the new output. Review
# the diff: the state lines must only change with an intended change of the model or the
# Controller; the instruction counts and stack lines with any code change.
set -uo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
HIL_QEMU_REQUIRED=1 cargo test -p hil-tests-qemu --locked -- --nocapture > target/qemu-bless.log 2>&1
echo "cargo test -p hil-tests-qemu: exit $? (log: target/qemu-bless.log)"
for bin in model controller; do
  new="target/qemu-out/$bin.txt"
  old="hil-tests/qemu/expected/$bin.txt"
  [ -s "$new" ] || { echo "bless-qemu: no output for $bin (see the log)" >&2; exit 1; }
  if diff -u "$old" "$new"; then
    echo "$bin: unchanged"
  else
    cp "$new" "$old"
    echo "$bin: blessed $old"
  fi
done
