"""Walker speed against raw MuJoCo on the same compiled model, from the same walking state.

Prints strides per CPU-second (thread time) of ``Walker.walk`` with the Python stride loop and
with the compiled one (``gait/_stride.c``), and of plain ``mj_step`` on the same model for the
same number of physics steps, and raw / walker for each loop with a 95 % bootstrap interval of
its median over the repeats (goal: >= 0.95 compiled). Walker and raw repeats alternate in one
process (python, raw, compiled, raw, ...) so that all see the same machine load.

The raw run starts from the walking state saved after the walker's warm-up (``mj_getState``)
with the control held at the walker's last ``ctrl``. Without a controller the model falls
within about 0.8 s, and a body lying on the floor steps at another cost, so the raw run
restores the walking state every ``--restore-every`` steps (0.25 s by default, before it
leans far) and reports how many of its chunks ended fallen.

    python benchmarks/bench_walker.py [--strides 300] [--repeats 5] [--restore-every 250]
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np
import scipy.stats

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.gait.model import ROOT_PITCH_JOINT, ROOT_Z_JOINT, ModelIndex

STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def time_walker(walker: Walker, n_strides: int) -> tuple[float, int]:
    """Walk ``n_strides``; the thread CPU time, s, and the physics steps taken."""
    started = time.thread_time()
    records = walker.walk(n_strides)
    elapsed_s = time.thread_time() - started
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
        The thread CPU time of the ``mj_step`` calls alone, s; the number of chunks; how many of
        them ended fallen (HAT below ``fall_z_m`` or pitched as the controller's fall test).
    """
    root_z, root_pitch = index.qpos[ROOT_Z_JOINT], index.qpos[ROOT_PITCH_JOINT]
    elapsed_s, chunks, fallen = 0.0, 0, 0
    left = n_steps
    while left > 0:
        nstep = min(restore_every, left)
        mujoco.mj_setState(model, data, state, STATE)
        data.ctrl[:] = ctrl
        started = time.thread_time()
        mujoco.mj_step(model, data, nstep=nstep)
        elapsed_s += time.thread_time() - started
        z, pitch = data.qpos[root_z], data.qpos[root_pitch]
        fallen += bool(z < fall_z_m or pitch > 1.0 or pitch < -0.8)
        chunks += 1
        left -= nstep
    return elapsed_s, chunks, fallen


def _interval(values: list[float]) -> str:
    """The median and its 95 % bootstrap interval (percentile, 2000 resamples, seed 0)."""
    if len(values) < 3:
        return f"{statistics.median(values):.3f}"
    result = scipy.stats.bootstrap(
        (np.asarray(values),),
        np.median,
        n_resamples=2000,
        method="percentile",
        random_state=np.random.default_rng(0),
    )
    low, high = result.confidence_interval
    return f"{statistics.median(values):.3f} [{low:.3f}, {high:.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--restore-every", type=int, default=250, metavar="STEPS")
    args = parser.parse_args()

    subject = Subject.from_anthropometry(1.75, 75.0, "male")
    walkers = {
        loop: Walker(subject, seed=0, compiled=loop == "compiled")
        for loop in ("python", "compiled")
    }
    if walkers["compiled"].stride_loop != "compiled":
        raise SystemExit("the compiled stride loop is not built: pip install -e .")
    model = walkers["python"].model
    walking_state = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, walkers["python"].data, walking_state, STATE)
    raw_data = mujoco.MjData(model)
    fall_z_m = -0.35 * walkers["python"].body.leg_length_m
    ctrl = walkers["python"].data.ctrl.copy()

    ratios: dict[str, list[float]] = {loop: [] for loop in walkers}
    rates: dict[str, list[float]] = {loop: [] for loop in (*walkers, "raw")}
    chunks = fallen = 0
    for _ in range(args.repeats):
        for loop, walker in walkers.items():  # walker, raw, walker, raw: the same load for both
            walk_s, n_steps = time_walker(walker, args.strides)
            raw_s, n_chunks, n_fallen = time_raw(
                model,
                raw_data,
                walking_state,
                ctrl,
                n_steps,
                args.restore_every,
                fall_z_m,
                walker.index,
            )
            ratios[loop].append(raw_s / walk_s)
            rates[loop].append(args.strides / walk_s)
            rates["raw"].append(args.strides / raw_s)
            chunks, fallen = chunks + n_chunks, fallen + n_fallen

    steps_per_stride = n_steps / args.strides
    print(f"steps per stride      {steps_per_stride:.0f} (timestep {model.opt.timestep} s)")
    for loop in (*walkers, "raw"):
        label = f"Walker.walk ({loop})" if loop != "raw" else "raw mj_step"
        print(f"{label:24s}{statistics.median(rates[loop]):8.1f} strides/CPU-s (median)")
    print(f"raw chunks fallen     {fallen} of {chunks} (restored every {args.restore_every} steps)")
    for loop in walkers:
        per_pair = " ".join(f"{r:.3f}" for r in ratios[loop])
        print(f"raw / walker ({loop:8s}) {_interval(ratios[loop])}   per pair: {per_pair}")
    compiled_over_python = [
        c / p for c, p in zip(ratios["compiled"], ratios["python"], strict=True)
    ]
    print(f"compiled speed-up      {_interval(compiled_over_python)}")


if __name__ == "__main__":
    main()
