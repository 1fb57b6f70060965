# Biped walking on flat ground: n-step planning with a fixed footstep plan (paper Sec. III.D,
# P6), 5 steps, 5.2 s, 261 knots.
#
# Geometry: a 60 kg biped starts at rest, CoM 0.9 m above the middle of its feet (0.22 x
# 0.10 m soles, 0.2 m apart, mu = 0.8, max_normal_force 2.5 m g = 1472 N). It takes four
# 0.3 m steps (right, left, right, left) and a closing right step beside the last left foot.
# Every footstep is its own contact (right_foot_1 is the right foot's first new placement).
# Phases alternate single support (0.6 s, the other foot swings) and double support (0.2 s
# weight transfer); the plan starts with 0.4 s and ends with 1.0 s of double support and
# finishes at rest (FINAL_AT_REST) over the last two feet.
#
# What the paper shows: the footsteps and switching times are fixed, so P6 needs only the
# inactive contacts' wrenches removed (eq. 47-48, the hybrid modes of eq. 50-53); the CoM
# sways a few centimetres towards each stance foot, and the angular momentum is driven to
# essentially zero, as in human-like walking.
plan:
  plan_id: biped_walking
  mass: 60.0
  contacts:
    - name: left_foot_0
      type: 1
      pose: {position: {x: 0.0, y: 0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: right_foot_0
      type: 1
      pose: {position: {x: 0.0, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: right_foot_1
      type: 1
      pose: {position: {x: 0.3, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: left_foot_1
      type: 1
      pose: {position: {x: 0.6, y: 0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: right_foot_2
      type: 1
      pose: {position: {x: 0.9, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: left_foot_2
      type: 1
      pose: {position: {x: 1.2, y: 0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
    - name: right_foot_3
      type: 1
      pose: {position: {x: 1.2, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1472.0
  phases:
    - {duration: 0.4, active_contacts: [left_foot_0, right_foot_0]}  # initial double support, shift onto the left foot
    - {duration: 0.6, active_contacts: [left_foot_0]}  # right swing
    - {duration: 0.2, active_contacts: [left_foot_0, right_foot_1]}
    - {duration: 0.6, active_contacts: [right_foot_1]}  # left swing
    - {duration: 0.2, active_contacts: [right_foot_1, left_foot_1]}
    - {duration: 0.6, active_contacts: [left_foot_1]}  # right swing
    - {duration: 0.2, active_contacts: [left_foot_1, right_foot_2]}
    - {duration: 0.6, active_contacts: [right_foot_2]}  # left swing
    - {duration: 0.2, active_contacts: [right_foot_2, left_foot_2]}
    - {duration: 0.6, active_contacts: [left_foot_2]}  # right swing, closing step beside the left foot
    - {duration: 1.0, active_contacts: [left_foot_2, right_foot_3]}  # final double support: come to rest
  final_condition: 0
state:
  com: {x: 0.0, y: 0.0, z: 0.9}
  com_velocity: {x: 0.0, y: 0.0, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
