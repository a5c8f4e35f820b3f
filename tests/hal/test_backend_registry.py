"""The backend registry (`torobo.hal.backends`): one entry per backend, the same backends as
the robot YAML's schema, each entry answering for its own backend, and an unknown type
refused with the known ones named."""

from __future__ import annotations

import typing

import pytest
import yaml

from tests.can_bench_tools import CAN_ROBOT
from tests.mcc_tools import MCC_ROBOT
from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal.backends import BACKENDS, backend_entry, make_device, make_robot, require_backend
from torobo.hal.config import BackendConfig
from torobo.hal.errors import ConfigError, HalError

ROBOTS = {"mujoco": DEFAULT_ROBOT, "can": CAN_ROBOT, "master_controller": MCC_ROBOT}


def test_registry_and_schema_name_the_same_backends():
    """Every name `backend.type` accepts has an entry, every entry a section of that name
    holding its section class, and no more."""
    types = typing.get_args(BackendConfig.model_fields["type"].annotation)
    sections = set(BackendConfig.model_fields) - {"type"}
    assert list(BACKENDS) == list(types)
    assert set(BACKENDS) == sections == set(ROBOTS)
    for name, entry in BACKENDS.items():
        annotation = BackendConfig.model_fields[name].annotation
        assert entry.section in (annotation, *typing.get_args(annotation)), name


@pytest.mark.parametrize("name", list(ROBOTS))
def test_each_bundled_robot_finds_its_entry(name):
    """A bundled robot's type finds its entry, whose section is the YAML's section."""
    config = load_robot_config(ROBOTS[name])
    entry = backend_entry(config)
    assert entry is BACKENDS[name]
    assert isinstance(config.backend.section, entry.section)
    assert config.backend.section is getattr(config.backend, name)


def test_pacing_seed_and_compliance_come_from_the_chosen_section():
    """Each robot's own section answers: lockstep from its own pacing (never another
    backend's), the seed only where the readings are simulated, compliance on the host
    unless the master controllers run it."""
    mujoco, can, mcc = (load_robot_config(ROBOTS[n]) for n in ROBOTS)
    assert (mujoco.backend.lockstep, can.backend.lockstep, mcc.backend.lockstep) == (
        True,
        True,
        True,
    )
    paced = mcc.backend.model_copy(
        update={
            "master_controller": mcc.backend.master_controller.model_copy(
                update={"pacing": "realtime"}
            )
        }
    )
    assert not paced.lockstep  # the master controllers' own pacing, not the CAN section's
    assert (mujoco.backend.seed, can.backend.seed, mcc.backend.seed) == (0, None, None)
    assert not any(c.backend.paces_itself for c in (mujoco, can, mcc))
    assert not any(c.backend.device_compliance for c in (mujoco, can, mcc))


def test_unknown_backend_type_is_refused_naming_the_known_ones(write_config):
    """The YAML's schema refuses a type it does not know, listing the known ones; a config
    whose type bypassed the schema is refused by the registry the same way."""
    raw = yaml.safe_load(DEFAULT_ROBOT.read_text())
    raw["backend"]["type"] = "ethercat"
    with pytest.raises(ConfigError) as info:
        load_robot_config(write_config(raw))
    assert "backend.type: Input should be 'mujoco', 'can' or 'master_controller'" in str(info.value)
    config = load_robot_config(DEFAULT_ROBOT)
    odd = config.model_copy(
        update={"backend": config.backend.model_copy(update={"type": "ethercat"})}
    )
    with pytest.raises(HalError) as info:
        make_robot(odd)
    assert str(info.value) == (
        f"{DEFAULT_ROBOT}: backend.type: unknown backend `ethercat`; the known ones are "
        "mujoco, can, master_controller"
    )


def test_a_backend_without_a_virtual_device_says_which_have_one():
    """MuJoCo is its own simulation: asking it for a virtual device names the backends
    that have one."""
    with pytest.raises(HalError, match=r"has no virtual device \(these have: can, master_"):
        make_device(load_robot_config(DEFAULT_ROBOT))


def test_a_tool_of_one_backend_refuses_another():
    """`require_backend` names what the tool needs and what the config is."""
    with pytest.raises(ConfigError) as info:
        require_backend(load_robot_config(DEFAULT_ROBOT), "can", "the can benchmark")
    assert str(info.value) == (
        f"{DEFAULT_ROBOT}: backend.type: the can benchmark needs a `can` robot (this one is "
        "`mujoco`)"
    )
