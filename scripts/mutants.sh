#!/usr/bin/env bash
# Mutation testing of the firmware's safety modules with cargo-mutants: every mutant the
# firmware tests do not catch is printed (missed.txt), with the totals. Long (each mutant
# rebuilds and runs the firmware tests); not part of CI.
#   bash scripts/mutants.sh [FILE ...]      default: the safety modules and the assists below
#   MUTANTS_JOBS=N (default 2) builds and tests N mutants at once; each test run may take
#   120 s (the tests are 10-20x slower on a loaded machine than in the baseline run).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
command -v cargo-mutants >/dev/null 2>&1 || cargo install --locked cargo-mutants
files=("$@")
if [ ${#files[@]} -eq 0 ]; then
  files=(safety interlocks zones cylinder levers link spreader drives zero_interlock assists envelope)
  files=("${files[@]/#/firmware/src/}")
  files=("${files[@]/%/.rs}")
fi
args=()
for f in "${files[@]}"; do args+=(--file "$f"); done
out=target/mutants
cargo mutants -p firmware --test-package firmware "${args[@]}" --output "$out" --timeout 120 -j "${MUTANTS_JOBS:-2}" || true
for k in caught missed timeout unviable; do
  printf '%-9s %s\n' "$k" "$(wc -l < "$out/mutants.out/$k.txt" 2>/dev/null || echo 0)"
done
echo "missed mutants: $out/mutants.out/missed.txt"
