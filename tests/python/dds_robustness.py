"""Bad input for `centroidal node`, from an independent DDS peer (Cyclone DDS).

    dds_robustness.py bad-input SCENARIO.yaml   every INVALID_PLAN case, NaN states, a
                                                flood of states and plans, oversized plans
    dds_robustness.py stream SCENARIO.yaml      plan + a 100 Hz state stream, forever
                                                (the test kills it with SIGKILL)
    dds_robustness.py rejoin SCENARIO.yaml PLAN_ID T0
                                                a new peer after that: it gets the latched
                                                trajectory of PLAN_ID and fresh answers

Lines "SYNC <name>" on stdout mark points where tests/node_robustness.rs samples the
node's memory. Exit 0 and "PASS" when every check passes. Domain from ROS_DOMAIN_ID.
"""

import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import dds_peer as peer  # noqa: E402  (sets CYCLONEDDS_URI for loopback first)
import yaml  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

check = peer.check
XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
LATCHED = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1), XCDR1)
READER = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
             Policy.History.KeepLast(100), XCDR1)
STATE = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1), XCDR1)


def sync(name):
    print(f"SYNC {name}", flush=True)


class Peer:
    def __init__(self, scenario_path):
        self.scenario = yaml.safe_load(open(scenario_path))
        self.dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
        self.plans = DataWriter(self.dp, Topic(self.dp, "rt/centroidal/contact_plan", peer.ContactPlan), qos=LATCHED)
        self.states = DataWriter(self.dp, Topic(self.dp, "rt/centroidal/state", peer.CentroidalState), qos=STATE)
        self.trajectories = DataReader(
            self.dp, Topic(self.dp, "rt/centroidal/trajectory", peer.CentroidalTrajectory), qos=READER)
        deadline = time.time() + 30
        while not (self.plans.get_matched_subscriptions() and self.states.get_matched_subscriptions()
                   and self.trajectories.get_matched_publications()):
            if time.time() > deadline:
                raise peer.CheckFailed("the node was not matched within 30 s")
            time.sleep(0.05)
        # The node's best-effort state reader may match our writer after our writer
        # matched it, and nothing tells us when: a state written before is lost. So no
        # wait here: the first answer of every mode is awaited with its state
        # republished every 0.2 s (wait_for's `republish`), as a state estimator keeps
        # publishing; plans are reliable and transient local, and reach the node whenever
        # its reader matches.
        self.received = []

    def plan(self, plan_id):
        return peer.plan_message(self.scenario["plan"], plan_id)

    def state(self, stamp):
        return peer.state_message(self.scenario["state"], stamp)

    def wait_for(self, predicate, what, timeout=60, republish=None):
        end = time.time() + timeout
        next_write = 0.0
        while time.time() < end:
            if republish is not None and time.time() >= next_write:
                self.states.write(republish)
                next_write = time.time() + 0.2
            for sample in self.trajectories.take(N=100):
                self.received.append(sample)
                if predicate(sample):
                    return sample
            time.sleep(0.005)
        raise peer.CheckFailed(f"no trajectory {what} within {timeout} s")

    def answer_to(self, plan, timeout=60, republish=None):
        self.plans.write(plan)
        return self.wait_for(lambda s: s.plan_id == plan.plan_id, f"for plan {plan.plan_id}", timeout, republish)


def invalid_cases(p):
    """(plan_id, mutation, field the message must name, extra text it must contain)."""

    def mutate(f):
        def apply(plan):
            f(plan)
            return plan
        return apply

    def many_phases(n, each):
        def apply(plan):
            plan.phases = [peer.ContactPhase(duration=each, active_contacts=[]) for _ in range(n)]
        return apply

    def setattr_(obj_of, name, value):
        return lambda plan: setattr(obj_of(plan), name, value)

    def crowd(n, seconds):
        # n surface contacts on a grid, all active for `seconds`: the plan of the issue
        # (300 contacts over 20 s) is refused by the per-phase contact count, 64 contacts
        # over 20 s (1001 knots, under max_knots) by the memory budget.
        def apply(plan):
            side = math.ceil(math.sqrt(n))
            d = dict(p)
            d["contacts"] = [
                {"name": f"c{i}", "type": 1,
                 "pose": {"position": {"x": 0.3 * (i % side), "y": 0.3 * (i // side), "z": 0.0}},
                 "half_length_x": 0.05, "half_length_y": 0.05, "friction_coefficient": 0.8}
                for i in range(n)
            ]
            d["phases"] = [{"duration": seconds, "active_contacts": [f"c{i}" for i in range(n)]}]
            return peer.plan_message(d, plan.plan_id)
        return apply

    c0 = lambda plan: plan.contacts[0]  # noqa: E731
    c1 = lambda plan: plan.contacts[1]  # noqa: E731
    ph0 = lambda plan: plan.phases[0]  # noqa: E731
    return [
        ("unknown_contact", mutate(lambda plan: plan.phases[0].active_contacts.append("no_such_foot")),
         "plan.phases[0].active_contacts[2]", "no contact of that name"),
        ("zero_duration", mutate(setattr_(ph0, "duration", 0.0)), "plan.phases[0].duration", "> 0"),
        ("negative_duration", mutate(setattr_(ph0, "duration", -1.0)), "plan.phases[0].duration", "> 0"),
        ("nan_duration", mutate(setattr_(ph0, "duration", math.nan)), "plan.phases[0].duration", ""),
        ("zero_mass", mutate(lambda plan: setattr(plan, "mass", 0.0)), "plan.mass", "> 0"),
        ("negative_mass", mutate(lambda plan: setattr(plan, "mass", -50.0)), "plan.mass", "> 0"),
        ("infinite_mass", mutate(lambda plan: setattr(plan, "mass", math.inf)), "plan.mass", "finite"),
        ("zero_friction", mutate(setattr_(c0, "friction_coefficient", 0.0)),
         "plan.contacts[0].friction_coefficient", "> 0"),
        ("negative_friction", mutate(setattr_(c1, "friction_coefficient", -0.3)),
         "plan.contacts[1].friction_coefficient", "> 0"),
        ("nan_position", mutate(lambda plan: setattr(plan.contacts[1].pose.position, "x", math.nan)),
         "plan.contacts[1].pose.position.x", "finite"),
        ("infinite_final_com", mutate(lambda plan: setattr(plan.final_com, "z", -math.inf)),
         "plan.final_com.z", "finite"),
        ("non_unit_quaternion", mutate(lambda plan: setattr(plan.contacts[0].pose.orientation, "w", 2.0)),
         "plan.contacts[0].pose.orientation", "unit quaternion"),
        ("nan_quaternion", mutate(lambda plan: setattr(plan.contacts[0].pose.orientation, "z", math.nan)),
         "plan.contacts[0].pose.orientation.z", "finite"),
        ("degenerate_rectangle", mutate(setattr_(c1, "half_length_y", 0.0)),
         "plan.contacts[1].half_length_y", "degenerate rectangle"),
        ("bad_contact_type", mutate(setattr_(c0, "type", 7)), "plan.contacts[0].type", "POINT"),
        ("duplicate_name", mutate(setattr_(c1, "name", p["contacts"][0]["name"])), "plan.contacts[1].name", "unique"),
        ("no_phases", mutate(lambda plan: setattr(plan, "phases", [])), "plan.phases", "at least one"),
        ("long_phase", mutate(setattr_(ph0, "duration", 1e5)), "plan.phases", "max_knots"),
        ("huge_phase", mutate(setattr_(ph0, "duration", 1e300)), "plan.phases", "max_knots"),
        ("thousands_of_phases", mutate(many_phases(30000, 0.01)), "plan.phases", "max_knots"),
        ("too_many_phases", mutate(many_phases(110000, 0.01)), "plan.phases", "at most 100000 phases"),
        ("crowd_of_contacts", crowd(300, 20.0), "plan.phases[0].active_contacts", "300 contacts"),
        ("over_memory_budget", crowd(64, 20.0), "up to 64 active contacts", "max_memory_mb"),
    ]


def expect_invalid(node, plan_id, plan, field, text):
    answer = node.answer_to(plan)
    check(answer.status == peer.INVALID_PLAN, f"{plan_id}: INVALID_PLAN (got {answer.status}: {answer.message})")
    check(field in answer.message and text in answer.message,
          f"{plan_id}: names {field!r} ({answer.message[:140]!r})")
    check(len(answer.knots) == 0, f"{plan_id}: no knots")


def bad_input(path):
    node = Peer(path)
    p = node.scenario["plan"]
    t = 3000.0
    state = node.state(t)
    good = node.answer_to(node.plan("good_first"), republish=state)
    check(good.status == peer.CONVERGED, f"a good plan first: CONVERGED ({good.message})")

    for plan_id, apply, field, text in invalid_cases(p):
        expect_invalid(node, plan_id, apply(node.plan(plan_id)), field, text)
        # The node answers the next good plan after every bad one.
        if plan_id in ("nan_duration", "too_many_phases", "degenerate_rectangle",
                       "crowd_of_contacts", "over_memory_budget"):
            answer = node.answer_to(node.plan(f"good_after_{plan_id}"))
            check(answer.status == peer.CONVERGED, f"good plan after {plan_id}: CONVERGED")
    sync("invalid_done")

    # States with NaN or infinity are ignored; the next good state is planned from.
    node.answer_to(node.plan("for_states"))
    bad_stamps = set()
    for k, (name, value) in enumerate([("com", "x"), ("com_velocity", "y"), ("angular_momentum", "z")]):
        bad = node.state(t + 1 + 0.01 * k)
        setattr(getattr(bad, name), value, math.nan if k != 1 else math.inf)
        node.states.write(bad)
        bad_stamps.add((bad.header.stamp.sec, bad.header.stamp.nanosec))
    time.sleep(0.5)
    fresh = node.state(t + 0.2)
    replanned = node.wait_for(lambda s: s.plan_id == "for_states" and s.header.stamp == fresh.header.stamp,
                              "from the good state after NaN states", republish=fresh)
    check(replanned.status == peer.CONVERGED, "replanned from the good state after NaN/inf states")
    check(not any((s.header.stamp.sec, s.header.stamp.nanosec) in bad_stamps for s in node.received),
          "no trajectory was planned from a NaN/inf state")

    # Faster than it can solve: 2 s of states as fast as we can write and a new plan
    # every 10 ms; then one more plan, answered, from the newest state.
    start = time.time()
    writes = plans = 0
    stamp = t + 1.0
    next_plan = start
    while time.time() - start < 2.0:
        stamp += 1e-4
        node.states.write(node.state(stamp))
        writes += 1
        if time.time() >= next_plan:
            node.plans.write(node.plan(f"flood_{plans}"))
            plans += 1
            next_plan += 0.01
    last_state = node.state(stamp)
    node.states.write(last_state)
    after = node.answer_to(node.plan("after_flood"), timeout=60)
    check(after.status == peer.CONVERGED, f"after a flood of {writes} states and {plans} plans: CONVERGED")
    check(after.header.stamp == last_state.header.stamp, "planned from the newest state of the flood")
    sync("flood_done")

    # Oversized plans, over and over: refused, and the node's memory stays flat (the
    # test compares its RSS at the SYNC lines).
    for round_ in range(1, int(os.environ.get("OVERSIZED_ROUNDS", "5")) + 1):
        largest = 0
        for plan_id, apply, field, text in invalid_cases(p)[-4:]:
            plan = apply(node.plan(f"{plan_id}_{round_}"))
            largest = max(largest, len(plan.serialize()))
            expect_invalid(node, f"{plan_id}_{round_}", plan, field, text)
        # The largest plan's CDR size: the test bounds the node's growth by it.
        sync(f"oversized_{round_} {largest}")
    final = node.answer_to(node.plan("good_last"))
    check(final.status == peer.CONVERGED, "a good plan at the end: CONVERGED")
    print("PASS", flush=True)


def stream(path):
    node = Peer(path)
    plan = node.plan("disappearing_peer")
    t0 = time.time()
    first = node.answer_to(plan, republish=node.state(t0))
    check(first.status == peer.CONVERGED, "the first answer")
    print(f"STREAMING {t0!r}", flush=True)
    k = 0
    replanned = False
    while True:  # until SIGKILL
        k += 1
        # Within the plan's 1 s, so that the plan is still being followed afterwards.
        node.states.write(node.state(t0 + 0.01 * (k % 50)))
        for sample in node.trajectories.take(N=100):
            # The node answers the stream: a replan from a streamed state (mid-stream).
            if (not replanned and sample.plan_id == plan.plan_id
                    and sample.header.stamp != first.header.stamp):
                replanned = True
                print("REPLANNED", flush=True)
        time.sleep(0.01)


def rejoin(path, plan_id, t0):
    node = Peer(path)
    latched = node.wait_for(lambda s: True, "latched (transient local) for the new peer", timeout=30)
    check(latched.plan_id == plan_id, f"the latched trajectory is the old peer's plan ({latched.plan_id})")
    # The node still follows that plan: a new state is replanned from.
    now = t0 + 0.55  # within the plan the old peer started at t0
    fresh = node.state(now)
    answer = node.wait_for(lambda s: s.header.stamp == fresh.header.stamp, "for the new peer's state",
                           republish=fresh)
    check(answer.plan_id == plan_id and answer.status == peer.CONVERGED, "a fresh replan for the new peer")
    new_plan = node.answer_to(node.plan("after_rejoin"), republish=node.state(now + 0.1))
    check(new_plan.status == peer.CONVERGED, "a new plan from the new peer: CONVERGED")
    print("PASS", flush=True)


if __name__ == "__main__":
    try:
        mode = sys.argv[1]
        if mode == "bad-input":
            bad_input(sys.argv[2])
        elif mode == "stream":
            stream(sys.argv[2])
        elif mode == "rejoin":
            rejoin(sys.argv[2], sys.argv[3], float(sys.argv[4]))
        else:
            raise SystemExit(f"unknown mode {mode}")
    except peer.CheckFailed as error:
        print(f"FAIL: {error}", flush=True)
        sys.exit(1)
