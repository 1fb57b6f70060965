"""Independent checks of the recorder's MCAP files (tests/mcap_record.rs).

Everything here decodes from what the file itself stores: the PyPI `mcap` reader with
`mcap-ros2-support` (decoding from the ros2msg schema of each channel) and `rosbags`
(its rosbag2 reader on the bare .mcap, with types built from the stored schema text by
`get_types_from_msg`). Nothing is taken from the planner's Rust code.

Modes (the last line printed is a JSON summary):
  session FILE EXPECTED.json   decode every message with both readers, compare with the
                               expected values, check the trajectory's physics
  truncated FILE N             the seeking reader refuses a killed writer's file; the
                               streaming reader yields exactly N messages before the tail
  recovered FILE N             a valid file: summary with N messages, all decodable
  write-rosbags DIR INPUTS.json MSG_DIR
                               write a rosbag2 bag (MCAP storage) with rosbags' own
                               writer, as `ros2 bag record` would, for the replay test
"""

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import StreamReader, make_reader
from mcap.records import Message as McapMessage
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.rosbag2 import StoragePlugin, Writer as Rosbag2Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


class CheckFailed(Exception):
    pass


def check(condition, message):
    if not condition:
        raise CheckFailed(message)


# --------------------------------------------------------------------------------------
# Generic comparison of decoded messages with the expected JSON (message field names).


ROSBAGS_TYPESTORE = None


def plain(value):
    """A decoded message (mcap_ros2 object, rosbags dataclass) as JSON-like data."""
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, np.generic):
        return value.item()
    msgtype = getattr(value, "__msgtype__", None)
    if msgtype is not None and ROSBAGS_TYPESTORE is not None:
        # rosbags: the fields from its typestore (types built by get_types_from_msg
        # carry the constants as dataclass fields too)
        fields = [name for name, _ in ROSBAGS_TYPESTORE.fielddefs[msgtype][1]]
    elif dataclasses.is_dataclass(value):
        fields = [f.name for f in dataclasses.fields(value)]
    else:  # mcap_ros2
        fields = getattr(value, "__slots__", None) or list(vars(value).keys())
    return {f: plain(getattr(value, f)) for f in fields if not f.startswith("_") and f != "__msgtype__"}


def compare(expected, actual, where, float_rel=0.0):
    """Recursive equality; floats exactly unless float_rel (for float32 fields)."""
    if isinstance(expected, dict):
        check(isinstance(actual, dict), f"{where}: expected a message, got {actual!r}")
        for key, value in expected.items():
            check(key in actual, f"{where}: field {key} missing (decoded fields {sorted(actual)})")
            compare(value, actual[key], f"{where}.{key}", float_rel)
        extra = set(actual) - set(expected)
        check(not extra, f"{where}: fields not in the Rust message: {sorted(extra)}")
    elif isinstance(expected, list):
        check(isinstance(actual, list) and len(actual) == len(expected),
              f"{where}: expected {len(expected)} elements, got {actual!r}"[:300])
        for i, (e, a) in enumerate(zip(expected, actual)):
            compare(e, a, f"{where}[{i}]", float_rel)
    elif isinstance(expected, bool) or isinstance(actual, bool):
        check(bool(expected) == bool(actual) and isinstance(actual, (bool, int)), f"{where}: {expected!r} != {actual!r}")
    elif isinstance(expected, float) or isinstance(actual, float):
        if float_rel:
            ok = math.isclose(expected, actual, rel_tol=float_rel, abs_tol=1e-12)
        else:
            ok = float(expected) == float(actual)
        check(ok, f"{where}: {expected!r} != {actual!r}")
    else:
        check(expected == actual, f"{where}: {expected!r} != {actual!r}")


# --------------------------------------------------------------------------------------
# Physics of a decoded CentroidalTrajectory (docs/conventions.md).


def seconds(d):
    return d["sec"] + d["nanosec"] * 1e-9


def vec(p):
    return np.array([p["x"], p["y"], p["z"]], dtype=float)


def quat_matrix(q):
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def physics(trajectory, plan, state, gravity):
    """Scaled dynamics residual of the exact integrator and cone violation."""
    m = plan["mass"]
    g = np.array(gravity)
    weight = m * np.linalg.norm(g)
    contacts = {c["name"]: c for c in plan["contacts"]}
    names = trajectory["contact_names"]
    knots = trajectory["knots"]
    check(len(knots) >= 2, "trajectory has fewer than 2 knots")
    times = [seconds(k["time_from_start"]) for k in knots]
    check(times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])), "knot times not increasing from 0")
    # Phase of each interval [t_j, t_j+1]: the phase containing its midpoint.
    bounds = np.cumsum([p["duration"] for p in plan["phases"]])
    check(abs(bounds[-1] - times[-1]) < 1e-9, f"last knot {times[-1]} != plan duration {bounds[-1]}")

    def active_at(t):
        k = int(np.searchsorted(bounds, t, side="right"))
        return set(plan["phases"][min(k, len(bounds) - 1)]["active_contacts"])

    def state_of(k):
        r, v, L = vec(k["com"]), vec(k["com_velocity"]), vec(k["angular_momentum"])
        return r, v, L + m * np.cross(r, v)  # L2: about the world origin

    residual = 0.0
    for j in range(len(knots) - 1):
        T = times[j + 1] - times[j]
        r, v, L2 = state_of(knots[j])
        r1, v1, L21 = state_of(knots[j + 1])
        force = np.zeros(3)
        tau = np.zeros(3)
        for name, w in zip(names, knots[j]["wrenches"]):
            f, t = vec(w["force"]), vec(w["torque"])
            force += f
            tau += t + np.cross(vec(contacts[name]["pose"]["position"]), f)
        a = force / m + g
        r_pred = r + T * v + T * T / 2 * a
        v_pred = v + T * a
        L2_pred = L2 + T * tau + m * np.cross(T * r + T * T / 2 * v + T ** 3 / 6 * a, g)
        residual = max(residual,
                       np.max(np.abs(r_pred - r1)),
                       np.max(np.abs(v_pred - v1)),
                       np.max(np.abs(L2_pred - L21)) / m)
    # Initial condition and final rest (FINAL_AT_REST).
    r0, v0, _ = state_of(knots[0])
    residual = max(residual, np.max(np.abs(r0 - vec(state["com"]))), np.max(np.abs(v0 - vec(state["com_velocity"]))))
    last = knots[-1]
    rest = max(np.max(np.abs(vec(last["com_velocity"]))), np.max(np.abs(vec(last["angular_momentum"]))) / m)
    residual = max(residual, rest)

    # Cones: a simple friction check in each contact's frame, with mu' = mu / sqrt(2),
    # the rectangle's CoP limits, and zero wrenches on inactive contacts.
    violation = 0.0
    for j, k in enumerate(knots):
        t_mid = times[j] + 0.5 * (times[j + 1] - times[j]) if j + 1 < len(knots) else times[-1] - 1e-9
        active = active_at(t_mid)
        for name, w in zip(names, k["wrenches"]):
            c = contacts[name]
            R = quat_matrix(c["pose"]["orientation"])
            f = R.T @ vec(w["force"]) / weight
            t = R.T @ vec(w["torque"]) / weight
            if name not in active:
                violation = max(violation, np.max(np.abs(f)), np.max(np.abs(t)))
                continue
            mu = c["friction_coefficient"] / math.sqrt(2)
            fz = f[2]
            violation = max(violation, -fz, abs(f[0]) - mu * fz, abs(f[1]) - mu * fz)
            if c["type"] == 1:
                violation = max(violation, abs(t[0]) - c["half_length_y"] * fz, abs(t[1]) - c["half_length_x"] * fz)
            else:
                violation = max(violation, np.max(np.abs(t)))
    return residual, violation


# --------------------------------------------------------------------------------------
# Modes.

ROS2_DISTRO_STORE = Stores.ROS2_JAZZY
SEPARATOR = "=" * 80


def schema_blocks(text):
    """(type 'pkg/msg/T', body) of each block of a ros2msg schema after the first."""
    for block in text.split(SEPARATOR + "\n")[1:]:
        first, _, body = block.partition("\n")
        check(first.startswith("MSG: "), f"block without MSG line: {first!r}")
        pkg, name = first[5:].strip().split("/")
        yield f"{pkg}/msg/{name}", body


def check_standard_definitions(schemas):
    """Every standard type in the stored schemas has the fields of the upstream
    definition (rosbags' Jazzy typestore, built from ros2/common_interfaces)."""
    upstream = get_typestore(ROS2_DISTRO_STORE)
    checked = set()
    for schema in schemas:
        text = schema.data.decode()
        for name, body in [(schema.name, text.split(SEPARATOR)[0])] + list(schema_blocks(text)):
            if name.startswith("centroidal_msgs/") or name in checked:
                continue
            mine = get_types_from_msg(body, name)[name]
            theirs = upstream.fielddefs[name]
            check(plain_fields(mine[1]) == plain_fields(theirs[1]),
                  f"{name}: stored fields {mine[1]} differ from upstream {theirs[1]}")
            checked.add(name)
    return sorted(checked)


def plain_fields(fields):
    return [(n, repr(t)) for n, t in fields]


def read_metadata(reader):
    out = {}
    for record in reader.iter_metadata():
        out.setdefault(record.name, []).append(dict(record.metadata))
    return out


def mode_session(path, expected_path):
    expected = json.loads(Path(expected_path).read_text())
    topics = expected["topics"]
    by_topic = {topics["plan"]: ["plan"], topics["state"]: ["state"],
                topics["trajectory"]: ["intermediate", "trajectory"],
                topics["path"]: ["path"], topics["markers"]: ["markers"]}
    float32_topics = {topics["markers"]}
    decoded_per_reader = {}

    # 1. mcap + mcap-ros2-support
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        check(header.profile == "ros2", f"profile {header.profile!r}")
        summary = reader.get_summary()
        check(summary is not None, "no summary")
        check(summary.statistics.message_count == len(expected["log_times"]), "message count")
        check(summary.statistics.chunk_count >= 1, "no chunks")
        compressions = {c.compression for c in summary.chunk_indexes}
        check(compressions == {"zstd"}, f"chunk compression {compressions}")
        for schema in summary.schemas.values():
            check(schema.encoding == "ros2msg", f"schema encoding {schema.encoding}")
            check(schema.name.count("/msg/") == 1, f"schema name {schema.name}")
        for channel in summary.channels.values():
            check(channel.message_encoding == "cdr", f"{channel.topic}: {channel.message_encoding}")
            check(channel.metadata.get("offered_qos_profiles") == "", f"{channel.topic}: {channel.metadata}")
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        check(types == {topics["plan"]: "centroidal_msgs/msg/ContactPlan",
                        topics["state"]: "centroidal_msgs/msg/CentroidalState",
                        topics["trajectory"]: "centroidal_msgs/msg/CentroidalTrajectory",
                        topics["path"]: "nav_msgs/msg/Path",
                        topics["markers"]: "visualization_msgs/msg/MarkerArray"}, f"types {types}")
        standard = check_standard_definitions(summary.schemas.values())
        decoded = {}
        log_times = []
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
            check(message.data[:4] == b"\x00\x01\x00\x00", f"{channel.topic}: encapsulation {message.data[:4]!r}")
            check(message.publish_time <= message.log_time, "publish_time after log_time")
            log_times.append(message.log_time)
            decoded.setdefault(channel.topic, []).append(plain(ros_msg))
        check(log_times == expected["log_times"], f"log times {log_times}")
        metadata = read_metadata(reader)
    decoded_per_reader["mcap_ros2"] = decoded

    ours = metadata.get("centroidal")
    check(ours and len(ours) == 1, f"centroidal metadata records: {metadata.keys()}")
    ours = ours[0]
    check(ours["centroidal_version"] == expected["version"], f"version {ours}")
    check(ours["git_revision"] == expected["git_revision"], f"git revision {ours}")
    for name, value in expected["parameters"].items():
        check(ours["parameter." + name] == value, f"parameter {name}: {ours.get('parameter.' + name)} != {value}")
    rosbag2 = metadata.get("rosbag2")
    check(rosbag2 and len(rosbag2) == 1, "no rosbag2 metadata record")
    bag = yaml.safe_load(rosbag2[0]["serialized_metadata"])
    check(bag["version"] == 8 and bag["storage_identifier"] == "mcap", f"rosbag2 metadata {bag}")
    check(bag["message_count"] == len(expected["log_times"]), "rosbag2 message_count")
    check(bag["starting_time"]["nanoseconds_since_epoch"] == expected["log_times"][0], "rosbag2 starting_time")
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]}
    check(counts == {t: len(v) for t, v in by_topic.items()}, f"rosbag2 topic counts {counts}")
    for t in bag["topics_with_message_count"]:
        check(t["topic_metadata"]["type"] == types[t["topic_metadata"]["name"]], "rosbag2 topic type")
        check(t["topic_metadata"]["offered_qos_profiles"] == "", "rosbag2 qos")

    # 2. rosbags: its rosbag2 reader on the bare file, types from the stored schemas.
    global ROSBAGS_TYPESTORE
    typestore = ROSBAGS_TYPESTORE = get_typestore(Stores.EMPTY)
    decoded = {}
    with Rosbag2Reader(path) as bag_reader:
        for connection in bag_reader.connections:
            check(connection.msgdef.data, f"{connection.topic}: no stored definition")
            typestore.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, timestamp, raw in bag_reader.messages():
            value = typestore.deserialize_cdr(raw, connection.msgtype)
            check(bytes(typestore.serialize_cdr(value, connection.msgtype)) == bytes(raw),
                  f"{connection.topic}: rosbags re-serializes to other bytes")
            decoded.setdefault(connection.topic, []).append(plain(value))
    decoded_per_reader["rosbags"] = decoded

    for reader_name, decoded in decoded_per_reader.items():
        check(set(decoded) == set(by_topic), f"{reader_name}: topics {sorted(decoded)}")
        for topic, keys in by_topic.items():
            check(len(decoded[topic]) == len(keys), f"{reader_name}: {topic} has {len(decoded[topic])} messages")
            for key, value in zip(keys, decoded[topic]):
                compare(expected[key], value, f"{reader_name}:{key}", 1e-6 if topic in float32_topics else 0.0)

    trajectory = decoded_per_reader["mcap_ros2"][topics["trajectory"]][-1]
    residual, violation = physics(trajectory, expected["plan"], expected["state"], expected["gravity"])
    check(residual < 1e-6, f"dynamics residual {residual:.3e}")
    check(violation < 1e-6, f"cone violation {violation:.3e}")
    return {"messages": len(expected["log_times"]), "readers": sorted(decoded_per_reader),
            "standard_types_checked": standard, "dynamics_residual": residual, "cone_violation": violation}


def mode_truncated(path, count):
    count = int(count)
    with open(path, "rb") as f:
        try:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            refused = summary is None
        except Exception:  # the seeking reader finds no footer
            refused = True
    check(refused, "the seeking reader found a summary in a killed writer's file")
    streamed = 0
    factory = DecoderFactory()
    schemas, channels, decoders = {}, {}, {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                kind = type(record).__name__
                if kind == "Schema":
                    schemas[record.id] = record
                elif kind == "Channel":
                    channels[record.id] = record
                elif isinstance(record, McapMessage):
                    channel = channels[record.channel_id]
                    schema = schemas[channel.schema_id]
                    decoder = decoders.setdefault(schema.id, factory.decoder_for(channel.message_encoding, schema))
                    decoder(record.data)
                    streamed += 1
        except Exception as e:  # the placeholder chunk or the cut record
            print(f"stream stopped: {type(e).__name__}: {e}", file=sys.stderr)
    check(streamed == count, f"streamed {streamed} messages, expected {count}")
    return {"streamed_messages": streamed}


def mode_recovered(path, count):
    count = int(count)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        check(summary is not None, "no summary")
        check(summary.statistics.message_count == count, f"summary says {summary.statistics.message_count}")
        decoded = sum(1 for _ in reader.iter_decoded_messages())
        check(decoded == count, f"decoded {decoded}")
        metadata = read_metadata(reader)
    return {"summary_messages": count, "centroidal_metadata": "centroidal" in metadata}


def mode_write_rosbags(directory, inputs_path, msg_dir):
    inputs = json.loads(Path(inputs_path).read_text())
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(Path(msg_dir).glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"centroidal_msgs/msg/{f.stem}"))
    typestore.register(types)

    def build(msgtype, value):
        cls = typestore.types[msgtype]
        kwargs = {}
        for name, (kind, detail) in typestore.fielddefs[msgtype][1]:
            v = value.get(name)
            kwargs[name] = convert(kind, detail, v)
        return cls(**kwargs)

    def convert(kind, detail, v):
        # Nodetype: BASE 1, NAME 2, ARRAY 3, SEQUENCE 4
        if kind == 1:
            return v
        if kind == 2:
            return build(detail, v or {})
        inner_kind, inner = detail[0]
        if inner_kind == 1:
            return np.array(v or [], dtype=inner[0]) if inner[0] != "string" else list(v or [])
        return [convert(inner_kind, inner, x) for x in (v or [])]

    plan = build("centroidal_msgs/msg/ContactPlan", inputs["plan"])
    state = build("centroidal_msgs/msg/CentroidalState", inputs["state"])
    with Rosbag2Writer(directory, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        plan_conn = writer.add_connection(inputs["plan_topic"], "centroidal_msgs/msg/ContactPlan", typestore=typestore)
        state_conn = writer.add_connection(inputs["state_topic"], "centroidal_msgs/msg/CentroidalState", typestore=typestore)
        plan_time, state_time = inputs["log_times"]
        order = sorted([(state_time, state_conn, state), (plan_time, plan_conn, plan)], key=lambda x: x[0])
        for t, conn, value in order:
            writer.write(conn, t, typestore.serialize_cdr(value, conn.msgtype))
    files = sorted(Path(directory).glob("*.mcap"))
    check(len(files) == 1, f"rosbags wrote {files}")
    return {"mcap": str(files[0].resolve())}


def main():
    mode, args = sys.argv[1], sys.argv[2:]
    modes = {"session": mode_session, "truncated": mode_truncated, "recovered": mode_recovered,
             "write-rosbags": mode_write_rosbags}
    try:
        summary = modes[mode](*args)
    except CheckFailed as e:
        print(f"FAILED: {e}", file=sys.stderr)
        sys.exit(1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
