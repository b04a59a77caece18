"""A whole study against the physics it simulates: measured wall time over the ideal.

The study is what ``kneestudy run`` does after its imports: the serial run and the report. The
ideal is the study's physics steps (every ``mj_step`` of every job, warm-ups included,
counted in a counting run) times the raw ``mj_step`` time per step of the same subjects' models
in walking states. The raw steps are timed in this process, interleaved with the timed study
runs (raw, study, raw, study, raw), so that both see the same machine load; each raw chunk starts
from a state saved mid-walk (as ``bench_walker.py`` does). A profiled run gives the breakdown of
where the study's time goes (cProfile inflates Python-heavy parts, so read its shares, not its
seconds); the imports are timed in a fresh interpreter.

    python benchmarks/bench_study.py [PROTOCOL] [--repeats 2] [--json]

The walkers use the compiled stride loop when it is built; ``KNEESTUDY_STRIDE_LOOP=python``
measures the Python one.

Goal: measured / ideal <= 1.15 serially on a quiet machine.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from kneestudy.gait import Walker, stride_loop
from kneestudy.protocols import expand, load_protocol, run_study
from kneestudy.reports import write_report

STATE = mujoco.mjtState.mjSTATE_INTEGRATION
#: Raw steps per subject per raw measurement, and steps between state restores.
RAW_STEPS = 20_000
RESTORE_EVERY = 250
#: One allocation secret for every run, so that the counted and the timed runs walk the same
#: sessions (a blinded crossover draws a fresh key otherwise).
SECRET = "0" * 32

#: Breakdown groups: (label, how a profile entry is recognised, whose time counts).
GROUPS: tuple[tuple[str, str, str], ...] = (
    ("physics (mj_step)", "mj_step", "tottime"),
    ("compiled strides (physics + controller in C)", "stride_loop.py:walk", "tottime"),
    ("controller (GaitController.update)", "controller.py:update", "tottime"),
    ("walker loop (Walker._walk_one, own time)", "walker.py:_walk_one", "tottime"),
    ("learner fit (LinearQ.fit)", "qfunction.py:fit", "cumtime"),
    ("greedy (LinearQ.greedy)", "qfunction.py:greedy", "cumtime"),
    ("features (learning/features.py)", "features.py:", "tottime"),
    ("storage (protocols/storage.py)", "storage.py:", "tottime"),
    ("tables (protocols/tables.py)", "tables.py:", "tottime"),
    ("report (write_report)", "report.py:write_report", "cumtime"),
)


def count_physics_steps(protocol: str, out: Path) -> int:
    """Run the study serially with ``mujoco.mj_step`` wrapped to count the steps it takes."""
    original = mujoco.mj_step
    total = 0

    def counting(model, data, nstep=1):
        nonlocal total
        total += nstep
        return original(model, data, nstep=nstep)

    # The compiled stride loop calls mj_step from C, past the wrapper: count on the Python
    # loop, which takes the same steps (bit-identical strides).
    loop = os.environ.get(stride_loop.ENVIRONMENT_VARIABLE)
    os.environ[stride_loop.ENVIRONMENT_VARIABLE] = "python"
    mujoco.mj_step = counting
    try:
        run_study(protocol, out, executor="serial", allocation_secret=SECRET)
    finally:
        mujoco.mj_step = original
        if loop is None:
            del os.environ[stride_loop.ENVIRONMENT_VARIABLE]
        else:
            os.environ[stride_loop.ENVIRONMENT_VARIABLE] = loop
    return total


def walking_states(protocol: str) -> list[tuple[Walker, np.ndarray, np.ndarray]]:
    """Per test subject of the design: its walker after the warm-up, its state and ``ctrl``."""
    design = expand(load_protocol(protocol), allocation_secret=SECRET)
    states = []
    for plan in design.subjects:
        if plan.role != "test":
            continue
        walker = Walker(plan.subject, seed=plan.walker_seed)
        walker.walk(2)
        state = np.empty(mujoco.mj_stateSize(walker.model, STATE))
        mujoco.mj_getState(walker.model, walker.data, state, STATE)
        states.append((walker, state, walker.data.ctrl.copy()))
    return states


def raw_seconds_per_step(states: list[tuple[Walker, np.ndarray, np.ndarray]]) -> float:
    """Mean wall time of one raw ``mj_step`` over the subjects' models from walking states."""
    per_step = []
    for walker, state, ctrl in states:
        data = mujoco.MjData(walker.model)
        elapsed, left = 0.0, RAW_STEPS
        while left > 0:
            nstep = min(RESTORE_EVERY, left)
            mujoco.mj_setState(walker.model, data, state, STATE)
            data.ctrl[:] = ctrl
            started = time.perf_counter()
            mujoco.mj_step(walker.model, data, nstep=nstep)
            elapsed += time.perf_counter() - started
            left -= nstep
        per_step.append(elapsed / RAW_STEPS)
    return statistics.fmean(per_step)


def import_seconds() -> float:
    """Wall time of importing what a study run imports, in a fresh interpreter."""
    code = "import kneestudy.protocols.runner, kneestudy.reports.report, kneestudy.learning"
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - started


def breakdown(protocol: str, out: Path) -> dict[str, float]:
    """Shares of the profiled study's time per :data:`GROUPS` entry (and the rest)."""
    profile = cProfile.Profile()
    profile.enable()
    run_study(protocol, out, executor="serial", allocation_secret=SECRET)
    write_report(out)
    profile.disable()
    stats = pstats.Stats(profile)
    total = stats.total_tt  # type: ignore[attr-defined]
    shares = {}
    for label, pattern, column in GROUPS:
        seconds = 0.0
        for (path, _, name), (_, _, tottime, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
            where = f"{os.path.basename(path)}:{name}"
            if pattern in where or (pattern == "mj_step" and name == "mj_step"):
                seconds += tottime if column == "tottime" else cumtime
        shares[label] = seconds / total
    shares["total profiled, s"] = total
    return shares


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("protocol", nargs="?", default="quickstart")
    parser.add_argument("--repeats", type=int, default=2, help="timed study runs (default 2)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="bench-study-") as folder:
        root = Path(folder)
        steps = count_physics_steps(args.protocol, root / "count")
        states = walking_states(args.protocol)
        raw = [raw_seconds_per_step(states)]
        walls = []
        for k in range(args.repeats):
            started = time.perf_counter()
            run_study(
                args.protocol, root / f"timed{k}", executor="serial", allocation_secret=SECRET
            )
            write_report(root / f"timed{k}")  # as kneestudy run does
            walls.append(time.perf_counter() - started)
            raw.append(raw_seconds_per_step(states))
        shares = breakdown(args.protocol, root / "profiled")
    imports_s = import_seconds()
    ideal_s = steps * statistics.fmean(raw)
    result = {
        "protocol": args.protocol,
        "physics_steps": steps,
        "raw_us_per_step": [1e6 * r for r in raw],
        "ideal_s": ideal_s,
        "measured_s": walls,
        "measured_over_ideal": [wall / ideal_s for wall in walls],
        "imports_s_fresh_interpreter": imports_s,
        "load_1min": os.getloadavg()[0],
        "breakdown_shares": shares,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"{args.protocol}: {steps:,} physics steps; raw mj_step "
        f"{' '.join(f'{1e6 * r:.2f}' for r in raw)} us/step (interleaved)"
    )
    print(
        f"ideal {ideal_s:.1f} s; measured {' '.join(f'{w:.1f}' for w in walls)} s; "
        f"measured/ideal {' '.join(f'{w / ideal_s:.2f}' for w in walls)} "
        f"(load {result['load_1min']:.2f}); imports {imports_s:.1f} s in a fresh interpreter"
    )
    for label, share in shares.items():
        text = f"{share:.1f}" if label.endswith(", s") else f"{100 * share:5.1f}%"
        print(f"  {label:45s} {text}")


if __name__ == "__main__":
    main()
