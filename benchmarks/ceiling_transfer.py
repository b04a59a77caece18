"""How personal the all-phase ceiling is: each body's best fixed setting walked on the others.

The ceiling's settings (``benchmarks/ceiling_table.py --json``) are scaled actions, deviations
from each body's own naive impedances (:mod:`learning.actions`), so one body's setting can be
walked by another. For each body of ``benchmarks/learners_table.py`` this prints the knee RMSE
of the naive controller, of its own ceiling setting, of each other body's, and of the mean of
the other two bodies' settings (a population setting that has not seen this body), each with
its fraction of the body's own ceiling gain. All are walked as the learners table walks its
learners (100 strides of the evaluation walker after the same warm-up, common random numbers,
``learning.ceiling.walk_setting``). A fraction near 1 for another body's setting means that the
gain is not personal: a population setting would give it.

Last it prints the population setting of every all-phase row of ``FILE`` (the mean of their
scaled actions, rounded to 3 decimals) as the ``fixed`` tuner block that
``protocols/library/population_vs_personal.yaml`` walks.

Run: ``python benchmarks/ceiling_transfer.py --ceiling-json FILE`` (about 20 s).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from learners_table import EVAL_SEED, EVAL_STRIDES, PHASES, subjects


def main() -> None:
    """Walk every setting on every body and print one line per body."""
    from kneestudy.gait import Walker
    from kneestudy.learning.actions import ActionScaling
    from kneestudy.learning.ceiling import walk_setting
    from kneestudy.learning.threads import single_blas_thread

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ceiling-json", metavar="FILE", required=True)
    args = parser.parse_args()
    with open(args.ceiling_json, encoding="utf-8") as file:
        table = json.load(file)
    bodies = subjects()
    settings = {
        row["body"]: np.asarray(row["action"], dtype=np.float64)
        for row in table
        if tuple(row["phases"]) == PHASES and row["body"] in bodies
    }
    with single_blas_thread():
        for label, body in bodies.items():
            # The walker's body mass (the model's: the prosthesis weighs less than the limb it
            # replaces), as the ceiling and every learner scale by.
            scaling = ActionScaling(PHASES, Walker(body, seed=EVAL_SEED).body.mass_kg)

            def rmse(action: np.ndarray | None, body=body, scaling=scaling) -> float:
                knee = None if action is None else scaling.to_knee(scaling.clip(action))
                walked = walk_setting(Walker(body, seed=EVAL_SEED), knee, EVAL_STRIDES)
                return float(np.nanmean(walked.rmse_deg))

            naive, own = rmse(None), rmse(settings[label])
            cells = [f"naive {naive:.2f}", f"own {own:.2f}"]
            others = {source: action for source, action in settings.items() if source != label}
            others["mean of the other two"] = np.mean(list(others.values()), axis=0)
            for source, action in others.items():
                value = rmse(action)
                cells.append(f"{source} {value:.2f} ({(naive - value) / (naive - own):.2f})")
            print(f"{label:24s} " + ", ".join(cells), flush=True)
    rows = [row for row in table if tuple(row["phases"]) == PHASES]
    population = np.mean([row["action"] for row in rows], axis=0).round(3).tolist()
    print(
        f"population setting, mean of {', '.join(row['body'] for row in rows)}: "
        f"- {{name: fixed, label: population, params: {{action: {population}}}}}"
    )


if __name__ == "__main__":
    main()
