"""The peer of the f64 RK4 step: MuJoCo's RK4 on the same 5-DOF chain (gantry y, trolley x,
the swing angles θ and φ, rope length l), 1 ms steps, timed in MuJoCo's own C loop.

The chain is MODEL.md's: the gantry slides along Y, the trolley along X on it; the rope
plane turns by θ about X, the rope by φ about it (so the payload is at
(x + l sinφ, y + l cosφ sinθ, H − l cosφ cosθ)); the payload (a point mass m) slides along
the rope. Masses from MODEL.md §6, the drives' rotor-equivalent masses as joint armature,
the paper case's wind as a constant force on the payload, the trolley pushed by a constant
force (MuJoCo has no motor curve), the hoist held by a stiff position servo (locked, as in
the paper case). No contacts. This is the mechanics the model-core step
integrates; the drive characteristics, running resistance and rope elasticity are ours
alone, so MuJoCo's step does less physics than ours, not more.

Prints `mujoco VERSION rk4 step: MEDIAN ns (min MIN, max MAX, ROUNDS rounds of N steps)`.
Run: python3 model-core/benches/mujoco_chain.py [--rounds 5] [--steps 200000]
(scripts/bench-peers.sh runs it interleaved with the Rust bench).
"""

import argparse
import statistics
import time

import mujoco

M = 25_813.0  # payload: container + spreader [kg]
M_TROLLEY = 30_000.0
M_GANTRY = 700_000.0
# Rotor-equivalent masses I κ / (c η) of hoist, trolley and gantry drives [kg] (MODEL.md §6).
ARM_HOIST, ARM_TROLLEY, ARM_GANTRY = 33_750.0, 24_927.0, 10_774.0
H = 34.0  # suspension height [m]
L0 = 20.0  # rope length at the start [m]
WIND_FORCE = 6_000.0  # order of the paper case's 20 m/s on the box [N], per axis

CHAIN = f"""
<mujoco model="crane chain">
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="gantry" pos="0 0 {H}">
      <joint name="y" type="slide" axis="0 1 0" armature="{ARM_GANTRY}"/>
      <inertial pos="0 0 0" mass="{M_GANTRY}" diaginertia="1 1 1"/>
      <body name="trolley">
        <joint name="x" type="slide" axis="1 0 0" armature="{ARM_TROLLEY}"/>
        <inertial pos="0 0 0" mass="{M_TROLLEY}" diaginertia="1 1 1"/>
        <body name="rope">
          <joint name="theta" type="hinge" axis="1 0 0"/>
          <joint name="phi" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
          <body name="payload">
            <joint name="l" type="slide" axis="0 0 -1" armature="{ARM_HOIST}" damping="2e5"/>
            <inertial pos="0 0 -{L0}" mass="{M}" diaginertia="1e-3 1e-3 1e-3"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="trolley" joint="x" gear="1"/>
    <position name="hoist" joint="l" kp="1e7"/>
  </actuator>
</mujoco>
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=200_000)
    a = ap.parse_args()
    model = mujoco.MjModel.from_xml_string(CHAIN)
    assert model.nv == 5, f"expected 5 DOF, the model has {model.nv}"
    data = mujoco.MjData(model)
    payload = model.body("payload").id

    def reset():
        mujoco.mj_resetData(model, data)
        data.ctrl[0] = 10_000.0  # trolley push [N]
        data.ctrl[1] = 0.0  # the hoist holds the rope length (stiffly: locked, as in the paper case)
        data.xfrc_applied[payload, :3] = [WIND_FORCE, WIND_FORCE, 0.0]

    reset()
    mujoco.mj_step(model, data, nstep=2_000)  # warm up
    per_step = []
    for _ in range(a.rounds):
        reset()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=a.steps)
        per_step.append((time.perf_counter() - t0) / a.steps * 1e9)
        # The run stays physical: the load swings, the rope holds its length.
        assert abs(data.qpos[2]) < 0.5 and abs(data.qpos[3]) < 0.5 and abs(data.qpos[4]) < 1.0, data.qpos
    print(
        f"mujoco {mujoco.__version__} rk4 step: {statistics.median(per_step):.0f} ns "
        f"(min {min(per_step):.0f}, max {max(per_step):.0f}, {a.rounds} rounds of {a.steps} steps)"
    )


if __name__ == "__main__":
    main()
