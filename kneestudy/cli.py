"""The ``kneestudy`` command line: parse, dispatch to one subcommand, map errors to exit codes."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from kneestudy import __version__
from kneestudy.infra.errors import InputError
from kneestudy.infra.paths import check_path

#: Subcommand modules under ``kneestudy.commands``, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "cohort",
    "walk",
    "train",
    "validate",
    "run",
    "report",
    "power",
    "reproduce",
)

#: Arguments that name a file or folder but stay text (a protocol may be a shipped name).
TEXT_PATHS: tuple[str, ...] = ("protocol", "cohort", "plot", "save_agent", "save_xml")
#: Positional arguments, named as such in messages (options by their flag).
POSITIONAL: tuple[str, ...] = ("protocol", "study")

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


class OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line on stderr and exit code 2.

    Subcommand parsers inherit the class, so every bad argument reads
    ``kneestudy cohort: error: argument --n: ... (see 'kneestudy cohort --help')``.
    """

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every subcommand registered."""
    parser = OneLineErrorParser(
        prog="kneestudy",
        description=(
            "Virtual clinical studies of reinforcement-learning control of an active knee "
            "prosthesis: draw cohorts, walk subjects in MuJoCo, train Harmonic-RL agents, "
            "run protocol YAMLs and report them."
        ),
    )
    parser.add_argument("--version", action="version", version=f"kneestudy {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"kneestudy.commands.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line and return its exit code (0 ok, 1 failure, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, --version and usage errors
        code = exit_request.code
        if code is None:
            return EXIT_OK
        return code if isinstance(code, int) else EXIT_USAGE
    try:
        check_path_arguments(args)
        check_environment()
        return int(args.func(args))
    except InputError as error:
        for line in str(error).splitlines():  # several errors of one file: one line each
            print(f"kneestudy {args.command}: error: {line}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"kneestudy {args.command}: interrupted", file=sys.stderr)
        return 130


def check_environment() -> None:
    """The environment variables the commands read, checked before any command starts."""
    # Only when it is set: the check imports MuJoCo, which most commands need no sooner.
    if os.environ.get("KNEESTUDY_STRIDE_LOOP"):
        from kneestudy.gait import stride_loop

        stride_loop.check_environment()


def check_path_arguments(args: argparse.Namespace) -> None:
    """Every path argument is text the file system can hold (:func:`infra.paths.check_path`),
    before any command starts."""
    for dest, value in vars(args).items():
        if isinstance(value, Path) or (dest in TEXT_PATHS and isinstance(value, str)):
            check_path(value, dest if dest in POSITIONAL else "--" + dest.replace("_", "-"))


if __name__ == "__main__":
    raise SystemExit(main())
