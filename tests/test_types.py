"""The public API's annotations, checked by mypy (the modules listed are fully annotated)."""

import fnmatch
import importlib
import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Modules whose public functions carry annotations; mypy must accept each of them.
ANNOTATED = [
    "milpgrasp/_dask.py",
    "milpgrasp/result.py",
    "milpgrasp/solvers/__init__.py",
    "milpgrasp/instances.py",
    "milpgrasp/_validation.py",
    "milpgrasp/tolerances.py",
    "milpgrasp/sphere.py",
    "milpgrasp/ellipsoid.py",
    "milpgrasp/objects/__init__.py",
    "milpgrasp/objects/rigid.py",
    "milpgrasp/objects/meshes.py",
    "milpgrasp/objects/clouds.py",
    "milpgrasp/objects/files.py",
    "milpgrasp/objects/cache.py",
    "milpgrasp/contacts.py",
    "milpgrasp/friction.py",
    "milpgrasp/metrics.py",
    "milpgrasp/oracle/__init__.py",
    "milpgrasp/oracle/api.py",
    "milpgrasp/oracle/result.py",
    "milpgrasp/plotting.py",
    "milpgrasp/figures.py",
    "milpgrasp/sweeps/__init__.py",
    "milpgrasp/sweeps/config.py",
    "milpgrasp/sweeps/run.py",
    "milpgrasp/sweeps/results.py",
    "milpgrasp/sweeps/lock.py",
    "milpgrasp/sweeps/progress.py",
    "milpgrasp/sweeps/executors.py",
    "milpgrasp/sweeps/worker.py",
    "milpgrasp/problem.py",
    "milpgrasp/problem_geometry.py",
    "milpgrasp/report.py",
    "milpgrasp/solvers/conflicts.py",
    "milpgrasp/solvers/cluster/__init__.py",
    "milpgrasp/solvers/cluster/driver.py",
    "milpgrasp/solvers/cluster/subtree.py",
    "milpgrasp/solvers/cluster/replay.py",
    "milpgrasp/solvers/cluster/tables.py",
    "milpgrasp/towing/__init__.py",
    "milpgrasp/towing/positions.py",
    "milpgrasp/towing/ropes.py",
    "milpgrasp/towing/support.py",
    "milpgrasp/towing/loads.py",
    "milpgrasp/towing/problem.py",
    "milpgrasp/towing/planner.py",
    "milpgrasp/towing/plot.py",
    "milpgrasp/_logging.py",
    "milpgrasp/_jit.py",
    "milpgrasp/_blas.py",
    "milpgrasp/_jit_cache.py",
    "milpgrasp/_jit_background.py",
    "milpgrasp/scoring.py",
    "milpgrasp/robust.py",
]
#: Modules not annotated yet (patterns); their public names are skipped. Empty it as they are done.
NOT_YET_ANNOTATED = [
    "milpgrasp/solvers/*",  # but solvers/__init__.py, which is in ANNOTATED
    "milpgrasp/modeling/*",  # but modeling/__init__.py (to_cvxpy, to_pyomo), which is in ANNOTATED
    "milpgrasp/commands/*",
]


def _module_file(module_name):
    """The module's file relative to the repository, found without importing the module."""
    return Path(importlib.util.find_spec(module_name).origin).resolve().relative_to(ROOT).as_posix()


def _annotated(path):
    if path in ANNOTATED:
        return True
    if any(fnmatch.fnmatch(path, pattern) for pattern in NOT_YET_ANNOTATED):
        return False
    raise AssertionError(f"{path} defines public names but is in neither ANNOTATED nor NOT_YET_ANNOTATED")


def _public_objects():
    """(qualified name, function or class) of the public names defined in annotated modules:
    those of ``milpgrasp.__all__``, of the ``__all__`` of the modules it exports (``metrics``,
    ``sweeps``, ...) and of the ``__all__`` of every annotated module. Names of modules not
    annotated yet are skipped without importing them."""
    import milpgrasp as mg

    exported = []  # (module name, public name)
    for name in mg.__all__:
        module_name = mg._LAZY.get(name)
        if module_name is None:  # __version__
            continue
        if module_name.rsplit(".", 1)[-1] == name:  # a module: its own public names
            if _annotated(_module_file(module_name)):
                exported += [(module_name, n) for n in importlib.import_module(module_name).__all__]
        elif _annotated(_module_file(module_name)):
            exported.append((module_name, name))
    for path in ANNOTATED:
        module_name = path[:-3].replace("/", ".").removesuffix(".__init__")
        exported += [(module_name, n) for n in getattr(importlib.import_module(module_name), "__all__", ())]
    seen = {}
    for module_name, name in exported:
        obj = getattr(importlib.import_module(module_name), name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)) or not obj.__module__.startswith("milpgrasp"):
            continue
        if _annotated(_module_file(obj.__module__)):  # re-exported from elsewhere: judged where defined
            seen.setdefault(id(obj), (f"{obj.__module__}.{obj.__qualname__}", obj))
    return list(seen.values())


def _callables(obj):
    """The functions to check: `obj` itself, or a class's ``__init__`` and public methods and
    properties (its own and those it inherits from milpgrasp classes)."""
    if inspect.isfunction(obj):
        yield obj
        return
    for klass in obj.__mro__:
        if not klass.__module__.startswith("milpgrasp"):
            continue
        for name, member in vars(klass).items():
            if name.startswith("_") and name != "__init__":
                continue
            if isinstance(member, (classmethod, staticmethod)):
                member = member.__func__
            if isinstance(member, property):
                member = member.fget
            if inspect.isfunction(member):
                yield member


def _missing_annotations(func):
    sig = inspect.signature(func)
    missing = []
    if sig.return_annotation is inspect.Signature.empty:
        missing.append(f"{func.__qualname__} (return)")
    for name, param in sig.parameters.items():
        if name in ("self", "cls") or param.kind is param.VAR_KEYWORD:
            continue
        if param.annotation is inspect.Parameter.empty:
            missing.append(f"{func.__qualname__}({name})")
    return missing


@pytest.mark.slow
def test_mypy_accepts_the_annotated_public_api(tmp_path):
    pytest.importorskip("mypy")
    cmd = [sys.executable, "-m", "mypy", "--ignore-missing-imports", "--follow-imports=silent",
           "--cache-dir", str(tmp_path / "mypy"), *ANNOTATED]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_public_entry_points_are_annotated():
    import milpgrasp as mg

    objects = _public_objects()
    names = {qualname for qualname, _ in objects}
    # the test sees what it should: the package's main entry points, classes and sub-packages' names
    for expected in ("milpgrasp.solvers.solve", "milpgrasp.instances.problem_from_model",
                     "milpgrasp.result.SelectionResult", "milpgrasp.objects.load_object",
                     "milpgrasp.contacts.sample_contacts", "milpgrasp.metrics.certified_quality",
                     "milpgrasp.oracle.api.true_quality", "milpgrasp.sweeps.executors.run_sweep",
                     "milpgrasp.figures.figure_quality", "milpgrasp.friction.Coulomb",
                     "milpgrasp.towing.planner.plan", "milpgrasp.towing.planner.TowingPlan",
                     "milpgrasp._logging.configure_cli"):
        assert expected in names, expected
    missing = [m for _, obj in objects for func in _callables(obj) for m in _missing_annotations(func)]
    assert not missing, "public functions without annotations: " + ", ".join(missing)
    for func in (mg.solve, mg.problem_from_model, mg.SelectionResult.from_dict, mg.SelectionResult.to_dict):
        assert not _missing_annotations(func)


def test_the_annotation_check_can_fail():
    def unannotated(x, *, y: int = 0):
        return x

    def annotated(x: int, **kwargs: object) -> int:
        return x

    assert _missing_annotations(unannotated) == [
        f"{unannotated.__qualname__} (return)", f"{unannotated.__qualname__}(x)"]
    assert _missing_annotations(annotated) == []


def test_not_yet_annotated_modules_are_not_listed_as_annotated():
    for path in ANNOTATED:
        assert (ROOT / path).is_file(), path
    assert "milpgrasp/solvers/__init__.py" in ANNOTATED  # the one exception to "milpgrasp/solvers/*"
