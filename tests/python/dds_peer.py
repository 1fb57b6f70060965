"""An independent DDS peer for the node (Eclipse Cyclone DDS, not RustDDS).

Speaks to `centroidal node` the way an rclpy stack would: the topics
/centroidal/{contact_plan,state,trajectory} with the DDS type names
`centroidal_msgs::msg::dds_::X_`, CDR (XCDR1) little endian, the QoS of docs/topics.md.

It sends a plan and a state (best effort, as a state estimator would), checks the
trajectory against the physics with its own integration of the exact dynamics,
replans from a later state, sends an invalid plan (friction 0) and expects
INVALID_PLAN naming the field, then a good plan again.

Usage: dds_peer.py SCENARIO.yaml   (domain from ROS_DOMAIN_ID; exit 0 = all checks pass)
"""

import math
import os
import sys
import time
from dataclasses import dataclass, field

# Loopback only, and discovery without relying on multicast.
os.environ.setdefault(
    "CYCLONEDDS_URI",
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/>"
    "</Interfaces></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>",
)

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl import types as t  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


# --- the messages, field order as in msg/*.msg ---------------------------------------
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class Contact(IdlStruct, typename="centroidal_msgs::msg::dds_::Contact_"):
    name: str = ""
    type: t.uint8 = 0
    pose: Pose = field(default_factory=Pose)
    half_length_x: t.float64 = 0.0
    half_length_y: t.float64 = 0.0
    friction_coefficient: t.float64 = 0.0
    max_normal_force: t.float64 = 0.0


@dataclass
class ContactPhase(IdlStruct, typename="centroidal_msgs::msg::dds_::ContactPhase_"):
    duration: t.float64 = 0.0
    active_contacts: t.sequence[str] = field(default_factory=list)


@dataclass
class ContactPlan(IdlStruct, typename="centroidal_msgs::msg::dds_::ContactPlan_"):
    header: Header = field(default_factory=Header)
    plan_id: str = ""
    mass: t.float64 = 0.0
    contacts: t.sequence[Contact] = field(default_factory=list)
    phases: t.sequence[ContactPhase] = field(default_factory=list)
    final_condition: t.uint8 = 0
    final_com: Point = field(default_factory=Point)
    com_lower_bound: Point = field(default_factory=Point)
    com_upper_bound: Point = field(default_factory=Point)


@dataclass
class CentroidalState(IdlStruct, typename="centroidal_msgs::msg::dds_::CentroidalState_"):
    header: Header = field(default_factory=Header)
    com: Point = field(default_factory=Point)
    com_velocity: Vector3 = field(default_factory=Vector3)
    angular_momentum: Vector3 = field(default_factory=Vector3)


@dataclass
class CentroidalKnot(IdlStruct, typename="centroidal_msgs::msg::dds_::CentroidalKnot_"):
    time_from_start: Duration = field(default_factory=Duration)
    com: Point = field(default_factory=Point)
    com_velocity: Vector3 = field(default_factory=Vector3)
    angular_momentum: Vector3 = field(default_factory=Vector3)
    wrenches: t.sequence[Wrench] = field(default_factory=list)


@dataclass
class CentroidalTrajectory(
    IdlStruct, typename="centroidal_msgs::msg::dds_::CentroidalTrajectory_"
):
    header: Header = field(default_factory=Header)
    plan_id: str = ""
    iteration: t.uint32 = 0
    status: t.uint8 = 0
    message: str = ""
    angular_momentum_cost: t.float64 = 0.0
    solve_time: t.float64 = 0.0
    contact_names: t.sequence[str] = field(default_factory=list)
    knots: t.sequence[CentroidalKnot] = field(default_factory=list)


CONVERGED, ITERATION_LIMIT, INFEASIBLE, INVALID_PLAN, SOLVER_ERROR = range(5)
GRAVITY = np.array([0.0, 0.0, -9.81])


# --- scenario YAML -> messages ---------------------------------------------------------
def point(d, cls=Point):
    d = d or {}
    return cls(x=float(d.get("x", 0.0)), y=float(d.get("y", 0.0)), z=float(d.get("z", 0.0)))


def plan_message(p, plan_id):
    contacts = []
    for c in p["contacts"]:
        pose = c.get("pose", {})
        q = pose.get("orientation", {})
        contacts.append(
            Contact(
                name=c["name"],
                type=int(c.get("type", 0)),
                pose=Pose(
                    position=point(pose.get("position")),
                    orientation=Quaternion(
                        x=float(q.get("x", 0.0)),
                        y=float(q.get("y", 0.0)),
                        z=float(q.get("z", 0.0)),
                        w=float(q.get("w", 1.0)),
                    ),
                ),
                half_length_x=float(c.get("half_length_x", 0.0)),
                half_length_y=float(c.get("half_length_y", 0.0)),
                friction_coefficient=float(c.get("friction_coefficient", 0.0)),
                max_normal_force=float(c.get("max_normal_force", 0.0)),
            )
        )
    return ContactPlan(
        header=Header(frame_id="world"),
        plan_id=plan_id,
        mass=float(p["mass"]),
        contacts=contacts,
        phases=[
            ContactPhase(duration=float(ph["duration"]), active_contacts=list(ph["active_contacts"]))
            for ph in p["phases"]
        ],
        final_condition=int(p.get("final_condition", 0)),
        final_com=point(p.get("final_com")),
        com_lower_bound=point(p.get("com_lower_bound")),
        com_upper_bound=point(p.get("com_upper_bound")),
    )


def state_message(s, stamp_seconds):
    sec = int(math.floor(stamp_seconds))
    return CentroidalState(
        header=Header(stamp=Time(sec=sec, nanosec=int(round((stamp_seconds - sec) * 1e9))), frame_id="world"),
        com=point(s.get("com")),
        com_velocity=point(s.get("com_velocity"), Vector3),
        angular_momentum=point(s.get("angular_momentum"), Vector3),
    )


# --- checks ----------------------------------------------------------------------------
class CheckFailed(Exception):
    pass


def check(condition, what):
    if not condition:
        raise CheckFailed(what)
    print(f"ok: {what}", flush=True)


def vec(v):
    return np.array([v.x, v.y, v.z])


def seconds(tm):
    return tm.sec + tm.nanosec * 1e-9


def dynamics_residual(traj, plan):
    """Largest mismatch between each knot and the exact integration (zero-order hold on
    the wrenches) of the previous one; positions in m, velocities in m/s, L2 per mass."""
    m = plan.mass
    centre = {c.name: vec(c.pose.position) for c in plan.contacts}
    positions = [centre[n] for n in traj.contact_names]
    worst = 0.0
    knots = traj.knots
    for j in range(len(knots) - 1):
        k0, k1 = knots[j], knots[j + 1]
        T = seconds(k1.time_from_start) - seconds(k0.time_from_start)
        r, v = vec(k0.com), vec(k0.com_velocity)
        l2 = vec(k0.angular_momentum) + m * np.cross(r, v)
        f_sum = sum((vec(w.force) for w in k0.wrenches), np.zeros(3))
        tau = sum(
            (vec(w.torque) + np.cross(p, vec(w.force)) for w, p in zip(k0.wrenches, positions)),
            np.zeros(3),
        )
        a = f_sum / m + GRAVITY
        r1 = r + T * v + T**2 / 2 * a
        v1 = v + T * a
        l2_1 = l2 + T * tau + m * np.cross(T * r + T**2 / 2 * v + T**3 / 6 * a, GRAVITY)
        got_r, got_v = vec(k1.com), vec(k1.com_velocity)
        got_l2 = vec(k1.angular_momentum) + m * np.cross(got_r, got_v)
        worst = max(
            worst,
            np.abs(r1 - got_r).max(),
            np.abs(v1 - got_v).max(),
            np.abs(l2_1 - got_l2).max() / m,
        )
    return worst


def check_trajectory(traj, plan, state, duration):
    tag = f"[{traj.plan_id} @ {seconds(traj.header.stamp):.3f}]"
    check(traj.status == CONVERGED, f"{tag} status CONVERGED (got {traj.status}: {traj.message})")
    check(traj.header.stamp == state.header.stamp, f"{tag} header stamp = the state's stamp")
    check(len(traj.knots) >= 2, f"{tag} has knots ({len(traj.knots)})")
    k0 = traj.knots[0]
    check(seconds(k0.time_from_start) == 0.0, f"{tag} knot 0 at time_from_start 0")
    for name, got, want in [
        ("com", k0.com, state.com),
        ("com_velocity", k0.com_velocity, state.com_velocity),
        ("angular_momentum", k0.angular_momentum, state.angular_momentum),
    ]:
        err = np.abs(vec(got) - vec(want)).max()
        check(err < 1e-6, f"{tag} knot 0 {name} = the state's (error {err:.1e})")
    end = seconds(traj.knots[-1].time_from_start)
    check(abs(end - duration) < 1e-6, f"{tag} spans the remaining plan ({end:.3f} s vs {duration:.3f} s)")
    check(list(traj.contact_names) == [c.name for c in plan.contacts], f"{tag} contact_names in plan order")
    residual = dynamics_residual(traj, plan)
    check(residual < 1e-6, f"{tag} exact-dynamics residual {residual:.1e} < 1e-6")
    last = traj.knots[-1]
    check(np.linalg.norm(vec(last.com_velocity)) < 1e-5, f"{tag} ends at rest")
    check(math.isfinite(traj.angular_momentum_cost) and traj.angular_momentum_cost >= 0, f"{tag} cost finite")


def main():
    scenario = yaml.safe_load(open(sys.argv[1]))
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    dp = DomainParticipant(domain)
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    latched = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
        xcdr1,
    )
    state_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1), xcdr1)
    reader_qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(50),
        xcdr1,
    )
    plan_writer = DataWriter(dp, Topic(dp, "rt/centroidal/contact_plan", ContactPlan), qos=latched)
    state_writer = DataWriter(dp, Topic(dp, "rt/centroidal/state", CentroidalState), qos=state_qos)
    reader = DataReader(dp, Topic(dp, "rt/centroidal/trajectory", CentroidalTrajectory), qos=reader_qos)

    deadline = time.time() + 30
    while not (
        plan_writer.get_matched_subscriptions()
        and state_writer.get_matched_subscriptions()
        and reader.get_matched_publications()
    ):
        if time.time() > deadline:
            raise CheckFailed("the node's readers and writer were not matched within 30 s")
        time.sleep(0.05)
    print("ok: matched the node's plan and state readers and its trajectory writer", flush=True)

    def wait_for(predicate, what, timeout=60, republish=None):
        """Takes trajectories until one matches. `republish` is written every 0.2 s
        meanwhile: a best-effort sample written before the node's reader has matched
        our writer is lost, as it would be from a real state estimator, which simply
        keeps publishing."""
        end = time.time() + timeout
        next_write = 0.0
        while time.time() < end:
            if republish is not None and time.time() >= next_write:
                state_writer.write(republish)
                next_write = time.time() + 0.2
            for sample in reader.take(N=50):
                if predicate(sample):
                    return sample
            time.sleep(0.01)
        raise CheckFailed(f"no trajectory {what} within {timeout} s")

    plan_yaml = scenario["plan"]
    plan_duration = sum(float(ph["duration"]) for ph in plan_yaml["phases"])
    t0 = 1000.25

    # 1. A plan, then a state (best effort): solved from the state.
    good = plan_message(plan_yaml, "dds_peer_good_1")
    plan_writer.write(good)
    state = state_message(scenario["state"], t0)
    traj = wait_for(lambda s: s.plan_id == good.plan_id, "for the first plan", republish=state)
    check_trajectory(traj, good, state, plan_duration)

    # 2. A later state replans over what remains of the plan, from that state.
    later = state_message(scenario["state"], t0 + 0.3)
    later.com = traj.knots[15].com  # where the plan said the CoM would be at 0.3 s
    later.com_velocity = traj.knots[15].com_velocity
    later.angular_momentum = traj.knots[15].angular_momentum
    replanned = wait_for(
        lambda s: s.plan_id == good.plan_id and s.header.stamp == later.header.stamp,
        "replanned from the later state",
        republish=later,
    )
    check_trajectory(replanned, good, later, plan_duration - 0.3)

    # 3. An invalid plan: INVALID_PLAN naming the field.
    bad = plan_message(plan_yaml, "dds_peer_invalid")
    bad.contacts[1].friction_coefficient = 0.0
    plan_writer.write(bad)
    answer = wait_for(lambda s: s.plan_id == bad.plan_id, "for the invalid plan")
    check(answer.status == INVALID_PLAN, f"invalid plan -> INVALID_PLAN (got {answer.status})")
    check(
        "plan.contacts[1].friction_coefficient" in answer.message,
        f"the message names the field: {answer.message!r}",
    )
    check(len(answer.knots) == 0, "INVALID_PLAN carries no knots")

    # 4. A good plan again, solved from the latest state the node has.
    good2 = plan_message(plan_yaml, "dds_peer_good_2")
    plan_writer.write(good2)
    traj2 = wait_for(lambda s: s.plan_id == good2.plan_id, "for the second good plan")
    check_trajectory(traj2, good2, later, plan_duration)
    print("PASS", flush=True)


if __name__ == "__main__":
    try:
        main()
    except CheckFailed as e:
        print(f"FAIL: {e}", flush=True)
        sys.exit(1)
