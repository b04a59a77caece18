"""``kneestudy reproduce``: run the reproduction set and write the page of Table II and Fig. 4."""

from __future__ import annotations

import argparse
from pathlib import Path

from kneestudy.commands.run import positive_int, run_with_progress, write_study_report
from kneestudy.infra.errors import InputError

#: The page's file name in ``--out`` unless ``--page`` says otherwise.
PAGE = "reproduction.md"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` subcommand."""
    from kneestudy.protocols.reproduction import REPRODUCTION_SET

    studies = ", ".join(f"{s.folder}/ ({s.protocol})" for s in REPRODUCTION_SET)
    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Table II and Fig. 4 on a cohort, on one page",
        description=(
            "Run the shipped reproduction set into DIR, one study folder each "
            f"({studies}), write each study's report, then the page: the paper's Table II and "
            "Fig. 4 beside this project's, on the paper's swing-extension setting and on all "
            "four phases, on the held-out ΔBE and on knee RMSE, and the tuner ranking with the "
            "ceiling. The page's tables are printed too. Run again to resume: finished studies "
            "are kept, unfinished ones continue."
        ),
        epilog=(
            "Example: kneestudy reproduce --out repro (the three studies took 42 CPU-minutes "
            "of walking and learning, measured on a two-core machine)."
        ),
    )
    parser.add_argument(
        "--out", required=True, type=Path, metavar="DIR", help="the reproduction folder"
    )
    parser.add_argument(
        "--page",
        type=Path,
        metavar="FILE.md",
        help=f"where to write the page (default DIR/{PAGE}); its figure goes beside it in "
        "FILE_figures/",
    )
    parser.add_argument(
        "--workers", type=positive_int, metavar="N", help="jobs at once (default: one per core)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy reproduce``.

    Returns:
        0 on success, 1 if a study's job or report failed (finished work is kept).

    Raises:
        InputError: a bad ``--out`` or ``--page``, before any walking.
    """
    from kneestudy.protocols.reproduction import REPRODUCTION_SET
    from kneestudy.protocols.validation import load_protocol
    from kneestudy.reports.reproduction import Setting, write_page

    out: Path = args.out
    page: Path = args.page or out / PAGE
    _check_out(out, {s.folder for s in REPRODUCTION_SET}, page)
    _check_page(page, out)
    loaded = [(study, load_protocol(study.protocol)) for study in REPRODUCTION_SET]
    out.mkdir(parents=True, exist_ok=True)
    for study, protocol in loaded:
        folder = out / study.folder
        print(f"{study.folder}: {study.protocol} ({study.label})", flush=True)
        codes: list[int] = []
        ran = run_with_progress(
            protocol,
            folder,
            "reproduce",
            context=f"{study.folder}: ",
            workers=args.workers,
            resume=(folder / "manifest.json").is_file(),
            then=lambda result, codes=codes: codes.append(write_study_report(result.out)),
        )
        if ran is None or codes != [0]:
            return 1
    text = write_page(
        [Setting(s.label, out / s.folder) for s in REPRODUCTION_SET if s.role == "table2"],
        page,
        tuners=next((out / s.folder for s in REPRODUCTION_SET if s.role == "tuners"), None),
        command=_command(args),
    )
    print(text, end="")
    print(f"Page: {page}")
    return 0


def _check_out(out: Path, folders: set[str], page: Path) -> None:
    """``--out`` is new, empty, or a reproduction folder (only the set's folders and the page)."""
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", field="--out", source=str(out))
    if not out.is_dir():
        if not out.resolve().parent.is_dir():
            raise InputError(
                f"is inside {str(out.resolve().parent)!r}, which does not exist", field="--out"
            )
        return
    allowed = folders | {PAGE, f"{Path(PAGE).stem}_figures", page.name, f"{page.stem}_figures"}
    strangers = sorted(p.name for p in out.iterdir() if p.name not in allowed)
    if strangers:
        raise InputError(
            f"holds {', '.join(strangers[:3])}{' ...' if len(strangers) > 3 else ''}, which no "
            "reproduction writes; choose a new or empty folder, or a previous reproduction's",
            field="--out",
            source=str(out),
        )


def _check_page(page: Path, out: Path) -> None:
    if page.suffix != ".md":
        raise InputError(f"must end in .md, got {page.name!r}", field="--page")
    parent = page.resolve().parent
    if not parent.is_dir() and parent != out.resolve():
        raise InputError(f"is inside {str(page.parent)!r}, which does not exist", field="--page")
    if page.exists() and not page.is_file():
        raise InputError("exists and is not a file", field="--page", source=str(page))
    figures = page.with_name(f"{page.stem}_figures")
    if figures.exists() and not figures.is_dir():
        raise InputError(
            f"needs {str(figures)!r} for its figure, which exists and is not a folder",
            field="--page",
        )


def _command(args: argparse.Namespace) -> str:
    """The command as the page quotes it (the folders as given, no worker count)."""
    text = f"kneestudy reproduce --out {args.out}"
    return text + (f" --page {args.page}" if args.page else "")
