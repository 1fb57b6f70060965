# Quadruped climbing a rock face inclined 82 degrees on point feet (paper Fig. 6, Sec. III.D,
# P6), after goats walking on dam walls.
#
# Geometry: the rock face is the plane through the world y axis that rises along +x at 82
# degrees from the horizontal: points s (cos 82, 0, sin 82) + (0, y, 0), outward normal
# (-0.990, 0, 0.139). The robot (40 kg) has its feet 0.35 m up and down the slope from the
# body's centre and 0.2 m to each side; every foothold is a POINT contact of its own
# (left_hind_0, ..., right_front_2) lying on the 82 degree plane.
#
# Friction, as in the paper: mu = 1, but taken relative to a "virtual plane" of 37 degrees:
# the face is irregular at the scale of a foot, so a well placed foot stands on a ledge whose
# surface is far less steep than the mean face. Each contact's normal is therefore the
# virtual plane's, (-sin 37, 0, cos 37), while its position is on the 82 degree face. The
# solver's inner pyramid limits each tangential axis to mu / sqrt 2, which would leave
# 35 degrees of friction angle, less than the 37 degrees needed to stand; each contact is
# yawed 45 degrees about its normal so that a diagonal of the pyramid (where the full mu = 1,
# 45 degrees, is reached) points straight up the virtual plane. With yaw 0 the plan is
# INFEASIBLE. max_normal_force 1.5 m g per foot.
#
# Gait: a crawl (one foot in the air at a time: left hind, left front, right hind, right
# front), 0.3 s swings separated by 0.1 s on four feet, each step 0.15 m up the slope, two
# cycles (8 steps, 0.3 m climbed along the face), then 0.6 s on four feet. The plan ends at
# rest (FINAL_FIXED) 0.3 m up the face from the start, at the same 0.03 m from it.
#
# What the paper shows: a quadruped can make the resultant contact force pass through its
# CoM, so the angular momentum stays of the order of 1e-3 (here |L| <= 0.005 kg m^2/s).
# Why the CoM hugs the face: the upper feet can tilt their force towards the rock by only
# 45 - 37 = 8 degrees, and that pull is what holds the body's weight, hanging outside the
# feet, from toppling backwards; with feet 0.69 m apart in height this allows the CoM no
# more than about 5 cm from the mean face when standing still (the same plan ending 8 cm
# from the face is INFEASIBLE); while a front foot swings the CoM comes within a few
# millimetres of the face. The CoM box (z between 0.9
# and 1.5 m) stops the plan from dropping the CoM down the face and pushing it back up.
plan:
  plan_id: quadruped_slope
  mass: 40.0
  contacts:
    - name: left_hind_0
      type: 0
      pose:
        position: {x: 0.090463, y: 0.2, z: 0.643674}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: left_front_0
      type: 0
      pose:
        position: {x: 0.187884, y: 0.2, z: 1.336862}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_hind_0
      type: 0
      pose:
        position: {x: 0.090463, y: -0.2, z: 0.643674}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_front_0
      type: 0
      pose:
        position: {x: 0.187884, y: -0.2, z: 1.336862}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: left_hind_1
      type: 0
      pose:
        position: {x: 0.111338, y: 0.2, z: 0.792214}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: left_front_1
      type: 0
      pose:
        position: {x: 0.20876, y: 0.2, z: 1.485402}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_hind_1
      type: 0
      pose:
        position: {x: 0.111338, y: -0.2, z: 0.792214}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_front_1
      type: 0
      pose:
        position: {x: 0.20876, y: -0.2, z: 1.485402}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: left_hind_2
      type: 0
      pose:
        position: {x: 0.132214, y: 0.2, z: 0.940755}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: left_front_2
      type: 0
      pose:
        position: {x: 0.229636, y: 0.2, z: 1.633942}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_hind_2
      type: 0
      pose:
        position: {x: 0.132214, y: -0.2, z: 0.940755}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
    - name: right_front_2
      type: 0
      pose:
        position: {x: 0.229636, y: -0.2, z: 1.633942}
        orientation: {x: -0.121427, y: -0.293151, z: 0.362908, w: 0.876137}
      friction_coefficient: 1.0
      max_normal_force: 589.0
  phases:
    - {duration: 0.3, active_contacts: [left_hind_0, left_front_0, right_hind_0, right_front_0]}  # all four feet
    - {duration: 0.3, active_contacts: [left_front_0, right_hind_0, right_front_0]}  # left_hind swings
    - {duration: 0.1, active_contacts: [left_hind_1, left_front_0, right_hind_0, right_front_0]}
    - {duration: 0.3, active_contacts: [left_hind_1, right_hind_0, right_front_0]}  # left_front swings
    - {duration: 0.1, active_contacts: [left_hind_1, left_front_1, right_hind_0, right_front_0]}
    - {duration: 0.3, active_contacts: [left_hind_1, left_front_1, right_front_0]}  # right_hind swings
    - {duration: 0.1, active_contacts: [left_hind_1, left_front_1, right_hind_1, right_front_0]}
    - {duration: 0.3, active_contacts: [left_hind_1, left_front_1, right_hind_1]}  # right_front swings
    - {duration: 0.1, active_contacts: [left_hind_1, left_front_1, right_hind_1, right_front_1]}
    - {duration: 0.3, active_contacts: [left_front_1, right_hind_1, right_front_1]}  # left_hind swings
    - {duration: 0.1, active_contacts: [left_hind_2, left_front_1, right_hind_1, right_front_1]}
    - {duration: 0.3, active_contacts: [left_hind_2, right_hind_1, right_front_1]}  # left_front swings
    - {duration: 0.1, active_contacts: [left_hind_2, left_front_2, right_hind_1, right_front_1]}
    - {duration: 0.3, active_contacts: [left_hind_2, left_front_2, right_front_1]}  # right_hind swings
    - {duration: 0.1, active_contacts: [left_hind_2, left_front_2, right_hind_2, right_front_1]}
    - {duration: 0.3, active_contacts: [left_hind_2, left_front_2, right_hind_2]}  # right_front swings
    - {duration: 0.6, active_contacts: [left_hind_2, left_front_2, right_hind_2, right_front_2]}  # all four feet: come to rest
  final_condition: 1
  final_com: {x: 0.151217, y: 0.0, z: 1.291524}
  com_lower_bound: {x: -0.3, y: -0.3, z: 0.9}
  com_upper_bound: {x: 0.25, y: 0.3, z: 1.5}
state:
  com: {x: 0.109465, y: 0.0, z: 0.994443}
  com_velocity: {x: 0.0, y: 0.0, z: 0.0}
  angular_momentum: {x: 0.0, y: 0.0, z: 0.0}
