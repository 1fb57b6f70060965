# The planner's input: the contacts, their sequence in time and the end condition.
# Frames: world frame (z up, gravity (0, 0, -9.81)), units SI.

# End conditions (values of `final_condition`).
# FINAL_AT_REST: end at rest (zero CoM velocity, zero angular momentum) anywhere
# the last phase's contacts can hold the robot statically (paper eq. 29).
uint8 FINAL_AT_REST=0
# FINAL_FIXED: end at rest at `final_com` (paper eq. 23).
uint8 FINAL_FIXED=1

# stamp: time at which phases[0] starts; zero = "starts at the state's time".
std_msgs/Header header
# Echoed in every CentroidalTrajectory planned from this plan.
string plan_id
# Robot mass (kg, > 0).
float64 mass
# Every contact used by any phase.
Contact[] contacts
# In time order.
ContactPhase[] phases
# FINAL_AT_REST or FINAL_FIXED.
uint8 final_condition
# Final CoM position (m, world). Used with FINAL_FIXED; with FINAL_AT_REST a hint
# for the initial guess, ignored if all zero.
geometry_msgs/Point final_com
# World-frame box on the CoM at every knot (kinematic limits, paper eq. 26, m);
# both all-zero = no box.
geometry_msgs/Point com_lower_bound
geometry_msgs/Point com_upper_bound
