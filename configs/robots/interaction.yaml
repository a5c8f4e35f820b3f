# The settings of the kinaesthetic interaction, applied over a robot YAML by
# `torobo demo`, `torobo experiment` and `torobo teach` (dotted key paths, as `--set` takes
# them). The paper gives no admittance gains; these are ours.
#
# The target law and estimator settings of the interaction (paper Eq. target joint angle):
# follow the PV-RNN's intention fully (k_r = 1) and yield to the filtered excess torque. The
# time filter e~_t = alpha e~_{t-1} + e_t at 1 kHz with alpha = 0.5 smooths over ~2 ms with a
# gain of 1 / (1 - alpha) = 2, so the shoulders yield 0.015 and the elbows 0.03 rad per N m in
# steady state. The elbows get twice the shoulders' k_p: a force at the hand reaches them
# through a shorter lever, so a person's hand stiffness loads them less, and the loop keeps
# the same margin. Much higher gains (e.g. alpha = 0.9 with k_p = 0.004 on all four joints)
# make the arm and the person's hand-spring oscillate at ~3.5 Hz, the classic instability of an
# admittance coupled to a stiff partner (measured; see docs/interaction.md and the tests).
controller.k_r: 1.0
controller.k_p:
  left_arm/joint_1: 0.0075
  left_arm/joint_4: 0.015
  right_arm/joint_1: 0.0075
  right_arm/joint_4: 0.015
estimator.alpha: 0.5
estimator.e_max: 60.0
estimator.threshold: 0.5
