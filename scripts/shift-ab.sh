#!/usr/bin/env bash
# Two SITL builds timed on the shift in one session, interleaved (the machine's speed drifts
# by the hour, so only runs taken side by side compare): ROUNDS rounds of `sitl shift --runs
# RUNS` for A then B. Prints each round's medians and the ratio of the medians of all rounds.
#
#   bash scripts/shift-ab.sh A/sitl B/sitl [ROUNDS=5] [RUNS=3]
#
# A build of another commit: `git worktree add /tmp/base COMMIT` (or `git archive COMMIT |
# tar -x -C /tmp/base`), then `cargo build --release -p hil-tests --bin sitl` there.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: shift-ab.sh A/sitl B/sitl [ROUNDS] [RUNS]" >&2; exit 2; }
a=$1 b=$2 rounds=${3:-5} runs=${4:-3}
for x in "$a" "$b"; do [ -x "$x" ] || { echo "shift-ab: $x is not an executable" >&2; exit 2; }; done
median() { tr ' ' '\n' | sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
all_a=() all_b=()
for r in $(seq "$rounds"); do
  line=()
  for x in "$a" "$b"; do
    # "host CPU of the shift  min / median / max 0.420 / 0.530 / 0.544 s = ..."
    m=$("$x" shift --runs "$runs" 2>/dev/null | sed -n 's/.*host CPU of the shift.* \([0-9.]*\) \/ \([0-9.]*\) \/ \([0-9.]*\) s = .*/\2/p')
    [ -n "$m" ] || { echo "shift-ab: no shift figure from $x" >&2; exit 1; }
    line+=("$m")
  done
  all_a+=("${line[0]}") all_b+=("${line[1]}")
  echo "round $r: A ${line[0]} s, B ${line[1]} s (median of $runs runs each), A/B $(awk -v x="${line[0]}" -v y="${line[1]}" 'BEGIN {printf "%.2f", x / y}')"
done
ma=$(echo "${all_a[*]}" | median) mb=$(echo "${all_b[*]}" | median)
echo "medians over $rounds rounds: A $ma s, B $mb s; A/B $(awk -v x="$ma" -v y="$mb" 'BEGIN {printf "%.2f", x / y}') (600 000 ticks: A $(awk -v x="$ma" 'BEGIN {printf "%.0f", 600 / x}')x, B $(awk -v y="$mb" 'BEGIN {printf "%.0f", 600 / y}')x real time)"
