"""One end of a channel between two searches: a send that never raises, a receive that never blocks.

Shared by the raced search of ``bnb`` (:mod:`milpgrasp.solvers.bnb.race`) and the second
process of ``dsearch`` (:mod:`milpgrasp.solvers.dsearch.driver`).
"""

__all__ = ["Link"]


class Link:
    """One end of the channel: a send that never raises, a receive that never blocks.

    A peer that died or closed its end is simply gone (``alive`` turns False): the
    search on this side goes on alone.
    """

    def __init__(self, conn):
        self.conn = conn
        self.alive = True

    def send(self, msg):
        if not self.alive:
            return
        try:
            self.conn.send(msg)
        except (OSError, ValueError):
            self.alive = False

    def poll(self, timeout=0.0):
        """Every message already waiting (after waiting up to `timeout` for the first)."""
        out = []
        while self.alive:
            try:
                if not self.conn.poll(timeout):
                    break
                out.append(self.conn.recv())
            except (EOFError, OSError):
                self.alive = False
            timeout = 0.0
        return out

    def close(self):
        self.alive = False
        self.conn.close()
