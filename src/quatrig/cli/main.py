"""``quatrig`` entry point: one subcommand a module, errors in one line.

Each subcommand lives in ``quatrig.cli.<name>`` with ``register(subparsers)``
that adds its parser and sets ``func``.  Heavy imports happen inside the
command functions, so ``quatrig --help`` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import QuatrigError

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ["demo", "play", "render", "plot", "info", "convert", "retarget", "batch", "serve", "export_html"]


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="quatrig",
        description="Quaternion skeletal animation: inspect, play, render, plot and convert BVH/glTF motion.",
    )
    parser.add_argument("--version", action="version", version=f"quatrig {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"quatrig.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"quatrig.cli.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 error, 2 usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("quatrig: interrupted", file=sys.stderr)
        return 1
    except (QuatrigError, OSError) as exc:
        if args.debug:
            raise
        print(f"quatrig {args.command}: error: {exc}", file=sys.stderr)
        return 1
