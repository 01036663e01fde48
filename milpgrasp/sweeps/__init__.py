"""Solver comparison sweeps: objects x k x methods x seeds x settings, resumable.

A *sweep* is the Cartesian product of a few lists of settings (models, k, methods,
seeds, metrics, friction models, gravity magnitudes) at a fixed number of candidate
contacts and direction resolution. Every finished run is appended at once to a JSON-lines
file, one row per run, flushed and fsynced; the row carries its settings, a stable run
key (a hash of the settings), the result (quality, margin, bound, gap, status, nodes,
wall time, anytime history, selected set) and the versions of the software that produced
it. Running the same sweep again skips the runs whose key is already in the file, so a
sweep killed at any moment loses at most the runs that were in flight.

A sweep holds the results file's lock (``<results>.lock``) while it runs: a second sweep
on the file refuses at once (or waits, with ``wait=True``). Lines that are not rows (one
torn by a kill, a foreign line) are moved to ``<results>.quarantine`` before resuming; a
file with no row at all is not a results file and is refused untouched. Ctrl-C stops the
sweep (:class:`SweepInterrupted`); the runs in flight get no row and are pending on the
next run. Local workers die with their parent. ``docs/guarantees.md`` states all this
precisely.

Runs go to local worker processes (see :mod:`milpgrasp.sweeps.worker`) by
default, or to a Dask distributed cluster with ``scheduler=ADDRESS``. Only the parent
process writes the results file.

Configuration files
-------------------
A sweep can be read from TOML (Python >= 3.11) or JSON with these keys, all optional
except ``models``, ``k`` and ``methods``::

    models      = ["airplane", "brain"]   # bundled model names, mesh paths, or "random-table"
    k           = "7:39:4"                # list of ints, an int, or "start:stop:step" (stop inclusive)
    methods     = ["saturate", "bnb"]     # names from milpgrasp.methods()
    seeds       = [0]                     # candidate sample (and randomised methods') seeds
    metrics     = ["qinf"]                # "qinf" and/or "q1"
    frictions   = ["frictionless"]        # "frictionless", "coulomb:MU", "pyramid:MU:EDGES", "softfinger:MU:TORSION"
    gravity     = [0.0]                   # gravity magnitudes in units of the disturbance scale (0 = none)
    candidates  = 100                     # candidate contacts per instance
    resolution  = 3                       # direction grid resolution n (2*6*n^5 directions in 6-D)
    results     = "results.jsonl"         # where rows go (the command line may override it)

    [options]                             # options for every method that accepts them
    time_limit = 60
    [options.bnb]                         # options for one method (each must be accepted)
    rel_gap = 1e-4

Every instance is built by :func:`milpgrasp.problem_from_model`; the model
``"random-table"`` is its synthetic instance that needs no mesh (``candidates`` random
frictionless 6-D wrenches, see :mod:`milpgrasp.instances`).

The package's modules: :mod:`~milpgrasp.sweeps.config` (the settings, validated),
:mod:`~milpgrasp.sweeps.run` (one run: problem, solve, row), :mod:`~milpgrasp.sweeps.results`
(the results file: reading, appending, quarantining, resuming), :mod:`~milpgrasp.sweeps.lock`
(one sweep per results file), :mod:`~milpgrasp.sweeps.progress`,
:mod:`~milpgrasp.sweeps.worker` (a local worker process) and
:mod:`~milpgrasp.sweeps.executors` (here, local processes or Dask, and :func:`run_sweep`).

Examples
--------
>>> from milpgrasp.sweeps import Sweep, run_sweep, read_results
>>> sweep = Sweep(models=["random-table"], k=[3, 4], methods=["saturate"], candidates=12, resolution=2)
>>> len(sweep.runs())
2
"""

from ..instances import SYNTHETIC_MODELS
from .config import RunSpec, Sweep, load_config, parse_friction, parse_k, run_key
from .executors import SweepInterrupted, run_sweep
from .lock import ResultsFileLocked
from .progress import ProgressBar
from .results import NotAResultsFile, read_results, repair_results
from .run import build_problem, run_one

__all__ = [
    "Sweep",
    "RunSpec",
    "load_config",
    "parse_k",
    "parse_friction",
    "build_problem",
    "run_one",
    "run_sweep",
    "SweepInterrupted",
    "ResultsFileLocked",
    "NotAResultsFile",
    "read_results",
    "repair_results",
    "run_key",
    "ProgressBar",
    "SYNTHETIC_MODELS",
]
