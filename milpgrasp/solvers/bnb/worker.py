"""The raced search's process: ``python -m milpgrasp.solvers.bnb.worker FD``.

It reads the :class:`~.race.Start` message from the socket descriptor ``FD``, searches,
exchanges incumbents and bounds with the main search while it runs, sends its
:class:`~.race.Result` and exits.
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
    if start.incumbent is not None:
        search.offer(start.incumbent, shared=True)
    search.race.receive(msgs[1:])
    status, bound = search.run()
    link.send(Result(status.name, bound, search.incumbent, search.nodes))
    link.close()
    return 0


if __name__ == "__main__":  # pragma: no cover - runs in the subprocess
    sys.exit(main(sys.argv))
