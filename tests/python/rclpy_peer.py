#!/usr/bin/env python3
"""rclpy (ROS 2 Jazzy from PyPI, rmw_fastrtps_cpp) against `centroidal node`, for
tests/node_rclpy.rs. Run with the interpreter of scripts/rclpy-env.sh. Every message
received is written as JSON with the message's own field names (the Rust test reads it
into its serde types, which deny unknown fields, and checks it field by field and by
physics); nothing is judged here except what only rclpy can see.

    plans OUT SCENARIO...   each scenario's plan and state; its trajectory, and the CoM
                            path and markers through a VOLATILE and a TRANSIENT_LOCAL
                            subscription each, to OUT/<stem>.json; then late
                            TRANSIENT_LOCAL subscriptions of the three topics, to
                            OUT/late.json. OUT/ready appears once the endpoints exist.
    params                  the parameter client (list, get, set, refusals) and the
                            graph (node, topic types, endpoint QoS); JSON on stdout.
    listen OUT SECONDS      a VOLATILE trajectory subscription, already up when
                            `centroidal demo` starts: every trajectory received within
                            SECONDS, to OUT/listened.json (OUT/ready once it exists).
    conversion-cost JSON... the time rclpy takes to turn a received CentroidalTrajectory
                            (CDR) into Python objects, as a subscription's take does
                            (rclpy.serialization.deserialize_message), for trajectories
                            written by `centroidal plan --output`; median of 7 per file.
    latency-plan SCENARIO   from this fresh process: plan published -> its trajectory
                            received, less the solve time; JSON on stdout.
    latency-service         from this fresh process: the first GetParameters request
                            -> its answer; JSON on stdout.
    dds-listen              the delivery listener of tests/node_fastdds.rs and
                            benches/dds_delivery.rs, as tests/python/dds_listen.py is
                            for Cyclone DDS: a RELIABLE TRANSIENT_LOCAL KEEP_LAST(10)
                            trajectory subscription printing "RECV <plan_id> <unix ns>
                            <knots>" per sample, the time taken when rclpy hands over
                            the serialized sample (raw=True), before it is decoded;
                            "MATCHED n" when the matched writers change. With
                            CENTROIDAL_LISTEN_DUMP=DIR the decoded sample, serialized
                            again by rclpy, goes to DIR/<plan_id>.cdr before its RECV
                            line. Ends when standard input closes.
"""

import array
import json
import os
import sys
import time

import rclpy
import yaml
from centroidal_msgs.msg import CentroidalState, CentroidalTrajectory, ContactPlan
from nav_msgs.msg import Path
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples"))
from rclpy_planner_client import plan_from_yaml, xyz  # noqa: E402  the example's conversion

from geometry_msgs.msg import Point, Vector3  # noqa: E402


def qos(durability, reliability=ReliabilityPolicy.RELIABLE, depth=10):
    return QoSProfile(reliability=reliability, durability=durability, history=HistoryPolicy.KEEP_LAST, depth=depth)


LATCHED = qos(DurabilityPolicy.TRANSIENT_LOCAL, depth=1)
VOLATILE = qos(DurabilityPolicy.VOLATILE)
LATE = qos(DurabilityPolicy.TRANSIENT_LOCAL)
STATE = qos(DurabilityPolicy.VOLATILE, ReliabilityPolicy.BEST_EFFORT, depth=1)
NODE = "/centroidal_planner"


def plain(m):
    """A message as JSON-able values under its field names."""
    if hasattr(m, "get_fields_and_field_types"):
        return {f: plain(getattr(m, f)) for f in m.get_fields_and_field_types()}
    if isinstance(m, (list, tuple, array.array)):
        return [plain(x) for x in m]
    if isinstance(m, (bytes, bytearray)):
        return list(m)
    if hasattr(m, "tolist"):  # numpy arrays and scalars
        return m.tolist()
    return m


def stamp_ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


def spin_until(node, done, limit, what, step=None):
    start = time.monotonic()
    while not done():
        if time.monotonic() - start > limit:
            sys.exit(f"FAIL: {what}: not within {limit} s")
        if step:
            step()
        rclpy.spin_once(node, timeout_sec=0.02)


def state_message(s, stamp):
    state = CentroidalState()
    state.header.stamp = stamp
    state.header.frame_id = "world"
    state.com = xyz(Point, s.get("com"))
    state.com_velocity = xyz(Vector3, s.get("com_velocity"))
    state.angular_momentum = xyz(Vector3, s.get("angular_momentum"))
    return state


def plans(out, scenarios):
    node = rclpy.create_node("rclpy_test_peer")
    plan_pub = node.create_publisher(ContactPlan, "/centroidal/contact_plan", LATCHED)
    state_pub = node.create_publisher(CentroidalState, "/centroidal/state", STATE)
    got = {}

    def keep(key):
        return lambda m: got.setdefault(key, []).append(m)

    node.create_subscription(CentroidalTrajectory, "/centroidal/trajectory", keep("trajectory"), LATE)
    for durability, name in ((DurabilityPolicy.VOLATILE, "volatile"), (DurabilityPolicy.TRANSIENT_LOCAL, "latched")):
        node.create_subscription(Path, "/centroidal/com_path", keep(f"path_{name}"), qos(durability))
        node.create_subscription(MarkerArray, "/centroidal/markers", keep(f"markers_{name}"), qos(durability))
    open(os.path.join(out, "ready"), "w").close()
    last_t0 = None
    for path in scenarios:
        stem = os.path.splitext(os.path.basename(path))[0]
        with open(path) as f:
            scenario = yaml.safe_load(f)
        # T0 explicit; the state 0.1 s before it is planned as the state at T0 (within
        # max_state_age), so the whole plan is solved. The state held from the previous
        # scenario is more than max_state_age older than this T0: never planned from.
        if last_t0 is not None:
            while time.time() - last_t0 < 0.7:
                rclpy.spin_once(node, timeout_sec=0.02)
        plan = plan_from_yaml(scenario["plan"])
        plan.plan_id = stem
        now = node.get_clock().now()
        plan.header.stamp = now.to_msg()
        last_t0 = time.time()
        state = state_message(scenario["state"], (now - rclpy.duration.Duration(seconds=0.1)).to_msg())
        got.clear()
        plan_pub.publish(plan)
        t0 = stamp_ns(plan.header.stamp)

        def publish_state(last=[0.0]):
            # Best effort: repeated (same stamp, so the node plans from it once) until
            # the trajectory comes.
            if time.monotonic() - last[0] > 0.1:
                state_pub.publish(state)
                last[0] = time.monotonic()

        def mine(key):
            if key.startswith("trajectory"):
                return [m for m in got.get(key, []) if m.plan_id == stem]
            if key.startswith("path"):
                return [m for m in got.get(key, []) if stamp_ns(m.header.stamp) == t0]
            return [m for m in got.get(key, []) if m.markers and stamp_ns(m.markers[0].header.stamp) == t0]

        keys = ["trajectory", "path_volatile", "path_latched", "markers_volatile", "markers_latched"]
        spin_until(node, lambda: all(mine(k) for k in keys), 90, f"{stem}: trajectory, path and markers", publish_state)
        result = {"plan_stamp": plain(plan.header.stamp), "state": plain(state)}
        result.update({k: plain(mine(k)[-1]) for k in keys})
        with open(os.path.join(out, f"{stem}.json"), "w") as f:
            json.dump(result, f)
        print(f"{stem}: {len(mine('trajectory')[-1].knots)} knots", flush=True)

    # Late joiners: TRANSIENT_LOCAL subscriptions created after the last answer get it.
    # Every sample they get in 2 s is kept (the writers keep the last 1).
    late = {"trajectory": [], "path": [], "markers": []}
    node.create_subscription(CentroidalTrajectory, "/centroidal/trajectory", late["trajectory"].append, LATE)
    node.create_subscription(Path, "/centroidal/com_path", late["path"].append, LATE)
    node.create_subscription(MarkerArray, "/centroidal/markers", late["markers"].append, LATE)
    spin_until(node, lambda: all(late.values()), 30, "the late TRANSIENT_LOCAL subscribers' samples")
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
    with open(os.path.join(out, "late.json"), "w") as f:
        json.dump({k: plain(v) for k, v in late.items()}, f)
    print("PASS", flush=True)


def wait_future(node, future, limit, what):
    spin_until(node, future.done, limit, what)
    return future.result()


def params():
    node = rclpy.create_node("rclpy_param_peer")
    client = AsyncParameterClient(node, NODE)
    start = time.monotonic()
    if not client.wait_for_services(timeout_sec=30.0):
        sys.exit("FAIL: the node's parameter services are not there within 30 s")
    result = {"services_ready_s": time.monotonic() - start}
    t = time.monotonic()
    listed = wait_future(node, client.list_parameters(), 30, "list_parameters")
    result["first_request_s"] = time.monotonic() - t
    result["list"] = sorted(listed.result.names)
    got = wait_future(node, client.get_parameters(["time_step", "integrator", "max_iterations"]), 30, "get_parameters")
    result["get"] = [parameter_value_to_python(v) for v in got.values]
    sets = [
        Parameter("time_step", Parameter.Type.DOUBLE, 0.025),
        Parameter("time_step", Parameter.Type.DOUBLE, -1.0),
        Parameter("integrator", Parameter.Type.STRING, "rk4"),
        Parameter("no_such_parameter", Parameter.Type.DOUBLE, 1.0),
        Parameter("max_iterations", Parameter.Type.STRING, "many"),
    ]
    answers = wait_future(node, client.set_parameters(sets), 30, "set_parameters")
    result["set"] = [[p.name, p.value, r.successful, r.reason] for p, r in zip(sets, answers.results)]
    after = wait_future(node, client.get_parameters(["time_step"]), 30, "get_parameters after set")
    result["time_step_after"] = after.values[0].double_value

    # The graph as rclpy sees it.
    def graph_ready():
        names = dict(node.get_topic_names_and_types())
        return "/centroidal/markers" in names and "/centroidal/state" in names

    spin_until(node, graph_ready, 30, "the node's topics in rclpy's graph")
    result["nodes"] = [ns.rstrip("/") + "/" + n for n, ns in node.get_node_names_and_namespaces()]
    result["topics"] = {n: t for n, t in node.get_topic_names_and_types() if n.startswith("/centroidal")}

    def endpoint(info):
        q = info.qos_profile
        return {"node": info.node_name, "type": info.topic_type, "reliability": q.reliability.name,
                "durability": q.durability.name}

    result["publishers"] = {
        n: [endpoint(i) for i in node.get_publishers_info_by_topic(n)] for n in result["topics"]
    }
    result["subscriptions"] = {
        n: [endpoint(i) for i in node.get_subscriptions_info_by_topic(n)] for n in result["topics"]
    }
    print(json.dumps(result), flush=True)


def listen(out, seconds):
    node = rclpy.create_node("rclpy_listener")
    got = []
    node.create_subscription(CentroidalTrajectory, "/centroidal/trajectory", got.append, VOLATILE)
    open(os.path.join(out, "ready"), "w").close()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
    with open(os.path.join(out, "listened.json"), "w") as f:
        json.dump([plain(m) for m in got], f)
    print(f"{len(got)} trajectories", flush=True)


def message_from_plain(cls, value):
    """The inverse of plain() for the trajectory's JSON (CentroidalTrajectory fields)."""
    msg = cls()
    types = msg.get_fields_and_field_types()
    for name, v in value.items():
        if name not in types:
            continue
        current = getattr(msg, name)
        if isinstance(v, dict):
            setattr(msg, name, message_from_plain(type(current), v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            element = types[name].split("<")[1].rstrip(">").split("/")
            module = __import__(f"{element[0]}.msg", fromlist=[element[-1]])
            setattr(msg, name, [message_from_plain(getattr(module, element[-1]), x) for x in v])
        else:
            setattr(msg, name, v)
    return msg


def conversion_cost(paths):
    from rclpy.serialization import deserialize_message, serialize_message

    for path in paths:
        with open(path) as f:
            traj = message_from_plain(CentroidalTrajectory, json.load(f))
        raw = serialize_message(traj)
        times = []
        for _ in range(7):
            t = time.perf_counter()
            back = deserialize_message(raw, CentroidalTrajectory)
            times.append(time.perf_counter() - t)
        assert len(back.knots) == len(traj.knots)
        median = sorted(times)[3]
        print(json.dumps({"file": os.path.basename(path), "knots": len(traj.knots), "bytes": len(raw),
                          "deserialize_ms": median * 1e3, "per_knot_ms": median * 1e3 / len(traj.knots)}), flush=True)


def latency_plan(path):
    """The example's first plan, from a fresh process: published at once (zero stamp),
    states at 20 Hz; the time to its trajectory less the node's solve time."""
    node = rclpy.create_node("rclpy_latency_peer")
    with open(path) as f:
        scenario = yaml.safe_load(f)
    plan = plan_from_yaml(scenario["plan"])
    plan.plan_id = f"latency_{os.getpid()}"
    plan_pub = node.create_publisher(ContactPlan, "/centroidal/contact_plan", LATCHED)
    state_pub = node.create_publisher(CentroidalState, "/centroidal/state", STATE)
    got = []
    node.create_subscription(
        CentroidalTrajectory, "/centroidal/trajectory", lambda m: got.append((time.monotonic(), m)), LATCHED
    )
    plan_pub.publish(plan)
    published = time.monotonic()

    def publish_state(last=[0.0]):
        if time.monotonic() - last[0] > 0.05:
            state_pub.publish(state_message(scenario["state"], node.get_clock().now().to_msg()))
            last[0] = time.monotonic()

    mine = lambda: [g for g in got if g[1].plan_id == plan.plan_id]
    spin_until(node, mine, 60, "the trajectory", publish_state)
    arrived, traj = mine()[0]
    print(json.dumps({"plan_to_trajectory_s": arrived - published, "solve_time_s": traj.solve_time,
                      "first_plan_s": arrived - published - traj.solve_time}), flush=True)


def latency_service():
    """The first GetParameters request of a fresh process: sent as soon as
    wait_for_service says the service is there; the time to its answer."""
    node = rclpy.create_node("rclpy_latency_peer")
    client = node.create_client(GetParameters, f"{NODE}/get_parameters")
    t = time.monotonic()
    if not client.wait_for_service(timeout_sec=30.0):
        sys.exit("FAIL: no get_parameters service within 30 s")
    ready = time.monotonic() - t
    t = time.monotonic()
    answer = wait_future(node, client.call_async(GetParameters.Request(names=["time_step"])), 30, "GetParameters")
    print(json.dumps({"service_ready_s": ready, "first_service_s": time.monotonic() - t,
                      "time_step": answer.values[0].double_value}), flush=True)


def dds_listen():
    import threading

    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.serialization import deserialize_message, serialize_message

    dump = os.environ.get("CENTROIDAL_LISTEN_DUMP", "")
    node = rclpy.create_node("rclpy_delivery_listener")

    def on_sample(raw):
        now = time.time_ns()
        t = deserialize_message(raw, CentroidalTrajectory)
        if dump:
            with open(os.path.join(dump, t.plan_id + ".cdr"), "wb") as f:
                f.write(serialize_message(t))
        print(f"RECV {t.plan_id} {now} {len(t.knots)}", flush=True)

    def on_matched(status):
        print(f"MATCHED {status.current_count}", flush=True)

    node.create_subscription(
        CentroidalTrajectory, "/centroidal/trajectory", on_sample, LATE, raw=True,
        event_callbacks=SubscriptionEventCallbacks(matched=on_matched),
    )
    stdin_closed = threading.Event()

    def wait_stdin():
        for _ in sys.stdin:
            pass
        stdin_closed.set()

    threading.Thread(target=wait_stdin, daemon=True).start()
    while not stdin_closed.is_set():
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()


def main():
    rclpy.init()
    try:
        mode, args = sys.argv[1], sys.argv[2:]
        if mode == "plans":
            plans(args[0], args[1:])
        elif mode == "params":
            params()
        elif mode == "listen":
            listen(args[0], float(args[1]))
        elif mode == "conversion-cost":
            conversion_cost(args)
        elif mode == "latency-plan":
            latency_plan(args[0])
        elif mode == "latency-service":
            latency_service()
        elif mode == "dds-listen":
            dds_listen()
        else:
            sys.exit(f"unknown mode {mode}")
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
