"""The cheap looks of the true-metric loop (:mod:`milpgrasp.solvers.lazy`): rows without the oracle.

Between two polish steps a direction where the set is below its table margin suffices to show
that it is weaker than the table says: facets near the table's weakest rows for polytopes
(:func:`._probe._near_facets`), then short descents of the exact ``phi`` on the sphere
(:func:`._probe.violated_directions`). :class:`CheapLooks` is the part of the loop's state
(`_Loop`) that asks them; only when they find nothing does the loop ask the certified oracle.
"""

import math

from ._probe import _near_facets, _table_values

__all__ = ["CheapLooks"]

# rows added per round: the worst directions of the round's set
_ROWS_PER_ROUND = 8
# the cheap look also starts from the last directions where the oracle found sets weakest (the
# weak directions of similar sets are near each other, and the table's weakest rows may miss them)
_ORACLE_STARTS = 24
# above this many facet subsets (k >= 19 frictionless in 6-D) a round first tries the local
# search of _near_facets, and a polished set it leaves alone that cannot beat the incumbent ends
# its start (CheapLooks.passed_over); below, every round asks the full scan, which is then cheap
_CHEAP_FACETS = 10_000
# with friction, a heuristic's set whose table value is within this (relative) of the incumbent's
# certified value is not worth an oracle call: it could beat the incumbent by at most this much
_NEAR_TIE = 5e-3
# a cheap cut that lowers a set's table value by less than this (relative: the cones' certified
# width, REL_TOL) is a descent creeping down a kink of phi (a cone's apex), each cut one row and
# smaller than the last, while the set's true weakness may be elsewhere: the set's rows are kept,
# and its next look skips that kind of cheap look (quick, then deep; then the oracle decides)
_CREEP = 1e-3


def _key(selected):
    return tuple(sorted(int(i) for i in selected))


class CheapLooks:
    """The cheap looks of a loop with ``problem``, ``current``, ``best``, ``rng``, ``oracle_dirs`` and
    the counters ``rounds``, ``cheap_cuts``, ``deep_cuts`` (:class:`milpgrasp.solvers.lazy._Loop`)."""

    creeping = None  # set (sorted tuple) -> the cheap looks it has crept under (1 quick, 2 deep too): _cut

    def facet_count(self, selected):
        """The number of edge subsets a full facet enumeration of `selected` visits."""
        geo = self.problem.geometry
        if not geo.friction.polyhedral:
            return 0  # cones: no facets to enumerate (the oracle brackets them)
        g = geo.friction.generators(geo.bases[selected[:1]]).shape[1]
        n_edges = len(selected) * (g if g == 1 else 2 * g)
        return math.comb(n_edges, geo.dim - 1)

    def cheap(self, selected):
        """Whether a look at `selected` first tries the cheap local searches (:meth:`local_cut`).

        Frictionless sets with few facet subsets skip them: the full facet scan is then as
        cheap and its worst direction is the global one. Every other set (large frictionless
        ones, pyramids, cones) tries them: the certified oracle costs far more than they do.
        """
        geo = self.problem.geometry
        return not (geo.friction.name == "frictionless" and self.facet_count(selected) <= _CHEAP_FACETS)

    def local_cut(self, selected):
        """Rows from a cheap local search for a violated direction; True when some were added.

        The full oracle finds the worst direction of the set over the whole sphere; between
        two polish rounds a direction where the set is below its table margin suffices to
        show it is weaker than the table says: facets near the table's weakest rows for
        polytopes (:func:`_near_facets`), then a descent of the exact ``phi`` on the sphere
        from those rows for every model (:func:`._probe.violated_directions`). Only when
        they find nothing is the full oracle asked (it is the one that may declare
        convergence).
        """
        if self.creeping.get(_key(selected), 0) < 1:
            return self._cut(selected, self.probe(self.current, selected), 1)
        return False

    def deep_cut(self, selected):
        """:meth:`local_cut` by the deep look (:meth:`probe`), asked right before the oracle."""
        if self.creeping.get(_key(selected), 0) < 2:
            return self._cut(selected, self.probe(self.current, selected, deep=True), 2)
        return False

    def _cut(self, selected, dirs, level):
        """Append `dirs` (None: nothing found); a cut of `selected` smaller than :data:`_CREEP` of
        its table value marks the set as creeping at `level` (1 quick, 2 deep: :attr:`creeping`)."""
        if dirs is None:
            return False
        before = float(_table_values(self.current, selected).min())
        self.current = self.current.with_directions(dirs)
        after = float(_table_values(self.current, selected).min())
        if before - after < _CREEP * abs(before):
            key = _key(selected)
            self.creeping[key] = max(self.creeping.get(key, 0), level)
        return True

    def probe(self, table, selected, deep=False):
        """The cheap searches of :meth:`local_cut` on `table`: directions that cut `selected`, or None.

        The quick look between two polish steps: facets near the weakest rows (polytopes),
        then short descents of ``phi`` from the set's few weakest rows and the oracle's last
        worst directions. `deep` (asked only when the certified oracle would be next, i.e.
        after a quick look found nothing; with friction only): the descents from many more
        weakest rows and from random directions (:data:`._probe.DEEP_STARTS`); a cut it finds
        saves an oracle call.
        """
        if not self.cheap(selected) or (deep and self.problem.geometry.friction.name == "frictionless"):
            return None  # (frictionless: the thresholded facet scan is itself cheap, no deep look before it)
        from ._probe import DEEP_RANDOM, DEEP_STARTS, DEEP_STEPS, violated_directions

        dirs = None if deep else _near_facets(self.problem, selected, table, count=_ROWS_PER_ROUND)
        if dirs is None:
            values = _table_values(table, selected)
            effort = dict(n_starts=DEEP_STARTS, steps=DEEP_STEPS, random_starts=DEEP_RANDOM, rng=self.rng) if deep else {}
            dirs = violated_directions(self.problem.geometry, self.problem.metric, selected,
                                       table.geometry.directions, values, count=_ROWS_PER_ROUND,
                                       extra_starts=self.oracle_dirs[-_ORACLE_STARTS:] if self.oracle_dirs else None,
                                       **effort)
        if dirs is not None:
            self.rounds += 1
            self.cheap_cuts += 1
            self.deep_cuts += deep
        return dirs

    def load_oracle(self, selected):
        """Load the oracle's compiled cell loop for sets such as `selected` now, when the looks use
        it (:func:`milpgrasp.oracle.separation.uses_cells`) and it is compiled
        (:func:`milpgrasp.oracle.fast_cells.load`): outside the CPU limit of the first look."""
        from ..oracle.fast_cells import load
        from ..oracle.separation import uses_cells

        if uses_cells(self.problem, selected):
            load(not self.problem.geometry.friction.polyhedral, self.problem.metric)

    def passed_over(self, selected):
        """True when the full oracle is not worth asking about `selected`: the cheap searches
        apply (:meth:`cheap`; :meth:`local_cut` found nothing) and the set's table value is at
        most the incumbent's certified true value, so its exact value could not change the
        incumbent; the scan would only say whether to go on polishing it.

        With friction the oracle costs far more (a cone's or a large pyramid's certified
        bracket, about a second), and a set whose table value is within :data:`_NEAR_TIE` of
        the incumbent's certified value could beat it by at most that much: it is passed over
        too (a heuristic's economy; the incumbent stays a set with a certified value).
        """
        if self.best is None or not self.cheap(selected):
            return False
        return float(_table_values(self.current, selected).min()) <= self.beat_level()

    def beat_level(self):
        """The table value a set needs to be worth a look (:meth:`passed_over`): the incumbent's
        certified value, plus :data:`_NEAR_TIE` of it with friction."""
        lower = self.best[1].lower
        return lower + _NEAR_TIE * abs(lower) if self.problem.geometry.friction.name != "frictionless" else lower
