"""The ``milpgrasp`` command.

Each subcommand lives in ``milpgrasp.commands.<name>`` and provides
``register(subparsers)``, which adds its parser and sets ``run`` (a function of the
parsed arguments returning an exit status). Subcommand modules import heavy
dependencies inside ``run`` only, so that ``milpgrasp --help`` stays fast.

Errors of the user's making (bad input, missing files, a missing optional layer) end in
a one-line message on stderr and exit status 2, never a traceback; a mistyped option or
choice gets a "did you mean" (:mod:`difflib`). The exit status follows one rule for every
subcommand (:data:`milpgrasp.commands.EXIT_RULE`, printed by every ``--help``). SIGTERM is
handled as Ctrl-C (the result is still written), with exit status 143. stdout carries the
result only (:class:`milpgrasp._logging.CommandStdout`). The command line's process ends by
``os._exit`` once everything is written and the exit handlers have run (:func:`_end`: the
interpreter's teardown after numba costs about 0.4 s).
"""

import argparse
import difflib
import re
import sys
from importlib import import_module

from . import __version__
from .commands import EXIT_INTERRUPTED, EXIT_RULE, EXIT_TERMINATED, EXIT_USAGE

__all__ = ["main", "build_parser", "flag_message", "suggest"]

SUBCOMMANDS = ("select", "tow", "bench", "plot", "score")


def _add_output_options(p):
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more on stderr: -v progress (bnb's line every second), -vv solver logs")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="quiet stderr: errors and the warnings that matter only (no progress); the result on "
                        "stdout stays")


def suggest(word, choices):
    """`` (did you mean X?)`` for the closest of `choices` to `word`, or ``""``."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


class _Parser(argparse.ArgumentParser):
    """argparse with "did you mean" for mistyped options and choices."""

    def parse_known_args(self, args=None, namespace=None):
        self._argv = list(sys.argv[1:] if args is None else args)  # (error() reads the subcommand from it)
        return super().parse_known_args(args, namespace)

    def _subcommands(self):
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices
        return {}

    def _option_strings(self, only=None):
        # the top-level parser reports a subcommand's unknown options: offer that subcommand's
        # (`only`; every subcommand's when it is not known)
        names = [s for action in self._actions for s in action.option_strings if s.startswith("--")]
        for name, sub in self._subcommands().items():
            if only is None or name == only:
                names += sub._option_strings()
        return list(dict.fromkeys(names))

    def error(self, message):
        unknown = re.match(r"unrecognized arguments: (.*)", message)
        if unknown:
            subs = self._subcommands()
            used = next((w for w in getattr(self, "_argv", ()) if w in subs), None)
            hints = []
            for word in unknown.group(1).split():
                flag = word.split("=", 1)[0]
                if not flag.startswith("-"):
                    continue
                other = [name for name, sub in subs.items() if name != used and flag in sub._option_strings()]
                hints.append(f" ({flag} is an option of 'milpgrasp {other[0]}')" if used and other
                             else suggest(flag, self._option_strings(used)))
            message += "".join(h for h in hints if h)
        choice = re.match(r"argument (\S+): invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if choice:
            options = [c.strip().strip("'") for c in choice.group(3).split(",")]
            message += suggest(choice.group(2), options)
        super().error(message)


def build_parser():
    parser = _Parser(
        prog="milpgrasp",
        description="Choose contact points (grasps, fixtures, towing vehicles) that hold an object securely.",
    )
    parser.add_argument("--version", action="version", version=f"milpgrasp {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        try:
            module = import_module(f"milpgrasp.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"milpgrasp.commands.{name}":
                continue
            raise
        sub = module.register(subparsers)
        _add_output_options(sub)
        sub.epilog = (sub.epilog or "").rstrip("\n") + "\n\n" + EXIT_RULE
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
    # a hint in Python words (use scheme='surface') in the command line's (use `--scheme surface`)
    text = re.sub(r"\b([a-z_]+)='([^']*)'",
                  lambda m: f"`{flags[m.group(1)].split('/')[-1]} {m.group(2)}`"
                  if flags.get(m.group(1), "").startswith("-") else m.group(0), text)
    return text


def main(argv=None):
    status = _main(argv)
    if argv is None:  # the command line (not a call with arguments)
        if "milpgrasp.solvers._highs" in sys.modules:
            # a HiGHS run that Ctrl-C or a limit left running must not abort the interpreter's shutdown
            sys.modules["milpgrasp.solvers._highs"].exit_if_left_running(status)
        _end(status)
    return status


def _end(status):
    """End the command-line process with `status` now, everything written, without the interpreter's teardown.

    Once numba has loaded a kernel, the interpreter's own shutdown (freeing every module and
    object, then LLVM's static destructors) takes about 0.4 s, a fifth of a default solve with
    friction from the command line. The exit handlers (:mod:`atexit`: the log handlers'
    ``logging.shutdown``, ``weakref.finalize`` hooks) are run and stdout and stderr flushed
    first; every file of the command was closed when it was written. A thread that the
    interpreter would wait for (not a daemon) keeps the ordinary shutdown.
    """
    import atexit
    import os
    import threading

    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
        return
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):  # closed, or a pipe whose reader left
            pass
    os._exit(int(status))


def _main(argv):
    from ._interrupt import TermAsInterrupt
    from ._logging import CommandStdout, configure_cli, unconfigure_cli

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return EXIT_USAGE
    handler = configure_cli(args.verbose, args.quiet, command=args.command)
    module = import_module(f"milpgrasp.commands.{args.command}")
    term = TermAsInterrupt()
    try:
        with term, CommandStdout():
            try:
                status = int(args.run(args) or 0)
            except KeyboardInterrupt:
                print(f"milpgrasp {args.command}: {'terminated' if term.received else 'interrupted'}", file=sys.stderr)
                status = EXIT_INTERRUPTED
            except (ValueError, TypeError, OSError, ImportError, MemoryError) as exc:
                text = flag_message(exc, getattr(module, "FLAGS", {}), getattr(module, "REWRITES", ()))
                print(f"milpgrasp {args.command}: error: {text}", file=sys.stderr)
                status = EXIT_USAGE
    finally:
        unconfigure_cli(handler)
    if status == EXIT_INTERRUPTED and term.received:
        return EXIT_TERMINATED  # SIGTERM, handled as Ctrl-C
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
