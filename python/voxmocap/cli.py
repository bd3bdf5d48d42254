"""The ``voxmocap`` command line (one entry point; ``python -m voxmocap`` does the same).

Each subcommand lives in ``voxmocap.commands.<name>`` and provides ``add_parser(subparsers)``
(registering its arguments and ``func``). Exit codes: 0 success, 1 the run failed on its data,
2 bad usage or bad input (a file that is missing or malformed), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

# Order shown in --help. A subcommand whose module is not there yet is left out of the parser.
COMMANDS = ["demo", "run", "carve", "segment", "synth", "evaluate", "info", "config"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """A problem with the user's input: printed without a traceback, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="voxmocap",
        description="Markerless motion capture from multiple calibrated cameras.",
    )
    parser.add_argument("--version", action="version", version=f"voxmocap {__version__}")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("-q", "--quiet", action="store_true", help="only errors")
    verbosity.add_argument("-v", "--verbose", action="store_true", help="debug output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.endswith(f"commands.{name}"):
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.ERROR if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or EXIT_OK)
    except UserError as exc:
        print(f"voxmocap {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (FileNotFoundError, ValueError) as exc:
        print(f"voxmocap {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
