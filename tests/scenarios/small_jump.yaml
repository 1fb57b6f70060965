# Test-only: a small jump in place. Standing on both feet, the robot pushes off, flies
# for 0.2 s with no contact (a flight phase: wrenches must be zero and the motion
# ballistic) and lands on both feet, where it must come to rest.
plan:
  plan_id: small_jump
  mass: 50.0
  contacts:
    - name: left_foot
      type: 1
      pose: {position: {x: 0.0, y: 0.12, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
    - name: right_foot
      type: 1
      pose: {position: {x: 0.0, y: -0.12, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
  phases:
    - {duration: 0.5, active_contacts: [left_foot, right_foot]}
    - {duration: 0.2, active_contacts: []}
    - {duration: 0.55, active_contacts: [left_foot, right_foot]}
  final_condition: 0
  com_lower_bound: {x: -0.5, y: -0.5, z: 0.7}
  com_upper_bound: {x: 0.5, y: 0.5, z: 1.05}
state:
  com: {x: 0.02, y: 0.0, z: 0.9}
  com_velocity: {x: 0.1, y: 0.0, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
solver:
  time_step: 0.03
