"""One module per subcommand; each exposes ``register(subparsers)``.

``register`` adds the subcommand's parser and sets ``func`` to a handler
``handler(args: argparse.Namespace) -> int`` that returns the exit code.
"""
