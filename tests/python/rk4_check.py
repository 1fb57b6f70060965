#!/usr/bin/env python3
"""Independent check of a planned trajectory against the continuous centroidal dynamics.

    rk4_check.py SCENARIO.yaml TRAJ.json [--substeps N] [--tolerance TOL] [--set k=v ...]

1. Open-loop rollout: from the returned knot 0, integrate the continuous dynamics of the
   paper's eq. 3 in (r, rdot, L about the CoM),
       Ldot = sum_i (tau_i + (p_i - r) x f_i),   m rddot = sum_i f_i + m g,
   with classical RK4 (N substeps per knot interval) under the piecewise-constant
   returned wrenches (knot j's wrench over [t_j, t_j+1]), and compare every knot's com,
   com_velocity and angular_momentum. Also the per-interval defect (the same integration
   restarted from each returned knot), which does not accumulate.
2. Cone membership of every wrench, tested against the cone SPANNED BY the generators of
   the corner friction pyramids (mu' = mu / sqrt(2); edges (+-mu', +-mu', 1) in the contact
   frame) with scipy's non-negative least squares -- not the closed-form H-representation
   the planner uses; zero wrench on every inactive contact; max_normal_force.
3. Boundary: knot 0 equals the scenario's state; the last knot is at rest (rdot = 0,
   L = 0) and its wrench holds it statically; FINAL_FIXED: r_p = final_com; the CoM box.
4. angular_momentum_cost = sum_{j<p} dt_j |L_j|^2 recomputed from the knots.

Tolerance. Along one interval r is quadratic and L cubic in time (constant wrenches), so
RK4 -- exact for solutions that are polynomials of degree <= 4 -- reproduces the
continuous solution up to rounding whatever N is; N only matters if a wrench were not
constant. With the `exact` integrator the planner's knots are the exact continuous
solution too, so the only differences are rounding and the QP's equality residual:
1e-9 scaled (m, m/s, L/m in m^2/s) per interval is a strict bound, and the open-loop
rollout, where a velocity defect turns into a position error over the remaining time,
gets 1e-9 * p. With `euler` the knots drift from the continuous motion by centimetres;
pass a larger --tolerance to quantify it.

Exits 1 with a message per failed property.
"""

import argparse
import sys

import numpy as np
from scipy.optimize import nnls

from common import FINAL_FIXED, load_pair, parse_overrides, run_main, fail

# Cone and boundary tolerances, in body weights (N / (m g)), body weight metres, m, m/s,
# m^2/s. The planner returns what its QP solver returns, whose inequality and equality
# residuals are around 1e-9 relative; a wrong cone (mu instead of mu', a yaw bound too
# wide) is off by percent of a body weight.
CONE_TOLERANCE = 1e-7
ZERO_TOLERANCE = 1e-12
BOUNDARY_TOLERANCE = 1e-9
COST_RELATIVE_TOLERANCE = 1e-9


def derivative(scenario, wrench, active_contacts, r, v, angular_momentum):
    """Time derivative of (r, rdot, L about the CoM) under constant contact wrenches."""
    del angular_momentum  # the dynamics do not depend on L
    force = np.zeros(3)
    moment = np.zeros(3)
    for c in active_contacts:
        contact = scenario.contacts[c]
        f, tau = wrench[c, :3], wrench[c, 3:]
        force += f
        moment += tau + np.cross(contact.position - r, f)
    return v, force / scenario.mass + scenario.gravity, moment


def rk4_interval(scenario, wrench, active_contacts, state, duration, substeps):
    """Classical RK4 over one knot interval with the wrench held constant."""
    h = duration / substeps
    y = [np.array(s, dtype=float) for s in state]
    f = lambda y: derivative(scenario, wrench, active_contacts, *y)
    for _ in range(substeps):
        k1 = f(y)
        k2 = f([a + h / 2 * b for a, b in zip(y, k1)])
        k3 = f([a + h / 2 * b for a, b in zip(y, k2)])
        k4 = f([a + h * b for a, b in zip(y, k3)])
        y = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
    return y


def scaled_state_error(scenario, a, b):
    """max-norm of the difference of two (r, rdot, L) states, L per unit mass."""
    return max(
        np.max(np.abs(a[0] - b[0])),
        np.max(np.abs(a[1] - b[1])),
        np.max(np.abs(a[2] - b[2])) / scenario.mass,
    )


def generators(contact):
    """Columns: the wrenches (force; torque about the centre) spanning the linear cone of a
    contact: for each corner, the edges of its friction pyramid |fx|, |fy| <= mu' fz in
    the contact frame. A point contact transmits a force only (3 rows)."""
    mu = contact.inner_mu
    edges = [contact.rotation @ np.array([sx * mu, sy * mu, 1.0]) for sx in (1, -1) for sy in (1, -1)]
    if not contact.is_surface:
        return np.array(edges).T
    columns = []
    for corner in contact.corners():
        lever = corner - contact.position
        for e in edges:
            columns.append(np.concatenate([e, np.cross(lever, e)]))
    return np.array(columns).T


def check_cones(scenario, traj, failures):
    knot_phases = scenario.knot_phases()
    worst = 0.0
    gens = [generators(c) for c in scenario.contacts]
    for j in range(traj.knots()):
        active = scenario.phases[knot_phases[j]][1]
        for c, contact in enumerate(scenario.contacts):
            w = traj.wrenches[j, c] / scenario.body_weight
            if c not in active:
                if np.max(np.abs(w)) > ZERO_TOLERANCE:
                    failures.append(
                        f"knot {j}: inactive contact '{contact.name}' has wrench {traj.wrenches[j, c]}"
                    )
                continue
            if not contact.is_surface and np.max(np.abs(w[3:])) > ZERO_TOLERANCE:
                failures.append(f"knot {j}: POINT contact '{contact.name}' has a torque {traj.wrenches[j, c, 3:]}")
            target = w if contact.is_surface else w[:3]
            _, residual = nnls(gens[c], target)
            worst = max(worst, residual)
            if residual > CONE_TOLERANCE:
                failures.append(
                    f"knot {j}: wrench of '{contact.name}' {traj.wrenches[j, c]} is outside its cone "
                    f"(distance to the generators' span {residual:.3e} body weights)"
                )
            if contact.max_normal_force is not None:
                fn = traj.wrenches[j, c, :3] @ contact.normal
                if fn > contact.max_normal_force * (1 + CONE_TOLERANCE):
                    failures.append(
                        f"knot {j}: normal force of '{contact.name}' {fn:.6f} N > max_normal_force "
                        f"{contact.max_normal_force} N"
                    )
    return worst


def check_boundary(scenario, traj, failures):
    m = scenario.mass
    p = traj.knots() - 1
    initial = scaled_state_error(
        scenario,
        (traj.com[0], traj.vel[0], traj.angular_momentum[0]),
        (scenario.com0, scenario.vel0, scenario.angular_momentum0),
    )
    if initial > BOUNDARY_TOLERANCE:
        failures.append(
            f"knot 0 (com {traj.com[0]}, com_velocity {traj.vel[0]}, angular_momentum "
            f"{traj.angular_momentum[0]}) differs from the scenario's state by {initial:.3e} (scaled)"
        )
    rest = max(np.max(np.abs(traj.vel[p])), np.max(np.abs(traj.angular_momentum[p])) / m)
    if rest > BOUNDARY_TOLERANCE:
        failures.append(
            f"last knot {p} is not at rest: com_velocity {traj.vel[p]}, angular_momentum {traj.angular_momentum[p]}"
        )
    # Static balance of the final wrench: sum f + m g = 0 and no moment about the CoM.
    active = scenario.phases[scenario.knot_phases()[p]][1]
    force, moment = np.zeros(3), np.zeros(3)
    for c in active:
        f, tau = traj.wrenches[p, c, :3], traj.wrenches[p, c, 3:]
        force += f
        moment += tau + np.cross(scenario.contacts[c].position - traj.com[p], f)
    balance = max(
        np.max(np.abs(force + m * scenario.gravity)), np.max(np.abs(moment))
    ) / scenario.body_weight
    if balance > BOUNDARY_TOLERANCE:
        failures.append(
            f"last knot {p}: the final wrench does not hold the robot statically "
            f"(sum f + m g = {force + m * scenario.gravity} N, moment about the CoM {moment} N m)"
        )
    if scenario.final_condition == FINAL_FIXED:
        err = np.max(np.abs(traj.com[p] - scenario.final_com))
        if err > BOUNDARY_TOLERANCE:
            failures.append(f"last knot {p}: com {traj.com[p]} is not final_com {scenario.final_com}")
    if scenario.com_box is not None:
        lower, upper = scenario.com_box
        below = np.max(lower - traj.com)
        above = np.max(traj.com - upper)
        if max(below, above) > BOUNDARY_TOLERANCE:
            j = int(np.argmax(np.maximum(lower - traj.com, traj.com - upper).max(axis=1)))
            failures.append(f"knot {j}: com {traj.com[j]} is outside the CoM box [{lower}, {upper}]")
    return max(initial, rest, balance)


def check_dynamics(scenario, traj, substeps, tolerance, failures):
    times = scenario.schedule()[0]
    knot_phases = scenario.knot_phases()
    p = traj.knots() - 1
    knot = lambda j: (traj.com[j], traj.vel[j], traj.angular_momentum[j])
    rollout = knot(0)
    worst_rollout, worst_defect = 0.0, 0.0
    rollout_tolerance = tolerance * max(1, p)
    names = ("com", "com_velocity", "angular_momentum")
    for j in range(p):
        active = scenario.phases[knot_phases[j]][1]
        dt = times[j + 1] - times[j]
        rollout = rk4_interval(scenario, traj.wrenches[j], active, rollout, dt, substeps)
        restarted = rk4_interval(scenario, traj.wrenches[j], active, knot(j), dt, substeps)
        err_rollout = scaled_state_error(scenario, rollout, knot(j + 1))
        err_defect = scaled_state_error(scenario, restarted, knot(j + 1))
        worst_rollout = max(worst_rollout, err_rollout)
        worst_defect = max(worst_defect, err_defect)
        if err_defect > tolerance:
            detail = ", ".join(
                f"{n} {q} (RK4 {r})" for n, q, r in zip(names, knot(j + 1), restarted)
            )
            failures.append(
                f"interval {j} [{times[j]:.4f}, {times[j + 1]:.4f}] s: knot {j + 1} is not the continuous "
                f"dynamics from knot {j} (error {err_defect:.3e} scaled > {tolerance:.1e}): {detail}"
            )
        elif err_rollout > rollout_tolerance:
            failures.append(
                f"knot {j + 1}: the open-loop RK4 rollout from knot 0 is {err_rollout:.3e} (scaled) "
                f"away, > {rollout_tolerance:.1e}"
            )
    return worst_rollout, worst_defect


def check_cost(scenario, traj, failures):
    times = scenario.schedule()[0]
    dt = np.diff(times)
    cost = float(np.sum(dt * np.sum(traj.angular_momentum[:-1] ** 2, axis=1)))
    if abs(cost - traj.cost) > COST_RELATIVE_TOLERANCE * max(abs(cost), scenario.mass**2 * 1e-6):
        failures.append(
            f"angular_momentum_cost {traj.cost!r} differs from sum dt_j |L_j|^2 = {cost!r} of the knots"
        )
    return cost


def summarize(failures, per_kind=6):
    """The first few failures of each kind (dynamics, cone, boundary, cost), so that a
    broken cone is not hidden behind the dynamics failures it causes."""
    kinds = {}
    for f in failures:
        kind = "dynamics" if f.startswith("interval") or "rollout" in f else "other"
        kind = "cone" if ("cone" in f or "contact" in f) and kind == "other" else kind
        kinds.setdefault(kind, []).append(f)
    lines = []
    for kind in ("cone", "other", "dynamics"):
        items = kinds.get(kind, [])
        lines += items[:per_kind]
        if len(items) > per_kind:
            lines.append(f"... and {len(items) - per_kind} more {kind} failures")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("scenario")
    parser.add_argument("trajectory")
    parser.add_argument("--substeps", type=int, default=50, help="RK4 substeps per knot interval")
    parser.add_argument(
        "--tolerance", type=float, default=1e-9, help="per-interval dynamics tolerance (scaled)"
    )
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    scenario, traj = load_pair(args.scenario, args.trajectory, parse_overrides(args.set))
    failures = []
    worst_rollout, worst_defect = check_dynamics(scenario, traj, args.substeps, args.tolerance, failures)
    worst_cone = check_cones(scenario, traj, failures)
    worst_boundary = check_boundary(scenario, traj, failures)
    cost = check_cost(scenario, traj, failures)
    print(
        f"rk4_check {args.scenario}: {traj.knots()} knots, status {traj.status_name}, "
        f"integrator {scenario.integrator}, {args.substeps} RK4 substeps per interval"
    )
    print(f"  open-loop rollout from knot 0: max error {worst_rollout:.3e} (scaled)")
    print(f"  per-interval defect:           max error {worst_defect:.3e} (scaled, tolerance {args.tolerance:.1e})")
    print(f"  cone membership (generators, nnls): max distance {worst_cone:.3e} body weights")
    print(f"  initial state / final rest:    max error {worst_boundary:.3e}")
    print(f"  cost sum dt |L|^2 = {cost:.9e} (reported {traj.cost:.9e})")
    if failures:
        fail(f"{len(failures)} check(s) failed:\n  " + "\n  ".join(summarize(failures)))
    print("rk4_check: OK")


if __name__ == "__main__":
    run_main(main)
    sys.exit(0)
