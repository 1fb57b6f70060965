#!/usr/bin/env python3
"""Side by side: the whole `centroidal plan` process against CasADi + Ipopt's solve time on
the true non-convex problem (30), on the same scenario files.

    ipopt_bench.py [--centroidal BIN] [--repeats N] [--ipopt-tol TOL] [--set k=v ...] SCENARIO.yaml...

For every scenario:
  centroidal  `BIN plan SCENARIO --output tmp.json` run max(N, 9) times; the wall time of
              the whole process (start, parsing, transcription, every QP, verification,
              writing the JSON), median of those runs; status, iterations and
              angular_momentum_cost from the JSON.
  Ipopt       the model of ipopt_check.py (problem (30) on the scenario's knots, `exact`
              or `euler` dynamics, the cones written from the paper, per-unit-mass
              objective), solved from the cubic guess of eq. 31 with Ipopt's default
              tolerance 1e-8 (--ipopt-tol) and MUMPS; the time of the solver call alone
              (building the CasADi expressions is not counted), median of N.
  ratio       Ipopt seconds / centroidal seconds, and the planner's cost relative to
              Ipopt's optimum.

Prints one table; exits 1 only when a run fails outright (no trajectory, Ipopt error).
Both run in this process's machine one after the other, so the ratio is taken in one run.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from common import Scenario, parse_overrides
from ipopt_check import COST_FLOOR, Problem

# The planner is run at least this many times (its median is quoted).
PLANNER_RUNS = 9


def run_planner(binary, scenario, overrides, repeats, workdir):
    output = os.path.join(workdir, "trajectory.json")
    args = [binary, "plan", scenario, "--output", output]
    for pair in overrides:
        args += ["--set", pair]
    # The planner's runs take milliseconds, so a few more of them cost nothing and keep
    # one slow run on this shared machine from setting the median. The child writes to
    # /dev/null: no pipe for this process to drain while the clock runs.
    times = []
    for _ in range(max(repeats, PLANNER_RUNS)):
        start = time.perf_counter()
        done = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            again = subprocess.run(args, capture_output=True, text=True)
            return {"error": f"exit {done.returncode}: {again.stderr.strip() or again.stdout.strip()}"}
    with open(output) as f:
        doc = json.load(f)
    names = {0: "CONVERGED", 1: "ITERATION_LIMIT", 2: "INFEASIBLE", 3: "INVALID_PLAN", 4: "SOLVER_ERROR"}
    return {
        "seconds": statistics.median(times),
        "status": names.get(doc["status"], str(doc["status"])),
        "iterations": doc["iteration"],
        "newton_steps": doc.get("newton_steps"),
        "method": doc.get("method", "?"),
        "cost": doc["angular_momentum_cost"],
        "knots": len(doc["knots"]),
    }


def run_ipopt(scenario_path, overrides, repeats, tol):
    scenario = Scenario(scenario_path, parse_overrides(overrides))
    problem = Problem(scenario)
    runs = [problem.solve(problem.cubic_guess(), tol=tol) for _ in range(repeats)]
    best = runs[0]
    return {
        "seconds": statistics.median(r["seconds"] for r in runs),
        "status": best["status"],
        "success": best["success"],
        "iterations": best["iterations"],
        "cost": best["cost"],
        "knots": problem.p + 1,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("scenarios", nargs="+")
    parser.add_argument("--centroidal", default="target/release/centroidal")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ipopt-tol", type=float, default=1e-8)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()

    header = (
        f"{'scenario':<30} {'knots':>5} | {'centroidal':>10} {'it':>4} {'KKT':>5} {'cost':>12} {'status':<15} | "
        f"{'Ipopt':>9} {'its':>4} {'cost':>12} | {'ratio':>6} {'cost vs Ipopt':>13}"
    )
    print(f"centroidal: whole `plan` process, median of {max(args.repeats, PLANNER_RUNS)}; "
          f"Ipopt: solver call, tol {args.ipopt_tol:g}, median of {args.repeats}")
    print("it: the planner's iterations (QPs for `sequence`, Newton steps for `gauss_newton`); "
          "KKT: its KKT factorisations over the whole solve (newton_steps); its: Ipopt's iterations")
    print(header)
    print("-" * len(header))
    failed = False
    ratios = []
    with tempfile.TemporaryDirectory() as workdir:
        for path in args.scenarios:
            name = os.path.splitext(os.path.basename(path))[0]
            planner = run_planner(args.centroidal, path, args.set, args.repeats, workdir)
            if "error" in planner:
                print(f"{name:<30} centroidal failed: {planner['error']}")
                failed = True
                continue
            ipopt = run_ipopt(path, args.set, args.repeats, args.ipopt_tol)
            ratio = ipopt["seconds"] / planner["seconds"]
            ratios.append(ratio)
            rel = (planner["cost"] - ipopt["cost"]) / max(abs(ipopt["cost"]), COST_FLOOR)
            ipopt_note = "" if ipopt["success"] else f"  Ipopt: {ipopt['status']}"
            print(
                f"{name:<30} {planner['knots']:>5} | {planner['seconds'] * 1e3:>8.1f}ms {planner['iterations']:>4} "
                f"{planner['newton_steps'] if planner['newton_steps'] is not None else '?':>5} "
                f"{planner['cost']:>12.6g} {planner['status']:<15} | {ipopt['seconds'] * 1e3:>7.1f}ms "
                f"{ipopt['iterations']:>4} {ipopt['cost']:>12.6g} | {ratio:>5.1f}x {rel * 100:>+12.4f}%{ipopt_note}"
            )
            sys.stdout.flush()
            failed |= not ipopt["success"]
    if ratios:
        print(f"ratio Ipopt / centroidal: min {min(ratios):.1f}x, median {statistics.median(ratios):.1f}x, "
              f"max {max(ratios):.1f}x")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
