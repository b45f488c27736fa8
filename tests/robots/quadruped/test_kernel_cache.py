"""The A1's kernels cache on disk keyed on the sources they compile in (robots/quadruped/_jit)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from resadapt._compiled import PACKAGE, KeyedCache
from resadapt.robots.quadruped import _jit, controller, estimator, kinematics, stance_qp


def test_every_a1_kernel_is_keyed_on_the_fingerprint():
    for kernel in (controller.whole_step_at, controller.rest_step_at, controller.plan_step_at,
                   controller.solve_and_drive_at, estimator.exact_state,
                   kinematics.legs_fk_jac, stance_qp.fill_and_solve_at):
        assert isinstance(kernel._cache, KeyedCache), kernel
        assert kernel._cache._key == _jit.FINGERPRINT
    # the files the kernels compile in from elsewhere are in it
    assert _jit.FINGERPRINT == _jit.sources_checksum(*_jit.SOURCES)
    for source in ("robots/quadruped/kinematics.py", "robots/quadruped/estimator.py",
                   "robots/quadruped/swing.py", "control/qp.py", "learning/_step_kernels.py",
                   "learning/_split_kernels.py", "learning/_kernels.py"):
        assert source in _jit.SOURCES


def test_another_key_compiles_anew_and_the_same_key_loads(tmp_path):
    """Two processes with one key: the second loads the first's machine code; a process with
    another key (an edited source) compiles its own, and each key then loads its own."""
    (tmp_path / "keyed.py").write_text(textwrap.dedent("""
        import sys
        from resadapt.robots.quadruped._jit import kernel

        def twice(x):
            return 2 * x

        f = kernel(twice, int(sys.argv[1]))
        f(3.0)
        print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
        """))
    env = dict(os.environ, PYTHONPATH=f"{PACKAGE.parent}{os.pathsep}{tmp_path}",
               NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run(key):
        return subprocess.run([sys.executable, str(tmp_path / "keyed.py"), str(key)], env=env,
                              capture_output=True, text=True, check=True).stdout.split()

    assert run(1) == ["0", "1"]  # compiled and saved
    assert run(1) == ["1", "0"]  # loaded
    assert run(2) == ["0", "1"]  # another key: compiled, not the first key's code
    assert run(2) == ["1", "0"] and run(1) == ["1", "0"]
