"""Shared loaders for the independent checks: a scenario (docs/scenarios.md)
and a trajectory JSON written by `centroidal plan --output` (CentroidalTrajectory's
field names). Written from the contract, not from the planner's Rust code, so that the
checks are independent of it.

Scaling shared by every check, so one tolerance fits every robot: states per unit mass
(L / m in m^2/s, r in m, rdot in m/s), wrenches in body weights (N / (m |g|)).
"""

import json
import math
import sys

import numpy as np
import yaml

STANDARD_GRAVITY = (0.0, 0.0, -9.81)
POINT, SURFACE = 0, 1
FINAL_AT_REST, FINAL_FIXED = 0, 1
STATUS_NAMES = {0: "CONVERGED", 1: "ITERATION_LIMIT", 2: "INFEASIBLE", 3: "INVALID_PLAN", 4: "SOLVER_ERROR"}
# Defaults of the solver settings this code needs (docs/settings.md, "Planner settings").
DEFAULT_TIME_STEP = 0.02
DEFAULT_INTEGRATOR = "exact"
# A phase whose duration is a multiple of the time step up to rounding
# (0.1 / 0.02 = 5.000000000000001) must not get a spurious tiny last step.
STEP_SLACK = 1e-6


class CheckFailed(Exception):
    """A property of the planner's output that does not hold."""


def fail(message):
    raise CheckFailed(message)


def run_main(main):
    """Runs a check; any CheckFailed becomes exit status 1 with its message."""
    try:
        main()
    except CheckFailed as e:
        print(f"FAIL: {e}", file=sys.stderr)
        sys.exit(1)


def vec(mapping, keys=("x", "y", "z"), default=0.0):
    mapping = mapping or {}
    return np.array([float(mapping.get(k, default)) for k in keys])


def rotation_from_quaternion(q):
    """Rotation matrix contact -> world of a geometry_msgs/Quaternion (default identity)."""
    q = q or {}
    x, y, z = (float(q.get(k, 0.0)) for k in ("x", "y", "z"))
    w = float(q.get("w", 1.0))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class Contact:
    def __init__(self, msg):
        self.name = msg["name"]
        self.type = int(msg.get("type", 0))
        pose = msg.get("pose") or {}
        self.position = vec(pose.get("position"))
        self.rotation = rotation_from_quaternion(pose.get("orientation"))
        self.half_x = float(msg.get("half_length_x", 0.0))
        self.half_y = float(msg.get("half_length_y", 0.0))
        self.mu = float(msg["friction_coefficient"])
        fmax = float(msg.get("max_normal_force", 0.0))
        self.max_normal_force = fmax if fmax > 0 else None

    @property
    def is_surface(self):
        return self.type == SURFACE

    @property
    def inner_mu(self):
        """mu' = mu / sqrt(2): the linear pyramid inside the Coulomb cone."""
        return self.mu / math.sqrt(2.0)

    @property
    def normal(self):
        return self.rotation[:, 2]

    def corners(self):
        """World positions of the rectangle's corners (the centre alone for a point)."""
        if not self.is_surface:
            return [self.position]
        return [
            self.position + self.rotation @ np.array([sx * self.half_x, sy * self.half_y, 0.0])
            for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]


class Scenario:
    def __init__(self, path, overrides=None):
        with open(path) as f:
            doc = yaml.safe_load(f)
        plan = doc["plan"]
        state = doc.get("state") or {}
        solver = dict(doc.get("solver") or {})
        solver.update(overrides or {})
        self.path = path
        self.mass = float(plan["mass"])
        self.gravity = np.array(doc.get("gravity", STANDARD_GRAVITY), dtype=float)
        self.contacts = [Contact(c) for c in plan.get("contacts") or []]
        index = {c.name: i for i, c in enumerate(self.contacts)}
        self.phases = [
            (float(ph["duration"]), [index[n] for n in ph.get("active_contacts") or []])
            for ph in plan["phases"]
        ]
        self.final_condition = int(plan.get("final_condition", FINAL_AT_REST))
        self.final_com = vec(plan.get("final_com"))
        lower, upper = vec(plan.get("com_lower_bound")), vec(plan.get("com_upper_bound"))
        both_zero = not lower.any() and not upper.any()
        self.com_box = None if both_zero else (lower, upper)
        self.com0 = vec(state.get("com"))
        self.vel0 = vec(state.get("com_velocity"))
        self.angular_momentum0 = vec(state.get("angular_momentum"))
        self.time_step = float(solver.get("time_step", DEFAULT_TIME_STEP))
        self.integrator = str(solver.get("integrator", DEFAULT_INTEGRATOR))
        g = float(np.linalg.norm(self.gravity))
        self.accel_unit = g if g > 1e-6 else 9.81
        self.body_weight = self.mass * self.accel_unit

    def schedule(self):
        """Knot times t_0 = 0 < ... < t_p and the phase of each interval [t_j, t_j+1].

        Full steps of time_step, a shorter last step where a phase is not a multiple,
        so that every switching time is a knot.
        """
        times, interval_phase = [0.0], []
        start = 0.0
        for i, (duration, _) in enumerate(self.phases):
            n = max(1, math.ceil(duration / self.time_step - STEP_SLACK))
            for k in range(1, n):
                times.append(start + k * self.time_step)
                interval_phase.append(i)
            start += duration
            times.append(start)
            interval_phase.append(i)
        return np.array(times), interval_phase

    def knot_phases(self):
        """Phase whose contacts each knot's wrench belongs to; the last phase for knot p."""
        _, interval_phase = self.schedule()
        return interval_phase + [interval_phase[-1]]

    def initial_guess_com(self):
        """r_f of the initial iterate (eq. 31): final_com when given, else the mean of the
        last phase's contact centres raised by the initial CoM height above the mean of
        the first phase (with contacts)'s centres."""
        fixed = self.final_condition == FINAL_FIXED
        if fixed or self.final_com.any():
            return self.final_com.copy()
        last = self.phases[-1][1]
        first = next(active for _, active in self.phases if active)
        mean = lambda ids: np.mean([self.contacts[i].position for i in ids], axis=0)
        height = self.com0[2] - mean(first)[2]
        return mean(last) + np.array([0.0, 0.0, height])


class Trajectory:
    def __init__(self, path):
        with open(path) as f:
            doc = json.load(f)
        self.doc = doc
        self.status = int(doc.get("status", -1))
        self.message = doc.get("message", "")
        self.cost = float(doc.get("angular_momentum_cost", float("nan")))
        self.contact_names = list(doc.get("contact_names") or [])
        knots = doc.get("knots") or []
        self.times = np.array(
            [k["time_from_start"]["sec"] + 1e-9 * k["time_from_start"]["nanosec"] for k in knots]
        )
        self.com = np.array([vec(k["com"]) for k in knots])
        self.vel = np.array([vec(k["com_velocity"]) for k in knots])
        self.angular_momentum = np.array([vec(k["angular_momentum"]) for k in knots])
        # wrenches[j, c] = (force, torque about the contact centre), world frame.
        self.wrenches = np.array(
            [[np.concatenate([vec(w["force"]), vec(w["torque"])]) for w in k["wrenches"]] for k in knots]
        )

    @property
    def status_name(self):
        return STATUS_NAMES.get(self.status, f"unknown status {self.status}")

    def knots(self):
        return len(self.times)


def load_pair(scenario_path, trajectory_path, overrides=None):
    """The scenario and the trajectory, with the checks every script needs first: a plan
    came back, its contacts are the scenario's, and its knots are the scenario's."""
    scenario = Scenario(scenario_path, overrides)
    traj = Trajectory(trajectory_path)
    if traj.status not in (0, 1) or traj.knots() == 0:
        fail(f"{trajectory_path}: no trajectory ({traj.status_name}: {traj.message})")
    names = [c.name for c in scenario.contacts]
    if traj.contact_names != names:
        fail(f"contact_names {traj.contact_names} differ from the scenario's contacts {names}")
    times, _ = scenario.schedule()
    if len(times) != traj.knots():
        fail(f"{traj.knots()} knots in the trajectory, the schedule has {len(times)}")
    # Durations on the wire are whole nanoseconds.
    worst = np.max(np.abs(times - traj.times))
    if worst > 1e-9:
        j = int(np.argmax(np.abs(times - traj.times)))
        fail(f"knot {j}: time_from_start {traj.times[j]:.9f} s, the schedule says {times[j]:.9f} s")
    if traj.wrenches.shape[1:] != (len(names), 6):
        fail(f"wrenches have shape {traj.wrenches.shape[1:]}, expected ({len(names)}, 6) per knot")
    return scenario, traj


def parse_overrides(pairs):
    """`--set NAME=VALUE` pairs, as the CLI takes them (numbers parsed as floats)."""
    out = {}
    for pair in pairs or []:
        name, _, value = pair.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            out[name.strip()] = value.strip()
    return out
