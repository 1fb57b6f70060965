# Push recovery with one step and a tight CoM box: the robot is shoved forward and to the
# left while standing, steps forward with its right foot and comes to rest on both feet.
#
# Geometry: a 50 kg biped on flat ground, feet 0.24 m apart (0.22 x 0.10 m soles, mu =
# 0.8, legs 2 m g = 981 N); the CoM is 0.88 m up over the feet's middle, moving at
# (0.9, 0.25, 0) m/s. Phases: 0.1 s in double support, 0.35 s on the left foot while the
# right foot swings, the right foot lands 0.35 m ahead (right_foot_1), then 0.85 s in
# double support to come to rest; 66 knots. The CoM box is tight: the height within
# 0.86-0.90 m and the CoM no more than 0.45 m forward or 0.15 m sideways, so the push
# cannot be absorbed by raising or lowering the CoM or by running far ahead.
#
# What it shows: a multi-contact plan whose optimum keeps L != 0. With the height held
# the forces cannot all pass through the CoM while it decelerates in single support, so
# the minimum-angular-momentum plan spins the body: angular_momentum_cost 50.93
# (kg m^2/s)^2 s, Ipopt's optimum of the true problem 50.9234 (tests/independent.rs).
plan:
  plan_id: push_recovery
  mass: 50.0
  contacts:
    - name: left_foot
      type: 1
      pose: {position: {x: 0.0, y: 0.12, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 981.0
    - name: right_foot_0
      type: 1
      pose: {position: {x: 0.0, y: -0.12, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 981.0
    - name: right_foot_1
      type: 1
      pose: {position: {x: 0.35, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 981.0
  phases:
    - {duration: 0.1, active_contacts: [left_foot, right_foot_0]}  # the push lands
    - {duration: 0.35, active_contacts: [left_foot]}  # right foot swings
    - {duration: 0.85, active_contacts: [left_foot, right_foot_1]}  # come to rest
  final_condition: 0
  com_lower_bound: {x: -0.1, y: -0.15, z: 0.86}
  com_upper_bound: {x: 0.45, y: 0.15, z: 0.90}
state:
  com: {x: 0.0, y: 0.0, z: 0.88}
  com_velocity: {x: 0.9, y: 0.25, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
