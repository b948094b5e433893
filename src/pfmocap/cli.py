"""The ``pfmocap`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pfmocap import __version__
from pfmocap.errors import PfmocapError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pfmocap`` command and its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="pfmocap",
        description="Markerless human motion capture with particle filters.",
    )
    parser.add_argument("--version", action="version", version=f"pfmocap {__version__}")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; user errors print a one-line message and return 1."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command is None:
            parser.print_help()
            return 0
        handler = getattr(args, "handler", None)
        if handler is None:  # pragma: no cover - every sub-command sets one
            parser.error(f"unknown command {args.command!r}")
        return int(handler(args) or 0)
    except PfmocapError as error:
        print(f"pfmocap: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
