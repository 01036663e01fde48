"""The results file of a sweep: JSON lines, one row per finished run, appended and fsynced
at once; reading it (the last row of a key wins), quarantining the lines that are not
rows, refusing files that are not results files, and the runs of a sweep still to do
(resuming).

A *row* is a JSON object with at least the fields ``key``, ``model``, ``k``, ``method`` and
``status``; the writer puts ``key`` first, so every row starts with ``{"key": "``. A file
is a *results file* when it is empty (or blank), when some line is a row, or when it
starts like a row (a first row torn by a kill). Any other file is refused untouched.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .config import RunSpec, Sweep

#: A path argument: a string or a path-like object.
PathLike = str | os.PathLike[str]
#: A results row, as read from its JSON line.
Row = dict[str, Any]

__all__ = ["read_results", "repair_results", "pending_runs", "quarantine_path", "NotAResultsFile", "ResultsWriter"]

ROW_FIELDS = ("key", "model", "k", "method", "status")
_ROW_START = b'{"key": "'


class NotAResultsFile(ValueError):
    """The file given as a results file holds something else (no line is a results row)."""


def quarantine_path(path: PathLike) -> Path:
    """The side file that receives the lines of `path` that are not rows: ``<path>.quarantine``."""
    path = Path(path)
    return path.with_name(path.name + ".quarantine")


def _as_row(line: bytes) -> Row | None:
    """The row a line holds, or None."""
    try:
        row = json.loads(line.decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(row, dict) or not all(field in row for field in ROW_FIELDS) or not isinstance(row["key"], str):
        return None
    return row


class _Scan:
    """The lines of a results file sorted into rows and bad lines.

    ``lines`` are ``(number, bytes, row_or_None, terminated)`` for every non-blank line.
    """

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        self.data = self.path.read_bytes() if self.path.exists() else b""
        parts = self.data.split(b"\n")
        self.lines: list[tuple[int, bytes, Row | None, bool]] = []
        for number, line in enumerate(parts, 1):
            if not line.strip():
                continue
            self.lines.append((number, line, _as_row(line), number < len(parts)))

    @property
    def rows(self) -> list[Row]:
        return [row for _, _, row, _ in self.lines if row is not None]

    @property
    def bad(self) -> list[tuple[int, bytes, bool]]:
        return [(number, line, terminated) for number, line, row, terminated in self.lines if row is None]

    def foreign(self) -> bool:
        """True when the file is neither empty nor a results file (see the module docstring)."""
        return bool(self.lines) and not self.rows and not self.data.lstrip().startswith(_ROW_START)

    def refuse_foreign(self) -> None:
        if self.foreign():
            raise NotAResultsFile(
                f"results file {str(self.path)!r} is not a milpgrasp results file (no line is a results row); "
                "it is left as it is: give another file"
            )


def _fsync_dir(directory: PathLike) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - Windows cannot open directories
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _quarantine(path: PathLike) -> str:
    """Move the lines of `path` that are not rows to its quarantine file; returns a one-line
    report, or "" when there was nothing to do. Needs the file's lock (see :func:`repair_results`).

    The quarantined lines are appended (and fsynced) to the side file before the results
    file is replaced, atomically, by its rows alone; a kill in between leaves the lines in
    both files, never in neither. A complete row missing only its newline gets the newline.
    """
    scan = _Scan(path)
    scan.refuse_foreign()
    bad = scan.bad
    if not bad:
        if scan.data and not scan.data.endswith(b"\n"):
            with open(scan.path, "ab") as fh:  # a whole row whose newline was not written
                fh.write(b"\n")
                fh.flush()
                os.fsync(fh.fileno())
        return ""
    side = quarantine_path(path)
    with open(side, "ab") as fh:
        fh.writelines(line + b"\n" for _, line, _ in bad)
        fh.flush()
        os.fsync(fh.fileno())
    target = Path(os.path.realpath(scan.path))
    kept = b"".join(line + b"\n" for _, line, row, _ in scan.lines if row is not None)
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(kept)
            fh.flush()
            os.fsync(fh.fileno())
        shutil.copymode(target, tmp)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(target.parent)
    numbers = [number for number, _, _ in bad]
    shown = ", ".join(map(str, numbers[:10])) + (", ..." if len(numbers) > 10 else "")
    word = "line" if len(numbers) == 1 else "lines"
    return f"moved {len(numbers)} {word} that are not results rows ({word} {shown}) from {scan.path} to {side}"


def repair_results(path: PathLike, *, wait: bool = False) -> int:
    """Move the lines of a results file that are not rows (a line torn by a kill, a foreign
    line) to ``<path>.quarantine``; returns the number of lines moved.

    Takes the file's lock (see :class:`~milpgrasp.sweeps.lock.ResultsLock`), so it never
    runs beside a sweep that writes the file.

    Raises
    ------
    NotAResultsFile
        No line of the file is a results row (it is left untouched).
    ResultsFileLocked
        A sweep holds the file (and `wait` is false).
    """
    from .lock import ResultsLock

    path = Path(path)
    if not path.exists():
        return 0
    with ResultsLock(path, wait=wait):
        moved = sum(len(line) for _, line, _ in _Scan(path).bad)
        _quarantine(path)
    return moved


def read_results(path: PathLike, *, repair: bool = False) -> list[Row]:
    """The rows of a results file, one dict per run (the last row wins for a repeated key).

    Parameters
    ----------
    path : str or Path
    repair : bool, default False
        First move the lines that are not rows to the quarantine file (see
        :func:`repair_results`); otherwise an unfinished last line (no newline: a sweep may
        be writing it) is ignored and any other bad line is an error.

    Raises
    ------
    ValueError
        A line other than an unfinished last line is not a results row, or no line is
        (:class:`NotAResultsFile`).
    """
    path = Path(path)
    if repair:
        repair_results(path)
    scan = _Scan(path)
    scan.refuse_foreign()
    for number, _, terminated in scan.bad:
        if terminated:
            raise ValueError(
                f"results file {str(path)!r}: line {number} is not a results row "
                "(the next sweep on the file, or milpgrasp.sweeps.repair_results, moves such lines "
                f"to {quarantine_path(path).name})"
            )
    rows: dict[str, Row] = {}
    for row in scan.rows:
        rows[row["key"]] = row
    return list(rows.values())


class ResultsWriter:
    """Appends rows to a results file, each flushed and fsynced as it is written (the
    caller holds the file's :class:`~milpgrasp.sweeps.lock.ResultsLock`)."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fh = open(self.path, "ab")

    def write(self, row: Row) -> None:
        self.fh.write((json.dumps(row, sort_keys=False, allow_nan=False, default=_json_default) + "\n").encode())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _json_default(value: object) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _still_to_do(row: Row | None, retry_errors: bool) -> bool:
    if row is None or row.get("status") == "interrupted":  # rows of older versions
        return True
    return retry_errors and row.get("status") == "error"


def pending_runs(sweep: Sweep, path: PathLike, *, retry_errors: bool = False) -> list[RunSpec]:
    """The :class:`~milpgrasp.sweeps.RunSpec` of `sweep` still to do, in the sweep's order:
    those whose key has no row in the results file `path`, or only a row with status
    ``"interrupted"``; with `retry_errors` also those whose row has status ``"error"``.

    Lines that are not rows are ignored (a sweep quarantines them first); the file is only read.

    Raises
    ------
    NotAResultsFile
        No line of the file is a results row.
    """
    scan = _Scan(path)
    scan.refuse_foreign()
    done = {row["key"]: row for row in scan.rows}
    return [spec for spec in sweep.runs() if _still_to_do(done.get(spec.key), retry_errors)]
