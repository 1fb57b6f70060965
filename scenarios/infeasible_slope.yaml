# A plan that must come back INFEASIBLE (for the tests): a 60 kg biped at rest, its CoM
# 0.9 m straight above its feet, in double support on a 30 degree slope (rising along +x,
# surface normal (-sin 30, 0, cos 30)) with friction mu = 0.05, as on ice. Standing still
# needs a friction force of tan 30 = 0.58 of the normal force, and the inner pyramid allows
# mu / sqrt 2 = 0.035: no contact force can balance gravity, so neither P1 (`centroidal
# capturable` says "not capturable") nor P6 (status INFEASIBLE, exit code 1) has a
# solution, whatever the timing. The same file with mu = 0.9 converges.
plan:
  plan_id: infeasible_slope
  mass: 60.0
  contacts:
    - name: left_foot
      type: 1
      pose:
        position: {x: 0.0, y: 0.1, z: 0.0}
        orientation: {x: 0.0, y: -0.258819, z: 0.0, w: 0.965926}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.05
      max_normal_force: 1472.0
    - name: right_foot
      type: 1
      pose:
        position: {x: 0.0, y: -0.1, z: 0.0}
        orientation: {x: 0.0, y: -0.258819, z: 0.0, w: 0.965926}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.05
      max_normal_force: 1472.0
  phases:
    - {duration: 1.0, active_contacts: [left_foot, right_foot]}  # stand still
  final_condition: 0
state:
  com: {x: 0.0, y: 0.0, z: 0.9}
  com_velocity: {x: 0.0, y: 0.0, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
