"""The backends by name: the one registry, and the one place that knows every backend (the
backends do not know each other). A robot YAML's `backend.type` names an entry of `BACKENDS`,
which owns all that differs between backends:

- its section of the robot YAML (`backend.<name>`, a `BackendSection` in `torobo.hal.config`):
  the parsing and validation, and its answers on pacing, the noise seed and the compliance
  side;
- its arrangement checked against the robot (`torobo.config` runs it when it loads a YAML);
- making its robot, and its virtual device with the MuJoCo simulation behind it;
- what `torobo check` says of it, and whether it simulates the person's body.

A new backend is its folder (its robot, its virtual device), its section in
`torobo.hal.config`, and one entry here. A backend's modules load only when it is used.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

from torobo.hal.config import (
    BackendSection,
    CanBackend,
    HalConfig,
    MasterControllerBackend,
    MujocoBackend,
)
from torobo.hal.errors import ConfigError, HalError
from torobo.hal.robot import Robot

if TYPE_CHECKING:
    from torobo.hal.can import VirtualTorobo
    from torobo.hal.master_controller import ForceFollowing, VirtualMasterControllers
    from torobo.hal.simulated_device import SimulatedDevice


class VirtualDevice(NamedTuple):
    """A backend's simulated device (the MuJoCo simulation behind the backend's wire), for a
    host in this process or, served by `torobo device`, in another.

    make: `(config, **options)`: the device, not yet started.
    check_remote: refuses (ConfigError) a config whose device a host in another process
        cannot reach.
    banner: `(config, device)`: what a started device serves, in a line.
    runs_law: the device can run the stack's compliance law itself (`make` takes it as
        `follower`; `torobo.build` builds it, the HAL cannot).
    """

    make: Callable[..., SimulatedDevice]
    check_remote: Callable[[HalConfig], None]
    banner: Callable[[HalConfig, Any], str]
    runs_law: bool = False


class Backend(NamedTuple):
    """One backend: its section of the robot YAML, its arrangement check, how its robot (and
    its virtual device) is made, and what is said of it.

    section: its section's class (the field `backend.<name>`).
    make_robot: the robot of a config, not yet connected.
    summary: what `torobo check` prints after the backend's name.
    check: its arrangement against the robot; raises ValueError naming the key.
    device: its virtual device, None when it has none.
    simulates_person: its robot is the simulation with the person's body (hands, impedance,
        effort), which the simulated experimenter drives.
    """

    section: type[BackendSection]
    make_robot: Callable[[HalConfig], Robot]
    summary: Callable[[HalConfig], str]
    check: Callable[[HalConfig], None] = lambda config: None
    device: VirtualDevice | None = None
    simulates_person: bool = False


def backend_entry(config: HalConfig) -> Backend:
    """The registry's entry of `config.backend.type`.

    Raises:
        HalError: a type no backend is registered for, listing the known ones.
    """
    entry = BACKENDS.get(config.backend.type)
    if entry is None:
        raise HalError(
            f"{config.path or 'robot config'}: backend.type: unknown backend "
            f"`{config.backend.type}`; the known ones are {', '.join(BACKENDS)}"
        )
    return entry


def require_backend(config: HalConfig, name: str, what: str) -> None:
    """Refuse a robot of another backend than `name` for `what` (a tool of that backend).

    Raises:
        ConfigError: naming the backend `what` needs and the one the config has.
    """
    if config.backend.type != name:
        raise ConfigError(
            f"{config.path or 'robot config'}: backend.type: {what} needs a `{name}` robot "
            f"(this one is `{config.backend.type}`)"
        )


def make_robot(config: HalConfig) -> Robot:
    """The robot of `config.backend.type`, not yet connected (call `connect()`).

    Raises:
        HalError: an unknown backend, or one that cannot be built in this process.
    """
    return backend_entry(config).make_robot(config)


def make_device(config: HalConfig, **options: Any) -> SimulatedDevice:
    """The virtual device of `config`'s backend, not yet started; `options` go to it.

    Raises:
        HalError: the backend has no virtual device.
    """
    device = backend_entry(config).device
    if device is None:
        with_one = ", ".join(n for n, b in BACKENDS.items() if b.device is not None)
        raise HalError(
            f"{config.path or 'robot config'}: backend.type: the `{config.backend.type}` "
            f"backend has no virtual device (these have: {with_one})"
        )
    return device.make(config, **options)


def make_virtual_torobo(config: HalConfig, **options: Any) -> VirtualTorobo:
    """The virtual Torobo on the buses of a CAN config, simulated by the MuJoCo backend in
    lockstep (the device paces the simulation itself). `options` go to `VirtualTorobo`
    (`open_bus`, `codec`)."""
    from torobo.hal.can import VirtualTorobo
    from torobo.hal.mujoco import MujocoRobot

    return VirtualTorobo(config, lambda: MujocoRobot(simulation_config(config)), **options)


def make_virtual_master_controllers(
    config: HalConfig, follower: Callable[[], ForceFollowing] | None = None, **options: Any
) -> VirtualMasterControllers:
    """The virtual master controllers of a master-controller config, simulated by the MuJoCo
    backend in lockstep at `device_rate_hz`. `follower` makes the external-force-following
    law (`torobo.build.build_virtual_master_controllers` gives the stack's; None: that mode
    holds). `options` go to `VirtualMasterControllers` (`wrap_link`)."""
    from torobo.hal.master_controller import VirtualMasterControllers
    from torobo.hal.mujoco import MujocoRobot

    rate = config.backend.section_as(MasterControllerBackend).device_rate_hz
    control = config.control.model_copy(update={"rate_hz": rate, "planner_rate_hz": rate})
    simulation = simulation_config(config).model_copy(update={"control": control})
    return VirtualMasterControllers(config, lambda: MujocoRobot(simulation), follower, **options)


_Config = TypeVar("_Config", bound=HalConfig)


def simulation_config(config: _Config) -> _Config:
    """`config` (of its class: the HAL's or the stack's) as a MuJoCo robot in lockstep: the
    simulation behind a virtual device."""
    backend = config.backend
    mujoco = backend.mujoco.model_copy(update={"pacing": "lockstep"})
    return config.model_copy(
        update={"backend": backend.model_copy(update={"type": "mujoco", "mujoco": mujoco})}
    )


def _mujoco_robot(config: HalConfig) -> Robot:
    from torobo.hal.mujoco import MujocoRobot  # deferred: only the chosen backend loads

    return MujocoRobot(config)


def _can_robot(config: HalConfig) -> Robot:
    from torobo.hal.can import CanRobot

    device = (
        make_virtual_torobo(config)
        if config.backend.section_as(CanBackend).device == "virtual"
        else None
    )
    return CanRobot(config, device=device)


def _can_check(config: HalConfig) -> None:
    from torobo.hal.can.arrangement import check_arrangement  # cantools for CAN only

    check_arrangement(config)


def _can_summary(config: HalConfig) -> str:
    """Interface, pacing and every bus with its worst-case load (docs/can.md)."""
    from torobo.hal.can.arrangement import bus_loads

    can = config.backend.section_as(CanBackend)
    lines = [f" ({can.interface}, {can.pacing}, device {can.device})"]
    for i, (bus, load) in enumerate(zip(can.buses, bus_loads(config), strict=True)):
        lines.append(
            f"\n  bus {i} {bus.channel}: {len(bus.joints)} joints, {load.frames_per_s:.0f} "
            f"frames/s, worst-case load {100 * load.load:.1f}% at {can.bitrate}/"
            f"{can.data_bitrate} bit/s"
        )
    return "".join(lines)


def _can_remote(config: HalConfig) -> None:
    if config.backend.section_as(CanBackend).interface == "virtual":
        raise ConfigError(
            f"{config.path}: backend.can.interface: a `virtual` bus lives inside one process; "
            "use `udp_loopback` (or socketcan) to reach the device from another process, or "
            "`device: virtual` to run it inside the host"
        )


def _can_banner(config: HalConfig, device: VirtualTorobo) -> str:
    can = config.backend.section_as(CanBackend)
    buses = ", ".join(
        f"{b.channel}" + (f":{can.udp_port + i}" if can.interface == "udp_multicast" else "")
        for i, b in enumerate(can.buses)
    )
    return (
        f"virtual Torobo: {len(config.joints)} joint controllers on {can.interface} "
        f"{buses}, {can.pacing}, watchdog {1e3 * can.watchdog_timeout:g} ms; Ctrl-C to stop"
    )


def _mcc_robot(config: HalConfig) -> Robot:
    from torobo.hal.master_controller import MasterControllerRobot

    virtual = config.backend.section_as(MasterControllerBackend).device == "virtual"
    if virtual and config.backend.device_compliance:
        raise HalError(
            f"{config.path or 'robot config'}: backend.master_controller: device-side "
            "compliance needs the virtual controllers' law, which the HAL does not build: "
            "run them in another process (`torobo device`, device: external) or build them "
            "with torobo.build.build_virtual_master_controllers"
        )
    return MasterControllerRobot(
        config, device=make_virtual_master_controllers(config) if virtual else None
    )


def _mcc_check(config: HalConfig) -> None:
    config.backend.section_as(MasterControllerBackend).check(
        config.joint_names, config.control.rate_hz
    )


def _mcc_summary(config: HalConfig) -> str:
    """Transport, compliance and every controller, then what is still unverified
    (docs/hardware.md)."""
    from torobo.hal.master_controller.protocol import UNVERIFIED
    from torobo.hal.master_controller.transport import link_specs

    mc = config.backend.section_as(MasterControllerBackend)
    lines = [f" ({mc.transport}, compliance {mc.compliance}, {mc.pacing}, device {mc.device})"]
    for spec, c in zip(link_specs(mc), mc.controllers, strict=True):
        lines.append(f"\n  controller {spec}: {len(c.joints)} joints")
    lines.append("\n  unverified (check with `torobo probe`, docs/hardware.md):")
    lines += [f"\n    {name}: {value}" for name, value in UNVERIFIED.items()]
    return "".join(lines)


def _mcc_remote(config: HalConfig) -> None:
    if config.backend.section_as(MasterControllerBackend).device == "virtual":
        raise ConfigError(
            f"{config.path}: backend.master_controller.device: `virtual` starts the "
            "controllers inside the host; for a host in another process set `external`"
        )


def _mcc_banner(config: HalConfig, device: VirtualMasterControllers) -> str:
    mc = config.backend.section_as(MasterControllerBackend)
    links = "; ".join(str(link.spec) for link in device.links)
    return (
        f"virtual master controllers: {links}; {mc.pacing}, {mc.device_rate_hz:g} Hz, "
        f"watchdog {1e3 * mc.watchdog_timeout:g} ms; Ctrl-C to stop"
    )


BACKENDS: dict[str, Backend] = {
    "mujoco": Backend(
        MujocoBackend,
        _mujoco_robot,
        lambda config: f" ({config.backend.mujoco.pacing})",
        simulates_person=True,
    ),
    "can": Backend(
        CanBackend,
        _can_robot,
        _can_summary,
        _can_check,
        VirtualDevice(make_virtual_torobo, _can_remote, _can_banner),
    ),
    "master_controller": Backend(
        MasterControllerBackend,
        _mcc_robot,
        _mcc_summary,
        _mcc_check,
        VirtualDevice(make_virtual_master_controllers, _mcc_remote, _mcc_banner, runs_law=True),
    ),
}
