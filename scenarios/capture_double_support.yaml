# 0-step capture in double support (paper Figs. 2-3): the robot is pushed sideways and
# forward while standing on both feet and must come to rest on them within 1 s.
plan:
  plan_id: capture_double_support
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
    - {duration: 1.0, active_contacts: [left_foot, right_foot]}
  final_condition: 0
state:
  com: {x: 0.03, y: 0.02, z: 0.9}
  com_velocity: {x: 0.35, y: 0.15, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
