"""Walker speed against raw MuJoCo on the same compiled model.

Prints strides/s of ``Walker.walk`` (controller at 200 Hz, impedance laws inside
MuJoCo) and of plain ``mj_step`` with zero control on the same model, and their
ratio (goal: >= 0.9).

    python benchmarks/bench_walker.py [--strides 300]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from cohort import Subject
from gait import Walker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    walker = Walker(Subject.from_anthropometry(1.75, 75.0, "male"), seed=0)
    walk_rates, durations = [], []
    for _ in range(args.repeats):
        started = time.perf_counter()
        records = walker.walk(args.strides)
        walk_rates.append(args.strides / (time.perf_counter() - started))
        durations += [r.duration_s for r in records if not r.fell]
    steps_per_stride = float(np.mean(durations)) / walker.model.opt.timestep

    model = walker.model
    data = mujoco.MjData(model)
    n_steps = int(args.strides * steps_per_stride)
    raw_rates = []
    for _ in range(args.repeats):
        mujoco.mj_resetData(model, data)
        started = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n_steps)
        raw_rates.append(n_steps / steps_per_stride / (time.perf_counter() - started))

    walk_rate, raw_rate = max(walk_rates), max(raw_rates)
    print(f"steps per stride      {steps_per_stride:.0f}")
    print(f"Walker.walk           {walk_rate:8.1f} strides/s")
    print(f"raw mj_step (ctrl 0)  {raw_rate:8.1f} strides/s")
    print(f"ratio                 {walk_rate / raw_rate:8.3f}")


if __name__ == "__main__":
    main()
