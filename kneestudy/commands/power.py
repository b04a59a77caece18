"""``kneestudy power``: simulation-based sample size from a finished pilot study folder."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from kneestudy import checks
from kneestudy.infra.errors import InputError

#: Numbers of subjects simulated when ``--n`` is not given.
DEFAULT_N = "4,8,12,16,24"
#: Replicates per number of subjects when ``--reps`` is not given (Monte-Carlo SE <= 0.016).
DEFAULT_REPS = 1000
#: Largest number of subjects and of replicates one call simulates.
MAX_SUBJECTS = 10_000
MAX_REPS = 100_000
#: The kinds whose primary analysis ``power`` can re-run.
SUPPORTED_KINDS = ("blinded_crossover",)
#: The output folder inside the study folder when ``--out`` is not given.
POWER_FOLDER = "power"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``power`` subcommand."""
    parser = subparsers.add_parser(
        "power",
        help="simulated power per number of subjects, from a finished pilot study's estimates",
        description=(
            "Draw new studies from a finished blinded crossover's estimates (a parametric "
            "bootstrap: each new subject's difference B - A is normal about its sequence's "
            "pilot mean, recentred on the MCID, with the pilot's within-sequence SD), run the "
            "primary analysis on each and report the power per number of subjects with exact "
            "95%% Monte-Carlo CIs, beside the analytic noncentral-t power and the power with "
            "the SD at its 80%% upper confidence limit. Writes power.json, power.csv and "
            "power_curve.png (reports/power.py explains the method)."
        ),
        epilog=(
            "Example: kneestudy power study --n 4,8,16 --reps 200 (the folder of kneestudy run "
            "quickstart --out study). "
            "--mcid 0 gives the size (type I error) of the analysis at each n: nominal for the "
            "primary. The SD of a small pilot is uncertain: size a study on the power at the "
            "SD's upper confidence limit."
        ),
    )
    parser.add_argument("study", type=Path, metavar="DIR", help="the pilot study folder")
    parser.add_argument(
        "--n",
        default=DEFAULT_N,
        metavar="N,N,...",
        help=f"numbers of subjects to simulate, each in [2, {MAX_SUBJECTS}] (default {DEFAULT_N})",
    )
    parser.add_argument(
        "--reps",
        type=int,
        default=DEFAULT_REPS,
        help=f"replicates per number of subjects, in [1, {MAX_REPS}] (default {DEFAULT_REPS})",
    )
    effect = parser.add_mutually_exclusive_group()
    effect.add_argument(
        "--mcid",
        type=float,
        metavar="DEG",
        help=(
            "the effect (treatment - reference, deg of knee RMSE) injected into the pilot "
            "(default: the protocol's outcome.mcid_deg)"
        ),
    )
    effect.add_argument(
        "--as-observed",
        action="store_true",
        help="inject nothing: power at the pilot's observed effect (post hoc)",
    )
    parser.add_argument(
        "--analysis",
        choices=("primary", "paired_t"),
        default="primary",
        help=(
            "what each replicate runs: the primary analysis (default; sequence-adjusted t) or "
            "the paired t-test"
        ),
    )
    parser.add_argument(
        "--unblind",
        action="store_true",
        help=(
            "contrast rl - naive: reads the sealed key after its hash check; only for a study "
            "already unblinded by 'kneestudy report DIR --unblind' (logs nothing new)"
        ),
    )
    parser.add_argument("--seed", type=int, help="seed of the draws (default: the study's)")
    parser.add_argument(
        "--workers", type=int, default=1, help="processes running replicates (default 1)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="FOLDER",
        help=f"where the outputs go (default DIR/{POWER_FOLDER}/)",
    )
    parser.add_argument("--json", action="store_true", help="print the curve as JSON on stdout")
    parser.set_defaults(func=run)


def parse_counts(text: str) -> list[int]:
    """``"4,8,12"`` -> ``[4, 8, 12]``: distinct integers in ``[2, MAX_SUBJECTS]``, in order.

    Raises:
        InputError: naming ``--n``.
    """
    counts = []
    for item in text.split(","):
        try:
            value = int(item.strip())
        except ValueError:
            raise InputError(
                f"expected comma-separated whole numbers, got {item.strip()!r}", field="--n"
            ) from None
        if not 2 <= value <= MAX_SUBJECTS:
            raise InputError(f"each n must be in [2, {MAX_SUBJECTS}], got {value}", field="--n")
        if value in counts:
            raise InputError(f"{value} is listed twice", field="--n")
        counts.append(value)
    return counts


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy power``.

    Raises:
        InputError: a bad option, a study folder that is not a readable blinded crossover, an
            output folder that cannot be written, or ``--unblind`` on a study not unblinded.
    """
    counts = parse_counts(args.n)
    if not 1 <= args.reps <= MAX_REPS:
        raise InputError(f"must be in [1, {MAX_REPS}], got {args.reps}", field="--reps")
    if not 1 <= args.workers <= (os.cpu_count() or 1) * 4:
        raise InputError(f"must be in [1, {(os.cpu_count() or 1) * 4}]", field="--workers")
    if args.seed is not None:
        checks.non_negative(args.seed, "--seed")
    if args.mcid is not None and not math.isfinite(args.mcid):
        raise InputError(f"must be a finite number, got {args.mcid}", field="--mcid")

    # Deferred: statsmodels, pandas and matplotlib load slowly.
    from kneestudy import jsonout
    from kneestudy.progress import ProgressDisplay
    from kneestudy.reports import figures, power_figures
    from kneestudy.reports.blinding import ARMS, CODES, LOG_FILE, check_open, read_allocation_key
    from kneestudy.reports.kinds.blinded_crossover import DEFAULT_MCID_DEG
    from kneestudy.reports.populations import outcome_sessions
    from kneestudy.reports.power import simulate_power
    from kneestudy.reports.report import REPORT_FOLDER
    from kneestudy.reports.study import load_study, read_manifest
    from kneestudy.reports.writer import with_arm

    # A pilot is only what its run wrote: its open tables are checked as a report checks them.
    check_open(Path(args.study), read_manifest(args.study))
    study = load_study(args.study)
    if study.kind not in SUPPORTED_KINDS:
        raise InputError(
            f"is a {study.kind} study; kneestudy power re-runs the primary analysis of "
            f"{', '.join(SUPPORTED_KINDS)} studies only",
            source=str(args.study),
        )
    out = args.out if args.out is not None else study.path / POWER_FOLDER
    _check_output_folder(out)
    key = None
    if args.unblind:
        if not (study.path / REPORT_FOLDER / LOG_FILE).is_file():
            raise InputError(
                "has not been unblinded; run 'kneestudy report DIR --unblind' first (it checks "
                "and logs the unblinding), then kneestudy power --unblind",
                source=str(args.study),
            )
        key = read_allocation_key(study)
    reference, treatment = CODES if key is None else ARMS
    if args.as_observed:
        effect = None
    elif args.mcid is not None:
        effect = args.mcid
    else:
        effect = float((study.manifest.get("outcome") or {}).get("mcid_deg") or DEFAULT_MCID_DEG)
    seed = args.seed if args.seed is not None else int(study.manifest["study"].get("seed") or 0)
    rows = with_arm(outcome_sessions(study.test_sessions), study, key=key)

    display = ProgressDisplay()
    try:
        curve = simulate_power(
            rows,
            reference=reference,
            treatment=treatment,
            n_subjects=counts,
            reps=args.reps,
            seed=seed,
            effect_deg=effect,
            analysis=args.analysis,
            workers=args.workers,
            progress=lambda done, total: display.count(done, total, label="power", unit="fits"),
        )
    except ValueError as error:
        raise InputError(str(error), source=str(args.study)) from None
    finally:
        display.close()

    out.mkdir(parents=True, exist_ok=True)
    payload = {"study": str(study.path), "kind": study.kind, **curve.to_dict()}
    (out / "power.json").write_text(jsonout.dumps(payload) + "\n", encoding="utf-8")
    curve.table().to_csv(out / "power.csv", index=False)
    figures.save(power_figures.plot_power_curve(curve), out / "power_curve.png")
    if args.json:
        print(jsonout.dumps(payload))
    else:
        print(_describe(curve))
        print(f"Wrote {out / 'power.json'}, power.csv and power_curve.png")
    return 0


def _check_output_folder(out: Path) -> None:
    """``out`` is, or can be made as, a writable folder (checked before any fit)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"is not a folder: {str(out)!r}", field="--out")
    existing = out
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK):
        raise InputError(f"folder {str(existing)!r} is not writable", field="--out")


def _describe(curve) -> str:
    what = "injected" if curve.injected else "observed in the pilot: post hoc"
    lines = [
        f"Power of the {curve.analysis} analysis for {curve.contrast} = "
        f"{curve.effect_deg:+.2f} deg ({what}); pilot of {curve.pilot_subjects} subjects, "
        f"within-sequence SD of the per-subject differences {curve.sd_within_sequence_deg:.2f} "
        f"deg (80% upper confidence limit {curve.sd_upper80_deg:.2f}); two-sided alpha "
        f"{curve.alpha:g}; seed {curve.seed}; {curve.method}.",
        f"{'n':>6} {'power':>7}  {'95% Monte-Carlo CI':<18} {'analytic t':>10} "
        f"{'at SD UCL':>9} {'not est.':>8}",
    ]
    for p in curve.points:
        analytic = "-" if math.isnan(p.analytic_power) else f"{p.analytic_power:.3f}"
        upper = (
            "-" if math.isnan(p.analytic_power_sd_upper80) else f"{p.analytic_power_sd_upper80:.3f}"
        )
        lines.append(
            f"{p.n_subjects:>6} {p.power:>7.3f}  [{p.ci_low:.3f}, {p.ci_high:.3f}]     "
            f"{analytic:>10} {upper:>9} {p.not_estimable:>8}"
        )
    return "\n".join(lines)
