#!/usr/bin/env bash
# Profile-guided build of the SITL, and the host-speed shift with and without it.
#
#   scripts/pgo.sh [RUNS]      RUNS shift runs per binary and round (default 5), two rounds
#
# Trains on the default cycle (`sitl`, 209 s simulated), measures on the 10-minute shift
# (`sitl shift`): different runs of the same Controller code. Needs llvm-profdata from the
# rustup component llvm-tools (`rustup component add llvm-tools`). The profile-guided binary
# must compute what the plain one does: the script fails if their summaries differ in
# anything but the CPU figures. Builds go to $CARGO_TARGET_DIR (or target/) under pgo-gen/
# and pgo-use/; about 6 minutes on 2 cores from clean.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
case $runs in '' | *[!0-9]* | 0) echo "pgo: RUNS must be a positive whole number, not '$runs'" >&2; exit 2 ;; esac

target=${CARGO_TARGET_DIR:-$PWD/target}
prof=$target/pgo-profile
profdata=$(ls "$(rustc --print sysroot)"/lib/rustlib/*/bin/llvm-profdata 2>/dev/null | head -1 || true)
if [ -z "$profdata" ]; then
    echo "pgo: llvm-profdata not found; install it with: rustup component add llvm-tools" >&2
    exit 1
fi
rm -rf "$prof"
mkdir -p "$prof"

echo "pgo: 1/4 instrumented build" >&2
RUSTFLAGS="-Cprofile-generate=$prof/build" \
    cargo build --release --quiet -p hil-tests --bin sitl --target-dir "$target/pgo-gen"
echo "pgo: 2/4 training run (the default cycle)" >&2
LLVM_PROFILE_FILE="$prof/train-%p.profraw" "$target/pgo-gen/release/sitl" > /dev/null 2>&1
"$profdata" merge -o "$prof/sitl.profdata" "$prof"/train-*.profraw
echo "pgo: 3/4 plain and profile-guided builds" >&2
cargo build --release --quiet -p hil-tests --bin sitl
RUSTFLAGS="-Cprofile-use=$prof/sitl.profdata" \
    cargo build --release --quiet -p hil-tests --bin sitl --target-dir "$target/pgo-use"

plain=$target/release/sitl
pgo=$target/pgo-use/release/sitl
echo "pgo: 4/4 the shift, $runs runs per binary, two rounds alternating (the machine's speed drifts)" >&2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for round in 1 2; do
    for b in plain pgo; do
        bin=$plain
        [ $b = pgo ] && bin=$pgo
        "$bin" shift --runs "$runs" > "$out/$b-$round.txt" 2> /dev/null
        echo "  round $round, $b: $(grep 'host CPU of the shift' "$out/$b-$round.txt" | sed 's/^ *host CPU of the shift *//')"
        echo "    its Controller's ticks alone: $(grep "Controller's ticks alone" "$out/$b-$round.txt" | sed "s/^ *the Controller's ticks alone *//")"
    done
done
# Everything but the CPU figures must agree: the optimisation may not change a bit.
strip_cpu() { grep -v -e 'host CPU' -e "Controller's ticks alone" "$1"; }
if ! diff <(strip_cpu "$out/plain-1.txt") <(strip_cpu "$out/pgo-1.txt") > "$out/diff.txt"; then
    echo "pgo: the profile-guided build computes something else:" >&2
    cat "$out/diff.txt" >&2
    exit 1
fi
echo "pgo: summaries identical apart from CPU time; profile-guided binary: $pgo"
