# The planner's output: one iterate of the QP sequence for a ContactPlan.
# Every iterate is dynamically feasible. Frames: world frame (z up), units SI.

# Outcomes (values of `status`).
# CONVERGED: the CoM iterates changed by less than the tolerance.
uint8 CONVERGED=0
# ITERATION_LIMIT: stopped at max_iterations; still dynamically feasible.
uint8 ITERATION_LIMIT=1
# INFEASIBLE: no trajectory satisfies the plan from this state.
uint8 INFEASIBLE=2
# INVALID_PLAN: the plan failed validation; `message` names the field and value.
uint8 INVALID_PLAN=3
# SOLVER_ERROR: the QP solver failed.
uint8 SOLVER_ERROR=4

# stamp: time of knot 0.
std_msgs/Header header
# From the ContactPlan.
string plan_id
# Which iterate of the QP sequence this is.
uint32 iteration
# One of the outcomes above.
uint8 status
# Human-readable reason; for INVALID_PLAN it names the offending field and value.
string message
# Sum over knots of |L|^2 * dt with the exact angular momentum L (kg^2 m^4 / s).
float64 angular_momentum_cost
# Wall-clock seconds spent on this plan so far (s).
float64 solve_time
# Order of CentroidalKnot.wrenches.
string[] contact_names
# The trajectory, knot 0 first.
CentroidalKnot[] knots
