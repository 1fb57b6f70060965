# Parameters of the centroidal_planner node (ROS 2 parameters-file format).
# Read by `centroidal node --params-file launch_scripts/params.yaml` (run_node.sh and
# centroidal.launch.py both pass it). Every value can be changed at run time with
# `ros2 param set /centroidal_planner NAME VALUE` (rmw_fastrtps); it applies to the next
# solve, and a refused value comes back with the reason.
centroidal_planner:
  ros__parameters:
    # Planner settings (docs/settings.md "Planner settings"; also the `solver:` keys of a
    # scenario file).
    time_step: 0.02                 # knot spacing, s
    integrator: exact               # exact (zero-order hold, eq. 15a) or euler (eqs. 20-21)
    max_iterations: 30              # QPs of the P6 sequence at most (gauss_newton: 5 x this many Newton steps)
    tolerance: 1.0e-4               # converged when the CoM step < tolerance (m), or momentum and cost changes are both small
    weight_com_tracking: 1.0e-3     # alpha_1
    weight_velocity_tracking: 1.0e-3  # alpha_2
    weight_wrench_tracking: 0.0     # alpha_3
    weight_wrench: 0.0              # alpha_4
    weight_wrench_rate: 1.0e-6      # alpha_5: wrench change between consecutive intervals
    max_knots: 5000                 # plans needing more knots are refused (INVALID_PLAN)
    max_memory_mb: 1024.0           # plans whose QP is estimated to need more heap are refused (INVALID_PLAN)
    max_solve_time: 0.0             # s of wall time per plan, best feasible iterate at the deadline; 0 = no limit
    qp_solver: clarabel             # the QP solver of the P6 sequence
    method: sequence                # sequence (the paper's QPs) or gauss_newton (one interior-point run)
    cost_quadrature: knots          # knots (the paper's sum over knots) or simpson
    # Node parameters (docs/settings.md "Node parameters").
    replan_rate: 10.0               # most replans per second from new states; 0 = only on new plans
    publish_iterations: false       # publish every feasible iterate as it comes
    marker_time: 0.0                # /centroidal/markers shows the wrenches of the knot this many s into each trajectory
    capture_region_rate: 0.0        # most capture regions (CoM x/y) per second on /centroidal/capture_region; 0 = none
    record_path: ""                 # MCAP file the node records its topics to; empty = none
    record_max_bytes: 0             # start a new file after this many bytes; 0 = never
    record_max_seconds: 0.0         # start a new file after this many s; 0 = never
    use_sim_time: false             # the node's clock is /clock (rosgraph_msgs/Clock)
    max_state_age: 0.5              # a new plan waits for a state at most this many s before its start
    clock_tolerance: 0.5            # states stamped more than this many s after the node's clock are refused
