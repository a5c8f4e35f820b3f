"""The kernels' warm-up: a compilation is told on stderr with its time, a load from numba's
cache is quiet, `compile_for` compiles without running, and after the parts are built the
loop of `torobo run --planner pvrnn`, of a session (`torobo demo`, `torobo experiment`) and
over the master controllers compiles and loads no kernel once the robot is activated:
everything it calls was compiled before."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from torobo.compiling import announced, compile_for

ROOT = Path(__file__).resolve().parents[1]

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


LOOPS = """
import json
import sys
from pathlib import Path

from numba.core.dispatcher import Dispatcher

from torobo.hal.robot import Robot


def loaded():
    out = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("torobo"):
            for value in list(vars(module).values()):
                if isinstance(value, Dispatcher):
                    f = value.py_func
                    out[f"{f.__module__}.{f.__qualname__}"] = len(value.overloads)
    return out


before, added = {}, {}
activate = Robot.activate


def activated(self):
    before.clear()
    before.update(loaded())
    activate(self)


Robot.activate = activated


def check(what):
    new = {k: n - before.get(k, 0) for k, n in loaded().items() if n > before.get(k, 0)}
    added[what] = new


case, out = sys.argv[1], Path(sys.argv[2])
if case == "torobo run":
    from torobo.tools.cli.main import main

    command = ["run", "--planner", "pvrnn", "--duration", "0.3", "--quiet", "--out", str(out)]
    assert main(command) == 0
    check(case)
elif case == "session":
    from torobo.configs import DEFAULT_MODEL
    from torobo.tools.interaction.schedule import Schedule
    from torobo.tools.interaction.session import SessionSettings, run_session

    schedule = Schedule(first=2, every=12, duration=10, steps=12)
    run_session(SessionSettings(model=str(DEFAULT_MODEL), schedule=schedule), out)
    check(case)
else:
    sys.path.insert(0, sys.argv[3])
    from tests.mcc_tools import mcc_config
    from torobo.build import build_loop, build_virtual_master_controllers
    from torobo.controllers.planners.hold import HoldPlanner
    from torobo.hal.master_controller import MasterControllerRobot

    for compliance in ("host", "device"):
        folder = out / compliance
        folder.mkdir(parents=True)
        controller = {"command": "position"} if compliance == "device" else {}
        config = mcc_config(folder, compliance=compliance, controller=controller)
        robot = MasterControllerRobot(config, device=build_virtual_master_controllers(config))
        robot.connect()
        result = build_loop(config, robot, HoldPlanner()).run(0.3)
        robot.close()
        assert result.status == "completed", result.reason
        check(f"{case}, {compliance} compliance")
print(json.dumps(added))
"""


@pytest.mark.parametrize("case", ["torobo run", "session", "master controllers"])
def test_a_loop_compiles_nothing_once_the_robot_is_activated(tmp_path, case):
    """In a new process (nothing compiled or loaded yet), the kernels each part compiles (or
    loads from the cache) where it is built are all the loop calls: from the robot's
    activation to the end of the run no kernel gets a new variant, in `torobo run --planner
    pvrnn` (MuJoCo), in a session with an attempt (`torobo demo`, `torobo experiment`) and
    over the (virtual) master controllers with the compliance on either side."""
    script = tmp_path / "loops.py"
    script.write_text(textwrap.dedent(LOOPS))
    done = subprocess.run(
        [sys.executable, str(script), case, str(tmp_path / "out"), str(ROOT)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    added = json.loads(done.stdout.strip().splitlines()[-1])
    assert added
    assert not any(added.values()), added
