"""Subcommands of the ``milpgrasp`` command (see :mod:`milpgrasp.cli`), and what they share.

The exit-status rule (:data:`EXIT_RULE`, printed in every subcommand's ``--help``), the
checks every subcommand makes before any solve (:func:`positive_seconds`,
:func:`check_output`), and the one spelling of the friction models
(:func:`canonical_friction`). This module imports nothing heavy.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

__all__ = [
    "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED", "EXIT_TERMINATED", "EXIT_RULE",
    "positive_seconds", "check_output", "is_stdout", "canonical_friction", "FRICTION_NAMES", "OLD_FRICTION_NAMES",
]

#: Solved, and the result holds (the set holds the object; every load can be lifted; the sweep ran).
EXIT_OK = 0
#: Solved, but the result cannot hold the object (not force closure), cannot lift a load, or
#: every run of a sweep ended in an error.
EXIT_FAILED = 1
#: Usage or input errors, found before any solve (nothing is written).
EXIT_USAGE = 2
#: Interrupted by Ctrl-C (SIGINT): what was found is still summarised and written.
EXIT_INTERRUPTED = 130
#: Stopped by SIGTERM, handled as Ctrl-C (128 + 15).
EXIT_TERMINATED = 143

EXIT_RULE = """\
exit status (the same for every milpgrasp command):
  0    solved, and the result holds
  1    solved, but the result does not hold: a set that is not force closure (select), a load
       the vehicles cannot lift (tow), every run of the sweep ended in an error (bench)
  2    usage or input error, found before any solve; nothing is written
  130  interrupted (Ctrl-C): what was found is still summarised and written
  143  stopped by SIGTERM, handled as Ctrl-C
stdout carries only the summary, or the JSON with --json - (then the summary is on stderr);
progress, solver logs and warnings go to stderr, and -q quiets stderr only.
"""

#: The friction models' names on the command line, in sweep configs and in the Python API.
FRICTION_NAMES = ("frictionless", "coulomb", "pyramid", "softfinger")
#: Spellings accepted for one release, with a warning: old name -> canonical name.
OLD_FRICTION_NAMES = {"none": "frictionless", "soft": "softfinger"}


def canonical_friction(name: str, *, flag: str = "--friction", warn=None) -> str:
    """The canonical spelling of friction model `name` (:data:`FRICTION_NAMES`).

    An old spelling (:data:`OLD_FRICTION_NAMES`) is accepted: `warn` (a callable taking
    the message) is told, then the canonical name is returned. Anything else is a
    ValueError naming `flag` and the valid names.
    """
    key = str(name).strip().lower()
    if key in FRICTION_NAMES:
        return key
    if key in OLD_FRICTION_NAMES:
        new = OLD_FRICTION_NAMES[key]
        if warn is not None:
            warn(f"`{flag}` {key!r} is the old spelling of {new!r}; it is accepted in this release only")
        return new
    raise ValueError(f"`{flag}` must be one of {', '.join(FRICTION_NAMES)}; got {name!r}")


def positive_seconds(text: str) -> float:
    """An argparse type: a finite number of seconds > 0 (``--time-limit``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def is_stdout(path: object) -> bool:
    """Whether an output path names stdout (``-``)."""
    return path is not None and str(path) == "-"


def check_output(path: str | os.PathLike[str] | None, flag: str, *, stdout: bool = True,
                 directory: bool = False, suffixes: tuple[str, ...] | None = None) -> None:
    """Refuse, before any solve, an output path that cannot be written.

    Parameters
    ----------
    path : str or path-like or None
        The path given to `flag` (None: the flag was not given, nothing to check).
    flag : str
        The flag, for the message (``--json``).
    stdout : bool, default True
        ``-`` (stdout) is allowed; else it is refused.
    directory : bool, default False
        `path` is a directory to write into (created when missing, so its nearest existing
        parent must be writable).
    suffixes : tuple of str, optional
        The file name must end in one of these (lower case, with the dot).

    Raises
    ------
    ValueError or FileNotFoundError or PermissionError
        Naming `flag` and the path.
    """
    if path is None:
        return
    if is_stdout(path):
        if not stdout:
            raise ValueError(f"`{flag}` cannot be stdout ('-'): give a path")
        return
    p = Path(path)
    if directory:
        if p.exists() and not p.is_dir():
            raise ValueError(f"`{flag}` {str(p)!r} is a file, not a directory")
        existing = p
        while not existing.exists() and existing != existing.parent:
            existing = existing.parent
        if existing.exists() and not existing.is_dir():
            raise ValueError(f"`{flag}` {str(p)!r}: {str(existing)!r} is a file, not a directory")
        if not os.access(existing if existing.exists() else Path("."), os.W_OK):
            raise PermissionError(f"`{flag}` {str(p)!r}: cannot write in {str(existing)!r}")
        return
    if p.is_dir():
        raise ValueError(f"`{flag}` {str(p)!r} is a directory; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"`{flag}` {str(p)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise PermissionError(f"`{flag}` {str(p)!r}: cannot write there")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ValueError(f"`{flag}` {str(p)!r} must end in {', '.join(suffixes)}")
