"""Method "bnb" as it was when issue 16 was filed, run from that commit's own code.

Issue 16 compares the new exact methods with "today's bnb", the LP search of commit
``FILED_COMMIT`` (section "bnb" of docs/benchmarks.md, 2026-12-15, proved 10 of the 45).
:func:`solve_filed` extracts that commit's tree once (``git archive``) under
``benchmarks/.cache/`` and solves one suite instance with it in a fresh interpreter (same
virtual environment), so the old code runs side by side with today's in one benchmark run.
The instance is built by the old code from the same model, faces and seed; its table is checked
against today's to 1e-7 of its largest entry (the natural norm's ellipsoid fit is converged to its
tolerance 1e-7: fitted in unit-free coordinates since 2026-12-25, the shark's entries moved by 2e-9),
so both solve the same problem to that.
"""

import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FILED_COMMIT = "84cca8f"
CACHE = ROOT / "benchmarks" / ".cache"

# run in the old tree: build the suite instance its way, solve, print one JSON line
_SCRIPT = r"""
import json, sys, time
import numpy as np
args = json.loads(sys.argv[1])
from benchmarks._suite import suite_contacts, suite_problem, timed_solve
problem = suite_problem(suite_contacts([args["model"]], seed=args["seed"]), args["model"], args["k"])
np.save(args["table"], np.ascontiguousarray(problem.support, dtype=np.float64))
res, elapsed = timed_solve(problem, "bnb", time_limit=args["time_limit"], rel_gap=1e-4)
print(json.dumps({"status": res.status.value, "optimal": bool(res.optimal), "gap": float(res.gap),
                  "bound": None if res.bound is None else float(res.bound), "margin": float(res.margin),
                  "nodes": int(res.nodes), "elapsed": elapsed}))
"""


def same_table(old, problem):
    """Whether the table `old` (the old code's) is today's `problem`'s, entry by entry to 1e-7 of its largest."""
    new = np.asarray(problem.support, dtype=np.float64)
    return old.shape == new.shape and bool(np.allclose(old, new, rtol=0.0, atol=1e-7 * max(1.0, np.abs(new).max())))


def checkout(commit=FILED_COMMIT):
    """The directory holding `commit`'s tree (extracted once with ``git archive``)."""
    target = CACHE / f"filed-{commit}"
    if (target / "milpgrasp" / "__init__.py").exists():
        return target
    CACHE.mkdir(parents=True, exist_ok=True)
    archive = CACHE / f"filed-{commit}.tar"
    try:
        with open(archive, "wb") as fh:
            subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT, stdout=fh, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise RuntimeError(f"column bnb-filed needs git and this repository's history (commit {commit}): {exc}")
    partial = CACHE / f"filed-{commit}.partial"
    with tarfile.open(archive) as tar:
        tar.extractall(partial, filter="data")
    partial.rename(target)
    archive.unlink()
    return target


def solve_filed(problem, name, k, *, time_limit, seed):
    """Solve the suite instance (`name`, `k`) with the filed bnb: ``(fields, elapsed)``.

    `fields` are the result's status, optimal, gap, bound, margin and nodes; `problem` is
    today's instance, whose table must be the one the old code builds.
    """
    tree = checkout()
    env = dict(os.environ, PYTHONPATH=str(tree))
    with tempfile.TemporaryDirectory() as folder:
        saved = os.path.join(folder, "table.npy")
        args = json.dumps({"model": name, "k": k, "seed": seed, "time_limit": time_limit, "table": saved})
        out = subprocess.run([sys.executable, "-c", _SCRIPT, args], cwd=tree, env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"bnb-filed on {name} k={k} failed:\n{out.stderr[-2000:]}")
        old = np.load(saved)
    fields = json.loads(out.stdout.strip().splitlines()[-1])
    if not same_table(old, problem):
        raise RuntimeError(f"bnb-filed on {name} k={k}: the old code built another table than today's")
    return fields, fields.pop("elapsed")
