# One contact between the robot and the environment, as the planner models it.
# Frames: world frame (z up), units SI.

# Contact kinds (values of `type`).
# POINT: a point contact; its wrench is a pure force at the contact centre,
# limited by a linear friction pyramid along the pose's x, y and z axes.
uint8 POINT=0
# SURFACE: a rectangular flat contact (a foot sole); force and torque about the
# centre, limited by the rectangle's contact wrench cone.
uint8 SURFACE=1

# Unique in the plan, e.g. "left_foot", "right_hand"; phases refer to it.
string name
# POINT or SURFACE.
uint8 type
# World frame. position: the contact centre, the point the wrench is taken about.
# orientation: its z axis is the surface normal, pointing from the environment
# into the robot; its x and y axes orient the rectangle and the friction pyramid.
geometry_msgs/Pose pose
# SURFACE only: half sides of the rectangle along the pose's x and y axes (m).
float64 half_length_x
float64 half_length_y
# Coulomb friction coefficient mu (> 0); the solver uses the inner linear
# pyramid with mu / sqrt(2).
float64 friction_coefficient
# Upper bound on the normal force (N); 0 means no bound.
float64 max_normal_force
