"""``kneestudy cohort``: draw a cohort from a spec, write it, print its summary."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from kneestudy.cohort import CohortSpec, generate
from kneestudy.infra.errors import InputError

#: Output formats by file suffix.
_WRITERS = {".csv": "to_csv", ".yaml": "to_yaml", ".yml": "to_yaml"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``cohort`` subcommand to the top-level parser."""
    parser = subparsers.add_parser(
        "cohort",
        help="draw a virtual cohort, write it to a file and print its summary",
        description=(
            "Draw candidates from a cohort spec, screen them against its inclusion criteria "
            "until N are enrolled, write the cohort and print the screening counts and a "
            "summary by sex (n, height, mass, BMI, age as mean ± SD). Subject k depends only "
            "on the spec and the seed, not on N."
        ),
        epilog=(
            "The CSV starts with '# key: JSON' comment lines (seed, screening counts, spec); "
            "pandas.read_csv(FILE, comment='#') reads the table. "
            "Example: kneestudy cohort --n 200 --seed 1 --out cohort.csv"
        ),
    )
    parser.add_argument(
        "--n",
        required=True,
        type=_integer(minimum=1, maximum=MAX_SUBJECTS),
        metavar="N",
        help=f"number of subjects to enrol (an integer in [1, {MAX_SUBJECTS:,}])",
    )
    parser.add_argument(
        "--seed",
        required=True,
        type=_integer(minimum=0),
        metavar="S",
        help="seed of the cohort (an integer >= 0); the same seed gives the same file",
    )
    parser.add_argument(
        "--spec",
        type=Path,
        metavar="FILE.yaml",
        help=(
            "cohort spec YAML naming only what differs from the default population "
            "(transfemoral amputees, ANSUR II bodies); default: the built-in spec"
        ),
    )
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        metavar="FILE.csv",
        help="output file: .csv (commented CSV) or .yaml/.yml; its folder must exist",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Generate the cohort described by ``args``, write it and print its summary.

    Returns:
        Exit code 0.

    Raises:
        InputError: a bad spec, unmet inclusion criteria or an unwritable output file.
    """
    out: Path = args.out
    writer = _WRITERS.get(out.suffix.lower())
    if writer is None:
        raise InputError(
            f"has suffix {out.suffix!r}; expected one of {', '.join(_WRITERS)}", source=str(out)
        )
    if not out.parent.is_dir():
        raise InputError(f"folder {str(out.parent)!r} does not exist", source=str(out))
    spec = CohortSpec() if args.spec is None else CohortSpec.from_yaml(args.spec)
    cohort = generate(spec, args.n, seed=args.seed)
    try:
        getattr(cohort, writer)(out)
    except OSError as error:
        raise InputError(f"cannot be written: {error.strerror}", source=str(out)) from None
    print(cohort.summary())
    print(f"Wrote {len(cohort)} subjects to {out}")
    return 0


#: Most subjects one ``kneestudy cohort`` call draws (about 25 s on one core; more is a typo).
MAX_SUBJECTS = 100_000


def _integer(*, minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """Return an argparse ``type`` that parses an integer in ``[minimum, maximum]``."""
    bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {text!r}")
        return value

    return parse
