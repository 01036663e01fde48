"""The messages between the two processes of method "dsearch", one named type per kind.

Pickled over the socket pair of a :class:`~milpgrasp.solvers._link.WorkerLink` (the table
itself goes through a file, :class:`~.parallel.WorkerProcess`). To the second process:
:class:`Start`, :class:`Task`, :class:`Incumbent`, :class:`Table`, :class:`Split`,
:class:`Stop`; from it: :class:`Want`, :class:`Incumbent`, :class:`Candidate`,
:class:`Nodes`, :class:`Gift` and, after a Stop, :class:`Stopped`. :class:`Incumbent` and
:class:`Stop` are the link's own (:mod:`milpgrasp.solvers._link`), shared with bnb's race.
"""

from typing import NamedTuple

import numpy as np

from .._link import Incumbent, Stop

__all__ = ["Start", "Task", "Incumbent", "Table", "Split", "Stop", "Want", "Candidate", "Nodes", "Gift", "Stopped"]


class Start(NamedTuple):
    """The first message: where the table is, and how to search it.

    ``lazy_level`` (true-metric mode) is the driver's level to search at; the worker then
    never trusts its own table's value of a set.
    """

    table_fd: int
    k: int
    metric: str
    pairs: bool
    options: object  # DsearchOptions: its gaps and node_lp (the limits and the separator stay with the driver)
    incumbent: np.ndarray | None
    lazy_level: float | None


class Task(NamedTuple):
    """A sub-problem of the root to search: candidates forced in and out."""

    include: np.ndarray
    exclude: np.ndarray


class Table(NamedTuple):
    """True-metric mode: the rows the worker lacks and the driver's level; `verdict` when it
    answers the worker's :class:`Candidate`."""

    rows: np.ndarray
    offset: np.ndarray
    level: float
    verdict: bool


class Split(NamedTuple):
    """The driver is idle: give back the untried siblings of the current search."""


class Want(NamedTuple):
    """The worker is ready for a task (its previous one is exhausted); its nodes so far."""

    nodes: int


class Candidate(NamedTuple):
    """True-metric mode: a set the worker found, for the driver to certify."""

    selected: np.ndarray


class Nodes(NamedTuple):
    """The worker's node count, about four times a second."""

    nodes: int


class Gift(NamedTuple):
    """The answer to a :class:`Split`: ``(include, exclude)`` pairs, maybe none."""

    tasks: list


class Stopped(NamedTuple):
    """The answer to a :class:`Stop`: the open bound of the worker's task (None without one) and its nodes."""

    bound: float | None
    nodes: int
