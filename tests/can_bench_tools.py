"""Test tools for the CAN backend: a config on private buses, a bus sniffer, and a bus wrapper
that injects faults into the frames an endpoint sends.

Host and virtual device talk over python-can's virtual bus in one process (python-canopen's
way of testing a client against a simulated node). Each test gets its own channel names so
that buses of one test never see frames of another.
"""

from __future__ import annotations

import itertools
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import yaml

from torobo.config import RobotConfig, load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.hal.can.codec import Codec
from torobo.hal.can.messages import CommandSet, Frame, Status
from torobo.hal.can.transport import BusSpec, bus_specs, open_bus
from torobo.hal.robot import Command

CAN_ROBOT = ROBOTS_DIR / "torobo_can.yaml"


def can_robot_yaml() -> dict:
    """The bundled CAN robot YAML as a dict."""
    return yaml.safe_load(CAN_ROBOT.read_text())


def private_config(tmp_path: Path, *, device: str = "external", **can_options) -> RobotConfig:
    """The bundled CAN robot on channels no other test uses, with `backend.can` options
    overridden (e.g. lockstep_timeout=0.2)."""
    raw = can_robot_yaml()
    can_section = raw["backend"]["can"]
    tag = uuid.uuid4().hex[:8]
    for bus in can_section["buses"]:
        bus["channel"] = f"{bus['channel']}_{tag}"
    can_section["device"] = device
    can_section.update(can_options)
    (tmp_path / "torobo.xml").write_text((ROBOTS_DIR / "torobo.xml").read_text())
    path = tmp_path / f"can_{tag}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot_config(path)


def gains(config: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """PD gains (kp [N m/rad], kd [N m s/rad]) of every joint, config order."""
    return (
        np.array([j.pid.kp for j in config.joints.values()]),
        np.array([j.pid.kd for j in config.joints.values()]),
    )


def reference_motion(config: RobotConfig, t: float) -> np.ndarray:
    """The test trajectory [rad] at time t [s]: home, with the planner joints swinging
    0.3 rad at 0.5 Hz and the other arm joints 0.1 rad at 0.8 Hz."""
    target = config.joint_array("home").copy()
    planner = config.planner_indices
    target[planner] += 0.3 * np.sin(2 * np.pi * 0.5 * t)
    arms = [i for i, n in enumerate(config.joint_names) if "arm" in n and i not in planner]
    target[arms] += 0.1 * np.sin(2 * np.pi * 0.8 * t)
    return target


def pd_tick(robot, config: RobotConfig, kp: np.ndarray, kd: np.ndarray):
    """One control tick of the test's PD tracking `reference_motion`: read, command torque.
    Returns the state that was read."""
    s = robot.read()
    robot.write(
        Command.torque(kp * (reference_motion(config, s.time) - s.position) - kd * s.velocity)
    )
    return s


def run_pd(robot, config: RobotConfig, ticks: int, stop_on_fault: bool = True) -> np.ndarray:
    """Run the PD loop for `ticks`; the positions read [rad], shape (ticks, joints)."""
    kp, kd = gains(config)
    out = []
    for _ in range(ticks):
        out.append(pd_tick(robot, config, kp, kd).position)
        if stop_on_fault and robot.fault is not None:
            break
    return np.array(out)


# -- sniffer -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sniffed:
    """One frame seen on a bus: which bus, the raw message, and what it decodes to."""

    bus: int
    msg: can.Message
    frame: Frame | None


class BusSniffer:
    """A passive listener on every bus of a config (virtual interface): it keeps every frame
    sent on the buses while it is open; `frames()` returns them in order per bus."""

    def __init__(self, config: RobotConfig) -> None:
        self._codec = Codec()
        self._specs = bus_specs(config.backend.can)
        self._buses = [open_bus(s) for s in self._specs]
        self._seen: list[Sniffed] = []

    def frames(self, settle: float = 0.05) -> list[Sniffed]:
        """Every frame so far (bus by bus, each in the order sent), once each bus has been
        quiet for `settle` s (at most 1 s of waiting per bus): a frame the robot has already
        received may not have reached this listener yet (python-can's virtual bus hands a
        sent frame to its receivers one after another; CI once read 602 of 603 statuses)."""
        for b, bus in enumerate(self._buses):
            end = time.monotonic() + 1.0
            while (msg := bus.recv(settle if time.monotonic() < end else 0.0)) is not None:
                frame = None if msg.is_error_frame else self._codec.decode(msg)
                self._seen.append(Sniffed(b, msg, frame))
        return list(self._seen)

    def close(self) -> None:
        for bus in self._buses:
            bus.shutdown()


# -- fault injection ----------------------------------------------------------------------
Injector = Callable[[BusSpec, can.Message], list[can.Message]]
"""What becomes of one frame an endpoint sends on a bus: the frames that go out instead
([] drops it, [m, m] duplicates it, a changed copy corrupts it); may raise to refuse it."""


class FaultyBus(can.BusABC):
    """A python-can bus whose sent frames pass through an injector first."""

    def __init__(self, inner: can.BusABC, spec: BusSpec, injector: Injector) -> None:
        self._inner, self._spec, self._injector = inner, spec, injector
        super().__init__(channel=spec.channel)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        for out in self._injector(self._spec, msg):
            self._inner.send(out, timeout)

    def _recv_internal(self, timeout: float | None):
        return self._inner.recv(timeout), False

    def shutdown(self) -> None:
        self._inner.shutdown()
        super().shutdown()


def faulty(injector: Injector) -> Callable[[BusSpec], can.BusABC]:
    """An `open_bus` for CanRobot / VirtualTorobo whose buses inject faults on send."""
    return lambda spec: FaultyBus(open_bus(spec), spec, injector)


class StatusFaults:
    """Injects faults into the STATUS frames a device sends, chosen by (node, nth status of
    that node since `arm()`): drop, duplicate, delay (held back and sent after the next
    status of that node), corrupt (the status changed by a function, then encoded), garble
    (the frame's bytes changed in place by a function)."""

    def __init__(self) -> None:
        self._codec = Codec()
        self.drop: set[tuple[int, int]] = set()
        self.duplicate: set[tuple[int, int]] = set()
        self.delay: set[tuple[int, int]] = set()
        self.corrupt: dict[tuple[int, int], Callable[[Status], Status]] = {}
        self.garble: dict[tuple[int, int], Callable[[bytearray], None]] = {}
        self._count: dict[int, itertools.count] = {}
        self._held: dict[int, can.Message] = {}
        self._armed = False

    def arm(self) -> None:
        """Start counting statuses (after connect and activate)."""
        self._count = {}
        self._armed = True

    def __call__(self, spec: BusSpec, msg: can.Message) -> list[can.Message]:
        frame = self._codec.decode(msg)
        if not self._armed or not isinstance(frame, Status):
            return [msg]
        n = next(self._count.setdefault(frame.node, itertools.count()))
        key = (frame.node, n)
        out = [msg]
        if key in self.corrupt:
            out = [self._codec.encode(self.corrupt[key](frame))]
        if key in self.garble:
            data = bytearray(msg.data)
            self.garble[key](data)
            out = [
                can.Message(
                    arbitration_id=msg.arbitration_id, data=data, is_fd=True, is_extended_id=False
                )
            ]
        if key in self.drop:
            out = []
        if key in self.duplicate:
            out = [msg, msg]
        if frame.node in self._held:
            out.append(self._held.pop(frame.node))
        if key in self.delay:
            self._held[frame.node] = msg
            out = []
        return out


def command_values(sniffed: list[Sniffed], config: RobotConfig) -> dict[str, list[tuple]]:
    """Every command value seen on the buses per joint: (mode, value) in order."""
    out: dict[str, list[tuple]] = {j: [] for j in config.joint_names}
    for s in sniffed:
        if isinstance(s.frame, CommandSet):
            joints = config.backend.can.buses[s.bus].joints
            for j, v in zip(joints, s.frame.values, strict=True):
                out[j].append((s.frame.mode, v))
    return out


class CommandFaults:
    """Injects faults into the command frames a host sends, chosen by (bus, nth command
    frame on that bus since `arm()`): drop, corrupt (the command set changed by a function),
    or, from command frame `refuse_from` on, refuse every frame as a bus that is off does."""

    def __init__(self) -> None:
        self._codec = Codec()
        self.drop: set[tuple[int, int]] = set()
        self.corrupt: dict[tuple[int, int], Callable[[CommandSet], CommandSet]] = {}
        self.refuse_from: int | None = None
        self._count: dict[int, itertools.count] = {}
        self._armed = False
        self._off = False

    def arm(self) -> None:
        """Start counting command frames."""
        self._count = {}
        self._armed = True

    def __call__(self, spec: BusSpec, msg: can.Message) -> list[can.Message]:
        if self._off:
            raise can.CanOperationError("Failed to transmit: [Errno 105] No buffer space available")
        frame = self._codec.decode(msg)
        if not self._armed or not isinstance(frame, CommandSet):
            return [msg]
        n = next(self._count.setdefault(spec.index, itertools.count()))
        if self.refuse_from is not None and n >= self.refuse_from:
            self._off = True  # bus off: from now on no frame goes out
            return self(spec, msg)
        key = (spec.index, n)
        if key in self.drop:
            return []
        if key in self.corrupt:
            return [self._codec.encode(self.corrupt[key](frame))]
        return [msg]
