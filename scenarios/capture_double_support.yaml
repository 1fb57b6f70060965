# 0-step capture in double support (paper Figs. 2-3): the robot is pushed sideways and
# forward while standing on both feet and must come to rest on them within 1 s.
#
# Geometry: a 50 kg biped on flat ground, feet 0.24 m apart (0.22 x 0.10 m soles, mu =
# 0.8, no force bound); the CoM is 0.9 m up and 3 cm forward, 2 cm left of the feet's
# middle, moving at (0.35, 0.15, 0) m/s. One phase, 51 knots. What the paper shows: P1
# (`centroidal capturable`) decides that the push can be absorbed in 1 s; the first P6
# iterate departs from the cubic initial guess (eq. 31), and the second is already close
# to the first (Fig. 2), the angular momentum settling within a few iterations (Fig. 3).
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
  # Kinematic limits (eq. 26): without them the cheapest way to keep L = 0 is to
  # raise the CoM by decimetres on impulsive normal forces.
  com_lower_bound: {x: -0.5, y: -0.5, z: 0.80}
  com_upper_bound: {x: 0.5, y: 0.5, z: 0.95}
state:
  com: {x: 0.03, y: 0.02, z: 0.9}
  com_velocity: {x: 0.35, y: 0.15, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
