"""The package's loggers: ``milpgrasp`` and one child per module.

The library never prints. Solver progress (bnb's once-a-second line) is logged at INFO,
raw solver logs (HiGHS, cvxpy, pyomo) at DEBUG, and problems a user should know about
(a mesh that is not watertight, a set that is not force closure) are warnings. The
package logger carries a :class:`logging.NullHandler`, so a library user sees nothing
until they configure logging, as with scipy or trimesh::

    import logging
    logging.basicConfig(level=logging.INFO)     # bnb progress
    logging.getLogger("milpgrasp").setLevel(logging.DEBUG)   # and the HiGHS log

A method's ``verbose=True`` still shows its progress when logging is not configured:
the lines then go to stderr through a fallback handler (never to stdout).

The ``milpgrasp`` command configures a stderr handler from ``-v``/``-q``
(:func:`configure_cli`).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import TextIO

__all__ = [
    "LOGGER_NAME", "get_logger", "progress", "solver_log_callback", "solver_log_enabled", "configure_cli",
    "unconfigure_cli", "cli_level",
]

LOGGER_NAME = "milpgrasp"

logging.getLogger(LOGGER_NAME).addHandler(logging.NullHandler())

class _CurrentStderr(logging.StreamHandler):
    """A stream handler on whatever ``sys.stderr`` is when a record is emitted (tests swap it)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


_FALLBACK = _CurrentStderr()
_FALLBACK.setFormatter(logging.Formatter("%(message)s"))


def get_logger(name: str) -> logging.Logger:
    """The logger of module `name` (``milpgrasp.x.y``), a child of ``milpgrasp``."""
    if name != LOGGER_NAME and not name.startswith(LOGGER_NAME + "."):
        name = f"{LOGGER_NAME}.{name}"
    return logging.getLogger(name)


def _has_handler(logger: logging.Logger | None, level: int) -> bool:
    """Whether a handler other than a NullHandler would emit a `level` record of `logger`."""
    current = logger
    while current is not None:
        for handler in current.handlers:
            if not isinstance(handler, logging.NullHandler) and level >= handler.level:
                return True
        if not current.propagate:
            return False
        current = current.parent
    return False


def progress(logger: logging.Logger, message: str, *, verbose: bool = False) -> None:
    """Log `message` at INFO on `logger`.

    With `verbose` (a method's ``verbose=True``) the line is shown on stderr even when
    logging is not configured for INFO, so that ``verbose=True`` keeps meaning "show me".
    """
    if logger.isEnabledFor(logging.INFO) and _has_handler(logger, logging.INFO):
        logger.info(message)
    elif verbose:
        _FALLBACK.handle(logger.makeRecord(logger.name, logging.INFO, "(progress)", 0, message, (), None))


def solver_log_callback(
    logger: logging.Logger | None = None, *, level: int = logging.DEBUG, prefix: str = ""
) -> Callable[..., None]:
    """A highspy logging callback that sends HiGHS's log lines to `logger` at `level`.

    Parameters
    ----------
    logger : logging.Logger, optional
        Default ``milpgrasp.solvers.highs``.
    level : int, default logging.DEBUG
    prefix : str, default ""
        Put before every line (e.g. ``"cover level 3: "``).

    Returns
    -------
    callable
        ``callback(callback_type, message, data_out, data_in, user_data)``, the signature
        :meth:`highspy.Highs.setCallback` expects. Use it as::

            h.setOptionValue("output_flag", True)
            h.setOptionValue("log_to_console", False)  # nothing on stdout
            h.setCallback(solver_log_callback(), None)
            h.startCallback(highspy.cb.HighsCallbackType.kCallbackLogging)

        and only when ``logger.isEnabledFor(level)`` (:func:`solver_log_enabled`), since
        HiGHS formats every line it logs.
    """
    log = logger if logger is not None else get_logger("milpgrasp.solvers.highs")

    def callback(callback_type: object, message: object, data_out: object = None, data_in: object = None,
                 user_data: object = None) -> None:
        text = str(message).rstrip("\n")
        if text.strip() and log.isEnabledFor(level):
            log.log(level, "%s%s", prefix, text)

    return callback


def solver_log_enabled(logger: logging.Logger | None = None, level: int = logging.DEBUG) -> bool:
    """Whether solver logs sent to `logger` at `level` would be shown (worth turning on)."""
    log = logger if logger is not None else get_logger("milpgrasp.solvers.highs")
    return log.isEnabledFor(level) and _has_handler(log, level)



def cli_level(verbose: int = 0, quiet: bool = False) -> int:
    """The stderr log level of the command line: WARNING, INFO with ``-v``, DEBUG with ``-vv``.

    ``-q`` shows errors and the warnings that matter only: those are logged at WARNING
    through the ``milpgrasp.important`` channel, everything else at WARNING is hidden.
    """
    if quiet:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(int(verbose), logging.DEBUG)


class _CliFilter(logging.Filter):
    def __init__(self, level):
        super().__init__()
        self.level = level

    def filter(self, record):
        return record.levelno >= self.level or getattr(record, "important", False)


class _CliFormatter(logging.Formatter):
    def __init__(self, prefix, show_names):
        super().__init__()
        self.prefix = prefix
        self.show_names = show_names

    def format(self, record):
        level = "" if record.levelno < logging.WARNING else record.levelname.lower() + ": "
        where = f"[{record.name}] " if self.show_names else ""
        return f"{self.prefix}{where}{level}{' '.join(record.getMessage().split()) if level else record.getMessage()}"


def configure_cli(
    verbose: int = 0, quiet: bool = False, *, command: str | None = None, stream: TextIO | None = None
) -> logging.Handler:
    """Send the ``milpgrasp`` loggers to stderr for one command-line run; returns the handler.

    The level follows :func:`cli_level`; records logged with ``extra={"important": True}``
    (not watertight, not force closure, the k <= dim warning) pass even with ``-q``.
    Lines read ``milpgrasp COMMAND: warning: ...`` (warnings and errors on one line), and
    progress lines ``milpgrasp COMMAND: bnb: nodes ...``; with ``-vv`` the logger's name
    is shown too.
    Call :func:`unconfigure_cli` with the handler when the run ends.
    """
    level = cli_level(verbose, quiet)
    handler = _CurrentStderr() if stream is None else logging.StreamHandler(stream)
    handler.setLevel(logging.DEBUG)
    handler.addFilter(_CliFilter(level))
    handler.setFormatter(_CliFormatter(f"milpgrasp {command}: " if command else "milpgrasp: ", level <= logging.DEBUG))
    logger = logging.getLogger(LOGGER_NAME)
    handler._milpgrasp_saved_level = logger.level  # type: ignore[union-attr]  # our mark, for unconfigure_cli
    logger.setLevel(min(level, logging.WARNING))
    logger.addHandler(handler)
    return handler


def unconfigure_cli(handler: logging.Handler) -> None:
    """Undo :func:`configure_cli`."""
    logger = logging.getLogger(LOGGER_NAME)
    logger.removeHandler(handler)
    logger.setLevel(getattr(handler, "_milpgrasp_saved_level", logging.NOTSET))

