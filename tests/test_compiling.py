"""The kernels' warm-up: a compilation is told on stderr with its time, a load from numba's
cache is quiet, and `compile_for` compiles without running."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np

from torobo.compiling import announced, compile_for

KERNEL = """
from numba import njit

from torobo.compiling import announced


@njit(cache=True)
def twice(x):
    return 2.0 * x


with announced("the test kernel"):
    twice(1.0)
"""


def test_a_compilation_is_told_and_a_cache_load_is_quiet(tmp_path):
    """The first process compiles and says so with its time; the next loads the kernel from
    the cache and says nothing."""
    (tmp_path / "kernel.py").write_text(KERNEL)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    run = lambda: subprocess.run(  # noqa: E731
        [sys.executable, "kernel.py"], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    first, second = run(), run()
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    assert first.stderr.startswith("compiling the test kernel ... ")
    assert first.stderr.endswith(" s (once; cached after)\n")
    assert second.stderr == ""


def test_an_inner_block_counts_toward_the_outer_one(capsys):
    """One line for a group, however its parts nest their own blocks."""
    inner = numba.njit(lambda x: x + 1.0)
    outer = numba.njit(lambda x: x - 1.0)
    with announced("the outer group"):
        with announced("the inner part"):
            inner(1.0)
        outer(1.0)
    err = capsys.readouterr().err
    assert err.startswith("compiling the outer group ... ")
    assert err.count("\n") == 1
    with announced("the outer group"):  # compiled: nothing to tell
        outer(2.0)
    assert capsys.readouterr().err == ""


def test_compile_for_compiles_without_running():
    """The kernel gets the signature a call would give it; the arrays stay as they were."""

    @numba.njit
    def fill(out, value):
        out[:] = value

    out = np.zeros(3, dtype=np.float32)
    compile_for(fill, out, 1.0)
    assert fill.signatures == [(numba.typeof(out), numba.float64)]
    assert np.all(out == 0.0)

