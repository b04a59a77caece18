"""``kneestudy report``: analyse a study folder and write its report to ``DIR/report/``."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``report`` subcommand to the top-level parser."""
    parser = subparsers.add_parser(
        "report",
        help="analyse a study folder and write DIR/report/ (HTML, Markdown, figures, tables)",
        description=(
            "Run the pre-specified analyses of a study folder's protocol kind and write "
            "DIR/report/: report.html (one self-contained file), report.md, figures/*.png, "
            "tables/*.csv and results.json. A blinded crossover is reported by arm code "
            "(contrast B - A) until --unblind. Before reading any table it checks every open "
            "table against the SHA-256 manifest.json's open_sha256 records, and refuses a "
            "folder whose tables differ from those the run wrote (exit 2) unless "
            "--accept-modified."
        ),
        epilog=(
            "The folder is read as protocols/STUDY_FOLDER.md describes. "
            "Example: kneestudy report study (the folder of kneestudy run quickstart --out "
            "study), then kneestudy report "
            "study --unblind"
        ),
    )
    parser.add_argument("study", type=Path, metavar="DIR", help="the study folder")
    parser.add_argument(
        "--unblind",
        action="store_true",
        help=(
            "open sealed/ after checking the SHA-256 of the key, of every sealed file and of "
            "every open table against manifest.json, append to report/unblinding_log.txt and "
            "add the unblinded section "
            "(rl - naive); a modified open table is refused even with --accept-modified"
        ),
    )
    parser.add_argument(
        "--accept-modified",
        action="store_true",
        help=(
            "report a folder whose open tables differ from (or lack) those the run wrote, as "
            "manifest.json's open_sha256 records them; the report's first line then names "
            "them and says its results are not the run's. Unblinding never accepts them: "
            "with --unblind a modified folder is still refused"
        ),
    )
    parser.add_argument(
        "--vector-figures",
        nargs="+",
        choices=("svg", "pdf"),
        default=(),
        metavar="FORMAT",
        help=(
            "also write every figure as figures/NAME.svg and/or .pdf (vector, for "
            "publication; the same figure gives the same bytes) beside the PNG the report shows"
        ),
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the report of ``args.study`` and print where it is.

    Returns:
        Exit code 0.

    Raises:
        InputError: a malformed study folder, an open table that differs from the manifest's
            ``open_sha256`` (unless ``--accept-modified``, and always with ``--unblind``) or,
            with ``--unblind``, a missing or altered key or sealed file.
    """
    from kneestudy.reports import write_report  # deferred: statsmodels and matplotlib load slowly

    html = write_report(
        args.study,
        unblind=args.unblind,
        accept_modified=args.accept_modified,
        vector_formats=args.vector_figures,
    )
    print(f"Wrote {html} (and report.md, results.json, figures/, tables/ beside it)")
    return 0
