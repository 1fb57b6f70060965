# The robot's measured centroidal state, the initial condition of a plan.
# Frames: world frame (z up), units SI.

# stamp: time of the measurement.
std_msgs/Header header
# Centre of mass position (m).
geometry_msgs/Point com
# Centre of mass velocity (m/s).
geometry_msgs/Vector3 com_velocity
# Centroidal angular momentum, about the CoM (kg m^2/s).
geometry_msgs/Vector3 angular_momentum
