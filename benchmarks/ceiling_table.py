"""The room a tuner has: the best fixed setting per phase set, and where the naive error lies.

For each of four bodies (the default 1.75 m / 75 kg man, the first woman and the first man of
``generate(CohortSpec(), 30, seed=2026)``, and a 1.64 m / 92 kg woman) this prints:

* the naive knee's squared error against Winter's curve per phase window (deg², mean over
  strides; windows from the strides' mean events: late-stance onset, toe-off, swing-extension
  onset), its bias² and its stride-to-stride variance;
* ``learning.best_fixed`` for the swing-extension phase alone (the paper's setting), swing
  flexion and extension, and all four phases, each with its default budget (CMA-ES to
  convergence): naive and best RMSE with SEs, the improvement with its paired SE, generations,
  why the search stopped, strides spent and the coordinates on a bound (with their basis);
* the error the all-phase best setting leaves per window.

Run: ``python benchmarks/ceiling_table.py [--workers 2] [--sets swe swf+swe stf+ste+swf+swe]
[--json FILE]`` (about 15-25 min on two cores).
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

PHASE_SETS: tuple[tuple[str, ...], ...] = (("stf", "ste", "swf", "swe"), ("swf", "swe"), ("swe",))
#: Seed of every search (the one behind the ceiling figures in the README).
SEED = 11
#: Strides of the window analysis, per setting.
WINDOW_STRIDES = 200
#: Walker seed of the window analysis.
WINDOW_SEED = 123


def bodies() -> dict[str, Any]:
    """The four bodies, by label."""
    from kneestudy.cohort import CohortSpec, Subject, generate

    cohort = list(generate(CohortSpec(), 30, seed=2026))
    woman = next(s for s in cohort if s.sex == "female")
    man = next(s for s in cohort if s.sex == "male")
    return {
        "default 1.75/75 M": Subject.from_anthropometry(1.75, 75.0, "male"),
        f"drawn {woman.subject_id} {woman.height_m:.2f}/{woman.mass_kg:.0f} F": woman,
        f"drawn {man.subject_id} {man.height_m:.2f}/{man.mass_kg:.0f} M": man,
        "1.64/92 F": Subject.from_anthropometry(1.64, 92.0, "female"),
    }


def window_errors(subject: Any, knee: dict[str, Any] | None) -> dict[str, Any]:
    """Squared error per phase window of ``knee`` (None: naive) over the window strides."""
    from kneestudy.gait import Walker
    from kneestudy.gait.targets import normative_knee_deg
    from kneestudy.learning.strides import warm_up

    walker = Walker(subject, seed=WINDOW_SEED)
    warm_up(walker, None, 6)
    records = [walker.step_stride(knee) for _ in range(WINDOW_STRIDES)]
    standing = [r for r in records if not r.fell]
    curves = np.array([r.prosthetic_knee_deg for r in standing])
    target = normative_knee_deg()
    events = [
        float(np.nanmean([getattr(r, name) for r in standing]))
        for name in ("ste_onset_pct", "toe_off_pct", "swe_onset_pct")
    ]
    edges = [0, *(round(e) for e in events), 101]
    squared = (curves - target) ** 2
    mean_curve = curves.mean(axis=0)
    windows = {}
    for name, lo, hi in zip(("stf", "ste", "swf", "swe"), edges[:-1], edges[1:], strict=True):
        # Mean over strides of the window's share of the cycle-mean squared error, deg².
        windows[name] = float(squared[:, lo:hi].sum(axis=1).mean() / 101)
    return {
        "events_pct": events,
        "windows_deg2": windows,
        "total_deg2": float(squared.mean()),
        "bias2_deg2": float(((mean_curve - target) ** 2).mean()),
        "variance_deg2": float(curves.var(axis=0, ddof=1).mean()),
        "falls": len(records) - len(standing),
        "mean_curve_deg": mean_curve.tolist(),
    }


def search(task: tuple[str, tuple[str, ...]]) -> dict[str, Any]:
    """One body's best fixed setting for one phase set, with the windows of the all-phase one."""
    from kneestudy.learning.ceiling import best_fixed
    from kneestudy.learning.threads import single_blas_thread

    label, phases = task
    subject = bodies()[label]
    with single_blas_thread():
        found = best_fixed(subject, phases=phases, seed=SEED)
        result = {"body": label, "phases": list(phases), **found.to_dict()}
        if len(phases) == 4:
            result["windows_best"] = window_errors(subject, dict(found.knee))
            result["windows_naive"] = window_errors(subject, None)
    return result


def _print(results: list[dict[str, Any]]) -> None:
    for label in dict.fromkeys(r["body"] for r in results):
        print(f"\n## {label}")
        rows = [r for r in results if r["body"] == label]
        for r in sorted(rows, key=lambda r: len(r["phases"])):
            change = 100.0 * (r["rmse_deg"] - r["rmse_naive_deg"]) / r["rmse_naive_deg"]
            print(
                f"{'+'.join(r['phases']):16s} naive {r['rmse_naive_deg']:.2f} ± "
                f"{r['rmse_naive_se_deg']:.2f}  best {r['rmse_deg']:.2f} ± {r['rmse_se_deg']:.2f}"
                f"  change {change:+.1f}% (improvement {r['improvement_deg']:.2f} ± "
                f"{r['improvement_se_deg']:.2f} deg)  {r['generations']} generations, stopped "
                f"{r['stop_reason']}, {r['strides_spent']} strides, {r['final_strides']} "
                f"re-evaluation strides, falls {r['falls']}; on bounds: "
                + (
                    ", ".join(
                        f"{c['phase']} {c['parameter']} {c['side']} ({c['basis']})"
                        for c in r["on_bounds"]
                    )
                    or "none"
                )
            )
        full = next((r for r in rows if len(r["phases"]) == 4), None)
        if full is None:
            continue
        for name in ("windows_naive", "windows_best"):
            w = full[name]
            parts = ", ".join(
                f"{k} {v:.1f} ({100 * v / w['total_deg2']:.0f}%)"
                for k, v in w["windows_deg2"].items()
            )
            print(
                f"{name[8:]:5s} squared error {w['total_deg2']:.1f} deg² = bias² "
                f"{w['bias2_deg2']:.1f} + variance {w['variance_deg2']:.1f}; by window: {parts};"
                f" events {', '.join(f'{e:.1f}' for e in w['events_pct'])}%; falls {w['falls']}"
            )
        curve = np.array(full["windows_naive"]["mean_curve_deg"])
        print(
            "naive knee at 46/50/55% and toe-off: "
            + ", ".join(f"{curve[p]:.1f}" for p in (46, 50, 55))
            + f", {curve[round(full['windows_naive']['events_pct'][1])]:.1f} deg"
        )


def main() -> None:
    """Run the searches (longest first) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    parser.add_argument(
        "--sets",
        nargs="+",
        default=["+".join(p) for p in PHASE_SETS],
        metavar="SET",
        help="phase sets to search, e.g. swe swf+swe (default all three)",
    )
    args = parser.parse_args()
    if args.json and not Path(args.json).resolve().parent.is_dir():
        parser.error(f"--json: folder {str(Path(args.json).parent)!r} does not exist")
    chosen = [tuple(text.split("+")) for text in args.sets]
    tasks = [(label, phases) for phases in chosen for label in bodies()]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(search, tasks))
    _print(results)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(results, file, indent=1, default=lambda v: None if math.isnan(v) else v)


if __name__ == "__main__":
    main()
