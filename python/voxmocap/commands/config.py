"""``voxmocap config``: print the configuration (defaults, or a file merged over them)."""

from __future__ import annotations

import argparse
import sys

from ..cli import UserError
from ..config import defaults_toml, load_config


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "config",
        help="print the configuration keys and their defaults",
        description="Print every configuration key with its default and documentation "
        "(--defaults), or check a configuration file and print it merged over the defaults.",
    )
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--defaults", action="store_true", help="print every key, its default and what it does"
    )
    group.add_argument(
        "--check", metavar="FILE", help="validate FILE and print it merged over the defaults"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.defaults:
        sys.stdout.write(defaults_toml())
        return 0
    try:
        cfg = load_config(args.check)
    except FileNotFoundError as exc:
        raise UserError(str(exc)) from None
    sys.stdout.write(cfg.to_toml())
    return 0
