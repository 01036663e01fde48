"""The raced search's process: ``python -m milpgrasp.solvers.bnb.worker FD``.

It reads the :class:`~.race.Start` message from the socket descriptor ``FD``, searches
(the whole tree with its own rule, or in a split the main search's nodes handed over),
exchanges incumbents, bounds and (split) nodes with the main search while it runs, sends
its :class:`~.race.Result` and exits.
"""

import signal
import sys
from multiprocessing.connection import Connection

from .options import BnbOptions
from .race import Link, Result, Start
from .search import _Search

__all__ = ["main"]


def main(argv):
    """The subprocess: read the problem, search, report, exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main search handles Ctrl-C and stops us
    link = Link(Connection(int(argv[1])))
    msgs = link.poll(timeout=30.0)
    if not msgs or not isinstance(msgs[0], Start):
        return 1
    start = msgs[0]
    search = _Search(start.problem, BnbOptions(**start.options))
    search.race.link = link
    if start.seed is not None:
        search.race.adopt(start.seed)  # a split: the main search's nodes, not a root of our own
    if start.incumbent is not None:
        search.offer(start.incumbent, shared=True)
    search.race.receive(msgs[1:])
    status, bound = search.run()
    if search.race.split:
        bound = search.own_bound(outbox=False)  # our regions only (the main search adds its own)
    link.send(Result(status.name, bound, search.incumbent, search.nodes, search.race.acked))
    link.close()
    return 0


if __name__ == "__main__":  # pragma: no cover - runs in the subprocess
    sys.exit(main(sys.argv))
