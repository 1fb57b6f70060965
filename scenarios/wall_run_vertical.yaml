# Wall run on a vertical wall with the feet and a hand (paper Fig. 4 with a vertical wall,
# the paper's force limits): 2.0 s, 101 knots.
#
# Geometry: the robot (60 kg) runs along +x at 2 m/s beside a vertical wall on its left,
# the plane y = 0.6 m; its surface normal, pointing into the robot, is (0, -1, 0) (contact
# orientation: 90 degrees about x). One ground step (right_foot_0), two steps on the wall
# (left_foot_1, right_foot_2; 0.22 x 0.10 m soles, their x axis along the run), the left
# hand on the wall above them (a POINT contact), then a landing step (right_foot_3) and a
# closing step (left_foot_4) on the ground. Legs: max_normal_force 2 m g = 1177 N, mu = 1;
# hand: 0.4 m g = 235 N, mu = 0.8, as in the paper.
#
# Timing: running stances of 0.2 s separated by 0.06 s, each a flight or a hand-only
# phase (the hand touches the wall from the end of the first wall step to the end of the
# second); after the landing step, 1.0 s in double support to come to rest. The CoM box
# keeps the CoM between 0.7 and 1.5 m high and at least 0.1 m short of the wall in y.
#
# What it shows: on a vertical wall with mu = 1 the inner friction pyramid (mu / sqrt 2)
# limits a wall step's upward force to 0.71 of its push off the wall, so the wall steps
# cannot carry the robot with the forces through the CoM: the optimum keeps L != 0 in
# the multi-contact phases: angular_momentum_cost 13.77 (kg m^2/s)^2 s, Ipopt's optimum
# of the true problem 13.7721 (tests/independent.rs). Two wall steps rather than the
# three of wall_run.yaml: with three on a vertical wall the plan is INFEASIBLE at these
# force limits (wall_run.yaml's note).
plan:
  plan_id: wall_run_vertical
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
        position: {x: 0.55, y: 0.6, z: 0.45}
        orientation: {x: 0.7071068, y: 0.0, z: 0.0, w: 0.7071068}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # second step on the wall, 0.55 m up
    - name: right_foot_2
      type: 1
      pose:
        position: {x: 1.1, y: 0.6, z: 0.55}
        orientation: {x: 0.7071068, y: 0.0, z: 0.0, w: 0.7071068}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # left hand on the wall, 1.4 m up (POINT contact, 0.4 m g)
    - name: left_hand
      type: 0
      pose:
        position: {x: 1.0, y: 0.6, z: 1.4}
        orientation: {x: 0.7071068, y: 0.0, z: 0.0, w: 0.7071068}
      friction_coefficient: 0.8
      max_normal_force: 235.0
    # landing step on the ground
    - name: right_foot_3
      type: 1
      pose: {position: {x: 1.65, y: 0.15, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 1.0
      max_normal_force: 1177.0
    # closing step on the ground
    - name: left_foot_4
      type: 1
      pose: {position: {x: 1.75, y: 0.4, z: 0.0}}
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
    - {duration: 0.06, active_contacts: []}  # flight back to the ground
    - {duration: 0.2, active_contacts: [right_foot_3]}  # landing
    - {duration: 0.1, active_contacts: [right_foot_3, left_foot_4]}  # closing step lands
    - {duration: 0.92, active_contacts: [right_foot_3, left_foot_4]}  # double support: come to rest
  final_condition: 0
  com_lower_bound: {x: -1.0, y: -1.0, z: 0.7}
  com_upper_bound: {x: 4.0, y: 0.5, z: 1.5}
state:
  com: {x: -0.15, y: 0.0, z: 0.95}
  com_velocity: {x: 2.0, y: 0.5, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
