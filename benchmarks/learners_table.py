"""How far learners get towards the all-phase ceiling, at clinical stride budgets.

On the default subject and the first woman and man of ``generate(CohortSpec(), 30, seed=2026)``
(the bodies of ``benchmarks/ceiling_table.py``), each learner tunes all four knee phases and
is trained once, evaluated greedily after 300, 1000 and 4000 learning strides
(``learning.session.train_at_checkpoints``: each checkpoint is the from-scratch training of
that budget) on 100 strides of a fresh walker; the naive controller and the all-phase best
fixed setting are walked on the same evaluation strides after the same warm-up (common random
numbers, ``learning.ceiling.walk_setting``). Printed per subject, learner and budget: the knee
RMSE, the fraction of the ceiling's gain with its 95 % paired bootstrap CI
(``learning.gain_fraction``), the falls while learning against the naive controller's over
the same strides (one naive walk of the training seed), and the held-out ΔBE (harmonic_q).

The ceiling's setting comes from ``--ceiling-json`` (the JSON of ``ceiling_table.py``) when
given, else from ``learning.best_fixed`` here (about 5,000-9,000 strides per subject).

Run: ``python benchmarks/learners_table.py [--ceiling-json FILE] [--workers 2] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

PHASES = ("stf", "ste", "swf", "swe")
BUDGETS = (300, 1000, 4000)
EVAL_STRIDES = 100
#: (label, registered tuner, params)
LEARNERS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("harmonic_q fourier", "harmonic_q", {"representation": "fourier"}),
    ("harmonic_q time", "harmonic_q", {"representation": "time"}),
    ("cmaes", "cmaes", {}),
    ("bayesopt", "bayesopt", {}),
)
TRAIN_SEED, EVAL_SEED, TUNER_SEED = 101, 202, 303


def subjects() -> dict[str, Any]:
    """Three of the ceiling table's bodies, by its labels."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ceiling_table import bodies

    return {label: body for label, body in bodies().items() if "1.64/92" not in label}


def _ceiling_knee(label: str, subject: Any, table: list[dict[str, Any]] | None) -> dict[str, Any]:
    from kneestudy.gait.prosthesis import KneeImpedance
    from kneestudy.learning.ceiling import best_fixed

    for row in table or ():
        if row["body"] == label and tuple(row["phases"]) == PHASES:
            return {p: KneeImpedance(**v) for p, v in row["knee"].items()}
    return dict(best_fixed(subject, phases=PHASES, seed=11).knee)


def _per_stride(log: Any) -> np.ndarray:
    return np.array([math.nan if e["fell"] else e["knee_rmse_deg"] for e in log])


def train_against_ceiling(
    subject: Any,
    knee: dict[str, Any],
    tuner_name: str,
    params: dict[str, Any],
    budgets: Sequence[int],
    *,
    tuner_seed: int = TUNER_SEED,
) -> tuple[Any, list[Any], np.ndarray, np.ndarray]:
    """Train one tuner once, evaluated greedily at each budget, beside naive and the ceiling.

    Returns:
        The tuner, its checkpoints (``learning.session.train_at_checkpoints``), and the
        per-stride knee RMSE (deg, NaN where a stride fell) of the naive controller and of the
        ceiling setting ``knee`` on the same evaluation strides, shape ``(EVAL_STRIDES,)``.
    """
    from kneestudy.gait import Walker
    from kneestudy.learning.ceiling import walk_setting
    from kneestudy.learning.session import train_at_checkpoints
    from kneestudy.learning.threads import single_blas_thread
    from kneestudy.learning.tuners import TunerContext, build_tuner, resolve_tuner

    with single_blas_thread():
        best = walk_setting(Walker(subject, seed=EVAL_SEED), knee, EVAL_STRIDES).rmse_deg
        context = TunerContext(phases=PHASES, batch_size=100, random_state=tuner_seed)
        tuner = build_tuner(resolve_tuner(tuner_name), params, context)
        checkpoints, naive, _ = train_at_checkpoints(
            tuner,
            subject,
            checkpoints=list(budgets),
            eval_strides=EVAL_STRIDES,
            train_seed=TRAIN_SEED,
            eval_seed=EVAL_SEED,
        )
    return tuner, checkpoints, _per_stride(naive), best


def run_one(
    task: tuple[str, str, list[dict[str, Any]] | None, tuple[int, ...]],
) -> list[dict[str, Any]]:
    """Every budget of one learner on one subject."""
    from kneestudy.gait import Walker
    from kneestudy.learning.ceiling import gain_fraction

    label, learner, table, budgets = task
    subject = subjects()[label]
    name, tuner_name, params = next(row for row in LEARNERS if row[0] == learner)
    from kneestudy.learning.threads import single_blas_thread

    with single_blas_thread():
        knee = _ceiling_knee(label, subject, table)
    tuner, checkpoints, naive_rmse, best = train_against_ceiling(
        subject, knee, tuner_name, params, budgets
    )
    walker = Walker(subject, seed=TRAIN_SEED)
    naive_falls = np.cumsum([walker.step_stride().fell for _ in range(max(budgets))])
    rows = []
    log = tuner.stride_log_
    for checkpoint in checkpoints:
        learned = _per_stride(checkpoint.learned) if checkpoint.learned else None
        fraction = (
            gain_fraction(naive_rmse, learned, best, seed=checkpoint.strides)
            if learned is not None
            else None
        )
        iterations = checkpoint.iterations
        rows.append(
            {
                "subject": label,
                "learner": name,
                "budget": checkpoint.strides,
                "reason": checkpoint.reason,
                "rmse_naive_deg": float(np.nanmean(naive_rmse)),
                "rmse_best_deg": float(np.nanmean(best)),
                "rmse_deg": float(np.nanmean(learned)) if learned is not None else math.nan,
                "fraction": fraction.to_dict() if fraction else None,
                "falls": int(sum(e["fell"] for e in log[: checkpoint.strides_walked])),
                "naive_falls": int(naive_falls[checkpoint.strides - 1]),
                "delta_be_pct": (
                    iterations[-1].get("delta_be_pct", math.nan)
                    if iterations and tuner_name == "harmonic_q"
                    else math.nan
                ),
            }
        )
    return rows


def main() -> None:
    """Run every (subject, learner) on the workers and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ceiling-json", metavar="FILE")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument(
        "--learners", nargs="+", default=[row[0] for row in LEARNERS], metavar="NAME"
    )
    parser.add_argument("--budgets", nargs="+", type=int, default=list(BUDGETS), metavar="N")
    parser.add_argument("--subjects", nargs="+", default=None, metavar="LABEL")
    args = parser.parse_args()
    if args.json and not Path(args.json).resolve().parent.is_dir():
        parser.error(f"--json: folder {str(Path(args.json).parent)!r} does not exist")
    budgets = tuple(sorted(args.budgets))
    table = None
    if args.ceiling_json:
        with open(args.ceiling_json, encoding="utf-8") as file:
            table = json.load(file)
    # The cheap learners first; each (subject, learner) is printed as soon as it is done.
    chosen = [row for row in LEARNERS if row[0] in args.learners]
    labels = [label for label in subjects() if args.subjects is None or label in args.subjects]
    tasks = [(label, learner[0], table, budgets) for learner in chosen for label in labels]
    tasks.sort(key=lambda task: ORDER.index(task[1]))
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for future in as_completed([pool.submit(run_one, task) for task in tasks]):
            done = future.result()
            rows.extend(done)
            _print(done)
            if args.json:
                with open(args.json, "w", encoding="utf-8") as file:
                    json.dump(rows, file, indent=1, default=lambda v: None if math.isnan(v) else v)


#: Order of the runs (cheapest first).
ORDER = ("cmaes", "bayesopt", "harmonic_q fourier", "harmonic_q time")


def _print(rows: list[dict[str, Any]]) -> None:
    for row in rows:
        f = row["fraction"] or {}
        print(
            f"{row['subject']:24s} {row['learner']:19s} {row['budget']:5d}  RMSE "
            f"{row['rmse_naive_deg']:.2f} -> {row['rmse_deg']:.2f} (best fixed "
            f"{row['rmse_best_deg']:.2f})  fraction {f.get('estimate', math.nan):.2f} "
            f"[{f.get('ci_low', math.nan):.2f}, {f.get('ci_high', math.nan):.2f}]  falls "
            f"{row['falls']} vs naive {row['naive_falls']}  ΔBE {row['delta_be_pct']:.0f}%"
            + (f"  ({row['reason']})" if row["reason"] else ""),
            flush=True,
        )


if __name__ == "__main__":
    main()
