# Forward jump with a flight phase: a contact plan whose middle phase has no contact (paper
# Sec. III.D, P6; the inactive-contact rows of eq. 47 cover a phase with none).
#
# Geometry: a 60 kg biped stands at rest on flat ground, CoM 0.85 m up, feet 0.2 m apart
# (0.22 x 0.10 m soles, mu = 0.8, max_normal_force 2 m g = 1177 N each). It pushes off for
# 0.6 s, flies for 0.26 s (only gravity acts, so the CoM follows a parabola and the
# angular momentum is constant), lands on feet placed 0.4 m further forward and comes to
# rest on them within 1.0 s (FINAL_AT_REST).
#
# What it shows: the planner chooses the take-off velocity that makes the ballistic flight
# end over the landing feet, and the take-off and landing impulses saturate the 2 m g per
# foot for a few knots; with the forces through the CoM the angular momentum stays zero.
plan:
  plan_id: jump
  mass: 60.0
  contacts:
    - name: left_foot_takeoff
      type: 1
      pose: {position: {x: 0.0, y: 0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1177.0
    - name: right_foot_takeoff
      type: 1
      pose: {position: {x: 0.0, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1177.0
    - name: left_foot_landing
      type: 1
      pose: {position: {x: 0.4, y: 0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1177.0
    - name: right_foot_landing
      type: 1
      pose: {position: {x: 0.4, y: -0.1, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
      max_normal_force: 1177.0
  phases:
    - {duration: 0.6, active_contacts: [left_foot_takeoff, right_foot_takeoff]}  # stand, then push off
    - {duration: 0.26, active_contacts: []}  # flight
    - {duration: 1.0, active_contacts: [left_foot_landing, right_foot_landing]}  # land and come to rest
  final_condition: 0
state:
  com: {x: 0.0, y: 0.0, z: 0.85}
  com_velocity: {x: 0.0, y: 0.0, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
