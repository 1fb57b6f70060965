# Test-only: pushed sideways towards a wall while standing on one narrow, yawed foot,
# the robot puts a hand (a POINT contact whose normal points out of the wall, world -y)
# on the wall after 0.15 s and must come to rest on foot and hand. Exercises rotated
# cones, a point contact and max_normal_force. The hand may push with 40 N at most, so
# neither the foot alone nor foot and hand can stop the CoM with L = 0: the optimum of
# problem (30) has a clearly positive cost (about 27 (kg m^2/s)^2 s).
plan:
  plan_id: hand_on_wall
  mass: 45.0
  contacts:
    - name: stance_foot
      type: 1
      pose:
        position: {x: 0.0, y: 0.0, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: 0.2588190451, w: 0.9659258263}  # 30 deg yaw
      half_length_x: 0.10
      half_length_y: 0.025
      friction_coefficient: 0.7
    - name: right_hand
      type: 0
      pose:
        position: {x: 0.1, y: 0.45, z: 1.1}
        # +90 deg about x: the contact z axis (normal) is world -y, out of the wall.
        orientation: {x: 0.7071067812, y: 0.0, z: 0.0, w: 0.7071067812}
      friction_coefficient: 0.6
      max_normal_force: 40.0
  phases:
    - {duration: 0.15, active_contacts: [stance_foot]}
    - {duration: 0.45, active_contacts: [stance_foot, right_hand]}
  final_condition: 0
  com_lower_bound: {x: -0.3, y: -0.3, z: 0.78}
  com_upper_bound: {x: 0.3, y: 0.3, z: 0.84}
state:
  com: {x: 0.0, y: 0.0, z: 0.8}
  com_velocity: {x: 0.1, y: 0.6, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
solver:
  time_step: 0.04
