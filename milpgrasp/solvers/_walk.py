"""The budget of a start's walk in the true-metric loop with friction (:mod:`milpgrasp.solvers.lazy`).

A heuristic solve with friction polishes each SATURATE start and then walks: look at the set
(cheap cuts, the deep look, the oracle), add the rows found, polish again, until the set's
table value meets its truth. At ``k = 8`` on the bundled vase such a walk ran 100-200 rounds
(2-4 CPU s) over sets whose table values the cuts lower a little each round, while the answer
came from another start (profiled: the first start's walk ended on a set 8-10% below the
answer, after 2.6-3.9 of 6-9 CPU s). So, where no 2-swap kicks follow the starts
(``k > KICK_MAX_K``, :mod:`._pair_swap`), each start's walk gets :data:`WALK_ROUNDS` rounds of
cheap looks (a count, not a time, so that the same problem gets the same answer on any machine, at
any load, compiled or not: a CPU budget first made a sweep's row and the same solve run beside it
differ while the kernels compiled in the background). Past it the walk goes on with the
oracle's looks only (:attr:`Walks.oracle_only`: no quick or deep look; a short look cuts a set the table overstates by 1% or more, by a few cells, and takes the
set as converged otherwise) for at most :data:`WALK_ORACLE_ROUNDS` rounds: so the walk ends on
a set the oracle has looked at, which the final effort may certify (a walk simply stopped at its
budget left its set unknown to the final effort: in one run the vase at k = 8 then ended on the
first start's certified set, 90% of the best known). The incumbent is the best certified set, as
ever. At small ``k`` the kicks walk from the incumbent afterwards and have their own budget;
the starts' walks are left whole there.
"""

from ._pair_swap import KICK_MAX_K

__all__ = ["WALK_ROUNDS", "Walks"]

#: Rounds of one start's walk before its looks become the oracle's only (a heuristic solve with
#: friction, ``k > KICK_MAX_K``). Set from the CPU budget it replaces (0.9 s, measured on the vase at
#: ``k = 8``, Coulomb, soft finger, pyramid 8, and the torus: 0.6 s left soft finger at 94% of the best
#: known in one run of two, 0.9 s kept every run at 95.9% or more), which those walks reached after
#: 18-58 rounds on this machine.
WALK_ROUNDS = 40
#: Rounds of oracle looks only that a walk past its budget takes at most before it ends.
WALK_ORACLE_ROUNDS = 4


class Walks:
    """The budgets of the walks of a loop with ``may_shorten`` and ``kicking``
    (:class:`milpgrasp.solvers.lazy._Loop`)."""

    walks_cut = 0  # starts whose walk ran past its budget
    oracle_only = False  # the current walk is past its budget: its looks are the oracle's only
    _oracle_rounds = 0  # rounds the current walk took past its budget

    def walk_budget(self, selected):
        """The rounds the walk from `selected` gets before its looks become the oracle's only, or
        None (no budget: not a heuristic with friction, a kick, or ``k <= KICK_MAX_K``). A new walk
        starts with every look (:attr:`oracle_only` off)."""
        self.oracle_only = False
        if not self.may_shorten or self.kicking or len(selected) <= KICK_MAX_K:
            return None
        return WALK_ROUNDS

    def walk_over(self, budget, rounds):
        """Whether the walk with `budget` (:meth:`walk_budget`) is to stop after `rounds` rounds:
        past the budget the walk's looks become the oracle's only (:attr:`oracle_only`), and it
        stops after :data:`WALK_ORACLE_ROUNDS` more rounds."""
        if budget is None or rounds <= budget:
            return False
        if not self.oracle_only:
            self.oracle_only = True
            self.walks_cut += 1
            self._oracle_rounds = 0
            return False
        self._oracle_rounds += 1
        return self._oracle_rounds > WALK_ORACLE_ROUNDS

    def walk_notes(self):
        """The result message's line on the walks the budget ended."""
        if not self.walks_cut:
            return []
        return [f"{self.walks_cut} start(s) walked past their budget of {WALK_ROUNDS} rounds (then the oracle's "
                "looks only)"]
