"""The second process of method "dsearch" (``python -m milpgrasp.solvers.dsearch.worker FD``).

It receives the table and the incumbent, then asks for tasks (sub-problems of the root)
one at a time and searches each at the level above the best incumbent it knows, sending
every set it finds (in true-metric mode, for the driver to certify first). Ctrl-C is
ignored here: the main process catches it and stops us. The messages are the named tuples
of :mod:`.messages` over a :class:`~milpgrasp.solvers._link.Link` (see
:class:`~milpgrasp.solvers.dsearch.parallel.WorkerProcess`).
"""

import os
import signal
import sys
import time
from multiprocessing.connection import Connection

import numpy as np

from .._link import Link

NODES_EVERY = 0.25  # seconds between node-count messages


def main(argv):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from .driver import SLICE_SECONDS, level_above
    from .codes import EXHAUSTED, FOUND
    from .nodelp import make_node_lp
    from .messages import Candidate, Gift, Incumbent, Nodes, Split, Start, Stop, Stopped, Table, Task, Want
    from .search import LevelSearch, Tables

    conn = Link(Connection(int(argv[1])))
    msgs = conn.poll(60.0)
    if not msgs or not isinstance(msgs[0], Start):
        return 1
    table_fd, k, metric, pairs, options, incumbent, lazy_level = msgs[0]
    early = msgs[1:]  # what came with the Start
    lazy = lazy_level is not None
    # the driver's anonymous table file (inherited descriptor, offset shared with the
    # driver's: read from the start); closing it frees the file, which has no name to remove
    with os.fdopen(table_fd, "rb") as fh:
        fh.seek(0)
        with np.load(fh) as data:
            rows, offset = data["rows"], data["offset"]
            directions = data.get("directions")
    tables = Tables(rows, offset, k, metric, pairs=pairs, directions=directions, slots=options.slots())
    nodelp = make_node_lp(tables, options.node_lp)
    from ...problem import SelectionProblem
    from ..polish import polish_indices

    problem = SelectionProblem.from_table(rows, k, metric=metric, offset=offset)
    inc_value = -np.inf
    level = -np.inf

    def offer(sel):
        nonlocal inc_value, level
        value = tables.margin(sel)
        if value > inc_value:
            inc_value = value
            level = max(level, level_above(value, options.rel_gap, options.abs_gap, tables.slack))
            return True
        return False

    if lazy:  # true-metric mode: the level is the driver's, never from this table's values
        level = lazy_level
    elif incumbent is not None:
        offer(np.asarray(incumbent, dtype=np.int64))
    nodes_done = 0
    search = None
    verdict_due = False  # true-metric mode: a set found awaits the driver's verdict
    budget = 200
    conn.send(Want(0))
    last_nodes = time.perf_counter()
    while True:
        msgs, early = early + conn.poll(0.0 if search is not None and not verdict_due else 0.05), []
        if not conn.alive:
            return 0  # the driver closed the connection first (it stopped us)
        for m in msgs:
            if isinstance(m, Task):
                search = LevelSearch(tables, m.include, m.exclude, lp=nodelp)
            elif isinstance(m, Incumbent):
                offer(np.asarray(m.selected, dtype=np.int64))
            elif isinstance(m, Table):  # true-metric mode: new rows, the driver's level
                level = m.level
                if len(m.offset):
                    tables = tables.grow(m.rows, m.offset)
                    if search is not None:
                        search.retable(tables)  # the NodeLP too (and the next task's search)
                verdict_due = verdict_due and not m.verdict
            elif isinstance(m, Split):
                gifts = search.split() if search is not None else []
                conn.send(Gift(gifts))
            elif isinstance(m, Stop):
                total = nodes_done + (0 if search is None else search.nodes)
                bound = None if search is None else float(search.open_bound())
                conn.send(Stopped(bound, total))
                return 0
        if search is None or verdict_due:
            continue
        before, t0 = search.nodes, time.perf_counter()
        code = search.run(level, budget)
        took = time.perf_counter() - t0
        if search.nodes > before and took > 0:
            budget = int(min(max((search.nodes - before) / took * SLICE_SECONDS, 1), 4 * budget + 1))
        if code == FOUND and lazy:
            conn.send(Candidate(np.sort(search.found.copy())))
            verdict_due = True
        elif code == FOUND:
            sel = np.sort(search.found.copy())
            if offer(sel):
                polished, swaps = polish_indices(problem, sel)
                if swaps and offer(np.sort(polished)):
                    sel = np.sort(polished)
                conn.send(Incumbent(sel))
        elif code == EXHAUSTED:
            nodes_done += search.nodes
            search = None
            conn.send(Want(nodes_done))
        if time.perf_counter() - last_nodes >= NODES_EVERY:
            last_nodes = time.perf_counter()
            conn.send(Nodes(nodes_done + (0 if search is None else search.nodes)))


def _run(argv):
    try:
        return main(argv)
    except (BrokenPipeError, ConnectionResetError, EOFError):
        return 0  # the driver closed the connection first (it stopped us): nothing to say


if __name__ == "__main__":  # pragma: no cover - runs in the subprocess
    sys.exit(_run(sys.argv))
