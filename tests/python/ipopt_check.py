#!/usr/bin/env python3
"""Independent check of the planner's optimum: the TRUE non-convex problem (30) in CasADi,
solved by Ipopt from an initial guess that is not the planner's solution.

    ipopt_check.py SCENARIO.yaml TRAJ.json [--min-cost C] [--rel-tol 0.01] [--set k=v ...]

Problem, on the scenario's knots (common.Scenario.schedule):
  variables  x_j = [l_j, r_j, rdot_j] with l = L2 / m (angular momentum about the world
             origin per unit mass, eq. 10), j = 0..p; the wrench of every contact active
             in knot j's phase, in body weights (N / (m |g|)), force then torque about the
             contact centre (surfaces) or force only (points);
  dynamics   the `exact` zero-order-hold formulas of docs/conventions.md (or forward Euler,
             eqs. 20-21, with integrator: euler), linear in the variables;
  cones      Caron et al.'s closed form of the rectangle CWC with mu' = mu / sqrt(2), the
             point pyramid, max_normal_force; written here from the paper, in the
             contact frame;
  boundary   x_0 = the scenario's state; FINAL_AT_REST: rdot_p = 0, l_p = 0 and knot p's
             wrench balances gravity and its moment (eq. 29 with L2 = 0); FINAL_FIXED also
             r_p = final_com (eq. 23); the CoM box on every r_j (eq. 26);
  objective  sum_{j<p} dt_j |l_j - r_j x rdot_j|^2, i.e. the angular_momentum_cost divided
             by m^2 (per unit mass, so it is O(1e-2) for a human-sized robot and Ipopt's
             tolerances mean the same for every mass); reported times m^2.

The cold start is the cubic Hermite of eq. 31 from (r_0, rdot_0) to (r_f, 0) with L = 0
and zero wrenches (computed here, not read from the planner). Its optimum must agree with
the planner's angular_momentum_cost within --rel-tol (1 %). Ipopt is also warm-started
from the planner's trajectory: if it does not move (same cost, CoM within millimetres),
the planner's trajectory is a KKT point of (30), a local optimum; that distinguishes "the
planner is not at an optimum" from "Ipopt found another local minimum".
Exits 1 when the costs disagree, when the planner's trajectory violates the NLP's
constraints, or when its cost is below --min-cost (the comparison would be vacuous).
"""

import argparse
import sys
import time

import casadi as ca
import numpy as np

from common import FINAL_FIXED, fail, load_pair, parse_overrides, run_main

# Absolute floor of the cost comparison in (kg m^2/s)^2 s: below it both costs are zero.
COST_FLOOR = 1e-6
# Largest constraint violation of the planner's trajectory in this NLP (scaled units).
FEASIBILITY_TOLERANCE = 1e-7


def surface_cone_rows(mu, x, y):
    """Rows a with a . (f, tau) <= 0 in the contact frame: the rectangle CWC of Caron,
    Pham & Nakamura 2015 (friction pyramids at the four corners)."""
    rows = [
        [1, 0, -mu, 0, 0, 0],
        [-1, 0, -mu, 0, 0, 0],
        [0, 1, -mu, 0, 0, 0],
        [0, -1, -mu, 0, 0, 0],
        [0, 0, -y, 1, 0, 0],
        [0, 0, -y, -1, 0, 0],
        [0, 0, -x, 0, 1, 0],
        [0, 0, -x, 0, -1, 0],
    ]
    # tau_min <= tau_z <= tau_max with
    #   tau_min = -mu (X+Y) fz + |Y fx - mu tx| + |X fy - mu ty|
    #   tau_max =  mu (X+Y) fz - |Y fx + mu tx| - |X fy + mu ty|
    for a in (1, -1):
        for b in (1, -1):
            rows.append([a * y, b * x, -mu * (x + y), a * mu, b * mu, 1])
            rows.append([-a * y, -b * x, -mu * (x + y), a * mu, b * mu, -1])
    return np.array(rows, dtype=float)


def world_cone(contact):
    """(A, b) with A w <= b on the world-frame wrench w of a contact, in body weights."""
    mu = contact.inner_mu
    rot = contact.rotation
    if contact.is_surface:
        local = surface_cone_rows(mu, contact.half_x, contact.half_y)
        # a . (R^T f, R^T tau) = (R a_f) . f + (R a_tau) . tau
        a = np.hstack([local[:, :3] @ rot.T, local[:, 3:] @ rot.T])
    else:
        local = np.array([[1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu]], dtype=float)
        a = local @ rot.T
    b = np.zeros(a.shape[0])
    if contact.max_normal_force is not None:
        row = np.zeros(a.shape[1])
        row[:3] = contact.normal
        a = np.vstack([a, row])
        b = np.append(b, contact.max_normal_force)
    return a, b


class Problem:
    """Problem (30) on the scenario's knots, as a CasADi NLP."""

    def __init__(self, scenario):
        self.scenario = scenario
        sc = scenario
        self.times, _ = sc.schedule()
        self.knot_phases = sc.knot_phases()
        self.p = len(self.times) - 1
        s = sc.accel_unit
        g = sc.gravity
        m = sc.mass
        dims = [6 if c.is_surface else 3 for c in sc.contacts]
        # Decision vector layout: all states, then per knot the active contacts' wrenches.
        self.n_states = 9 * (self.p + 1)
        self.wrench_slots = []  # (knot, contact, first column, dim)
        col = self.n_states
        for j in range(self.p + 1):
            for c in sc.phases[self.knot_phases[j]][1]:
                self.wrench_slots.append((j, c, col, dims[c]))
                col += dims[c]
        self.n = col
        z = ca.SX.sym("z", self.n)
        self.z = z
        state = lambda j: (z[9 * j : 9 * j + 3], z[9 * j + 3 : 9 * j + 6], z[9 * j + 6 : 9 * j + 9])
        by_knot = {}
        for j, c, start, dim in self.wrench_slots:
            by_knot.setdefault(j, []).append((c, z[start : start + dim]))

        def resultant(j):
            """sum f_i and sum (tau_i + p_i x f_i) per unit mass, for knot j's wrenches."""
            force, moment = ca.SX.zeros(3), ca.SX.zeros(3)
            for c, w in by_knot.get(j, []):
                f = w[:3] * s
                force += f
                moment += ca.cross(ca.DM(sc.contacts[c].position), f)
                if w.shape[0] == 6:
                    moment += w[3:] * s
            return force, moment

        g_dm = ca.DM(g)
        eqs, ineqs, ineq_ub = [], [], []
        exact = sc.integrator == "exact"
        if sc.integrator not in ("exact", "euler"):
            fail(f"unknown integrator {sc.integrator!r}")
        for j in range(self.p):
            t = self.times[j + 1] - self.times[j]
            l, r, v = state(j)
            l1, r1, v1 = state(j + 1)
            force, moment = resultant(j)
            a = force + g_dm
            if exact:
                eqs += [
                    l1 - (l + t * moment + ca.cross(t * r + t**2 / 2 * v + t**3 / 6 * a, g_dm)),
                    r1 - (r + t * v + t**2 / 2 * a),
                    v1 - (v + t * a),
                ]
            else:
                eqs += [l1 - (l + t * (moment + ca.cross(r, g_dm))), r1 - (r + t * v), v1 - (v + t * a)]
        # Cones.
        for j, c, start, dim in self.wrench_slots:
            a_cone, b_cone = world_cone(sc.contacts[c])
            ineqs.append(ca.mtimes(ca.DM(a_cone), z[start : start + dim]))
            # max_normal_force is in N; the wrench in body weights.
            ineq_ub.append(b_cone / sc.body_weight)
        # Initial state (eq. 22) with L2 = L + m r x rdot.
        l0 = sc.angular_momentum0 / m + np.cross(sc.com0, sc.vel0)
        l, r, v = state(0)
        eqs += [l - ca.DM(l0), r - ca.DM(sc.com0), v - ca.DM(sc.vel0)]
        # Final rest and static balance (eq. 29 with L2 = 0), FINAL_FIXED (eq. 23).
        l, r, v = state(self.p)
        force, moment = resultant(self.p)
        eqs += [v, l, force + g_dm, moment + ca.cross(r, g_dm)]
        if sc.final_condition == FINAL_FIXED:
            eqs.append(r - ca.DM(sc.final_com))
        g_eq = ca.vertcat(*eqs)
        g_in = ca.vertcat(*ineqs) if ineqs else ca.SX.zeros(0)
        self.g = ca.vertcat(g_eq, g_in)
        self.lbg = np.concatenate([np.zeros(g_eq.shape[0]), -np.inf * np.ones(g_in.shape[0])])
        self.ubg = np.concatenate([np.zeros(g_eq.shape[0])] + ineq_ub) if ineq_ub else np.zeros(g_eq.shape[0])
        # CoM box as bounds on r_j.
        self.lbx = -np.inf * np.ones(self.n)
        self.ubx = np.inf * np.ones(self.n)
        if sc.com_box is not None:
            lower, upper = sc.com_box
            for j in range(self.p + 1):
                self.lbx[9 * j + 3 : 9 * j + 6] = lower
                self.ubx[9 * j + 3 : 9 * j + 6] = upper
        # Objective (30) per unit mass: L / m = l - r x rdot.
        cost = 0
        for j in range(self.p):
            l, r, v = state(j)
            momentum = l - ca.cross(r, v)
            cost += (self.times[j + 1] - self.times[j]) * ca.dot(momentum, momentum)
        self.f = cost
        self.evaluate = ca.Function("evaluate", [z], [cost, self.g])

    def solve(self, z0, warm=False, tol=1e-10):
        options = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.tol": tol,
            "ipopt.acceptable_tol": max(tol, 1e-8),
            "ipopt.max_iter": 3000,
            "ipopt.sb": "yes",
        }
        if warm:
            # Start at the given point with a small barrier so that Ipopt does not push
            # the inequalities to the interior first: what it then does is pure descent.
            options.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": 1e-9,
                    "ipopt.warm_start_bound_push": 1e-12,
                    "ipopt.warm_start_mult_bound_push": 1e-12,
                    "ipopt.warm_start_slack_bound_push": 1e-12,
                    "ipopt.warm_start_bound_frac": 1e-12,
                    "ipopt.warm_start_slack_bound_frac": 1e-12,
                }
            )
        solver = ca.nlpsol("p30", "ipopt", {"x": self.z, "f": self.f, "g": self.g}, options)
        start = time.perf_counter()
        sol = solver(x0=z0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        stats = solver.stats()
        return {
            "z": np.array(sol["x"]).ravel(),
            "cost": float(sol["f"]) * self.scenario.mass**2,
            "status": stats["return_status"],
            "success": bool(stats["success"]),
            "iterations": stats["iter_count"],
            "seconds": time.perf_counter() - start,
        }

    def cubic_guess(self):
        """Eq. 31: the cubic Hermite from (r_0, rdot_0) to (r_f, 0), L = 0, zero wrenches."""
        sc = self.scenario
        rf = sc.initial_guess_com()
        total = self.times[-1]
        z = np.zeros(self.n)
        for j, t in enumerate(self.times):
            s = t / total
            h00, h10, h01 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2
            d00, d10, d01 = (6 * s**2 - 6 * s) / total, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / total
            r = h00 * sc.com0 + h10 * total * sc.vel0 + h01 * rf
            v = d00 * sc.com0 + d10 * sc.vel0 + d01 * rf
            z[9 * j : 9 * j + 9] = np.concatenate([np.cross(r, v), r, v])
        return z

    def from_trajectory(self, traj):
        """The planner's trajectory as a point of this NLP."""
        sc = self.scenario
        z = np.zeros(self.n)
        for j in range(self.p + 1):
            r, v = traj.com[j], traj.vel[j]
            l = traj.angular_momentum[j] / sc.mass + np.cross(r, v)
            z[9 * j : 9 * j + 9] = np.concatenate([l, r, v])
        for j, c, start, dim in self.wrench_slots:
            z[start : start + dim] = traj.wrenches[j, c, :dim] / sc.body_weight
        return z

    def violation(self, z):
        """Largest constraint violation of z (scaled units)."""
        _, g = self.evaluate(z)
        g = np.array(g).ravel()
        worst = max(np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0))
        worst = max(worst, np.max(self.lbx - z, initial=0.0), np.max(z - self.ubx, initial=0.0))
        return float(worst)

    def max_com_difference(self, a, b):
        ra = a[: self.n_states].reshape(-1, 9)[:, 3:6]
        rb = b[: self.n_states].reshape(-1, 9)[:, 3:6]
        return float(np.max(np.linalg.norm(ra - rb, axis=1)))


def agree(a, b, rel):
    return abs(a - b) <= rel * max(abs(a), abs(b)) + COST_FLOOR


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("scenario")
    parser.add_argument("trajectory")
    parser.add_argument("--rel-tol", type=float, default=0.01, help="relative cost agreement (default 1 %%)")
    parser.add_argument(
        "--min-cost",
        type=float,
        default=0.0,
        help="fail unless the planner's cost exceeds this (so that the comparison means something)",
    )
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    scenario, traj = load_pair(args.scenario, args.trajectory, parse_overrides(args.set))
    if traj.status != 0:
        fail(f"the planner did not converge ({traj.status_name}: {traj.message}); nothing to compare")

    built = time.perf_counter()
    problem = Problem(scenario)
    built = time.perf_counter() - built
    print(
        f"ipopt_check {args.scenario}: problem (30) with {problem.p + 1} knots, {problem.n} variables, "
        f"{problem.g.shape[0]} constraints, integrator {scenario.integrator} (built in {built:.2f} s)"
    )
    failures = []

    planner_point = problem.from_trajectory(traj)
    planner_violation = problem.violation(planner_point)
    planner_objective = float(problem.evaluate(planner_point)[0]) * scenario.mass**2
    print(f"  planner: angular_momentum_cost {traj.cost:.9g} (objective of (30) at its trajectory {planner_objective:.9g}), "
          f"constraint violation {planner_violation:.2e}")
    if planner_violation > FEASIBILITY_TOLERANCE:
        failures.append(f"the planner's trajectory violates the constraints of (30) by {planner_violation:.3e} (scaled)")
    if not agree(planner_objective, traj.cost, 1e-6):
        failures.append(f"angular_momentum_cost {traj.cost!r} is not the objective at its own trajectory {planner_objective!r}")
    if traj.cost <= args.min_cost:
        failures.append(f"the planner's cost {traj.cost:.3e} is not above --min-cost {args.min_cost:.1e}: comparison is vacuous")

    cold = problem.solve(problem.cubic_guess())
    print(
        f"  Ipopt from the cubic guess (eq. 31): cost {cold['cost']:.9g}, {cold['status']}, "
        f"{cold['iterations']} iterations, {cold['seconds']:.2f} s"
    )
    warm = problem.solve(planner_point, warm=True)
    moved = problem.max_com_difference(warm["z"], planner_point)
    print(
        f"  Ipopt warm-started from the planner: cost {warm['cost']:.9g}, {warm['status']}, "
        f"{warm['iterations']} iterations, CoM moved at most {moved * 1e3:.3f} mm"
    )
    if not cold["success"]:
        failures.append(f"Ipopt from the cubic guess did not solve (30): {cold['status']}")
    planner_is_local_optimum = warm["success"] and agree(warm["cost"], traj.cost, args.rel_tol)
    if not agree(cold["cost"], traj.cost, args.rel_tol):
        diff = (traj.cost - cold["cost"]) / max(abs(cold["cost"]), COST_FLOOR)
        if planner_is_local_optimum:
            verdict = (
                "Ipopt found a different local minimum; warm-started at the planner's trajectory it stays "
                f"(cost {warm['cost']:.6g}), so the planner's is a local optimum (KKT) of (30)"
            )
        else:
            verdict = (
                f"warm-started at the planner's trajectory Ipopt goes on to cost {warm['cost']:.6g} "
                f"({warm['status']}), so the planner's trajectory is NOT a local optimum of (30)"
            )
        failures.append(
            f"costs disagree: planner {traj.cost:.6g}, Ipopt {cold['cost']:.6g} "
            f"({diff * 100:+.2f} % relative to Ipopt, tolerance {args.rel_tol * 100:g} %); {verdict}"
        )
    elif not planner_is_local_optimum:
        failures.append(
            f"warm-started at the planner's trajectory Ipopt ends at cost {warm['cost']:.6g} ({warm['status']}), "
            f"not the planner's {traj.cost:.6g}"
        )
    else:
        print(
            f"  costs agree: planner {traj.cost:.6g}, Ipopt {cold['cost']:.6g} "
            f"({(traj.cost - cold['cost']) / max(abs(cold['cost']), COST_FLOOR) * 100:+.3f} %)"
        )
    if failures:
        fail(f"{len(failures)} check(s) failed:\n  " + "\n  ".join(failures))
    print("ipopt_check: OK")


if __name__ == "__main__":
    run_main(main)
    sys.exit(0)
