# Test-only: a sideways push while standing on one narrow foot (a 4 cm wide strip).
# The capture point lies well outside the foot and the CoM height box leaves no room
# for a vertical strategy, so no wrench in the cone can stop the CoM with L = 0:
# the optimum of problem (30) spins up angular momentum (a "hip strategy") and its
# cost is clearly positive. Small (0.6 s at 0.03 s) so Ipopt solves it in seconds.
plan:
  plan_id: lateral_push_narrow
  mass: 40.0
  contacts:
    - name: stance_foot
      type: 1
      pose: {position: {x: 0.0, y: 0.0, z: 0.0}}
      half_length_x: 0.10
      half_length_y: 0.02
      friction_coefficient: 0.7
  phases:
    - {duration: 0.6, active_contacts: [stance_foot]}
  final_condition: 0
  com_lower_bound: {x: -0.3, y: -0.3, z: 0.78}
  com_upper_bound: {x: 0.3, y: 0.3, z: 0.82}
state:
  com: {x: 0.0, y: 0.0, z: 0.8}
  com_velocity: {x: 0.0, y: 0.25, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
solver:
  time_step: 0.03
