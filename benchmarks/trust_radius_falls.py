"""Falls of fixed four-phase settings drawn inside trust boxes of growing radius.

``learning.SafetyRule``'s initial radius (0.25 scaled units) was set from the swing-extension
setting: a box of about that size had no fall in 54 fixed settings on the default subject. Does
it hold for all four phases, and how far could it grow? For each radius ``ρ`` and each body
(the three of ``benchmarks/learners_table.py`` and three more drawn subjects, S002-S004 of
``generate(CohortSpec(), 30, seed=2026)``), this walks ``--settings`` settings drawn uniformly
in ``[-ρ, ρ]^12`` (within the action box) for ``--strides`` strides each after the naive
warm-up (``learning.ceiling.walk_setting``), and prints the settings with a fall and the falls
per 1000 strides, with the naive controller's over as many strides.

Every draw flows from ``SeedSequence(--seed)``: one child per (radius, body) for the settings,
one walker seed per setting.

Run: ``python benchmarks/trust_radius_falls.py [--radii 0.25 0.4 0.6 0.8] [--settings 30]
[--strides 30] [--workers 2]`` (about 3 min on two cores with the defaults).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from learners_table import PHASES, subjects


def bodies() -> dict[str, Any]:
    """The learners table's bodies and three more drawn subjects."""
    from kneestudy.cohort import CohortSpec, generate

    chosen = dict(subjects())
    for subject in generate(CohortSpec(), 30, seed=2026).subjects:
        if subject.subject_id in ("S002", "S003", "S004"):
            chosen[f"drawn {subject.subject_id}"] = subject
    return chosen


def run_one(task: tuple[str, float, int, int, np.random.SeedSequence]) -> dict[str, Any]:
    """Every setting of one body at one radius, and the naive controller."""
    from kneestudy.gait import Walker
    from kneestudy.learning.actions import ActionScaling
    from kneestudy.learning.ceiling import walk_setting
    from kneestudy.learning.threads import single_blas_thread

    label, radius, n_settings, n_strides, seed = task
    body = bodies()[label]
    settings_seed, walker_seed = seed.spawn(2)
    rng = np.random.default_rng(settings_seed)
    walker_seeds = np.random.default_rng(walker_seed).integers(0, 2**31, n_settings)
    scaling = ActionScaling(PHASES, Walker(body, seed=0).body.mass_kg)
    low, high = np.maximum(scaling.low, -radius), np.minimum(scaling.high, radius)
    falls, fallen_settings, naive_falls = 0, 0, 0
    with single_blas_thread():
        for k in range(n_settings):
            action = rng.uniform(low, high)
            walked = walk_setting(
                Walker(body, seed=int(walker_seeds[k])), scaling.to_knee(action), n_strides
            )
            fell = int(np.sum(~np.isfinite(walked.rmse_deg)))
            falls += fell
            fallen_settings += fell > 0
            naive = walk_setting(Walker(body, seed=int(walker_seeds[k])), None, n_strides)
            naive_falls += int(np.sum(~np.isfinite(naive.rmse_deg)))
    strides = n_settings * n_strides
    return {
        "body": label,
        "radius": radius,
        "settings_with_fall": fallen_settings,
        "settings": n_settings,
        "falls_per_1000": 1000 * falls / strides,
        "naive_falls_per_1000": 1000 * naive_falls / strides,
    }


def main() -> None:
    """Run every (radius, body) on the workers and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radii", nargs="+", type=float, default=[0.25, 0.4, 0.6, 0.8])
    parser.add_argument("--settings", type=int, default=30)
    parser.add_argument("--strides", type=int, default=30)
    parser.add_argument("--seed", type=int, default=20261224)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    labels = list(bodies())
    children = np.random.SeedSequence(args.seed).spawn(len(args.radii) * len(labels))
    tasks = [
        (label, radius, args.settings, args.strides, children[i * len(labels) + j])
        for i, radius in enumerate(args.radii)
        for j, label in enumerate(labels)
    ]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_one, tasks):
            print(
                f"ρ {row['radius']:.2f}  {row['body']:24s} settings with a fall "
                f"{row['settings_with_fall']}/{row['settings']}, falls per 1000 strides "
                f"{row['falls_per_1000']:.1f} (naive {row['naive_falls_per_1000']:.1f})",
                flush=True,
            )


if __name__ == "__main__":
    main()
