"""Noise of the ceiling's objective: the SD of an N-stride mean knee RMSE, with and without CRN.

``learning.ceiling.best_fixed`` scores a fixed impedance setting by ``Walker.restart()`` followed
by a settling stride and ``N`` scored strides (the mean per-stride knee RMSE against Winter's
curve). This script measures, on the default subject (1.75 m, 75 kg, male), how precisely such
a score is known, for the naive setting and for a nearby one (``--delta`` scaled units along
the diagonal of the SWE action):

* ``sd(mean)``: SD over noise streams of one setting's N-stride mean (each score on its own
  stream: no common random numbers);
* ``sd(diff) CRN``: SD over streams of the difference between the two settings' means when both
  are walked on the same stream (``restart(seed=k)`` before each, as the ceiling does);
* ``sd(diff) indep``: the same difference with the two settings on different streams.

A difference is resolvable when it is about twice ``sd(diff)``. Every stream is a
``restart(seed=k)`` of one walker, so the strides start from the same steady state.

    python benchmarks/ceiling_noise.py [--streams 24] [--max-strides 160] [--delta 0.2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.learning.actions import ActionScaling

#: Strides walked after each restart and not scored (as ``learning.ceiling.SETTLE_STRIDES``).
SETTLE_STRIDES = 1


def stream_rmse(walker: Walker, knee: dict, seed: int, n_strides: int, target: np.ndarray):
    """Per-stride knee RMSE, deg, shape ``(n_strides,)``, after ``restart(seed=seed)``."""
    walker.restart(seed=seed)
    records = walker.walk(SETTLE_STRIDES + n_strides, knee)[SETTLE_STRIDES:]
    if any(r.fell for r in records):
        raise RuntimeError(f"a stride fell on stream {seed}")
    return np.array([knee_rmse_deg(r.prosthetic_knee_deg, target) for r in records])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--streams", type=int, default=24)
    parser.add_argument("--max-strides", type=int, default=160)
    parser.add_argument("--delta", type=float, default=0.2, help="scaled units from naive")
    parser.add_argument("--seed", type=int, default=0, help="the walker's seed")
    args = parser.parse_args()

    subject = Subject.from_anthropometry(1.75, 75.0, "male")
    walker = Walker(subject, seed=args.seed)
    scaling = ActionScaling(("swe",), walker.body.mass_kg)
    target = normative_knee_deg()
    nearby = np.full(scaling.dim, args.delta / np.sqrt(scaling.dim))
    started = time.perf_counter()
    rmse = {
        name: np.array(
            [
                stream_rmse(walker, scaling.to_knee(u), 1000 + k, args.max_strides, target)
                for k in range(args.streams)
            ]
        )
        for name, u in (("naive", np.zeros(scaling.dim)), ("nearby", nearby))
    }
    walked = 2 * args.streams * (SETTLE_STRIDES + args.max_strides)
    print(f"{walked} strides in {time.perf_counter() - started:.0f} s; {args.streams} streams")
    print(f"per-stride SD, naive: {rmse['naive'].std(ddof=1):.3f} deg")
    print(f"nearby setting: naive + {args.delta:g} scaled units along the diagonal")
    print("    N  sd(mean)  sd/sqrt(N) iid  sd(diff) CRN  sd(diff) indep  mean diff")
    per_stride_sd = rmse["naive"].std(ddof=1)
    n = 5
    while n <= args.max_strides:
        means = {name: r[:, :n].mean(axis=1) for name, r in rmse.items()}
        crn = means["nearby"] - means["naive"]
        indep = means["nearby"] - np.roll(means["naive"], 1)
        print(
            f"  {n:3d}  {means['naive'].std(ddof=1):8.3f}  {per_stride_sd / np.sqrt(n):14.3f}"
            f"  {crn.std(ddof=1):12.3f}  {indep.std(ddof=1):14.3f}  {crn.mean():+9.3f}"
        )
        n *= 2


if __name__ == "__main__":
    main()
