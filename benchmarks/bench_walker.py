"""Walker speed against raw MuJoCo on the same compiled model, from the same walking state.

Prints strides/s of ``Walker.walk`` (controller at 200 Hz, impedance laws inside MuJoCo)
and of plain ``mj_step`` on the same model for the same number of physics steps, and their
ratio (goal: >= 0.9). Walker and raw repeats alternate in one process (walker, raw, walker,
raw, ...) so that both see the same machine load.

The raw run starts from the walking state saved after the walker's warm-up (``mj_getState``)
with the control held at the walker's last ``ctrl``. Without a controller the model falls
within about 0.8 s, and a body lying on the floor steps at another cost, so the raw run
restores the walking state every ``--restore-every`` steps (0.25 s by default, before it
leans far) and reports how many of its chunks ended fallen.

    python benchmarks/bench_walker.py [--strides 300] [--repeats 3] [--restore-every 250]
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.gait.model import ROOT_PITCH_JOINT, ROOT_Z_JOINT, ModelIndex

STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def time_walker(walker: Walker, n_strides: int) -> tuple[float, int]:
    """Walk ``n_strides``; the wall time, s, and the physics steps taken."""
    started = time.perf_counter()
    records = walker.walk(n_strides)
    elapsed_s = time.perf_counter() - started
    simulated_s = sum(r.duration_s for r in records if np.isfinite(r.duration_s))
    return elapsed_s, round(simulated_s / walker.model.opt.timestep)


def time_raw(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    state: np.ndarray,
    ctrl: np.ndarray,
    n_steps: int,
    restore_every: int,
    fall_z_m: float,
    index: ModelIndex,
) -> tuple[float, int, int]:
    """Step ``n_steps`` raw, restoring ``state`` and ``ctrl`` every ``restore_every`` steps.

    ``index`` gives the root's qpos addresses for the fall test.

    Returns:
        The wall time of the ``mj_step`` calls alone, s; the number of chunks; how many of
        them ended fallen (HAT below ``fall_z_m`` or pitched as the controller's fall test).
    """
    root_z, root_pitch = index.qpos[ROOT_Z_JOINT], index.qpos[ROOT_PITCH_JOINT]
    elapsed_s, chunks, fallen = 0.0, 0, 0
    left = n_steps
    while left > 0:
        nstep = min(restore_every, left)
        mujoco.mj_setState(model, data, state, STATE)
        data.ctrl[:] = ctrl
        started = time.perf_counter()
        mujoco.mj_step(model, data, nstep=nstep)
        elapsed_s += time.perf_counter() - started
        z, pitch = data.qpos[root_z], data.qpos[root_pitch]
        fallen += bool(z < fall_z_m or pitch > 1.0 or pitch < -0.8)
        chunks += 1
        left -= nstep
    return elapsed_s, chunks, fallen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--restore-every", type=int, default=250, metavar="STEPS")
    args = parser.parse_args()

    walker = Walker(Subject.from_anthropometry(1.75, 75.0, "male"), seed=0)
    model = walker.model
    walking_state = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, walker.data, walking_state, STATE)
    raw_data = mujoco.MjData(model)
    fall_z_m = -0.35 * walker.body.leg_length_m

    ratios, walk_rates, raw_rates = [], [], []
    chunks = fallen = 0
    for _ in range(args.repeats):
        walk_s, n_steps = time_walker(walker, args.strides)
        steps_per_stride = n_steps / args.strides
        raw_s, n_chunks, n_fallen = time_raw(
            model,
            raw_data,
            walking_state,
            walker.data.ctrl.copy(),
            n_steps,
            args.restore_every,
            fall_z_m,
            walker.index,
        )
        walk_rates.append(args.strides / walk_s)
        raw_rates.append(n_steps / steps_per_stride / raw_s)
        ratios.append(raw_s / walk_s)
        chunks, fallen = chunks + n_chunks, fallen + n_fallen

    print(f"steps per stride      {steps_per_stride:.0f} (timestep {model.opt.timestep} s)")
    print(f"Walker.walk           {max(walk_rates):8.1f} strides/s (best of {args.repeats})")
    print(f"raw mj_step           {max(raw_rates):8.1f} strides/s (best of {args.repeats})")
    print(f"raw chunks fallen     {fallen} of {chunks} (restored every {args.restore_every} steps)")
    print(f"ratio, per pair       {' '.join(f'{r:.3f}' for r in ratios)}")
    print(f"ratio, median pair    {statistics.median(ratios):8.3f}")
    print(f"ratio, best / best    {max(walk_rates) / max(raw_rates):8.3f}")


if __name__ == "__main__":
    main()
