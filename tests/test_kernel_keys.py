"""Every compiled kernel that compiles in code or constants from another file caches on disk
keyed on those files (resadapt._compiled.keyed_njit): an edit to a callee compiles it anew."""

from __future__ import annotations

import ast
import importlib
import os
import re
import shutil
import subprocess
import sys
import textwrap
import types

import pytest
from numba.core.registry import CPUDispatcher

from resadapt._compiled import PACKAGE, KeyedCache, keyed_njit, sources_checksum

# the modules whose kernels compile in other files' code or constants: each lists them as
# SOURCES and keys every kernel it defines on them
KEYED = ("resadapt.control.qp", "resadapt.learning._kernels", "resadapt.learning._step_kernels",
         "resadapt.learning._split_kernels", "resadapt.robots.biped.sensing",
         "resadapt.robots.biped.dynamics", "resadapt.robots.biped.gait",
         "resadapt.robots.biped.clf_qp", "resadapt.robots.biped.controller",
         "resadapt.robots.biped.robot", "resadapt.experiments.bench.qp")
# the modules whose cache=True kernels compile in only their own file (numba's own time stamp
# check suffices)
SELF_CONTAINED = ("resadapt._compiled", "resadapt.sim.mujoco_c", "resadapt.sim.profile",
                  "resadapt.control.gait", "resadapt.control.bezier",
                  "resadapt.control.adaptive.rff", "resadapt.control.adaptive.rigid_body",
                  "resadapt.learning.accel",
                  "resadapt.experiments.bench.machine")
# keyed elsewhere: the A1's kernels (robots/quadruped/_jit, one fingerprint; its own test) and
# the batched learner, which generates its own module keyed on its sources; the learner
# bench's rate kernels compile in only their own file
OTHERS = ("robots/quadruped/", "learning/_kernels_batched.py", "learning/batched.py",
          "experiments/bench/learner.py")


def _rel(module) -> str:
    return os.path.relpath(module.__file__, PACKAGE).replace(os.sep, "/")


def _imports(module) -> dict:
    """name -> the package module it was imported from (``from resadapt.x import name``)."""
    found = {}
    for node in ast.walk(ast.parse(open(module.__file__).read())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("resadapt"):
            for alias in node.names:
                found[alias.asname or alias.name] = node.module
    return found


def _names(code) -> set:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _compiled_in(func, seen=None) -> tuple[set, set]:
    """(files, package modules) whose code or constants ``func`` reads by global name, through
    the same module's functions it calls (what numba compiles into its machine code)."""
    seen = set() if seen is None else seen
    seen.add(func)
    module = sys.modules[func.__module__]
    imports = _imports(module)
    files, modules = {_rel(module)}, set()
    for name in _names(func.__code__):
        value = func.__globals__.get(name)
        origin = None
        if isinstance(value, types.ModuleType):
            origin = value.__name__
        elif name in imports:
            origin = imports[name]
            if not origin.startswith("resadapt"):
                continue
            mod = importlib.import_module(origin)
            if isinstance(getattr(mod, name, None), types.ModuleType):  # from pkg import module
                origin = f"{origin}.{name}"
        if origin is not None:
            if origin.startswith("resadapt") and origin != module.__name__:
                mod = importlib.import_module(origin)
                files.add(_rel(mod))
                modules.add(mod)
            continue
        inner = getattr(value, "py_func", value)
        if (isinstance(inner, types.FunctionType) and inner.__module__ == module.__name__
                and inner not in seen):
            more_files, more_modules = _compiled_in(inner, seen)
            files |= more_files
            modules |= more_modules
    return files, modules


def _kernels(module) -> list:
    return [v for v in vars(module).values()
            if isinstance(v, CPUDispatcher) and v.py_func.__module__ == module.__name__]


def _factory_kernels():
    from resadapt.learning import _kernels, _split_kernels, _step_kernels
    return [_kernels.window_kernel(4, 4), _step_kernels.update_kernel(2, 2, 2),
            _step_kernels.bound_update_kernel(2, 2, 2),
            _split_kernels.split_kernel(2, 2, (1, 1), (0, 1, 1, 0))]


def _key(module) -> int:
    return sources_checksum(*dict.fromkeys(module.SOURCES))


@pytest.mark.parametrize("name", KEYED)
def test_every_kernel_is_keyed_on_the_files_it_compiles_in(name):
    module = importlib.import_module(name)
    kernels = _kernels(module)
    assert kernels or name.endswith("_split_kernels"), name  # that one's: factories' only
    for kernel in kernels:
        assert isinstance(kernel._cache, KeyedCache), kernel
        assert kernel._cache._key == _key(module), kernel
        files, modules = _compiled_in(kernel.py_func)
        assert files <= set(module.SOURCES), (kernel, files - set(module.SOURCES))
        for other in modules:  # transitively: a keyed callee's own sources are in this key
            assert set(getattr(other, "SOURCES", ())) <= set(module.SOURCES), (kernel, other)


def test_the_factories_kernels_are_keyed_too():
    for kernel in _factory_kernels():
        module = sys.modules[kernel.py_func.__module__]
        assert isinstance(kernel._cache, KeyedCache), kernel
        assert kernel._cache._key == _key(module), kernel
        files, _ = _compiled_in(kernel.py_func)
        assert files <= set(module.SOURCES), (kernel, files - set(module.SOURCES))


@pytest.mark.parametrize("name", SELF_CONTAINED)
def test_a_plainly_cached_kernel_compiles_in_only_its_own_file(name):
    module = importlib.import_module(name)
    kernels = _kernels(module)
    if name == "resadapt.learning.accel":  # compiled on first use, inside a function
        kernels = [module._compiled_difference()]
    assert kernels, name
    for kernel in kernels:
        files, _ = _compiled_in(kernel.py_func)
        assert files == {_rel(module)}, (kernel, files)


def test_every_cached_kernel_file_is_audited():
    """A new ``cache=True`` in the package lands in one of the lists above (or the keyed
    decorator), so its cross-file code cannot go stale unnoticed."""
    listed = {importlib.import_module(n).__file__ for n in KEYED + SELF_CONTAINED}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if re.search(r"cache\s*=\s*True", path.read_text()) and not rel.startswith(OTHERS):
            assert str(path) in listed or rel == "_compiled.py", rel


def test_the_keyed_cache_saves_under_the_index_lock():
    kernel = keyed_njit("learning/_layout.py")(lambda x: x + 1)
    assert isinstance(kernel._cache, KeyedCache)
    assert kernel._cache._key == sources_checksum("learning/_layout.py")
    assert kernel._cache._cache_file.save.locked and kernel._cache._cache_file.load.locked
    with pytest.raises(ValueError, match="source files"):
        keyed_njit()
    with pytest.raises(ValueError, match="always caches"):
        keyed_njit("learning/_layout.py", cache=True)


def test_an_edit_to_a_callee_file_compiles_the_caller_anew(tmp_path):
    """In a copy of the package, a keyed kernel calls a kernel of another file that reads a
    constant of its own: after an edit to that constant (the caller's file untouched) the keyed
    kernel compiles anew and returns the new value, then loads that code again."""
    package = tmp_path / "src" / "resadapt"
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    callee = package / "_probe_callee.py"
    callee.write_text("import numba\n\nSCALE = 2.0\n\n\n@numba.njit(cache=True)\n"
                      "def scaled(x):\n    return SCALE * x\n")
    (package / "_probe_caller.py").write_text(textwrap.dedent("""
        from resadapt._compiled import keyed_njit
        from resadapt._probe_callee import scaled


        @keyed_njit("_probe_caller.py", "_probe_callee.py")
        def keyed(x):
            return scaled(x) + 1.0
        """))
    script = tmp_path / "probe.py"
    script.write_text("from resadapt._probe_caller import keyed\n"
                      "print(keyed(1.0), sum(keyed.stats.cache_hits.values()))\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "src"),
               NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run():
        out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                             text=True, check=True).stdout.split()
        return float(out[0]), int(out[1])

    assert run() == (3.0, 0)  # compiled
    assert run() == (3.0, 1)  # loaded
    callee.write_text(callee.read_text().replace("SCALE = 2.0", "SCALE = 5.0"))
    stat = callee.stat()
    os.utime(callee, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert run() == (6.0, 0)  # the new constant: compiled anew, not the cached old code
    assert run() == (6.0, 1)


@pytest.mark.slow
def test_an_edit_to_the_layout_reaches_the_cached_step_update(tmp_path):
    """The real chain: the residual step's fused update (``_step_kernels``) reads the window
    kernels' constants (``_layout.MAX_ABS``, the sample bound). In a package copy with a warm
    cache, that bound cut to 1e-3 refuses every sample at once (a plain cache=True update kept
    learning with the old bound: measured, docs/results/cachekey.md)."""
    package = tmp_path / "src" / "resadapt"
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    script = tmp_path / "probe.py"
    script.write_text(textwrap.dedent("""
        import numpy as np
        from resadapt.learning.step import ResidualStep
        from resadapt.learning.window import SlidingWindowRidge

        step = ResidualStep(SlidingWindowRidge(2, 2, window=12, ridge=1e-2), 2, 2)
        assert step._fused is not None
        rng = np.random.default_rng(3)
        ydd = None
        for t in range(40):
            a_bar = np.eye(2) + 0.2 * rng.normal(0, 1, (2, 2))
            b_bar = rng.normal(0, 1, 2)
            step.update(ydd, a_bar, b_bar)
            u = rng.normal(0, 2, 2)
            step.hold(u)
            ydd = 1.5 * a_bar @ u + b_bar
        print(step.learned)
        """))
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "src"),
               NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def learned():
        return int(subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                                  text=True, check=True).stdout.split()[-1])

    assert learned() == 39
    layout = package / "learning" / "_layout.py"
    text = layout.read_text()
    assert "MAX_ABS = 1e150\n" in text
    layout.write_text(text.replace("MAX_ABS = 1e150\n", "MAX_ABS = 1e-3\n"))
    stat = layout.stat()
    os.utime(layout, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert learned() == 0
