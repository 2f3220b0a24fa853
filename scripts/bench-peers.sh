#!/usr/bin/env bash
# The f64 RK4 step beside its peer, measured in one session, interleaved (the machine's speed
# drifts by the hour): model-core's criterion bench `rk4_step_f64` and MuJoCo's RK4 on the
# same 5-DOF chain (model-core/benches/mujoco_chain.py), ROUNDS times each, alternating.
# Prints every sample and the ratio of the medians. Installs the `mujoco` Python package
# if it is missing. Usage: bash scripts/bench-peers.sh [ROUNDS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
rounds=${1:-3}
python3 -c 'import mujoco' 2>/dev/null || python3 -m pip install -q mujoco
cargo bench -p model-core --bench step --locked --no-run
ours=()
theirs=()
for r in $(seq "$rounds"); do
  # criterion: "rk4_step_f64  time:   [low median high]"
  line=$(cargo bench -p model-core --bench step --locked -- rk4_step_f64 2>/dev/null | grep -A1 '^rk4_step_f64' | grep 'time:')
  ns=$(python3 -c '
import re, sys
lo, med, hi = re.findall(r"([\d.]+) (ns|µs|us)", sys.argv[1])[:3]
scale = {"ns": 1.0, "µs": 1e3, "us": 1e3}
print(f"{float(med[0]) * scale[med[1]]:.1f}")' "$line")
  ours+=("$ns")
  m=$(python3 model-core/benches/mujoco_chain.py --rounds 3)
  theirs+=("$(sed -E 's/.*step: ([0-9.]+) ns.*/\1/' <<<"$m")")
  echo "round $r: model-core f64 RK4 step ${ns} ns (criterion median); $m"
done
python3 - "${ours[*]}" "${theirs[*]}" <<'EOF'
import statistics, sys
ours = [float(x) for x in sys.argv[1].split()]
theirs = [float(x) for x in sys.argv[2].split()]
o, t = statistics.median(ours), statistics.median(theirs)
print(f"medians: model-core f64 {o:.0f} ns, MuJoCo {t:.0f} ns: MuJoCo's step takes {t / o:.1f}x ours")
EOF
