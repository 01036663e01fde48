"""The package's loggers: ``milpgrasp`` and one child per module.

The library never prints. Solver progress (bnb's once-a-second line) is logged at INFO,
raw solver logs (HiGHS, cvxpy, pyomo) at DEBUG, and problems a user should know about
(a mesh that is not watertight, a set that is not force closure) are warnings. The
package logger carries a :class:`logging.NullHandler`, so a library user sees nothing
until they configure logging, as with scipy or trimesh::

    import logging
    logging.basicConfig(level=logging.INFO)     # bnb progress
    logging.getLogger("milpgrasp").setLevel(logging.DEBUG)   # and the HiGHS log

Raw solver logs: HiGHS's log of ``milp``, ``cover``, ``cvxpy`` and ``pyomo`` on
``milpgrasp.solvers.highs``, cvxpy's compilation log on ``milpgrasp.modeling.cvxpy``; the
HiGHS logs of the many small LPs of ``bnb`` and of the oracle on
``milpgrasp.solvers.highs.lp`` at :data:`TRACE` (below DEBUG: set that logger to
``TRACE`` to see them). Nothing of them reaches stdout: HiGHS's console output is off and
its lines come through a callback (:func:`solver_log_callback`).

A method's ``verbose=True`` still shows its progress (and its solver log) when logging is
not configured: the lines then go to stderr through a fallback handler (never to stdout).

The ``milpgrasp`` command configures a stderr handler from ``-v``/``-q``
(:func:`configure_cli`).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable
from typing import Any, Literal, TextIO

__all__ = [
    "LOGGER_NAME", "TRACE", "get_logger", "progress", "solver_log_callback", "solver_log_enabled",
    "ForwardRecords", "emit_log_line", "configure_cli", "unconfigure_cli", "cli_level", "CommandStdout",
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


#: Below DEBUG: the HiGHS logs of the many small LPs of ``bnb`` and of the oracle, shown only
#: when their logger (``milpgrasp.solvers.highs.lp``) is set to this level or lower.
TRACE = 5
logging.addLevelName(TRACE, "TRACE")


def emit_log_line(logger: logging.Logger, level: int, text: str, verbose: bool = False) -> None:
    """`text` on `logger` at `level` when that would be shown, else on stderr when `verbose`."""
    if logger.isEnabledFor(level) and _has_handler(logger, level):
        logger.log(level, "%s", text)
    elif verbose:
        _FALLBACK.handle(logger.makeRecord(logger.name, level, "(solver log)", 0, text, (), None))


def solver_log_callback(
    logger: logging.Logger | None = None, *, level: int = logging.DEBUG, prefix: str = "", verbose: bool = False
) -> Callable[..., None]:
    """A highspy logging callback that sends HiGHS's log lines to `logger` at `level`.

    Parameters
    ----------
    logger : logging.Logger, optional
        Default ``milpgrasp.solvers.highs``.
    level : int, default logging.DEBUG
    prefix : str, default ""
        Put before every line (e.g. ``"cover level 3: "``).
    verbose : bool, default False
        A method's ``verbose=True``: when `logger` would not show the lines (logging not
        configured for `level`), they go to stderr through the fallback handler
        (:func:`progress` does the same for progress lines). Never to stdout.

    Returns
    -------
    callable
        Accepts both of highspy's callback signatures: the single
        ``HighsCallbackEvent`` of ``Highs.cbLogging.subscribe`` (what milpgrasp uses:
        it leaves the interrupt callbacks of :func:`milpgrasp.solvers._highs.run_highs`
        in place) and ``(callback_type, message, data_out, data_in, user_data)`` of the
        low-level ``Highs.setCallback``. Use it as::

            h.setOptionValue("output_flag", True)
            h.setOptionValue("log_to_console", False)  # nothing on stdout
            h.cbLogging.subscribe(solver_log_callback())

        and only when the lines are wanted (:func:`solver_log_enabled`, or `verbose`),
        since HiGHS formats every line it logs. HiGHS may hand over a line in pieces:
        text after the last newline is kept until the line is complete (``callback.flush()``
        emits it).
    """
    log = logger if logger is not None else get_logger("milpgrasp.solvers.highs")
    pending: list[str] = []

    def emit(text: str) -> None:
        text = text.rstrip()
        if text.strip():
            emit_log_line(log, level, f"{prefix}{text}", verbose)

    def callback(*args: object) -> None:
        # highspy's cbLogging hands one event (with .message); setCallback hands (type, message, ...)
        message = getattr(args[0], "message", "") if len(args) == 1 else args[1]
        text = "".join(pending) + str(message)
        pending.clear()
        *lines, rest = text.split("\n")
        if rest:
            pending.append(rest)
        for line in lines:
            emit(line)

    def flush() -> None:
        text = "".join(pending)
        pending.clear()
        emit(text)

    callback.flush = flush  # type: ignore[attr-defined]  # a function attribute: emits a pending piece
    return callback


def solver_log_enabled(logger: logging.Logger | None = None, level: int = logging.DEBUG) -> bool:
    """Whether solver logs sent to `logger` at `level` would be shown (worth turning on)."""
    log = logger if logger is not None else get_logger("milpgrasp.solvers.highs")
    return log.isEnabledFor(level) and _has_handler(log, level)


class ForwardRecords(logging.Filter):
    """A filter for another library's logger that hands its records to a milpgrasp logger.

    Installed on e.g. cvxpy's ``__cvxpy__`` logger (which writes to stderr through its own
    handler and does not propagate), it takes the records that `claim` accepts, logs their
    text on `logger` at `level` (or on stderr when `verbose`, as :func:`solver_log_callback`)
    and drops them from the library's own handlers; other records pass untouched.

    Parameters
    ----------
    logger : logging.Logger
    claim : callable
        ``claim(record) -> bool``.
    level : int, default logging.DEBUG
    verbose : bool, default False
    """

    def __init__(self, logger: logging.Logger, claim: Callable[[logging.LogRecord], bool], *,
                 level: int = logging.DEBUG, verbose: bool = False) -> None:
        super().__init__()
        self.logger = logger
        self.claim = claim
        self.level = level
        self.verbose = verbose

    def filter(self, record: logging.LogRecord) -> bool:
        if not self.claim(record):
            return True
        for line in record.getMessage().splitlines():
            if line.strip():
                emit_log_line(self.logger, self.level, line.rstrip(), self.verbose)
        return False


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



class _PipeSafe:
    """A stream whose writes end quietly once its reader has gone (a closed pipe).

    After the first ``BrokenPipeError`` every later write is dropped, and the file
    descriptor under the stream is pointed at the null device, so that the interpreter's
    own flush at exit has nowhere to fail either.
    """

    def __init__(self, stream: Any, owner: CommandStdout) -> None:
        self._stream = stream
        self._owner = owner

    def _guarded(self, call: Callable[[], Any], default: Any = None) -> Any:
        if self._owner.broken:
            return default
        try:
            return call()
        except BrokenPipeError:
            self._owner.pipe_closed(self._stream)
            return default

    def write(self, data: Any) -> int:
        return self._guarded(lambda: self._stream.write(data), len(data))

    def writelines(self, lines: Any) -> None:
        self._guarded(lambda: self._stream.writelines(lines))

    def flush(self) -> None:
        self._guarded(self._stream.flush)

    @property
    def buffer(self) -> _PipeSafe:
        return _PipeSafe(self._stream.buffer, self._owner)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


class CommandStdout:
    """stdout for one command-line run: the result only, and a closed pipe ends quietly.

    While active (``with CommandStdout():``), ``sys.stdout`` is a stream that only the
    command writes to: when the process's stdout is a real file descriptor, that stream
    writes to a copy of it, and descriptor 1 itself points at stderr, so that whatever a
    compiled library prints there (HiGHS's C++ warnings, a banner) lands on stderr and
    cannot break ``--json -``. Writes after the reader closed the pipe
    (``milpgrasp select --json - | head -1``) are dropped without an error
    (:attr:`broken` says so). Everything is put back on exit.
    """

    def __init__(self) -> None:
        self.broken = False
        self._saved_stdout: Any = None
        self._copy: int | None = None
        self._stream: Any = None

    def pipe_closed(self, stream: Any) -> None:
        """The reader has gone: drop further output, and park the descriptor on /dev/null."""
        self.broken = True
        candidates: tuple[Any, ...] = (stream, getattr(stream, "raw", None))
        for candidate in candidates:
            try:
                fd = candidate.fileno()
            except (AttributeError, OSError, ValueError):
                continue
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, fd)
                os.close(devnull)
            except OSError:
                pass
            break

    def __enter__(self) -> CommandStdout:
        self._saved_stdout = sys.stdout
        stream = sys.stdout
        if stream is None:  # no stdout at all (pythonw, `>&-`): nothing to guard
            return self
        try:
            real = sys.stdout.fileno() == 1 and sys.stderr.fileno() == 2
        except (AttributeError, OSError, ValueError):  # a test's capture object, or no stdout at all
            real = False
        if real:
            try:
                sys.stdout.flush()
            except BrokenPipeError:
                self.broken = True
            self._copy = os.dup(1)
            stream = os.fdopen(self._copy, "w", encoding=getattr(sys.stdout, "encoding", None) or "utf-8",
                               errors=getattr(sys.stdout, "errors", None) or "strict",
                               buffering=1 if getattr(sys.stdout, "line_buffering", False) else -1, closefd=False)
            self._stream = stream
            os.dup2(2, 1)
        sys.stdout = _PipeSafe(stream, self)  # type: ignore[assignment]  # a proxy with the stream's methods
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        try:
            sys.stdout.flush()
        except (OSError, ValueError, AttributeError):
            pass
        if self._copy is not None:
            _flush_c_stdio()
            os.dup2(self._copy, 1)
            try:
                self._stream.close()
            except BrokenPipeError:
                pass
            os.close(self._copy)
            self._copy = None
            if self.broken:
                self.pipe_closed(self._saved_stdout)
        sys.stdout = self._saved_stdout
        return False


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers (what a compiled library printed), where ctypes can."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - no libc to ask
        pass
