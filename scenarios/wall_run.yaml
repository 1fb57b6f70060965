# Wall run with the feet and a hand (paper Fig. 4, Sec. III.D, P6): 2.5 s, 125 intervals of
# 0.02 s (126 knots), the default plan of the node's demo.
#
# Geometry: the robot (60 kg) runs along +x at 2 m/s beside a wall on its left. The wall
# is a plane inclined 60 degrees from the horizontal whose foot is the line y = 0.6 m, z = 0,
# leaning away from the robot (a steep banked wall); its surface normal, pointing into the
# robot, is (0, -sin 60, cos 60) = (0, -0.866, 0.5). Contacts are placements, so every
# footstep has its own name: one ground step (right_foot_0), three steps on the wall
# (left_foot_1, right_foot_2, left_foot_3; 0.22 x 0.10 m soles, their x axis along the run),
# the left hand on the wall above them (a POINT contact), then a landing step
# (right_foot_4) and a closing step (left_foot_5) on the ground. Legs: max_normal_force
# 2 m g = 1177 N, mu = 1; hand: 0.4 m g = 235 N, mu = 0.8.
#
# Timing: running stances of 0.2 s separated by 0.06 s, each a flight or a hand-only
# phase (the hand touches the wall from the end of the first wall step to the start of the
# third); after the landing step, 1.26 s in double support to come to rest. The CoM box keeps
# the CoM between 0.7 and 1.5 m high (leg length) and at least 0.1 m short of the wall's foot
# in y (it cannot enter the wall).
#
# What the paper shows: the CoM climbs along the wall (here from 0.95 m to about 1.45 m) by
# pushing on it, then drops back to the ground and comes to rest; the final position is not
# fixed (FINAL_AT_REST: it only has to lie where the last contacts hold it statically,
# eq. 29). With a vertical wall and mu = 1, the inner friction pyramid (mu / sqrt 2) limits
# a wall step's upward force to 0.71 of the force pushing the robot off the wall, so a 2 m g
# leg cannot hold a run of several wall steps at height: with these steps on a vertical
# wall the plan is INFEASIBLE, and on a 70 degree wall it converges only by spinning the
# body (cost 181, |L| up to 23 kg m^2/s). The 60 degree wall keeps the angular momentum near
# zero (cost about 1e-7), as in the paper's figure; the minimum-angular-momentum plan then
# leaves the hand almost unloaded (it is there to be used, not forced).
plan:
  plan_id: wall_run
  mass: 60.0
  contacts:
    # ground step before the wall
    - name: right_foot_0
      type: 1
      pose: {position: {x: 0.0, y: -0.05, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # first step on the wall, 0.45 m up
    - name: left_foot_1
      type: 1
      pose:
        position: {x: 0.55, y: 0.859808, z: 0.45}
        orientation: {x: 0.5, y: 0.0, z: 0.0, w: 0.866025}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # second step on the wall, 0.6 m up
    - name: right_foot_2
      type: 1
      pose:
        position: {x: 1.1, y: 0.94641, z: 0.6}
        orientation: {x: 0.5, y: 0.0, z: 0.0, w: 0.866025}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # left hand on the wall, 1.4 m up (POINT contact, 0.4 m g)
    - name: left_hand
      type: 0
      pose:
        position: {x: 1.1, y: 1.40829, z: 1.4}
        orientation: {x: 0.5, y: 0.0, z: 0.0, w: 0.866025}
      friction_coefficient: 0.8
      max_normal_force: 235.0
    # third step on the wall, 0.45 m up
    - name: left_foot_3
      type: 1
      pose:
        position: {x: 1.65, y: 0.859808, z: 0.45}
        orientation: {x: 0.5, y: 0.0, z: 0.0, w: 0.866025}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # landing step on the ground
    - name: right_foot_4
      type: 1
      pose: {position: {x: 2.2, y: 0.15, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # closing step on the ground
    - name: left_foot_5
      type: 1
      pose: {position: {x: 2.3, y: 0.4, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
  phases:
    - {duration: 0.2, active_contacts: [right_foot_0]}  # push off the ground towards the wall
    - {duration: 0.06, active_contacts: []}  # flight
    - {duration: 0.2, active_contacts: [left_foot_1]}  # first wall step
    - {duration: 0.06, active_contacts: [left_hand]}  # hand only
    - {duration: 0.2, active_contacts: [right_foot_2, left_hand]}  # second wall step with the hand
    - {duration: 0.06, active_contacts: [left_hand]}  # hand only
    - {duration: 0.2, active_contacts: [left_foot_3]}  # third wall step
    - {duration: 0.06, active_contacts: []}  # flight back to the ground
    - {duration: 0.2, active_contacts: [right_foot_4]}  # landing
    - {duration: 0.1, active_contacts: [right_foot_4, left_foot_5]}  # closing step lands
    - {duration: 1.16, active_contacts: [right_foot_4, left_foot_5]}  # double support: come to rest
  final_condition: 0
  com_lower_bound: {x: -1.0, y: -1.0, z: 0.7}
  com_upper_bound: {x: 4.0, y: 0.5, z: 1.5}
state:
  com: {x: -0.15, y: 0.0, z: 0.95}
  com_velocity: {x: 2.0, y: 0.5, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
