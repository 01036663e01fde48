"""The results file of a sweep: JSON lines, one row per finished run, appended and fsynced
at once; reading it (the last row of a key wins), repairing a torn last line, and the
runs of a sweep still to do (resuming).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["read_results", "repair_results", "pending_runs"]


def repair_results(path):
    """Cut a torn last line off a JSON-lines results file; returns the bytes removed.

    A line is torn when the writer was killed before its newline: everything after the
    last newline is dropped (a complete JSON object missing only its newline gets the
    newline instead).
    """
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return 0
        cut = data.rfind(b"\n") + 1
        tail = data[cut:]
        try:
            json.loads(tail.decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            fh.truncate(cut)
            fh.flush()
            os.fsync(fh.fileno())
            return len(tail)
        fh.seek(0, os.SEEK_END)
        fh.write(b"\n")
        fh.flush()
        os.fsync(fh.fileno())
        return 0


def read_results(path, *, repair=False):
    """The rows of a results file, one dict per run (the last row wins for a repeated key).

    Parameters
    ----------
    path : str or Path
    repair : bool, default False
        First cut a torn last line (see :func:`repair_results`); otherwise a torn last
        line is ignored.

    Raises
    ------
    ValueError
        A line other than the last is not a JSON object.
    """
    path = Path(path)
    if repair:
        repair_results(path)
    if not path.exists():
        return []
    rows = {}
    lines = path.read_bytes().split(b"\n")
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line.decode("utf-8"))
            if not isinstance(row, dict) or "key" not in row:
                raise ValueError
        except (ValueError, UnicodeDecodeError):
            if number == len(lines):  # torn last line (no newline after it)
                continue
            raise ValueError(f"results file {str(path)!r}: line {number} is not a results row") from None
        rows[row["key"]] = row
    return list(rows.values())


class _Writer:
    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fh = open(self.path, "ab")

    def write(self, row):
        self.fh.write((json.dumps(row, sort_keys=False, allow_nan=False, default=_json_default) + "\n").encode())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self):
        self.fh.close()


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def pending_runs(sweep, path, *, retry_errors=False):
    """The :class:`~milpgrasp.sweeps.RunSpec` of `sweep` whose key has no row in the results
    file `path` yet (a torn last line is repaired first), in the sweep's order; with
    `retry_errors` also those whose row has status ``"error"``."""
    done = {}
    for row in read_results(path, repair=True):
        done[row["key"]] = row
    todo = []
    for spec in sweep.runs():
        row = done.get(spec.key)
        if row is None or (retry_errors and row.get("status") == "error"):
            todo.append(spec)
    return todo
