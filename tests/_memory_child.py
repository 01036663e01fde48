"""Child process of tests/test_certificates.py: exact solves under an address-space limit.

``python tests/_memory_child.py CASES_JSON``: CASES_JSON is a list of ``[method, n_directions,
n_candidates, k, metric, extra_mb]``. Each method is first warmed up on a small table (its
imports and compiled kernels loaded, outside the limit); then each case's random table is
solved with the soft ``RLIMIT_AS`` at the process's present size plus ``extra_mb``, and the
limit lifted again. Prints one JSON line per case: the result's ``to_dict()`` with the
table's trivial bound and the re-evaluated margin, or the exception.
"""

import json
import resource
import sys

import numpy as np

import milpgrasp as mg


def vm_size():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")


def options(method):
    return {"time_limit": 5.0, **({"workers": 1} if method == "dsearch" else {})}


def main(argv):
    cases = json.loads(argv[1])
    rng = np.random.default_rng(0)
    for method, *_, metric, _ in cases:
        mg.solve(mg.SelectionProblem.from_table(rng.random((12, 10)), 3, metric=metric), method, **options(method))
    # OpenBLAS allocates its work buffer at a thread's first product, and aborts the process when
    # that fails (native, not a MemoryError: docs/guarantees.md): a long-running process has it
    # already, so it is made here, outside the limit, in single and double precision
    for dtype in (np.float32, np.float64):
        np.ones(256, dtype) @ np.ones((256, 256), dtype)
        np.ones((256, 256), dtype) @ np.ones((256, 256), dtype)
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    for method, m, n, k, metric, extra in cases:
        problem = mg.SelectionProblem.from_table(np.random.default_rng(1).random((m, n)), k, metric=metric)
        out = {"method": method, "trivial": problem.trivial_bound()}
        resource.setrlimit(resource.RLIMIT_AS, (int(vm_size() + extra * 2**20), hard))
        try:
            result = mg.solve(problem, method, **options(method))
            out["result"] = result.to_dict()
        except BaseException as exc:  # reported to the test, which fails on it
            out["error"] = f"{type(exc).__name__}: {exc}"
        finally:
            resource.setrlimit(resource.RLIMIT_AS, (hard, hard))
        if "result" in out:
            out["margin_check"] = problem.margin(out["result"]["selected"])
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
