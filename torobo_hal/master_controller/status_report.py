"""What a virtual joint reports in a status packet: its drive state, the law's last torque
and target, the measurement (effort less the offset taken), and its general registers."""

from __future__ import annotations

import numpy as np

from torobo.hal.master_controller.joint_drives import MODE_CODE, JointDrives
from torobo.hal.master_controller.messages import JointStatus
from torobo.hal.master_controller.protocol import PARAMETERS as _P
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.robot import JointState

TEMPERATURE = 30.0  # degC: the virtual motors stay at room temperature
_SERVO = UNVERIFIED.system_modes


def joint_statuses(
    d: JointDrives,
    slots: np.ndarray,
    reading: JointState,
    acceleration: np.ndarray,
    current: np.ndarray,
    com_status: int,
) -> tuple[JointStatus, ...]:
    """The statuses of the joints `slots` (config-order indices, in packet order) from the
    drives `d`, the simulation's `reading`, the joints' acceleration [rad/s^2] and motor
    current [A], and the controller's communication status."""
    joints = []
    for j in slots:
        traj = d.trajectory[j]
        quantities = {
            _P["gravity_effort"]: d.dynamics[0, j],
            _P["reference_dynamics_effort"]: d.dynamics[1, j],
            _P["dynamics_effort"]: d.dynamics[2, j],
            _P["external_effort"]: d.excess[j],
        }
        general = [d.params.register(j, k, quantities) for k in range(4)]
        joints.append(
            JointStatus(
                slave_type=1,
                com_status=com_status,
                system_mode=_SERVO["servo_on" if d.servo[j] else "servo_off"],
                control_mode=MODE_CODE[d.mode[j]],
                error_bits=int(d.errors[j]),
                trajectory_status=traj.status,
                via_points_remaining=traj.remaining,
                ref_current=float(d.ref[0, j]),
                ref_position=float(d.target[j]),
                ref_velocity=float(d.ref[2, j]),
                ref_acceleration=float(d.ref[3, j]),
                ref_effort=float(d.torque[j]),
                current=float(current[j]),
                position=float(reading.position[j]),
                velocity=float(reading.velocity[j]),
                out_velocity=float(reading.velocity[j]),
                acceleration=float(acceleration[j]),
                out_acceleration=float(acceleration[j]),
                effort=float(reading.torque[j] - d.offset[j]),
                temperature=TEMPERATURE,
                general_0=general[0],
                general_1=general[1],
                general_2=general[2],
                general_3=general[3],
            )
        )
    return tuple(joints)
