"""How much of the all-phase ceiling a safely exploring learner can reach at a stride budget.

``harmonic_q`` explores inside a trust box of radius ``ρ(E)`` around the naive setting
(:class:`learning.SafetyRule`, ``E`` the fall-free strides walked): after 300 fall-free strides
of the default rule ``ρ = 0.40`` scaled units, after 1000 ``0.75``. The all-phase ceiling's
setting lies further out (its largest coordinates are 0.9-1.5 units). So at a budget no policy
that the rule lets the learner walk can beat the best fixed setting *inside* that box. The
rule's step limit binds first: the greedy action moves at most ``max_step`` (0.1) per batch of
100 from the previous batch's mean, so the policy evaluated after ``B`` strides lies within
``min(ρ(B), max_step · B / 100)`` of naive (0.30 after 300 strides).

For the bodies of ``benchmarks/learners_table.py``, each budget and the default rule, and for
the trust box and (where smaller) the step-limited box, this prints the radius, the best fixed
setting inside the box (``learning.best_fixed(within=...)``, the ceiling's own search seed),
the ceiling's setting clipped to the box, and both as fractions of the ceiling's gain, walked
as the learners table walks its learners (100 strides of the evaluation walker after the same
warm-up, common random numbers, ``learning.ceiling.walk_setting``).

Run: ``python benchmarks/safe_reach.py --ceiling-json FILE [--workers 2] [--budgets 300 1000]``
(``FILE`` the JSON of ``benchmarks/ceiling_table.py``; about 12 min on two cores).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from learners_table import EVAL_SEED, EVAL_STRIDES, PHASES, subjects

#: The ceiling table's search seed (``benchmarks/ceiling_table.py``).
SEED = 11


def radii(budget: int, batch_size: int = 100) -> list[float]:
    """The trust box's radius after ``budget`` fall-free strides, and the step-limited one."""
    from kneestudy.learning.safety import SafetyRule

    rule = SafetyRule()
    trust = rule.radius(budget)
    step = rule.max_step * (budget // batch_size)
    return [trust] if step >= trust else [trust, step]


def run_one(task: tuple[str, dict[str, Any], int, float]) -> dict[str, Any]:
    """The box-limited ceiling of one body at one budget."""
    from kneestudy.gait import Walker
    from kneestudy.learning.actions import ActionScaling
    from kneestudy.learning.ceiling import best_fixed, walk_setting
    from kneestudy.learning.threads import single_blas_thread

    label, row, budget, radius = task
    subject = subjects()[label]
    # The walker's body mass (the model's: the prosthesis weighs less than the limb it
    # replaces), as the ceiling and every learner scale by.
    scaling = ActionScaling(PHASES, Walker(subject, seed=EVAL_SEED).body.mass_kg)
    low, high = np.maximum(scaling.low, -radius), np.minimum(scaling.high, radius)
    ceiling = np.asarray(row["action"], dtype=np.float64)

    def rmse(action: np.ndarray | None) -> float:
        knee = None if action is None else scaling.to_knee(action)
        walked = walk_setting(Walker(subject, seed=EVAL_SEED), knee, EVAL_STRIDES)
        return float(np.nanmean(walked.rmse_deg))

    with single_blas_thread():
        inside = best_fixed(subject, phases=PHASES, seed=SEED, within=(low, high))
        naive, best = rmse(None), rmse(ceiling)
        clipped = rmse(np.clip(ceiling, low, high))
        boxed = rmse(np.asarray(inside.action, dtype=np.float64))
    gain = naive - best
    return {
        "subject": label,
        "budget": budget,
        "radius": radius,
        "rmse_naive_deg": naive,
        "rmse_ceiling_deg": best,
        "rmse_inside_deg": boxed,
        "rmse_clipped_deg": clipped,
        "fraction_inside": (naive - boxed) / gain,
        "fraction_clipped": (naive - clipped) / gain,
        "search_strides": inside.strides_spent,
        "search_falls": inside.falls,
    }


def main() -> None:
    """Run every (body, budget) on the workers and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ceiling-json", metavar="FILE", required=True)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budgets", nargs="+", type=int, default=[300, 1000], metavar="N")
    args = parser.parse_args()
    with open(args.ceiling_json, encoding="utf-8") as file:
        table = json.load(file)
    rows = {
        row["body"]: row
        for row in table
        if tuple(row["phases"]) == PHASES and row["body"] in subjects()
    }
    tasks = [
        (label, rows[label], budget, radius)
        for budget in args.budgets
        for radius in radii(budget)
        for label in rows
    ]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_one, tasks):
            print(
                f"{row['subject']:24s} {row['budget']:5d} strides  ρ {row['radius']:.2f}  RMSE "
                f"naive {row['rmse_naive_deg']:.2f}, ceiling {row['rmse_ceiling_deg']:.2f}, "
                f"best inside {row['rmse_inside_deg']:.2f} (fraction "
                f"{row['fraction_inside']:.2f}), ceiling clipped {row['rmse_clipped_deg']:.2f} "
                f"(fraction {row['fraction_clipped']:.2f})  search {row['search_strides']} "
                f"strides, {row['search_falls']} falls",
                flush=True,
            )


if __name__ == "__main__":
    main()
