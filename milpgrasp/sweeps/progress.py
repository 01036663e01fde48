"""The progress bar of a sweep: runs done and left, elapsed time, the latest result."""

from __future__ import annotations

import logging
import sys
import time
from typing import IO, Any

from .._logging import _has_handler, get_logger

_log = get_logger("milpgrasp.sweeps")

__all__ = ["ProgressBar"]


class ProgressBar:
    """A one-line progress bar on a stream (stderr by default).

    Shows runs done, runs left, elapsed time and the latest result. On a terminal it
    redraws one line; elsewhere (logs, pipes) it writes one line per update, through the
    ``milpgrasp.sweeps`` logger at INFO when logging is configured to show it, else on
    the stream.
    """

    def __init__(self, total: int, *, stream: IO[str] | None = None, width: int = 24, skipped: int = 0) -> None:
        self.total = total
        self.done = 0
        self.skipped = skipped
        self.stream: IO[str] = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self, latest: str = "") -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        text = f"[{bar}] {self.done}/{self.total} done, {self.total - self.done} left, {elapsed:.1f}s"
        if latest:
            text += f" | {latest}"
        return text

    def update(self, latest: str = "") -> None:
        self.done += 1
        text = self.line(latest)
        if self.tty:
            self.stream.write("\r" + text[:200].ljust(120))
        elif _log.isEnabledFor(logging.INFO) and _has_handler(_log, logging.INFO):
            _log.info(text)
            return
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _describe(row: dict[str, Any]) -> str:
    head = f"{row['model']} k={row['k']} {row['method']}"
    if row["status"] == "error":
        return f"{head}: error {row['message'][:80]}"
    return f"{head}: Q={row['quality']:.4g} {row['status']} {row['wall_time']:.2g}s"
