"""A session recorded by `centroidal node --record`, checked end to end (tests/node_record.rs).

Two modes; the last line printed is a JSON summary.

  peer SCENARIO.yaml OUT.json
      An independent DDS peer (Eclipse Cyclone DDS): sends a plan and a state, then a
      later state (a replan), and writes to OUT.json the plan and states it sent and
      every trajectory it received over DDS, decoded by Cyclone.

  check FILE.mcap PEER.json RECORD_PATH
      Reads the node's recording with readers that know nothing of the node: the PyPI
      `mcap` reader with `mcap-ros2-support` and `rosbags`, both decoding from the
      schemas stored in the file. Checks that the file is complete (summary, rosbag2
      metadata), that both readers decode every message to the same values, that the
      recorded inputs are what the peer sent and every trajectory the peer received is
      recorded identically, and the physics (exact-dynamics residual, friction cones)
      of every recorded trajectory.
"""

import dataclasses
import json
import sys
import time
from pathlib import Path

import yaml

import mcap_check
from mcap_check import CheckFailed, check, compare, physics, plain, read_metadata

TOPICS = {
    "/centroidal/contact_plan": "centroidal_msgs/msg/ContactPlan",
    "/centroidal/state": "centroidal_msgs/msg/CentroidalState",
    "/centroidal/trajectory": "centroidal_msgs/msg/CentroidalTrajectory",
    "/centroidal/com_path": "nav_msgs/msg/Path",
    "/centroidal/markers": "visualization_msgs/msg/MarkerArray",
}
PLAN_ID = "recorded_session"


def mode_peer(scenario_path, out_path):
    # Imported here: the check mode needs no DDS.
    import dds_peer as dp_types
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
    import os

    scenario = yaml.safe_load(open(scenario_path))
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    reliable = Policy.Reliability.Reliable(duration(milliseconds=100))
    latched = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(1), xcdr1)
    state_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1), xcdr1)
    reader_qos = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100), xcdr1)
    plan_writer = DataWriter(dp, Topic(dp, "rt/centroidal/contact_plan", dp_types.ContactPlan), qos=latched)
    state_writer = DataWriter(dp, Topic(dp, "rt/centroidal/state", dp_types.CentroidalState), qos=state_qos)
    reader = DataReader(dp, Topic(dp, "rt/centroidal/trajectory", dp_types.CentroidalTrajectory), qos=reader_qos)
    deadline = time.time() + 30
    while not (plan_writer.get_matched_subscriptions() and state_writer.get_matched_subscriptions()
               and reader.get_matched_publications()):
        check(time.time() < deadline, "the node's readers and writer were not matched within 30 s")
        time.sleep(0.05)

    received, sent_states = [], []

    def take():
        for sample in reader.take(N=100):
            received.append(sample)

    def wait_for(predicate, what, republish):
        """Republishes the best-effort state every 0.2 s (a state written before the
        node's reader matched our writer is lost) until a trajectory matches."""
        end, next_write = time.time() + 60, 0.0
        while time.time() < end:
            if time.time() >= next_write:
                state_writer.write(republish)
                if republish not in sent_states:
                    sent_states.append(republish)
                next_write = time.time() + 0.2
            before = len(received)
            take()
            for sample in received[before:]:
                if predicate(sample):
                    return sample
            time.sleep(0.01)
        raise CheckFailed(f"no trajectory {what} within 60 s")

    plan = dp_types.plan_message(scenario["plan"], PLAN_ID)
    plan_writer.write(plan)
    t0 = 1_700_000_100.25
    state = dp_types.state_message(scenario["state"], t0)
    first = wait_for(lambda s: s.plan_id == PLAN_ID, "for the plan", state)
    later = dp_types.state_message(scenario["state"], t0 + 0.3)
    later.com = first.knots[15].com
    later.com_velocity = first.knots[15].com_velocity
    later.angular_momentum = first.knots[15].angular_momentum
    wait_for(lambda s: s.plan_id == PLAN_ID and s.header.stamp == later.header.stamp, "replanned", later)
    # Whatever else is on its way (replans from the repeated state).
    end = time.time() + 0.5
    while time.time() < end:
        take()
        time.sleep(0.02)
    Path(out_path).write_text(json.dumps({
        "plan": dataclasses.asdict(plan),
        "states": [dataclasses.asdict(s) for s in sent_states],
        "trajectories": [dataclasses.asdict(t) for t in received],
    }))
    return {"states_sent": len(sent_states), "trajectories_received": len(received)}


def seconds(t):
    return t["sec"] + t["nanosec"] * 1e-9


def remaining_plan(plan, elapsed):
    """The plan from `elapsed` seconds on (what a replan covers)."""
    phases, t = [], 0.0
    for phase in plan["phases"]:
        end = t + phase["duration"]
        if end > elapsed + 1e-9:
            phases.append(dict(phase, duration=end - max(t, elapsed)))
        t = end
    return dict(plan, phases=phases)


def decode_mcap_ros2(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        check(reader.get_header().profile == "ros2", "profile")
        summary = reader.get_summary()
        check(summary is not None, "no summary: the file was not finished")
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        check(types == TOPICS, f"recorded topics and types {types}")
        for schema in summary.schemas.values():
            check(schema.encoding == "ros2msg", f"schema encoding {schema.encoding}")
        messages = []
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
            check(message.data[:4] == b"\x00\x01\x00\x00", f"{channel.topic}: encapsulation {message.data[:4]!r}")
            messages.append((channel.topic, message.log_time, message.publish_time, plain(ros_msg)))
        check(summary.statistics.message_count == len(messages), "summary message count")
        metadata = read_metadata(reader)
    return messages, metadata


def decode_rosbags(path):
    from rosbags.rosbag2 import Reader as Rosbag2Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    typestore = mcap_check.ROSBAGS_TYPESTORE = get_typestore(Stores.EMPTY)
    messages = []
    with Rosbag2Reader(path) as bag:
        for connection in bag.connections:
            typestore.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, timestamp, raw in bag.messages():
            messages.append((connection.topic, timestamp, plain(typestore.deserialize_cdr(raw, connection.msgtype))))
    return messages


def mode_check(path, peer_path, record_path):
    peer = json.loads(Path(peer_path).read_text())
    messages, metadata = decode_mcap_ros2(path)
    by_topic = {}
    for topic, log_time, publish_time, value in messages:
        by_topic.setdefault(topic, []).append(value)
        if topic in ("/centroidal/contact_plan", "/centroidal/state"):
            # Receive time after the sender's source timestamp (one host, one clock).
            check(0 < publish_time <= log_time, f"{topic}: publish_time {publish_time} log_time {log_time}")
        else:
            check(publish_time == log_time, f"{topic}: a sent message has publish_time == log_time")

    # Both readers decode the same values from the stored schemas.
    other = decode_rosbags(path)
    check(len(other) == len(messages), f"rosbags read {len(other)} messages, mcap {len(messages)}")
    ordered = sorted(messages, key=lambda m: m[1])
    for (topic, log_time, _, value), (o_topic, o_time, o_value) in zip(ordered, sorted(other, key=lambda m: m[1])):
        check(topic == o_topic and log_time == o_time, f"message order: {topic}@{log_time} vs {o_topic}@{o_time}")
        # Float32 fields (marker colours) decode alike in both; exact everywhere.
        compare(value, o_value, f"rosbags vs mcap_ros2 on {topic}")

    # The inputs are what the peer sent.
    check(len(by_topic["/centroidal/contact_plan"]) == 1, "one plan recorded")
    compare(peer["plan"], by_topic["/centroidal/contact_plan"][0], "recorded plan")
    sent = peer["states"]
    for i, state in enumerate(by_topic["/centroidal/state"]):
        check(any(state == s for s in sent), f"recorded state {i} was not sent: {state['header']}")
    # Every trajectory the peer received over DDS is in the file, identical.
    recorded = by_topic["/centroidal/trajectory"]
    check(peer["trajectories"], "the peer received no trajectory")
    for i, traj in enumerate(peer["trajectories"]):
        matches = [r for r in recorded if r == traj]
        check(matches, f"trajectory {i} received over DDS (stamp {traj['header']['stamp']}) is not recorded as received")
    compare(peer["trajectories"][-1], [r for r in recorded if r == peer["trajectories"][-1]][0], "last trajectory")
    check(len(by_topic["/centroidal/com_path"]) == len(recorded) == len(by_topic["/centroidal/markers"]),
          "a CoM path and markers for every trajectory")
    for path_msg, traj in zip(by_topic["/centroidal/com_path"], recorded):
        check(path_msg["header"]["frame_id"] == "world" and len(path_msg["poses"]) == len(traj["knots"]),
              "CoM path in world with one pose per knot")

    # Physics of every recorded trajectory, from the recorded plan and states.
    plan = by_topic["/centroidal/contact_plan"][0]
    states = {json.dumps(s["header"]["stamp"]): s for s in by_topic["/centroidal/state"]}
    start = min(seconds(t["header"]["stamp"]) for t in recorded)
    worst_residual = worst_violation = 0.0
    for traj in recorded:
        check(traj["status"] == 0, f"status {traj['status']}: {traj['message']}")
        check("recording stopped" not in traj["message"], traj["message"])
        state = states[json.dumps(traj["header"]["stamp"])]
        elapsed = seconds(traj["header"]["stamp"]) - start
        residual, violation = physics(traj, remaining_plan(plan, elapsed), state, [0.0, 0.0, -9.81])
        worst_residual, worst_violation = max(worst_residual, residual), max(worst_violation, violation)
    check(worst_residual < 1e-6, f"dynamics residual {worst_residual:.3e}")
    check(worst_violation < 1e-6, f"cone violation {worst_violation:.3e}")

    # The parameters in force, and rosbag2's metadata.
    ours = metadata.get("centroidal") or []
    check(len(ours) >= 1, f"no centroidal metadata record: {sorted(metadata)}")
    check(ours[0].get("parameter.record_path") == record_path, f"record_path {ours[0].get('parameter.record_path')}")
    check(ours[0].get("parameter.time_step") == "0.02", f"time_step {ours[0].get('parameter.time_step')}")
    bag = yaml.safe_load(metadata["rosbag2"][0]["serialized_metadata"])
    check(bag["message_count"] == len(messages), "rosbag2 message_count")
    stamps = sorted({seconds(t["header"]["stamp"]) for t in recorded})
    return {"messages": len(messages), "trajectories": len(recorded), "received_over_dds": len(peer["trajectories"]),
            "replanned_from": [round(s - start, 6) for s in stamps],
            "dynamics_residual": worst_residual, "cone_violation": worst_violation}


def main():
    mode, args = sys.argv[1], sys.argv[2:]
    try:
        summary = {"peer": mode_peer, "check": mode_check}[mode](*args)
    except CheckFailed as e:
        print(f"FAILED: {e}", file=sys.stderr)
        sys.exit(1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
