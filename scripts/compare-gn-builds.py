#!/usr/bin/env python3
"""Two builds of examples/gn_trace side by side: `method: gauss_newton` on each scenario,
runs interleaved (A, B, A, B, ...) so that a loaded machine slows both alike, the median
of the process CPU time (user + sys) of each, the Newton steps, and the ratio A/B.

    cargo build --release --example gn_trace && cp target/release/examples/gn_trace /tmp/gn_a
    (change, rebuild) && cp target/release/examples/gn_trace /tmp/gn_b
    scripts/compare-gn-builds.py /tmp/gn_a /tmp/gn_b 5 scenarios/*.yaml [NAME=VALUE ...]

NAME=VALUE arguments are environment variables for B's runs only (gn_trace reads e.g.
REFINE, CG, TAU, Z0, S0, DAMP). The CPU time includes loading the scenario and building
the problem, the same for both."""
import os
import re
import resource
import statistics
import subprocess
import sys


def run(binary, scenario, extra):
    env = dict(os.environ, ONLY="gauss_newton", **extra)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([binary, scenario], capture_output=True, text=True, env=env).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    m = re.search(r"newton +(\d+)", out)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return (int(m.group(1)) if m else -1), 1e3 * cpu


def main():
    a, b, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
    rest = sys.argv[4:]
    env_b = dict(kv.split("=", 1) for kv in rest if "=" in kv and not kv.endswith(".yaml"))
    scenarios = [x for x in rest if x.endswith(".yaml")]
    results = {}
    for _ in range(rounds):
        for scenario in scenarios:
            for tag, binary, extra in (("a", a, {}), ("b", b, env_b)):
                results.setdefault((scenario, tag), []).append(run(binary, scenario, extra))
    ratios = []
    for scenario in scenarios:
        steps_a, steps_b = results[(scenario, "a")][0][0], results[(scenario, "b")][0][0]
        ta = statistics.median(t for _, t in results[(scenario, "a")])
        tb = statistics.median(t for _, t in results[(scenario, "b")])
        ratios.append(ta / tb)
        print(f"{os.path.basename(scenario):<30} A {steps_a:3d} steps {ta:7.1f} ms CPU"
              f"   B {steps_b:3d} steps {tb:7.1f} ms CPU   A/B {ta / tb:5.2f}")
    print(f"geometric mean of A/B: {statistics.geometric_mean(ratios):.3f}")


if __name__ == "__main__":
    main()
