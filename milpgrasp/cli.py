"""The ``milpgrasp`` command.

Each subcommand lives in ``milpgrasp.commands.<name>`` and provides
``register(subparsers)``, which adds its parser and sets ``run`` (a function of the
parsed arguments returning an exit status). Subcommand modules import heavy
dependencies inside ``run`` only, so that ``milpgrasp --help`` stays fast.

Errors of the user's making (bad input, missing files, a missing optional layer) end in
a one-line message on stderr and exit status 2, never a traceback.
"""

import argparse
import re
import sys
from importlib import import_module

from . import __version__

__all__ = ["main", "build_parser", "flag_message"]

SUBCOMMANDS = ("select", "tow", "bench", "plot", "score")


def _add_output_options(p):
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more on stderr: -v progress (bnb's line every second), -vv solver logs")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="stderr shows errors and the warnings that matter only (no progress bar)")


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
        _add_output_options(module.register(subparsers))
    return parser


def flag_message(message, flags, rewrites=()):
    """`message` (a library error) in the command line's terms.

    The library names its parameters in backticks (```n_candidates```); here each one
    that is a command-line flag becomes that flag (``--candidates``), and ``X=True``
    hints become the flag. `rewrites` are ``(pattern, replacement)`` regular expressions
    applied first, for parameters with no flag of their own (``max_table_bytes``).
    """
    text = str(message)
    for pattern, replacement in rewrites:
        text = re.sub(pattern, replacement, text)

    def flag(match):
        name = match.group(1)
        if name not in flags:
            return match.group(0)
        return f"`{flags[name]}`" if flags[name].startswith("-") else flags[name]  # MODEL: no backticks

    text = re.sub(r"`([A-Za-z_][A-Za-z0-9_]*)`", flag, text)
    text = re.sub(r"\b([a-z_]+)=True\b", lambda m: f"`{flags[m.group(1)]}`" if m.group(1) in flags else m.group(0),
                  text)
    return text


def main(argv=None):
    status = _main(argv)
    if argv is None and "milpgrasp.solvers._highs" in sys.modules:
        # the command line (not a call with arguments): a HiGHS run that Ctrl-C or a
        # limit left running must not abort the interpreter's shutdown
        sys.modules["milpgrasp.solvers._highs"].exit_if_left_running(status)
    return status


def _main(argv):
    from ._logging import configure_cli, unconfigure_cli

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    handler = configure_cli(args.verbose, args.quiet, command=args.command)
    module = import_module(f"milpgrasp.commands.{args.command}")
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("milpgrasp: interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, OSError, ImportError, MemoryError) as exc:
        text = flag_message(exc, getattr(module, "FLAGS", {}), getattr(module, "REWRITES", ()))
        print(f"milpgrasp {args.command}: error: {text}", file=sys.stderr)
        return 2
    finally:
        unconfigure_cli(handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
