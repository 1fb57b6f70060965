#!/usr/bin/env python3
"""Independent check of a capture region written by `centroidal capture-region --output`:
another transcription of P1 (eq. 28), solved by another LP solver (HiGHS, via scipy).

    capture_region_check.py SCENARIO.yaml REGION.json [--points N] [--directions K] [--set k=v ...]

The constraints are those of problem (30) in ipopt_check.py (written from the paper and
docs/conventions.md, not from the planner): the `exact` (or Euler) dynamics, the closed-form
cones, the final rest, the CoM box. They are linear, so CasADi's Jacobian gives them
exactly as a sparse matrix. The initial state x_0 = [L2 / m, r, rdot] is computed here as
a function of the slice's two coordinates s (eq. 10, L2 = L + m r x rdot, the rest of the
state held at the scenario's values), checked to be affine in s, and the LP gets s as two
more variables bounded to the region's window. Checks:
  - support function: for K directions d, h(d) = max d.s by HiGHS lies between the
    inner polygon's max d.v and the outer polygon's, and the two differ by at most the
    region's tolerance;
  - points: N random points inside the inner polygon (at least a fraction of the
    tolerance from its boundary) are capturable (the LP is feasible), N random points
    outside the outer polygon by 1 to 3 tolerances (inside the window) are not;
  - the JSON: slice names, counter-clockwise polygons, `empty` with both lists empty.
For an empty region, the LP over the whole window must be infeasible.
"""

import argparse
import json
import sys

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from common import fail, parse_overrides, run_main, Scenario
from ipopt_check import Problem

AXES = {"x": 0, "y": 1, "z": 2}
# Slack of the comparisons against HiGHS, in the slice's units.
SLACK = 1e-6


def coordinate(name):
    field, axis = name.split(".")
    if field not in ("com", "com_velocity") or axis not in AXES:
        fail(f"slice coordinate {name!r} is not com.x/y/z or com_velocity.x/y/z")
    return field, AXES[axis]


def initial_state(sc, slice_names, s):
    """x_0 = [L2/m, r, rdot] with the sliced coordinates set to s (eq. 10)."""
    r = sc.com0.copy()
    v = sc.vel0.copy()
    for name, value in zip(slice_names, s):
        field, i = coordinate(name)
        (r if field == "com" else v)[i] = value
    l2 = sc.angular_momentum0 / sc.mass + np.cross(r, v)
    return np.concatenate([l2, r, v])


class SliceLp:
    """P1's constraints (ipopt_check.Problem) with the initial state affine in s."""

    def __init__(self, sc, slice_names, window):
        problem = Problem(sc)
        n = problem.n
        z = problem.z
        jac = ca.Function("constraint_jacobian", [z], [ca.jacobian(problem.g, z)])
        a = sp.csc_matrix(jac(np.zeros(n)).sparse())
        g0 = np.array(problem.evaluate(np.zeros(n))[1]).ravel()
        lbg, ubg = problem.lbg - g0, problem.ubg - g0
        a = sp.csr_matrix(a)
        # The rows x_0[c] - const = 0: a single 1 in one of state 0's columns, and equality.
        init_rows = {}
        for row in range(a.shape[0]):
            start, end = a.indptr[row], a.indptr[row + 1]
            if end - start == 1 and a.indices[start] < 9 and a.data[start] == 1.0 and lbg[row] == ubg[row]:
                init_rows[int(a.indices[start])] = row
        if sorted(init_rows) != list(range(9)):
            fail(f"cannot find the 9 initial-state rows of the transcription (found {sorted(init_rows)})")
        x0 = initial_state(sc, slice_names, [0.0, 0.0])
        e1 = initial_state(sc, slice_names, [1.0, 0.0]) - x0
        e2 = initial_state(sc, slice_names, [0.0, 1.0]) - x0
        both = initial_state(sc, slice_names, [1.0, 1.0]) - x0
        if np.max(np.abs(both - e1 - e2)) > 1e-12:
            fail(f"the initial state is not affine in the slice {slice_names}: L2 would be bilinear")
        # Row: x_0[c] - e1[c] s1 - e2[c] s2 = x0[c].
        extra = sp.lil_matrix((a.shape[0], 2))
        for c, row in init_rows.items():
            extra[row, 0] = -e1[c]
            extra[row, 1] = -e2[c]
            lbg[row] = ubg[row] = x0[c]
        full = sp.hstack([a, extra.tocsr()]).tocsr()
        eq = lbg == ubg
        finite_up = ~eq & np.isfinite(ubg)
        finite_lo = ~eq & np.isfinite(lbg)
        self.a_eq, self.b_eq = full[eq], ubg[eq]
        self.a_ub = sp.vstack([full[finite_up], -full[finite_lo]]).tocsr()
        self.b_ub = np.concatenate([ubg[finite_up], -lbg[finite_lo]])
        lower, upper = np.array(window["lower"]), np.array(window["upper"])
        self.bounds = [
            (None if not np.isfinite(lo) else lo, None if not np.isfinite(hi) else hi)
            for lo, hi in zip(problem.lbx, problem.ubx)
        ] + [(lower[0], upper[0]), (lower[1], upper[1])]
        self.n = n
        self.fixed_bounds = list(self.bounds)

    def solve(self, c, point=None):
        bounds = list(self.bounds)
        if point is not None:
            bounds[-2] = (point[0], point[0])
            bounds[-1] = (point[1], point[1])
        # HiGHS's default (dual simplex after presolve) now and then ends with an unknown
        # model status near the boundary; its interior point method, then the simplex
        # without presolve, settle those.
        for method, options in (("highs", {}), ("highs-ipm", {}), ("highs-ds", {"presolve": False})):
            res = linprog(
                c,
                A_ub=self.a_ub,
                b_ub=self.b_ub,
                A_eq=self.a_eq,
                b_eq=self.b_eq,
                bounds=bounds,
                method=method,
                options=options,
            )
            if res.status in (0, 2):
                break
        return res

    def support(self, d):
        c = np.zeros(self.n + 2)
        c[-2:] = -np.asarray(d)
        res = self.solve(c)
        if res.status != 0:
            fail(f"HiGHS: the support LP in direction {d} ended with status {res.status}: {res.message}")
        return -res.fun

    def capturable(self, point):
        res = self.solve(np.zeros(self.n + 2), point)
        if res.status == 0:
            return True
        if res.status == 2:
            return False
        fail(f"HiGHS: the feasibility LP at {point} ended with status {res.status}: {res.message}")


def area(poly):
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def inside_by(poly, p):
    """Signed distance of p inside a counter-clockwise convex polygon (negative outside)."""
    best = np.inf
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # outward
        best = min(best, -float(np.dot(p - a, normal)))
    return best


def distance_outside(poly, p):
    """Distance from p to a convex polygon (0 inside)."""
    if inside_by(poly, p) >= 0:
        return 0.0
    best = np.inf
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * (b - a)))))
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("scenario")
    parser.add_argument("region")
    parser.add_argument("--points", type=int, default=12)
    parser.add_argument("--directions", type=int, default=12)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    sc = Scenario(args.scenario, parse_overrides(args.set))
    with open(args.region) as f:
        region = json.load(f)
    for key in ("slice", "inner", "outer", "tolerance", "empty"):
        if key not in region:
            fail(f"{args.region}: no '{key}' (docs/cli.md, capture-region --output)")
    names = region["slice"]
    if len(names) != 2:
        fail(f"slice {names!r} is not two coordinates")
    lp = SliceLp(sc, names, region["window"])
    print(f"capture_region_check {args.scenario} ({names[0]}, {names[1]}): {lp.n} + 2 variables")
    if region["empty"]:
        if region["inner"] or region["outer"]:
            fail("an empty region must have empty inner and outer lists")
        res = lp.solve(np.zeros(lp.n + 2))
        if res.status != 2:
            fail(f"the region is reported empty, but HiGHS finds the slice LP {res.message} (status {res.status})")
        print("  empty, and HiGHS agrees: no state of the slice in the window is capturable")
        print("capture_region_check: OK")
        return
    inner = np.array(region["inner"], dtype=float)
    outer = np.array(region["outer"], dtype=float)
    tol = float(region["tolerance"])
    if len(inner) < 3 or len(outer) < 3:
        fail(f"degenerate polygons: {len(inner)} inner, {len(outer)} outer vertices")
    if area(inner) <= 0 or area(outer) <= 0:
        fail(f"polygons not counter-clockwise: areas {area(inner)}, {area(outer)}")
    failures = []
    for v in inner:
        if distance_outside(outer, v) > SLACK:
            failures.append(f"inner vertex {v} lies outside the outer polygon")

    angles = np.linspace(0, 2 * np.pi, args.directions, endpoint=False) + 0.1
    worst = 0.0
    for t in angles:
        d = np.array([np.cos(t), np.sin(t)])
        h = lp.support(d)
        h_in, h_out = float(np.max(inner @ d)), float(np.max(outer @ d))
        worst = max(worst, h - h_in, h_out - h)
        if h < h_in - SLACK:
            failures.append(f"direction {d}: HiGHS's support {h:.9f} is below the inner polygon's {h_in:.9f}")
        if h > h_out + SLACK:
            failures.append(f"direction {d}: HiGHS's support {h:.9f} is beyond the outer polygon's {h_out:.9f}")
        if h_out - h_in > tol + SLACK:
            failures.append(f"direction {d}: outer and inner differ by {h_out - h_in:.3e} > tolerance {tol:.3e}")
    print(f"  support in {len(angles)} directions: HiGHS within [inner, outer], largest distance to either {worst:.3e}")

    rng = np.random.default_rng(args.seed)
    lower, upper = np.array(region["window"]["lower"]), np.array(region["window"]["upper"])
    # Inside: uniform in the inner polygon's bounding box, kept when a quarter of the
    # tolerance inside it.
    lo, hi = inner.min(axis=0), inner.max(axis=0)
    inside, tries = 0, 0
    while inside < args.points and tries < 100000:
        tries += 1
        p = lo + rng.random(2) * (hi - lo)
        if inside_by(inner, p) >= 0.25 * tol:
            inside += 1
            if not lp.capturable(p):
                failures.append(f"{p} inside the inner polygon (by {inside_by(inner, p):.3e}) is not capturable")
    # Outside: a random point of the outer boundary pushed out along its edge's normal
    # by 1 to 3 tolerances (its distance to the convex polygon is exactly that push),
    # kept when inside the window (beyond it the region is clipped, not ended).
    edges = [(outer[i], outer[(i + 1) % len(outer)]) for i in range(len(outer))]
    lengths = np.array([np.linalg.norm(b - a) for a, b in edges])
    outside, tries = 0, 0
    while outside < args.points and tries < 100000:
        tries += 1
        a, b = edges[rng.choice(len(edges), p=lengths / lengths.sum())]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
        push = tol * (1.0 + 2.0 * rng.random()) + SLACK
        p = a + rng.random() * edge + push * normal
        if np.all(p >= lower) and np.all(p <= upper) and distance_outside(outer, p) > tol:
            outside += 1
            if lp.capturable(p):
                failures.append(f"{p}, {distance_outside(outer, p):.3e} outside the outer polygon, is capturable")
    if inside < args.points:
        failures.append(f"could only sample {inside} points inside the inner polygon")
    print(f"  {inside} points inside the inner polygon capturable, {outside} beyond the outer one "
          f"(inside the window) not capturable (HiGHS)")
    if failures:
        fail(f"{len(failures)} check(s) failed:\n  " + "\n  ".join(failures[:20]))
    print("capture_region_check: OK")


if __name__ == "__main__":
    run_main(main)
    sys.exit(0)
