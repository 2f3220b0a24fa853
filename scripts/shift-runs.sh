#!/usr/bin/env bash
# SITL builds timed on the shift in one session, one run of each in turn, ROUNDS times (the
# machine's speed drifts by the hour, so only runs taken side by side compare). Prints each
# build's min / median / max and, against the first build, the ratio of the medians and of
# the fastest runs.
#
#   bash scripts/shift-runs.sh ROUNDS BASE/sitl OTHER/sitl...
#
# A build of another commit: `git worktree add /tmp/base COMMIT`, then
# `cargo build --release -p hil-tests --bin sitl` there.
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: shift-runs.sh ROUNDS BASE/sitl OTHER/sitl..." >&2; exit 2; }
rounds=$1; shift
[[ $rounds =~ ^[1-9][0-9]*$ ]] || { echo "shift-runs: ROUNDS must be a positive integer, not $rounds" >&2; exit 2; }
for x in "$@"; do [ -x "$x" ] || { echo "shift-runs: $x is not an executable" >&2; exit 2; }; done
out=$(mktemp); trap 'rm -f "$out"' EXIT
for r in $(seq "$rounds"); do
  for i in $(seq $#); do
    x=${!i}
    # "host CPU of the shift  min / median / max 0.420 / 0.420 / 0.420 s = ..."
    t=$("$x" shift --runs 1 2>/dev/null | sed -n 's/.*host CPU of the shift.* \([0-9.]*\) \/ \([0-9.]*\) \/ \([0-9.]*\) s = .*/\2/p')
    [ -n "$t" ] || { echo "shift-runs: no shift figure from $x" >&2; exit 1; }
    echo "$i $t" >> "$out"
  done
  echo "round $r of $rounds done" >&2
done
awk -v n=$# -v names="$*" '
  { t[$1, ++k[$1]] = $2 }
  END {
    split(names, name, " ")
    for (i = 1; i <= n; i++) {
      m = k[i]
      for (a = 1; a <= m; a++) v[a] = t[i, a]
      for (a = 1; a <= m; a++) for (b = a + 1; b <= m; b++) if (v[b] < v[a]) { x = v[a]; v[a] = v[b]; v[b] = x }
      lo[i] = v[1]; med[i] = (m % 2) ? v[(m + 1) / 2] : (v[m / 2] + v[m / 2 + 1]) / 2
      printf "%s: min / median / max %.3f / %.3f / %.3f s over %d runs (%.0fx real time at the median)\n", name[i], v[1], med[i], v[m], m, 600 / med[i]
    }
    for (i = 2; i <= n; i++)
      printf "%s against %s: %.2fx faster by the medians, %.2fx by the fastest runs\n", name[i], name[1], med[1] / med[i], lo[1] / lo[i]
  }' "$out"
