"""``kneestudy validate``: check a protocol file and print its expanded design."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``validate`` subcommand."""
    parser = subparsers.add_parser(
        "validate",
        help="check a protocol YAML and print its expanded design",
        description=(
            "Validate a study protocol (every error names the file, line, field and what was "
            "expected) and print its design: the subjects, the crossover sequences and the jobs "
            "with their planned strides, and a warning where the design is too small for its "
            "kind's primary analysis. Nothing is simulated."
        ),
        epilog="Example: kneestudy validate quickstart (a shipped protocol) or a path.",
    )
    parser.add_argument(
        "protocol", metavar="FILE", help="protocol YAML, or the name of a shipped protocol"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``kneestudy validate``.

    Raises:
        InputError: the protocol is invalid.
    """
    from kneestudy.protocols.design import expand
    from kneestudy.protocols.validation import load_protocol

    print(expand(load_protocol(args.protocol)).describe())
    return 0
