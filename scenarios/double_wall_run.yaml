# Double wall run between two walls, feet only (paper Fig. 5, Sec. III.D, P6).
#
# Geometry: two vertical walls meet in a corner along the z axis: wall A is the XZ plane
# (y = 0, surface normal +y) and wall B the YZ plane (x = 0, normal +x). The robot (60 kg)
# runs at 2 m/s along the corner's bisector towards it, pushes off the ground once
# (right_foot_0), then steps on A, B and A again (left_foot_1 0.7 m up, right_foot_2 1.0 m
# up, left_foot_3 1.3 m up: a parkour "tic-tac" up the corner), lands on the ground
# (right_foot_4, left_foot_5) and comes to rest (FINAL_AT_REST). Soles are 0.22 x 0.10 m,
# mu = 1, max_normal_force 4 m g = 2354 N; their x axis is horizontal along each wall (on the
# ground along the bisector). Every step is 0.15 s with 0.05 s flights, so each leg's swing
# (lift-off to its next touch-down) lasts 0.25 s, the swing time the paper says the run
# needs. The CoM box keeps the CoM 0.2 m off both walls and between 0.8 and 2.0 m high.
#
# What the paper shows: with 250 ms swings the run needs forces of about 4 m g (here the
# push-off, the second wall step and the landing reach 3.9-4 m g); the CoM rises from 0.95 m
# to about 1.27 m in the corner, the final position moves during the first iterations, and
# after many iterations (16 here, the slowest of these scenarios) the angular momentum is
# minimised to walking-like values. Walls can only push, so each wall step drives the CoM
# out of the corner: the run lives on the speed it brings in.
plan:
  plan_id: double_wall_run
  mass: 60.0
  contacts:
    # push-off on the ground towards the corner
    - name: right_foot_0
      type: 1
      pose:
        position: {x: 0.707107, y: 0.707107, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: -0.92388, w: 0.382683}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
    # wall A (y = 0), 0.7 m up
    - name: left_foot_1
      type: 1
      pose:
        position: {x: 0.4, y: 0.0, z: 0.7}
        orientation: {x: -0.707107, y: 0.0, z: 0.0, w: 0.707107}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
    # wall B (x = 0), 1.0 m up
    - name: right_foot_2
      type: 1
      pose:
        position: {x: 0.0, y: 0.4, z: 1.0}
        orientation: {x: 0.5, y: 0.5, z: 0.5, w: 0.5}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
    # wall A again, 1.3 m up
    - name: left_foot_3
      type: 1
      pose:
        position: {x: 0.5, y: 0.0, z: 1.3}
        orientation: {x: -0.707107, y: 0.0, z: 0.0, w: 0.707107}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
    # landing on the ground
    - name: right_foot_4
      type: 1
      pose:
        position: {x: 0.736396, y: 0.536396, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: -0.92388, w: 0.382683}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
    # closing step on the ground
    - name: left_foot_5
      type: 1
      pose:
        position: {x: 0.536396, y: 0.736396, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: -0.92388, w: 0.382683}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 2354.0
  phases:
    - {duration: 0.15, active_contacts: [right_foot_0]}  # push-off
    - {duration: 0.05, active_contacts: []}  # flight
    - {duration: 0.15, active_contacts: [left_foot_1]}  # step on wall A
    - {duration: 0.05, active_contacts: []}  # flight
    - {duration: 0.15, active_contacts: [right_foot_2]}  # step on wall B
    - {duration: 0.05, active_contacts: []}  # flight
    - {duration: 0.15, active_contacts: [left_foot_3]}  # step on wall A
    - {duration: 0.05, active_contacts: []}  # flight back to the ground
    - {duration: 0.15, active_contacts: [right_foot_4]}  # landing
    - {duration: 0.1, active_contacts: [right_foot_4, left_foot_5]}  # closing step lands
    - {duration: 1.0, active_contacts: [right_foot_4, left_foot_5]}  # double support: come to rest
  final_condition: 0
  com_lower_bound: {x: 0.2, y: 0.2, z: 0.8}
  com_upper_bound: {x: 4.0, y: 4.0, z: 2.0}
state:
  com: {x: 0.857107, y: 0.857107, z: 0.95}
  com_velocity: {x: -1.414214, y: -1.414214, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
