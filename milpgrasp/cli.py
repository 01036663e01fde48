"""The ``milpgrasp`` command.

Each subcommand lives in ``milpgrasp.commands.<name>`` and provides
``register(subparsers)``, which adds its parser and sets ``run`` (a function of the
parsed arguments returning an exit status). Subcommand modules import heavy
dependencies inside ``run`` only, so that ``milpgrasp --help`` stays fast.

Errors of the user's making (bad input, missing files, a missing optional layer) end in
a one-line message on stderr and exit status 2, never a traceback.
"""

import argparse
import sys
from importlib import import_module

from . import __version__

__all__ = ["main", "build_parser"]

SUBCOMMANDS = ("select", "tow", "bench", "plot")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="milpgrasp",
        description="Choose contact points (grasps, fixtures, towing vehicles) that hold an object securely.",
    )
    parser.add_argument("--version", action="version", version=f"milpgrasp {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = import_module(f"milpgrasp.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"milpgrasp.commands.{name}":
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("milpgrasp: interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, OSError, ImportError, MemoryError) as exc:
        print(f"milpgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
