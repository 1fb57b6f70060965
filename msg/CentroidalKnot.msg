# One knot of a planned centroidal trajectory.
# Frames: world frame (z up), units SI.

# Time of the knot, from the trajectory's header stamp.
builtin_interfaces/Duration time_from_start
# Centre of mass position (m).
geometry_msgs/Point com
# Centre of mass velocity (m/s).
geometry_msgs/Vector3 com_velocity
# Angular momentum about the CoM (kg m^2/s), recomputed exactly as L2 - m r x rdot.
geometry_msgs/Vector3 angular_momentum
# One wrench per CentroidalTrajectory.contact_names, in the world frame (N, N m),
# torque about that contact's centre; zero where the contact is inactive.
# The wrench of a knot is held until the next knot.
geometry_msgs/Wrench[] wrenches
