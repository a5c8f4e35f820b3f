# The settings of the kinaesthetic interaction, applied over a robot YAML by `torobo demo`,
# `torobo experiment`, `torobo teach` and `torobo bench backdrive` (dotted key paths, as `--set`
# takes them). The paper gives none of these numbers (its force-feedback controller is the
# manufacturer's); they are ours, chosen with `torobo bench backdrive` (docs/interaction.md,
# "A back-drivable arm"). Where each piece comes from:
#
# - The planner joints are held toward the PV-RNN's intention by a soft PD (k_r = 1: the PID
#   of Eq. target joint angle, kp 50 / 25 N m/rad at shoulders / elbows, kd scaled by k_r),
#   moving smoothly between planner steps (continuous acceleration, within the speed bound)
#   with the inertia of that motion fed forward, so the arm follows its own intention without
#   stiff gains.
# - The excess torque comes from the RNEA residual at a 70 Hz cutoff (delay ~3 ms instead of
#   the default 14 Hz's ~16 ms; noise at rest ~0.7 N m on the shoulders): the shorter the
#   delay, the more the arm can be lightened before it oscillates against a stiff hand.
# - The torque assist c e~ with c = 6 (the paper's k_p e~ term moved from the position target
#   to the torque, k_p = c / kp: the same push, without running the estimate's noise through
#   the target, where it trips the limiter's speed bound): the person feels the arm's
#   inertia, damping and stiffness divided by 7; bounded at 30 / 15 N m.
# - The stiffness felt against the intention is then kp / 7 = 7 / 3.6 N m/rad, so a person
#   can force the arm into another pattern (the patterns are 0.4-0.7 rad apart) even against a
#   robot that does not give way.
# - Damping of the planner joints: 2 / 0.8 N m s/rad that k_r does not scale (compliant mode),
#   and 15 / 6 N m s/rad through a band-pass at 12 Hz (Q 1): the assist's delay would
#   otherwise let a stiff, lightly damped hand (3000 N/m, 5 N s/m) pump a 7 Hz oscillation.
# - The limiter lets the target be up to 1 rad from the arm (two patterns differ by up to 0.9
#   rad at the elbows): with kp 50 / 25 N m/rad that bounds the pull toward the intention at
#   50 / 25 N m.
controller.k_r: 1.0
controller.k_p: 0.0
controller.interpolation: smooth
controller.inertia_feedforward: true
controller.assist: 6.0
controller.assist_limit:
  left_arm/joint_1: 30.0
  left_arm/joint_4: 15.0
  right_arm/joint_1: 30.0
  right_arm/joint_4: 15.0
controller.damping:
  left_arm/joint_1: 2.0
  left_arm/joint_4: 0.8
  right_arm/joint_1: 2.0
  right_arm/joint_4: 0.8
controller.resonance_damping:
  left_arm/joint_1: 15.0
  left_arm/joint_4: 6.0
  right_arm/joint_1: 15.0
  right_arm/joint_4: 6.0
controller.resonance_hz: 12.0
controller.resonance_q: 1.0
joints.left_arm/joint_1.pid.kp: 50.0
joints.left_arm/joint_1.pid.kd: 8.0
joints.left_arm/joint_4.pid.kp: 25.0
joints.left_arm/joint_4.pid.kd: 3.2
joints.right_arm/joint_1.pid.kp: 50.0
joints.right_arm/joint_1.pid.kd: 8.0
joints.right_arm/joint_4.pid.kp: 25.0
joints.right_arm/joint_4.pid.kd: 3.2
estimator.acceleration_cutoff_hz: 70.0
estimator.alpha: 0.0
estimator.e_max: 60.0
estimator.threshold: 0.5
safety.max_tracking_error: 1.0
