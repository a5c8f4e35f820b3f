# Torobo upper body through its three master controllers (left arm, right arm, torso with
# head), as a stock Torobo is driven; answered here by the virtual master controllers
# (`torobo device` on this file: MuJoCo behind loopback UDP). Everything but `backend` is
# torobo.yaml (a test holds them equal); protocol and bring-up: docs/master-controller.md,
# docs/hardware.md. Units: SI and radians. Reference of every key: docs/robot-yaml.md.
name: torobo
model: torobo.xml               # MJCF beside this file: the one model for MuJoCo and Pinocchio

backend:
  type: master_controller
  master_controller:
    transport: udp              # udp or tcp (Ethernet), serial (USB at baud_rate)
    compliance: host            # host: our law and PID, a current reference per tick;
                                # device: the controllers' external force following
    device: external            # the controllers: the robot, or `torobo device` in another process
    pacing: lockstep            # the virtual controllers run their physics to each packet's stamp
    device_rate_hz: 1000.0      # the virtual controllers' own control rate
    torque_constant: 1.0        # N m per A at the joint (the virtual controllers'; see docs/hardware.md)
    controllers:                # the vendor's ports; a real robot's addresses are yours to set
      - name: left_arm
        address: 127.0.0.1
        port: 50000
        device: /tmp/torobo-mcc-left_arm
        joints: [left_arm/joint_1, left_arm/joint_2, left_arm/joint_3, left_arm/joint_4, left_arm/joint_5, left_arm/joint_6, left_arm/joint_7]
      - name: right_arm
        address: 127.0.0.1
        port: 50010
        device: /tmp/torobo-mcc-right_arm
        joints: [right_arm/joint_1, right_arm/joint_2, right_arm/joint_3, right_arm/joint_4, right_arm/joint_5, right_arm/joint_6, right_arm/joint_7]
      - name: torso_head
        address: 127.0.0.1
        port: 50020
        device: /tmp/torobo-mcc-torso_head
        joints: [torso/joint_1, torso/joint_2, torso/joint_3, head/joint_1, head/joint_2, head/joint_3]
    status_timeout: 0.005       # s, realtime: a status later than this after its command
    lockstep_timeout: 1.0       # s of wall clock, lockstep: wait for the tick's statuses
    max_missed_status: 2        # ticks in a row a controller's status may be missing
    confirm_timeout: 0.1        # s: resend an unconfirmed command (the vendor's client: 100 counts)
    max_resends: 5              # the vendor's client: 5
    watchdog_timeout: 0.05      # s without a fresh reference -> the virtual joint holds (latched)
  mujoco:
    seed: 0                     # the virtual controllers' simulated sensor noise

control:
  rate_hz: 1000.0               # control tick (1 ms, one physics step)
  planner_rate_hz: 10.0         # one planner step per 100 ticks (paper: 20-step cycle in 2 s)

# The paper's planner joints: shoulder pitch and elbow of both arms.
planner_joints: [left_arm/joint_1, left_arm/joint_4, right_arm/joint_1, right_arm/joint_4]

# Position limits are the model's ranges, torque limits its actuators' (Torobo facts).
# Velocity limits and PID gains are ours: PD with damping ratio about 0.9 for each joint's
# inertia at home (arms: natural frequency about 25 rad/s; step overshoot 2-5%).
joints:
  torso/joint_1:     {home: 0.0,  position_limits: [-0.959931, 0.610865],  velocity_limit: 1.0, torque_limit: 400, pid: {kp: 3000, kd: 400, ki: 0.0, i_limit: 0.0}}
  torso/joint_2:     {home: 0.0,  position_limits: [-0.523599, 2.18166],   velocity_limit: 1.0, torque_limit: 250, pid: {kp: 2000, kd: 200, ki: 0.0, i_limit: 0.0}}
  torso/joint_3:     {home: 0.0,  position_limits: [-2.0944, 2.0944],      velocity_limit: 1.0, torque_limit: 300, pid: {kp: 1000, kd: 100, ki: 0.0, i_limit: 0.0}}
  head/joint_1:      {home: 0.0,  position_limits: [-2.96706, 2.96706],    velocity_limit: 2.0, torque_limit: 6,   pid: {kp: 30,   kd: 3.5, ki: 0.0, i_limit: 0.0}}
  head/joint_2:      {home: 0.0,  position_limits: [-0.872665, 1.0472],    velocity_limit: 2.0, torque_limit: 6,   pid: {kp: 30,   kd: 3.5, ki: 0.0, i_limit: 0.0}}
  head/joint_3:      {home: 0.0,  position_limits: [-0.872665, 0.872665],  velocity_limit: 2.0, torque_limit: 6,   pid: {kp: 30,   kd: 3.5, ki: 0.0, i_limit: 0.0}}
  left_arm/joint_1:  {home: 0.3,  position_limits: [-1.22173, 4.18879],    velocity_limit: 2.5, torque_limit: 135, pid: {kp: 1000, kd: 70,  ki: 0.0, i_limit: 0.0}}
  left_arm/joint_2:  {home: -0.3, position_limits: [-1.91986, 0.0],        velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 700,  kd: 50,  ki: 0.0, i_limit: 0.0}}
  left_arm/joint_3:  {home: 0.0,  position_limits: [-2.0944, 2.0944],      velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 300,  kd: 22,  ki: 0.0, i_limit: 0.0}}
  left_arm/joint_4:  {home: 1.2,  position_limits: [-0.0872665, 2.35619],  velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 350,  kd: 24,  ki: 0.0, i_limit: 0.0}}
  left_arm/joint_5:  {home: 0.0,  position_limits: [-1.5708, 1.5708],      velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}
  left_arm/joint_6:  {home: 0.0,  position_limits: [-1.5708, 1.5708],      velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}
  left_arm/joint_7:  {home: 0.0,  position_limits: [-0.349066, 1.5708],    velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}
  right_arm/joint_1: {home: 0.3,  position_limits: [-1.22173, 4.18879],    velocity_limit: 2.5, torque_limit: 135, pid: {kp: 1000, kd: 70,  ki: 0.0, i_limit: 0.0}}
  right_arm/joint_2: {home: -0.3, position_limits: [-1.91986, 0.0],        velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 700,  kd: 50,  ki: 0.0, i_limit: 0.0}}
  right_arm/joint_3: {home: 0.0,  position_limits: [-2.0944, 2.0944],      velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 300,  kd: 22,  ki: 0.0, i_limit: 0.0}}
  right_arm/joint_4: {home: 1.2,  position_limits: [-0.0872665, 2.35619],  velocity_limit: 2.5, torque_limit: 75,  pid: {kp: 350,  kd: 24,  ki: 0.0, i_limit: 0.0}}
  right_arm/joint_5: {home: 0.0,  position_limits: [-1.5708, 1.5708],      velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}
  right_arm/joint_6: {home: 0.0,  position_limits: [-1.5708, 1.5708],      velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}
  right_arm/joint_7: {home: 0.0,  position_limits: [-0.349066, 1.5708],    velocity_limit: 3.0, torque_limit: 30,  pid: {kp: 80,   kd: 5,   ki: 0.0, i_limit: 0.0}}

# Simulated sensors: a joint torque sensor with noise and quantization, a 17-bit encoder.
sensors:
  torque_noise_std: 0.05        # N m
  torque_resolution: 0.01       # N m
  position_noise_std: 0.0       # rad
  position_resolution: 4.8e-5   # rad (2 pi / 2^17)
  velocity_noise_std: 0.002     # rad/s

# Excess torque (paper Eq. ExcessTorque). Filter settings tuned with `torobo bench estimator`
# for the sensor noise above: delay about 16 ms at 1 kHz; noise at rest 0.03-0.07 N m (std)
# on the arm joints, so the deadband of 0.5 N m keeps e at zero when nobody pushes.
estimator:
  method: rnea                  # rnea: inverse-dynamics residual; momentum: momentum observer
  acceleration_cutoff_hz: 14.0  # rnea: Butterworth low-pass of q, dq, tau; ddq = d/dt dq
  observer_gain: 300.0          # momentum: K_O [1/s]
  observer_cutoff_hz: 16.0      # momentum: Butterworth low-pass after the observer
  threshold: 0.5                # N m, deadband of every joint
  alpha: 0.0                    # time-filter decay per control tick
  e_max: 30.0                   # N m

# Target law (paper Eq. target joint angle) and joint control.
controller:
  k_r: 1.0                      # follow the planner fully
  k_p: 0.0                      # rad per N m: no yielding by default
  command: torque               # torque: host PID; position: the device's own servo
  gravity_feedforward: true
  derivative_cutoff_hz: 100.0   # Hz, low-pass of the velocity in the PID's damping

safety:
  position_margin: 0.05         # rad inside position_limits
  max_target_speed: 2.0         # rad/s (and each joint's velocity_limit)
  max_tracking_error: 0.3       # rad between target and measured position
  stop_hold_s: 0.5              # s of hold after Ctrl-C before the motors go off
