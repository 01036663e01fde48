"""Fault injection into the compile cache (:mod:`milpgrasp._jit`): where it goes, and what breaks it.

Every case but the check of the ``READY`` mark runs in a fresh interpreter on a copy of the package whose in-package cache
place cannot be made (its ``__pycache__`` is a regular file: running as root, a chmod
would not stop a write, so the tests never rely on one), with ``HOME`` and the cache
variables pointing into the test's temporary directory. The kernel is a one-line module
compiled through the policy (a second or so); one end-to-end run of ``select`` on an
empty cache checks the background compile.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

KERNEL = """\
from milpgrasp._jit import njit


@njit(cache=True)
def add(x, y):
    return x + 2.0 * y
"""

# runs in the subprocess: the steps of argv[1] (a JSON list), one line of JSON per step; a
# "call" (re)defines the kernel (a reload: as a later run would, it looks in the cache) and
# reports what the cache did, a damage step damages the kernel's cache file of that suffix
DRIVER = """\
import importlib, json, os, sys, warnings
from pathlib import Path
warnings.simplefilter("always")
caught = []
warnings.showwarning = lambda message, category, *rest: caught.append((category, str(message)))
import tinykern
from milpgrasp import _jit
for step in json.loads(sys.argv[1]):
    if step == "call":
        importlib.reload(tinykern)
        value = tinykern.add(1.0, 2.0)
        stats = tinykern.add.stats
        print(json.dumps({"value": value, "hits": sum(stats.cache_hits.values()),
                          "misses": sum(stats.cache_misses.values()), "dir": _jit.module_dir("tinykern"),
                          "warnings": [m for c, m in caught if issubclass(c, _jit.CacheWarning)]}), flush=True)
        continue
    action, suffix = step.split()
    (target,) = sorted(Path(_jit.module_dir("tinykern")).glob("*." + suffix))
    if action == "truncate":
        os.truncate(target, 0)
    else:  # flip bits through the file
        blob = bytearray(target.read_bytes())
        for at in range(len(blob) // 3, len(blob), max(1, len(blob) // 7)):
            blob[at] ^= 0x5A
        target.write_bytes(bytes(blob))
"""

FSIZE = """\
import resource, signal
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail (EFBIG) instead of killing
resource.setrlimit(resource.RLIMIT_FSIZE, (300, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
"""


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    """A copy of the package whose in-package cache place cannot be created, and the kernel module."""
    base = tmp_path_factory.mktemp("install")
    shutil.copytree(ROOT / "milpgrasp", base / "milpgrasp", ignore=shutil.ignore_patterns("__pycache__"))
    (base / "milpgrasp" / "__pycache__").write_text("a file where the cache directory would go")
    (base / "tinykern.py").write_text(KERNEL)
    return base


def _env(install, home, **extra):
    env = {k: v for k, v in os.environ.items()
           if k not in ("MILPGRASP_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "MILPGRASP_JIT")}
    env.update(PYTHONPATH=str(install), HOME=str(home), PYTHONDONTWRITEBYTECODE="1")
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _run(install, tmp_path, steps=("call",), prelude="", home=None, **extra):
    """The reports of the "call" steps of `steps`, run in one fresh interpreter."""
    if home is None:
        home = tmp_path / "home"
        home.mkdir(exist_ok=True)
    proc = subprocess.run([sys.executable, "-c", prelude + DRIVER, json.dumps(list(steps))],
                          env=_env(install, home, **extra), capture_output=True, text=True, timeout=120,
                          cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    out = [json.loads(line) for line in proc.stdout.strip().splitlines()]
    assert [o["value"] for o in out] == [5.0] * steps.count("call")
    return out


def test_the_cache_goes_to_milpgrasp_cache_dir_and_a_damaged_entry_is_rebuilt(install, tmp_path):
    damages = ["truncate nbi", "truncate nbc", "flip nbc", "flip nbi"]
    steps = ["call", "call"]
    for damage in damages:
        steps += [damage, "call", "call"]
    out = _run(install, tmp_path, steps, MILPGRASP_CACHE_DIR=tmp_path / "c")
    first, again = out[:2]
    assert (first["misses"], first["hits"], again["hits"]) == (1, 0, 1)
    cache = Path(first["dir"])
    assert cache.parent == tmp_path / "c" and cache.name.startswith("tinykern-")
    (nbc,) = cache.glob("*.nbc")
    assert nbc.read_bytes().startswith(b"milpgrasp-jit-1\n")  # sealed: checked before numba reads it
    for i, damage in enumerate(damages):
        rebuilt, later = out[2 + 2 * i: 4 + 2 * i]
        assert (rebuilt["misses"], rebuilt["hits"]) == (1, 0), damage  # detected: compiled again
        assert later["hits"] == 1, damage  # and cached again
    assert out[-1]["warnings"] == []


def test_a_users_numba_cache_dir_is_respected(install, tmp_path):
    (out,) = _run(install, tmp_path, NUMBA_CACHE_DIR=tmp_path / "numba")
    assert Path(out["dir"]).parent == tmp_path / "numba"
    assert out["warnings"] == []


def test_a_read_only_install_caches_once_in_the_users_cache_directory(install, tmp_path):
    first, second = _run(install, tmp_path, ["call", "call"])
    assert Path(first["dir"]).parent == tmp_path / "home" / ".cache" / "milpgrasp" / "numba"
    assert (first["misses"], first["warnings"], second["hits"]) == (1, [], 1)


def test_the_users_cache_directory_follows_xdg_cache_home(monkeypatch, tmp_path):
    from milpgrasp import _jit_cache

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if sys.platform.startswith("linux"):
        assert _jit_cache._user_cache_dir() == os.path.join(str(tmp_path), "milpgrasp", "numba")


def test_no_writable_place_compiles_in_memory_with_one_warning(install, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / ".cache").write_text("not a directory")  # ~/.cache/milpgrasp cannot be made either
    (tmp_path / "file").write_text("")  # the variable names a place that cannot be created
    out = _run(install, tmp_path, ["call", "call"], home=home, MILPGRASP_CACHE_DIR=tmp_path / "file" / "sub")
    assert all(o["dir"] is None and o["hits"] == 0 for o in out)
    assert len(out[-1]["warnings"]) == 1 and "no writable place for the compile cache" in out[-1]["warnings"][0]


def test_failing_writes_degrade_to_no_cache_with_one_warning(install, tmp_path):
    out = _run(install, tmp_path, ["call", "call"], prelude=FSIZE, MILPGRASP_CACHE_DIR=tmp_path / "c")
    assert [o["misses"] for o in out] == [1, 1]  # the second definition compiles too: no cache any more
    assert len(out[-1]["warnings"]) == 1 and "cannot write the compile cache" in out[-1]["warnings"][0]
    assert not list(Path(out[0]["dir"]).glob("*.nbc*"))  # nothing half-written left to load


def test_select_on_an_empty_cache_answers_within_its_limit_and_compiles_in_the_background(tmp_path):
    """dsearch on an empty cache: the heuristic start on NumPy paths, the search waits for its
    kernels within the limit (they compile in a background process that outlives the run)."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "MILPGRASP_JIT")}
    env.update(MILPGRASP_CACHE_DIR=str(tmp_path / "c"), PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "milpgrasp", "select", "-k", "11", "--candidates", "30",
                           "--method", "dsearch", "--time-limit", "3", "--json", str(tmp_path / "r.json")],
                          env=env, capture_output=True, text=True, timeout=300)
    locks = list((tmp_path / "c").glob("*/WARMING"))
    try:
        assert proc.returncode == 0, proc.stderr
        lines = [line for line in proc.stderr.splitlines() if "compiling" in line]
        assert len(lines) == 1 and "compiling numba kernels once, in the background" in lines[0]
        result = json.loads((tmp_path / "r.json").read_text())["result"]
        assert result["status"] == "time_limit" and result["nodes"] == 0  # the search's kernels still compile
        assert result["wall_time"] < 3 + 5  # the limit held (generous: a loaded machine)
        assert len(result["selected"]) == 11 and result["bound"] >= result["margin"]
        assert len(locks) == 3, "a background compile per kernel module"
    finally:
        for lock in locks:  # the background compiles this test started
            try:
                os.killpg(int(float(lock.read_text().split()[0])), signal.SIGTERM)
            except (OSError, ValueError, IndexError):
                pass


def test_a_ready_mark_is_trusted_only_while_its_files_are_sound(monkeypatch, tmp_path):
    """A module marked compiled whose cache file was damaged (or removed) is compiled again in
    the background, not loaded: the mark and the damaged file go."""
    from milpgrasp import _jit, _jit_cache

    monkeypatch.setattr(_jit_cache, "module_dir", lambda name: str(tmp_path))
    names = ["k.f-1.py311.nbi", "k.f-1.py311.1.nbc"]
    for n in names:
        (tmp_path / n).write_bytes(_jit_cache._seal(b"payload of " + n.encode()))
    mark = tmp_path / "READY"
    mark.write_text(json.dumps({"files": names}))
    assert _jit.is_ready("sound")
    blob = bytearray((tmp_path / names[1]).read_bytes())
    blob[-3] ^= 1
    (tmp_path / names[1]).write_bytes(bytes(blob))
    assert not _jit.is_ready("damaged")
    assert not mark.exists() and not (tmp_path / names[1]).exists() and (tmp_path / names[0]).exists()
    mark.write_text(json.dumps({"files": names}))
    assert not _jit.is_ready("missing")  # the removed file is not there any more
    assert not mark.exists()


@pytest.mark.parametrize("files", [None, 5, "k.nbi", [1], ["../outside.txt"], ["/abs/outside.txt"], [".hidden"]])
def test_a_ready_mark_that_is_not_a_list_of_file_names_is_damaged_and_names_nothing_to_delete(monkeypatch, tmp_path,
                                                                                              files):
    """A mark whose ``files`` is not a list of plain file names is removed (the module is rebuilt), and what it
    names is not touched (``null`` crashed every solve; a name ``../x`` that failed its seal was deleted there)."""
    from milpgrasp import _jit_cache

    cache = tmp_path / "mod"
    cache.mkdir()
    monkeypatch.setattr(_jit_cache, "module_dir", lambda name: str(cache))
    (tmp_path / "outside.txt").write_text("not the cache's")
    (cache / ".hidden").write_text("nor this")
    mark = cache / "READY"
    mark.write_text(json.dumps({"files": files}))
    assert not _jit_cache.is_ready("odd") and not mark.exists()
    assert (tmp_path / "outside.txt").exists() and (cache / ".hidden").exists()


HOME_KERNEL = """\
from milpgrasp._jit import njit
from .part import scale


@njit(cache=True)
def add(x, y):
    return x + scale(y)
"""
PART_KERNEL = """\
from milpgrasp._jit import njit

JIT_HOME = "tinypkg.home"


@njit(cache=True)
def scale(y):
    return {factor} * y
"""
SPLIT_DRIVER = """\
import json
from milpgrasp import _jit
from tinypkg import home, part
value = home.add(1.0, 2.0)
print(json.dumps({"value": value, "home": _jit.module_dir("tinypkg.home"), "part": _jit.module_dir("tinypkg.part"),
                  "hits": sum(home.add.stats.cache_hits.values()),
                  "misses": sum(home.add.stats.cache_misses.values()) + sum(part.scale.stats.cache_misses.values())}))
"""


def test_a_kernel_module_split_over_files_keeps_one_cache_keyed_by_both_files(install, tmp_path):
    pkg = tmp_path / "src" / "tinypkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "home.py").write_text(HOME_KERNEL)
    env = _env(install, tmp_path, MILPGRASP_CACHE_DIR=tmp_path / "c")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path / "src")

    def run(factor):
        (pkg / "part.py").write_text(PART_KERNEL.format(factor=factor))
        proc = subprocess.run([sys.executable, "-c", SPLIT_DRIVER], env=env, capture_output=True, text=True,
                              timeout=120, cwd=str(tmp_path))
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    first, again = run(2.0), run(2.0)
    assert (first["value"], first["misses"]) == (5.0, 2)  # both compiled,
    assert (again["hits"], again["misses"]) == (1, 0)  # then loaded: nothing compiles
    files = sorted(p.name for p in Path(first["home"]).iterdir())
    assert any(n.startswith("part.scale-") and n.endswith(".nbi") for n in files), files  # the part in the home
    assert not (tmp_path / "c" / Path(first["part"]).name).exists()  # and no cache of its own
    edited = run(3.0)  # an edit of the part is a new key of the home: never the stale kernel
    assert (edited["value"], edited["misses"]) == (7.0, 2) and edited["home"] != first["home"]


def test_a_part_whose_home_does_not_import_it_is_refused(install, tmp_path):
    pkg = tmp_path / "src" / "tinypkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "home.py").write_text("x = 1\n")
    (pkg / "part.py").write_text(PART_KERNEL.format(factor=2.0))
    env = _env(install, tmp_path, MILPGRASP_CACHE_DIR=tmp_path / "c")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path / "src")
    proc = subprocess.run([sys.executable, "-c", "import tinypkg.part"], env=env, capture_output=True, text=True,
                          timeout=120, cwd=str(tmp_path))
    assert proc.returncode != 0 and "`JIT_HOME` of tinypkg.part names tinypkg.home" in proc.stderr


def test_the_package_s_split_kernel_modules_name_a_kernel_module_that_imports_them():
    from milpgrasp import _jit
    from milpgrasp.oracle import _cell_lp_kernels

    home = _cell_lp_kernels.JIT_HOME
    assert home in _jit.KERNEL_MODULES
    assert _jit._home(_cell_lp_kernels.cell_lp_bound.py_func) == home
    parts = [p for p in (ROOT / "milpgrasp").rglob("*.py") if "JIT_HOME =" in p.read_text()]
    assert sorted(parts) == [ROOT / "milpgrasp" / "oracle" / name  # a new part: add it here
                             for name in ("_cell_lp_kernels.py", "_cell_support.py")] + [
        ROOT / "milpgrasp" / "solvers" / "relax" / "_node_kernels.py"]
    from milpgrasp.solvers.relax import _node_kernels

    assert _node_kernels.JIT_HOME in _jit.KERNEL_MODULES
    assert _jit._home(_node_kernels.prune_mask.py_func) == _node_kernels.JIT_HOME


def test_caches_of_old_keys_unused_for_two_weeks_are_pruned(monkeypatch, tmp_path):
    """A kernel module's directories under other keys go once unused for `_STALE_DAYS`; its own
    directory, recent ones and other modules' stay; :func:`is_ready` marks its cache as used."""
    import time

    from milpgrasp import _jit_cache

    own = tmp_path / ("mod.k-" + "0" * 16)
    monkeypatch.setattr(_jit_cache, "module_dir", lambda name: str(own))
    old, recent, other = tmp_path / ("mod.k-" + "a" * 16), tmp_path / ("mod.k-" + "b" * 16), tmp_path / ("mod-" + "c" * 16)
    stale = time.time() - (_jit_cache._STALE_DAYS + 1) * 86400.0
    for folder in (own, old, recent, other):
        folder.mkdir()
        (folder / "READY").write_text(json.dumps({"files": []}))
        os.utime(folder / "READY", (stale, stale))
    os.utime(recent / "READY")  # used just now
    (tmp_path / "mod.k-notakey").mkdir()
    assert _jit_cache.prune("mod.k") == [old.name]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([own.name, recent.name, other.name, "mod.k-notakey"])
    assert _jit_cache.is_ready("mod.k") and time.time() - (own / "READY").stat().st_mtime < 60


RICH_KERNEL = """\
import numpy as np
from milpgrasp._jit import njit


@njit(cache=True)
def rich(x):
    if x.size > 100:
        raise ValueError("too many entries")
    seen = {}
    for i in range(x.size):
        seen[int(x[i] * 10.0) % 7] = hash(x[i])
    return np.empty(2).size + len(seen) + np.dot(x, x)
"""

RICH_DRIVER = """\
import json, sys
import numpy as np
import richkern
from numba.core.registry import cpu_target
x = np.arange(5.0)
if sys.argv[1] == "fallback":  # a light load that fails: numba's own load, the registries first
    from milpgrasp import _jit_cache

    def broken(*args):
        raise RuntimeError("a light load that fails")

    _jit_cache._light_load = broken
value = richkern.rich(x)
stats = richkern.rich.stats
try:
    richkern.rich(np.zeros(101))
    raised = ""
except ValueError as exc:
    raised = str(exc)
report = {"value": value, "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
          "registries": len(cpu_target.typing_context._registries), "raised": raised,
          "arrayobj": "numba.np.arrayobj" in sys.modules}  # (the module of np.empty's overload)
if sys.argv[1] == "load":  # a compile after the load: numba loads its registries itself
    import numba

    @numba.njit
    def twice(y):
        return 2.0 * richkern.rich(y) + y.sum()

    report["twice"] = twice(x)
print(json.dumps(report))
"""


def test_a_cached_kernel_loads_without_numba_s_registries_and_a_later_compile_still_works(install, tmp_path):
    """The light load (:func:`milpgrasp._jit_cache._light_load`): a kernel with a dict and a hash
    (the hash secret's symbols), an allocation (the runtime's) and BLAS (the C helpers) loads
    from the cache with none of numba's typing registries installed (a fifth of a second of
    every solve) nor the modules of its environments (numba's overloads: a tenth), gives the
    value and the exception it gave when compiled, and a function compiled afterwards in
    the same process calls it; a light load that fails falls back to numba's own load (the
    registries first), from the same cache entry."""
    (tmp_path / "richkern.py").write_text(RICH_KERNEL)
    home = tmp_path / "home"
    home.mkdir()
    env = _env(install, home, MILPGRASP_CACHE_DIR=tmp_path / "c")
    env["PYTHONPATH"] = os.pathsep.join([str(install), str(tmp_path)])

    def run(mode):
        proc = subprocess.run([sys.executable, "-c", RICH_DRIVER, mode], env=env, capture_output=True, text=True,
                              timeout=120, cwd=str(tmp_path))
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    x = np.arange(5.0)
    expected = 2.0 + len({int(v * 10.0) % 7 for v in x}) + float(x @ x)
    compiled = run("compile")
    assert (compiled["misses"], compiled["hits"]) == (1, 0) and compiled["registries"] > 0
    loaded = run("load")
    assert (loaded["misses"], loaded["hits"], loaded["registries"], loaded["arrayobj"]) == (0, 1, 0, False)
    assert compiled["raised"] == loaded["raised"] == "too many entries"
    assert loaded["value"] == pytest.approx(expected, rel=1e-12) and loaded["value"] == compiled["value"]
    assert loaded["twice"] == pytest.approx(2.0 * expected + x.sum(), rel=1e-12)
    fallback = run("fallback")
    assert (fallback["misses"], fallback["hits"]) == (0, 1) and fallback["registries"] > 0
    assert fallback["value"] == compiled["value"]


def _relative_imports_by_ast(path):
    """The reference of :func:`milpgrasp._jit_cache._imported_sources`: the module parsed."""
    import ast

    from milpgrasp import _jit_cache

    tree = ast.parse(Path(path).read_bytes())
    out = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = os.path.dirname(path)
            for _ in range(node.level - 1):
                base = os.path.dirname(base)
            target = os.path.join(base, *(node.module or "").split(".")) if node.module else base
            for candidate in (target + ".py", os.path.join(target, "__init__.py")):
                if os.path.isfile(candidate) and os.path.abspath(candidate) != _jit_cache._FACE:
                    out.add(candidate)
                    break
    return sorted(out)


def test_the_cache_key_s_sources_are_the_relative_imports_a_parse_finds():
    """The key's sources, read from the lines (no parse: 0.04 s of every process), are those of
    the module's top-level relative imports, on every module of the package (the kernel modules
    among them); a kernel module's key then changes with an edit of any file it imports from."""
    from milpgrasp import _jit_cache

    files = sorted((ROOT / "milpgrasp").rglob("*.py"))
    assert len(files) > 100
    for path in files:
        assert _jit_cache._imported_sources(str(path)) == _relative_imports_by_ast(str(path)), path
    kernels = _jit_cache._imported_sources(str(ROOT / "milpgrasp" / "oracle" / "_cell_kernels.py"))
    assert str(ROOT / "milpgrasp" / "oracle" / "_cell_lp_kernels.py") in kernels
