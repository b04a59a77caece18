"""``kneestudy walk``: walk one subject under the naive prosthetic controller and summarise."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from kneestudy import checks, jsonout
from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import counted


def add_subject_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--cohort FILE --subject ID`` or ``--height M --mass KG --sex S``."""
    group = parser.add_argument_group("subject (a cohort member, or a nominal body)")
    group.add_argument(
        "--cohort", metavar="FILE", help="cohort CSV/YAML written by `kneestudy cohort`"
    )
    group.add_argument("--subject", metavar="ID", help="subject id in --cohort, e.g. S001")
    group.add_argument("--height", type=float, metavar="M", help="stature, m (default 1.75)")
    group.add_argument("--mass", type=float, metavar="KG", help="body mass, kg (default 75)")
    group.add_argument(
        "--sex", choices=("male", "female"), help="sex of a nominal body (default male)"
    )


def resolve_subject(args: argparse.Namespace) -> Any:
    """The ``cohort.Subject`` the options name (``InputError`` if they conflict or miss)."""
    from kneestudy.cohort import Cohort, Subject

    nominal = any(v is not None for v in (args.height, args.mass, args.sex))
    if args.cohort or args.subject:
        if nominal:
            raise InputError("give either --cohort/--subject or --height/--mass/--sex, not both")
        if not (args.cohort and args.subject):
            raise InputError("--cohort and --subject go together")
        path = Path(args.cohort)
        if not path.exists():
            raise InputError("no such file", source=str(path))
        cohort = (
            Cohort.from_yaml(path) if path.suffix in (".yaml", ".yml") else Cohort.from_csv(path)
        )
        for subject in cohort:
            if subject.subject_id == args.subject:
                return subject
        ids = [s.subject_id for s in cohort]
        shown = ", ".join(ids[:5]) + (", ..." if len(ids) > 5 else "")
        raise InputError(
            f"no subject {args.subject!r} in the cohort (ids: {shown})", source=str(path)
        )
    return Subject.from_anthropometry(
        args.height if args.height is not None else 1.75,
        args.mass if args.mass is not None else 75.0,
        args.sex or "male",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``walk`` subcommand."""
    parser = subparsers.add_parser(
        "walk",
        help="walk one subject in MuJoCo and summarise the gait",
        description=(
            "Walk one subject (a cohort member or a nominal body) with the naive prosthetic "
            "knee controller and print gait metrics: stride time, speed, GRF, knee features, "
            "each foot's stance and GRF peaks, double support, swing scuffs and toe clearance."
        ),
    )
    add_subject_options(parser)
    parser.add_argument("--strides", type=int, default=100, help="strides to walk (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the gait noise (default 0)")
    parser.add_argument("--day", type=int, default=0, help="session day (speed varies by day)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--plot",
        metavar="FILE",
        help="plot both knees and each foot's GRF (.png, .svg or .pdf)",
    )
    parser.add_argument("--save-xml", metavar="FILE", help="write the compiled model as MJCF")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy walk``."""
    from kneestudy.gait import Walker, WalkerError, build_spec
    from kneestudy.gait.metrics import summarise

    checks.stride_count(args.strides, "--strides")
    checks.non_negative(args.seed, "--seed")
    checks.non_negative(args.day, "--day")
    checks.output_file(args.plot, "--plot", suffixes=checks.FIGURE_SUFFIXES)
    checks.output_file(args.save_xml, "--save-xml", suffixes=(".xml",))
    subject = resolve_subject(args)
    if args.save_xml:
        spec = build_spec(subject)
        spec.compile()
        try:
            Path(args.save_xml).write_text(spec.to_xml())
        except OSError as error:
            raise InputError(f"cannot be written: {error.strerror}", field="--save-xml") from None
    try:
        walker = Walker(subject, seed=args.seed, day=args.day)
    except WalkerError as error:
        print(f"kneestudy walk: {error}", file=sys.stderr)
        return 1
    started = time.perf_counter()
    records = _walk_with_progress(walker, args.strides)
    summary = summarise(records, elapsed_s=time.perf_counter() - started)
    if args.plot:
        from kneestudy.gait.plotting import plot_walk, walk_title

        plot_walk(records, args.plot, title=walk_title(subject, args.strides), summary=summary)
    summary = {"subject_id": subject.subject_id, **summary}
    if args.json:
        print(jsonout.dumps(summary))
    else:
        _print_table(summary)
    return 0


#: Strides walked between redraws of the progress line.
PROGRESS_EVERY = 10


def _walk_with_progress(walker: Any, n_strides: int) -> list[Any]:
    """``walker.walk(n_strides)`` with a progress line on a terminal (the same strides: a walk
    in pieces draws the same gait noise as one walk)."""
    from kneestudy.progress import ProgressDisplay

    display = ProgressDisplay()
    records: list[Any] = []
    try:
        while len(records) < n_strides:
            records += walker.walk(min(PROGRESS_EVERY, n_strides - len(records)))
            display.count(len(records), n_strides, label="walk", unit="strides")
    finally:
        display.close()
    return records


def _print_table(summary: dict[str, Any]) -> None:
    print(
        f"subject {summary['subject_id']}: {counted(summary['strides'], 'stride')}, "
        f"{counted(summary['falls'], 'fall')}"
    )
    if "stride_time_s" not in summary:
        return
    st = summary["stride_time_s"]
    print(f"stride time   {st['mean']:.3f} s (CV {100 * st['cv']:.1f}%)")
    print(
        f"speed         {summary['speed_m_s']:.2f} m/s, "
        f"cadence {summary['cadence_steps_min']:.0f}/min"
    )
    print(f"GRF peak      {summary['grf_peak_bw']:.2f} BW")
    for side in ("healthy_knee", "prosthetic_knee"):
        k = summary[side]
        print(
            f"{side:16s} stance {k['stance_peak_deg']:5.1f} deg at {k['stance_peak_pct']:.0f}%, "
            f"swing {k['swing_peak_deg']:5.1f} deg "
            f"at {k['swing_peak_pct']:.0f}%, heel strike {k['heel_strike_deg']:5.1f} deg, "
            f"RMSE vs normative {k['rmse_vs_normative_deg']:.1f} deg"
        )
    print(f"healthy knee vs normative: r = {summary['healthy_knee_corr_normative']:.3f}")
    print(
        f"toe-off       {summary['toe_off_pct']:.1f}% of the cycle, "
        f"double support {summary['double_support_pct']:.1f}%"
    )
    print(
        f"swing         {100 * summary['swing_foot_scuff_fraction']:.0f}% of strides scuff, "
        f"min toe clearance {summary['min_toe_clearance_mm']:.1f} mm (median)"
    )
    for side in ("healthy_foot", "prosthetic_foot"):
        f = summary[side]
        print(
            f"{side:16s} stance {f['stance_pct']:4.1f}%, GRF loading {f['grf_loading_peak_bw']:.2f}"
            f" / valley {f['grf_valley_bw']:.2f} / push-off {f['grf_pushoff_peak_bw']:.2f} BW, "
            f"heel transient {f['grf_heel_transient_bw']:.2f} BW"
        )
    if "strides_per_s" in summary:
        print(f"speed of simulation: {summary['strides_per_s']:.0f} strides/s")
