"""``kneestudy run``: run a study protocol into a study folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kneestudy.infra.errors import InputError
from kneestudy.progress import ProgressDisplay, format_duration

if TYPE_CHECKING:
    from kneestudy.protocols.executors import TlsFiles
    from kneestudy.protocols.runner import StudyResult
    from kneestudy.protocols.validation import LoadedProtocol


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="run a study protocol and write its study folder",
        description=(
            "Run a virtual clinical study: draw the cohort, expand the design into independent "
            "jobs, run them in parallel and write the study folder (manifest.json, "
            "subjects.csv, sessions.csv, strides.parquet, ..., see protocols/STUDY_FOLDER.md). "
            "Results do not depend on the executor or the number of workers."
        ),
        epilog=(
            "Example: kneestudy run quickstart --out study. An interrupted run continues with "
            "--resume; it loses at most the jobs that were running."
        ),
    )
    parser.add_argument(
        "protocol", metavar="FILE", help="protocol YAML, or the name of a shipped protocol"
    )
    parser.add_argument("--out", required=True, type=_folder, metavar="DIR", help="study folder")
    parser.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="jobs at once (default: one per core; with --scheduler, the cluster's threads)",
    )
    parser.add_argument(
        "--executor",
        choices=("serial", "process", "dask"),
        help="where jobs run (default: process, or dask with --scheduler)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a local cluster)",
    )
    for option, what in (
        ("--tls-ca-file", "the CA certificate (PEM) that signed a tls:// scheduler's certificate"),
        ("--tls-cert", "this client's certificate (PEM; it may hold the key too)"),
        ("--tls-key", "this client's private key (PEM), if not in --tls-cert"),
    ):
        parser.add_argument(option, type=Path, metavar="FILE", help=what)
    parser.add_argument(
        "--allocation-secret",
        metavar="HEX",
        help="a blinded crossover's allocation secret (the nonce in sealed/allocation_key.json "
        "of the study to reproduce; default: a fresh one, sealed)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the study in DIR, skipping finished jobs (the protocol must be unchanged)",
    )
    parser.add_argument(
        "--allow-large",
        action="store_true",
        help="run a design above the cap of 5,000,000 planned strides (kneestudy validate "
        "prints a design's strides and estimated time)",
    )
    parser.set_defaults(func=run)


def _folder(text: str) -> Path:
    """``--out``'s folder; an empty name is refused (it would write into the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got ''")
    return Path(text)


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy run``: run the study, then write its report if available.

    Returns:
        0 on success, 1 if a job failed (finished jobs are kept for ``--resume``).

    Raises:
        InputError: an invalid protocol, study folder or executor option.
    """
    from kneestudy.protocols.validation import load_protocol

    executor = args.executor or ("dask" if args.scheduler else "process")
    if args.scheduler and executor != "dask":
        raise InputError(f"needs --executor dask, got --executor {executor}", field="--scheduler")
    tls = _tls_files(args)
    secret = args.allocation_secret
    if secret is not None:
        from kneestudy.protocols.design import check_allocation_secret

        secret = check_allocation_secret(secret)
    loaded = load_protocol(args.protocol)
    codes: list[int] = []

    def summarise_and_report(result: StudyResult) -> None:
        settings = loaded.settings
        print(
            f"Study '{settings.study.name}' ({settings.kind}): {len(result.design.jobs)} jobs "
            f"({result.jobs_run} run now, {result.discontinued} discontinued), {result.walked} "
            f"strides in {format_duration(result.elapsed_s)} on {result.executor} "
            f"x{result.workers}; wrote {result.out}"
        )
        say_if_stopped(result.out)
        codes.append(write_study_report(result.out))

    result = run_with_progress(
        loaded,
        args.out,
        "run",
        executor=executor,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        allow_large=args.allow_large,
        tls=tls,
        allocation_secret=secret,
        then=summarise_and_report,
    )
    return 1 if result is None else codes[0]


def run_with_progress(
    protocol: LoadedProtocol, out: Path, command: str, *, context: str = "", **options: Any
) -> StudyResult | None:
    """``protocols.runner.run_study`` with the progress display.

    Args:
        protocol: the validated protocol.
        out: the study folder.
        command: the subcommand named in an error line (``run``).
        context: what precedes the error in that line (e.g. a study's folder name and ``": "``).
        **options: ``run_study``'s keywords (``workers``, ``resume``, ...).

    Returns:
        What the run did, or ``None`` after one error line on stderr when a job failed (the
        finished jobs are kept for a resume).
    """
    from kneestudy.protocols.runner import StudyError, run_study

    display = ProgressDisplay()
    then = options.pop("then", None)

    def close_then(result: StudyResult) -> None:  # the display ends before what follows it
        display.close()
        if then is not None:
            then(result)

    try:
        return run_study(protocol, out, progress=display, then=close_then, **options)
    except StudyError as error:
        display.close()
        print(f"kneestudy {command}: error: {context}{error}", file=sys.stderr)
        return None
    finally:
        display.close()


def _tls_files(args: argparse.Namespace) -> TlsFiles | None:
    """The client's TLS files, or ``None`` when no ``--tls-*`` option is given.

    Raises:
        InputError: a key or certificate without the CA file, or the CA without a certificate.
    """
    if args.tls_ca_file is None and args.tls_cert is None and args.tls_key is None:
        return None
    if args.tls_ca_file is None:
        raise InputError("is needed with --tls-cert and --tls-key", field="--tls-ca-file")
    if args.tls_cert is None:
        raise InputError("is needed with --tls-ca-file", field="--tls-cert")
    from kneestudy.protocols.executors import TlsFiles

    return TlsFiles(args.tls_ca_file, args.tls_cert, args.tls_key)


def say_if_stopped(out: Path) -> None:
    """One line when the study's stopping rule for harm fired (``manifest.json``'s ``stopping``)."""
    import json

    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    rule = manifest.get("stopping") or {}
    if rule.get("fired"):
        print(
            f"The stopping rule for harm (safety.stop_fall_rate_ratio "
            f"{rule['stop_fall_rate_ratio']:g}) fired after day {rule['stopped_after_day']}: "
            "the later days' sessions were not walked"
        )


def write_study_report(out: Path) -> int:
    """Write the study's report with ``reports.write_report``; return the exit code.

    The study folder is complete before the report starts, so a failing report is reported in
    one line (exit 1) and can be redone with ``kneestudy report DIR``.
    """
    try:
        from kneestudy.reports import write_report  # type: ignore[attr-defined]
    except ImportError:
        print(f"(no report: the reports package has no write_report yet; the data are in {out})")
        return 0
    try:
        report = write_report(out)
    except Exception as error:  # the data are safe; say so instead of a traceback
        print(
            f"kneestudy run: error: the study finished but its report failed: "
            f"{type(error).__name__}: {error} (the data are complete in {out}; retry with "
            f"'kneestudy report {out}')",
            file=sys.stderr,
        )
        return 1
    if report is not None:
        print(f"Report: {report}")
    return 0


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value
