"""Study: does the simulator's version change the runner's cost, whatever the machine's load?

Steps the runner's own G1 scene (skillmotion_runner.scene, the PD tracker's gains, held at its default pose from 0.8 m) and
prints the state reached (the same bits under every version that simulates identically) and the process CPU
time per physics step, which moves much less with the machine's load than wall time does. Run it alternately
under two environments, a few times each, and compare the smallest figures:

    python bench/studies/simulator_instructions.py --steps 4000

Instruction counts (valgrind's callgrind) would not move with the load at all, but valgrind 3.19 stops at an
instruction MuJoCo 4.2.0's collision code uses. Result (docs/benchmarks.md, speed): the same state under
4.2.0 and 4.1.0, at 32.2 and 34.5 us of CPU per physics step, the smallest of three alternating runs.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from skillmotion_runner.scene import build_scene
from skillmotion_runner.trackers import make_tracker


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=400, help="physics steps (default 400: 2 s at 200 Hz)")
    args = p.parse_args()
    scene = build_scene(make_tracker("pd").spec.scene_config())
    data = mujoco.MjData(scene.model)
    data.qpos[2] = 0.8
    data.ctrl[:] = data.qpos[scene.joint_qpos]
    cpu = time.process_time()
    for _ in range(args.steps):
        mujoco.mj_step(scene.model, data)
    cpu = time.process_time() - cpu
    print(f"mujoco {mujoco.__version__}: {args.steps} steps, pelvis z {float(data.qpos[2]):.4f}, "
          f"qpos checksum {float(np.abs(data.qpos).sum()):.12f}, {1e6 * cpu / args.steps:.1f} us CPU per step")


if __name__ == "__main__":
    main()
