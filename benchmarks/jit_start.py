"""Benchmark "jit_start": numba's fixed start in a fresh process, light cache loads against numba's own.

Every solve that uses the compiled kernels pays, once per process, ``import numba``, the kernel
modules' import (their dispatchers) and the first call of each kernel it calls (a cache load;
numba's own ``Cache.load_overload`` first loads all of its typing and lowering registries, which
only a compile needs: :func:`milpgrasp._jit_cache._light_load` skips them). Each run is a fresh
interpreter on this tree's compile cache (it must be warm: ``python -m milpgrasp._jit warm``) that
imports milpgrasp and numpy (not timed), then times, in CPU seconds (``time.process_time``) and wall
seconds: ``import numba`` (with milpgrasp's BLAS preload), the kernel modules a default solve with
friction imports, and their first calls: the warm paths (:mod:`milpgrasp.solvers._warm`) of the
swap polish and the row sums, the descent of the cheap looks and the facet scan, and the oracle's
compiled cell loop for cones and for polytopes (:func:`milpgrasp.oracle.fast_cells.load`), on tiny
inputs (so nearly all of it is loading). The baseline, ``LIGHT_LOAD = False`` (numba's own loads),
runs interleaved with the light loads, `--repeat` times each::

    python -m benchmarks jit_start [--repeat=7] [--no-write]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from ._report import cpu_body, table, write_section

ROOT = Path(__file__).resolve().parents[1]

_SCRIPT = r"""
import json, sys, time
import numpy as np
import milpgrasp
from milpgrasp import _jit_cache
_jit_cache.LIGHT_LOAD = sys.argv[1] == "light"
out = {}
def step(name, func):
    cpu, wall = time.process_time(), time.perf_counter()
    func()
    out[name] = (time.process_time() - cpu, time.perf_counter() - wall)
def numba_import():
    from milpgrasp import _blas
    _blas.preload()
    import numba  # noqa: F401
def kernel_modules():
    import milpgrasp.solvers._polish_kernel, milpgrasp.solvers._probe_kernel  # noqa: F401
    import milpgrasp.oracle.kernels, milpgrasp.oracle._cell_kernels  # noqa: F401
def first_calls():
    from milpgrasp.oracle import fast_cells
    from milpgrasp.solvers import _warm
    _warm.polish()
    _warm.probe()
    _warm.facets()
    assert fast_cells.load(True) and fast_cells.load(False, "qinf")
step("import numba", numba_import)
step("kernel modules", kernel_modules)
step("first calls", first_calls)
from numba.core.registry import cpu_target
misses = 0
for name, module in list(sys.modules.items()):
    if name.startswith("milpgrasp."):
        for value in list(vars(module).values()):
            stats = getattr(value, "stats", None)
            if getattr(value, "py_func", None) is not None and hasattr(stats, "cache_misses"):
                misses += sum(stats.cache_misses.values())
out["registries"] = len(cpu_target.typing_context._registries)
out["compiles"] = misses
print(json.dumps(out))
"""

STEPS = ("import numba", "kernel modules", "first calls")


def run_once(mode):
    """One fresh interpreter: a dict of (CPU s, wall s) per step, the registries loaded, the compiles."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, mode], env=env, capture_output=True, text=True,
                          cwd=str(ROOT))
    if proc.returncode != 0:
        raise RuntimeError(f"{mode}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout)


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks jit_start")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    runs = {"numba": [], "light": []}
    for rep in range(args.repeat):
        for mode in (("numba", "light") if rep % 2 == 0 else ("light", "numba")):
            res = run_once(mode)
            runs[mode].append(res)
            print(mode, {k: v for k, v in res.items()}, flush=True)
    rows = []
    for step in (*STEPS, "total"):
        cells = [step]
        medians = {}
        for mode in ("numba", "light"):
            cpu = [sum(r[s][0] for s in STEPS) if step == "total" else r[step][0] for r in runs[mode]]
            wall = [sum(r[s][1] for s in STEPS) if step == "total" else r[step][1] for r in runs[mode]]
            medians[mode] = statistics.median(cpu)
            cells += [f"{statistics.median(cpu):.3f}", f"{statistics.median(wall):.3f}"]
        paired = [(sum(b[s][0] for s in STEPS) if step == "total" else b[step][0])
                  / (sum(a[s][0] for s in STEPS) if step == "total" else a[step][0])
                  for a, b in zip(runs["numba"], runs["light"])]
        cells.append(f"{statistics.median(paired):.2f}")
        rows.append(cells)
    head = ["step", "numba's loads: CPU s", "wall s", "light loads: CPU s", "wall s", "paired CPU ratio light / numba"]
    registries = {m: sorted({r["registries"] for r in runs[m]}) for m in runs}
    compiles = {m: sum(r["compiles"] for r in runs[m]) for m in runs}
    text = table(head, rows)
    notes = (f"Medians of {args.repeat} fresh interpreters per mode, interleaved. numba's registries installed at the "
             f"end: {registries['numba']} with numba's loads, {registries['light']} with the light ones; compiles "
             f"(cache misses) over all runs: {compiles['numba']} and {compiles['light']} (a warm cache: 0).")
    print(text)
    print(notes)
    if not args.no_write:
        write_section("jit_start", cpu_body([text, notes]), argv=list(argv))


if __name__ == "__main__":
    main(sys.argv[1:])
