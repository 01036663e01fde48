"""The progress bar of a sweep: runs done and left, elapsed time, rate and ETA, the latest result.

Drawn by :mod:`tqdm` (its rate and remaining-time estimates, its terminal handling). On a
terminal the bar is redrawn in place; elsewhere (logs, pipes) one line is written per
finished run, through the ``milpgrasp.sweeps`` logger at INFO when logging is configured
to show it, else on the stream: a log then keeps every result, not only the last redraw.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import IO, Any

from tqdm import tqdm

from .._logging import _has_handler, get_logger

_log = get_logger("milpgrasp.sweeps")

__all__ = ["ProgressBar"]


class ProgressBar:
    """A progress bar for `total` runs on a stream (stderr by default).

    Shows runs done, runs left, elapsed time, the rate, the estimated time left and the
    latest result. On a terminal it redraws one line (a :class:`tqdm.tqdm`); elsewhere it
    writes one line per update, formatted by :meth:`tqdm.tqdm.format_meter`.
    """

    def __init__(self, total: int, *, stream: IO[str] | None = None, width: int = 24, skipped: int = 0) -> None:
        self.total = total
        self.done = 0
        self.skipped = skipped
        self.stream: IO[str] = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = (tqdm(total=total, file=self.stream, unit="run", ascii=".#", dynamic_ncols=True,
                          bar_format=self._format(total), mininterval=0.2)
                     if self.tty else None)

    def _format(self, left: int) -> str:
        return "[{bar:%d}] {n_fmt}/{total_fmt} done, %d left, {elapsed} elapsed, ETA {remaining}, {rate_fmt}" % (
            self.width, left)

    def line(self, latest: str = "") -> str:
        """The bar as one line of text."""
        text = tqdm.format_meter(self.done, self.total, time.perf_counter() - self.start, ascii=".#", unit="run",
                                 bar_format=self._format(self.total - self.done))
        return text + (f" | {latest}" if latest else "")

    def update(self, latest: str = "") -> None:
        self.done += 1
        if self._bar is not None:
            latest = latest[:120].replace("{", "{{").replace("}", "}}")
            self._bar.bar_format = self._format(self.total - self.done) + (f" | {latest}" if latest else "")
            self._bar.update(1)
            return
        text = self.line(latest)
        if _log.isEnabledFor(logging.INFO) and _has_handler(_log, logging.INFO):
            _log.info(text)
            return
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _describe(row: dict[str, Any]) -> str:
    head = f"{row['model']} k={row['k']} {row['method']}"
    if row["status"] == "error":
        return f"{head}: error {row['message'][:80]}"
    return f"{head}: Q={row['quality']:.4g} {row['status']} {row['wall_time']:.2g}s"
