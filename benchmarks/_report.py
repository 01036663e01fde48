"""Shared helpers for benchmarks: timing, machine description, docs/benchmarks.md sections.

A benchmark measures, it does not assert: it runs its baseline in the same process,
prints ratios, and replaces its own section of ``docs/benchmarks.md`` (delimited by
``<!-- BEGIN name -->`` / ``<!-- END name -->``) with its table and the command that
produced it.
"""

import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"

_HEADER = """# Benchmarks

Every section below is written by the benchmark command it names; rerun that command to
refresh it. Times are medians over repeats on a noisy 2-core machine: read the ratios
against the baseline run in the same process, not the absolute figures.
"""


def median_time(func, *, repeat=7, warmup=1, min_time=0.0):
    """Median wall time of ``func()`` in seconds over `repeat` calls (after `warmup`)."""
    for _ in range(warmup):
        func()
    times = []
    start_all = time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start_all < min_time:
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
        if len(times) > 10 * repeat:
            break
    return statistics.median(times)


def machine():
    """One line describing the machine and the main library versions."""
    import numpy
    import scipy

    parts = [
        platform.processor() or platform.machine(),
        f"{os.cpu_count()} cores",
        f"Python {platform.python_version()}",
        f"numpy {numpy.__version__}",
        f"scipy {scipy.__version__}",
    ]
    try:
        import highspy

        ver = getattr(highspy, "__version__", None)
        if ver is None:
            h = highspy.Highs()
            ver = f"{h.versionMajor()}.{h.versionMinor()}.{h.versionPatch()}"
        parts.append(f"highspy {ver}")
    except Exception:  # pragma: no cover - highspy is a dependency
        pass
    return ", ".join(parts)


def table(headers, rows):
    """A Markdown table."""
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for row in rows:
        out.append("| " + " | ".join(str(c) for c in row) + " |")
    return "\n".join(out)


def cpu_body(parts):
    """A section's body: the load line of a benchmark that reports CPU seconds, then `parts`."""
    load = os.getloadavg()
    return "\n\n".join([f"Load average at the end: {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f} (a shared 2-core "
                         "machine; CPU seconds of this process).", *parts])


def write_section(name, body, *, command=None, argv=(), path=DOCS):
    """Replace (or append) section `name` of docs/benchmarks.md with `body`.

    The section names the command that made it: `command`, or by default
    ``python -m benchmarks <name>`` followed by the benchmark's arguments `argv`.
    """
    command = command or " ".join(["python -m benchmarks", name, *argv])
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    block = (
        f"<!-- BEGIN {name} -->\n"
        f"_Command:_ `{command}`  \n_Run:_ {stamp} on {machine()}\n\n{body.strip()}\n"
        f"<!-- END {name} -->"
    )
    text = path.read_text() if path.exists() else _HEADER
    pattern = re.compile(rf"<!-- BEGIN {re.escape(name)} -->.*?<!-- END {re.escape(name)} -->", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: block, text)
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote section {name!r} of {path}", file=sys.stderr)
