"""Independent checks of the node's visualization topics (tests/node_visualization.rs).

    dds_visualization.py cdr --rust-dir R --python-dir P [--seed N]
    dds_visualization.py peer SCENARIO.yaml MARKER_TIME

`cdr`: nav_msgs/msg/Path and visualization_msgs/msg/MarkerArray against rosbags' ROS 2
Jazzy typestore (the upstream .msg definitions, not ours), byte for byte, in both
directions, with the generic machinery of cdr_check.py: R/manifest.json lists Rust's
NAME.cdr + NAME.yaml, which must equal rosbags' serialization of the YAML and decode
to it; seeded random messages of both types are written to P for Rust to decode.

`peer`: a Cyclone DDS peer (not RustDDS) that sends the scenario's plan and state,
subscribes to /centroidal/com_path (`nav_msgs::msg::dds_::Path_`) and
/centroidal/markers (`visualization_msgs::msg::dds_::MarkerArray_`) with the
trajectory's QoS, and checks them against the trajectory: one pose per knot at the
knot's CoM and time, DELETEALL first, one contact marker per contact in its pose, the
wrench arrows of the knot at MARKER_TIME scaled 1 m per m g. A second participant
joining afterwards must get the latched path and markers. Prints PASS.
"""

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path as FsPath

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

TYPES = ["nav_msgs/msg/Path", "visualization_msgs/msg/MarkerArray"]


# ------------------------------------------------------------------------------- cdr
def run_cdr(args):
    import cdr_check
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import Stores, get_typestore

    # cdr_check.py's messages have no bool fields; Marker has two. The YAML for Rust
    # holds true/false (serde refuses 0/1 for a bool).
    build_base, plain_field = cdr_check.build_base, cdr_check.plain_field

    def bool_aware_build_base(type_name, value, path):
        if type_name == "bool":
            # True/False from YAML; 0/1 from cdr_check.random_plain.
            if not (isinstance(value, bool) or (type(value) is int and value in (0, 1))):
                raise cdr_check.Mismatch(f"{path}: expected a bool, got {value!r:.80}")
            return bool(value)
        return build_base(type_name, value, path)

    def bool_aware_plain_field(store, desc, value):
        if desc[0] == Nodetype.BASE and desc[1][0] == "bool":
            return bool(value)
        return plain_field(store, desc, value)

    cdr_check.build_base = bool_aware_build_base
    cdr_check.plain_field = bool_aware_plain_field

    store = get_typestore(Stores.ROS2_JAZZY)
    manifest = json.loads((args.rust_dir / "manifest.json").read_text())
    failures = []
    checked = detected = 0
    for case in manifest["cases"]:
        try:
            problems = cdr_check.check_rust_case(store, args.rust_dir, case)
        except cdr_check.Mismatch as error:
            problems = [str(error)]
        if case.get("expect", "match") == "mismatch":
            if problems:
                detected += 1
            else:
                failures.append(f"{case['name']}: deliberately inconsistent case was NOT detected")
        else:
            checked += 1
            failures += [f"{case['name']} ({case['type']}): {p}" for p in problems]

    # The Marker constants must be the upstream ones (Jazzy adds ARROW_STRIP = 12).
    upstream = sorted((n, v) for n, _, v in cdr_check.constants(store, "visualization_msgs/msg/Marker"))
    ours = sorted((c["name"], c["value"]) for c in manifest["marker_constants"])
    if upstream != ours:
        failures.append(f"Marker constants differ: upstream {upstream}, Rust {ours}")

    import random

    import yaml

    rng = random.Random(args.seed)
    args.python_dir.mkdir(parents=True, exist_ok=True)
    cases = []
    for typename in TYPES:
        short = typename.split("/")[-1]
        for index in range(10):
            data = cdr_check.random_plain(store, typename, rng, 0)
            message = cdr_check.build(store, typename, data, short)
            name = f"{short}_{index}"
            le = bytes(store.serialize_cdr(message, typename, little_endian=True))
            be = bytes(store.serialize_cdr(message, typename, little_endian=False))
            (args.python_dir / f"{name}.le.cdr").write_bytes(le)
            (args.python_dir / f"{name}.be.cdr").write_bytes(be)
            dumped = cdr_check.plain(store, typename, store.deserialize_cdr(le, typename))
            with open(args.python_dir / f"{name}.yaml", "w", encoding="utf-8") as handle:
                yaml.dump(dumped, handle, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                          allow_unicode=True, sort_keys=False, width=2**30)
            cases.append({"name": name, "type": typename, "le": f"{name}.le.cdr", "be": f"{name}.be.cdr",
                          "yaml": f"{name}.yaml", "bytes": len(le)})
    (args.python_dir / "manifest.json").write_text(json.dumps({"cases": cases}, indent=1))
    print(json.dumps({"rust_cases_checked": checked, "mismatches_detected": detected,
                      "python_cases_written": len(cases), "failures": len(failures)}))
    if failures:
        print("\n".join(failures[:50]), file=sys.stderr)
        sys.exit(1)


# ------------------------------------------------------------------------------ peer
def run_peer(args):
    os.environ.setdefault(
        "CYCLONEDDS_URI",
        "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/>"
        "</Interfaces></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>",
    )
    import numpy as np
    import yaml
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl import types as t
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    import dds_peer as peer  # the centroidal_msgs types and scenario -> message helpers

    @dataclass
    class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
        r: t.float32 = 0.0
        g: t.float32 = 0.0
        b: t.float32 = 0.0
        a: t.float32 = 0.0

    @dataclass
    class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
        header: peer.Header = field(default_factory=peer.Header)
        pose: peer.Pose = field(default_factory=peer.Pose)

    @dataclass
    class NavPath(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
        header: peer.Header = field(default_factory=peer.Header)
        poses: t.sequence[PoseStamped] = field(default_factory=list)

    @dataclass
    class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
        header: peer.Header = field(default_factory=peer.Header)
        format: str = ""
        data: t.sequence[t.uint8] = field(default_factory=list)

    @dataclass
    class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
        u: t.float32 = 0.0
        v: t.float32 = 0.0

    @dataclass
    class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
        filename: str = ""
        data: t.sequence[t.uint8] = field(default_factory=list)

    @dataclass
    class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
        header: peer.Header = field(default_factory=peer.Header)
        ns: str = ""
        id: t.int32 = 0
        type: t.int32 = 0
        action: t.int32 = 0
        pose: peer.Pose = field(default_factory=peer.Pose)
        scale: peer.Vector3 = field(default_factory=peer.Vector3)
        color: ColorRGBA = field(default_factory=ColorRGBA)
        lifetime: peer.Duration = field(default_factory=peer.Duration)
        frame_locked: bool = False
        points: t.sequence[peer.Point] = field(default_factory=list)
        colors: t.sequence[ColorRGBA] = field(default_factory=list)
        texture_resource: str = ""
        texture: CompressedImage = field(default_factory=CompressedImage)
        uv_coordinates: t.sequence[UVCoordinate] = field(default_factory=list)
        text: str = ""
        mesh_resource: str = ""
        mesh_file: MeshFile = field(default_factory=MeshFile)
        mesh_use_embedded_materials: bool = False

    @dataclass
    class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
        markers: t.sequence[Marker] = field(default_factory=list)

    ARROW, SPHERE, LINE_STRIP, LINE_LIST, DELETEALL = 0, 2, 4, 5, 3
    check, vec, seconds = peer.check, peer.vec, peer.seconds

    scenario = yaml.safe_load(open(args.scenario))
    marker_time = float(args.marker_time)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    latched = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
                  Policy.History.KeepLast(1), xcdr1)
    reader_qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
                     Policy.History.KeepLast(50), xcdr1)
    state_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1), xcdr1)

    dp = DomainParticipant(domain)
    plan_writer = DataWriter(dp, Topic(dp, "rt/centroidal/contact_plan", peer.ContactPlan), qos=latched)
    state_writer = DataWriter(dp, Topic(dp, "rt/centroidal/state", peer.CentroidalState), qos=state_qos)
    trajectories = DataReader(dp, Topic(dp, "rt/centroidal/trajectory", peer.CentroidalTrajectory), qos=reader_qos)
    paths = DataReader(dp, Topic(dp, "rt/centroidal/com_path", NavPath), qos=reader_qos)
    marker_arrays = DataReader(dp, Topic(dp, "rt/centroidal/markers", MarkerArray), qos=reader_qos)
    deadline = time.time() + 30
    while not (plan_writer.get_matched_subscriptions() and state_writer.get_matched_subscriptions()
               and trajectories.get_matched_publications() and paths.get_matched_publications()
               and marker_arrays.get_matched_publications()):
        if time.time() > deadline:
            raise peer.CheckFailed("the node's readers and writers were not matched within 30 s")
        time.sleep(0.05)
    print("ok: matched the node, including its nav_msgs/Path and MarkerArray writers", flush=True)

    plan = peer.plan_message(scenario["plan"], "visualization")
    plan.header.frame_id = "odom"
    plan_writer.write(plan)
    state = peer.state_message(scenario["state"], 2000.5)
    trajectory, path, markers = None, None, None
    end = time.time() + 60
    next_state = 0.0
    while time.time() < end and (trajectory is None or path is None or markers is None):
        if time.time() >= next_state:
            state_writer.write(state)
            next_state = time.time() + 0.2
        for s in trajectories.take(N=50):
            if s.plan_id == plan.plan_id:
                trajectory = s
        # The path and markers of that trajectory carry its header.
        for s in paths.take(N=50):
            if s.header.stamp == state.header.stamp:
                path = s
        for s in marker_arrays.take(N=50):
            if s.markers and s.markers[0].header.stamp == state.header.stamp:
                markers = s
        time.sleep(0.01)
    check(trajectory is not None and path is not None and markers is not None,
          "received the trajectory, its CoM path and its markers")
    check(trajectory.status == peer.CONVERGED, f"trajectory CONVERGED ({trajectory.message})")

    # nav_msgs/Path
    check(path.header.frame_id == "odom", f"path frame is the plan's ({path.header.frame_id!r})")
    check(len(path.poses) == len(trajectory.knots), f"one pose per knot ({len(path.poses)})")
    t0 = seconds(trajectory.header.stamp)
    worst_position = worst_time = 0.0
    for pose, knot in zip(path.poses, trajectory.knots):
        worst_position = max(worst_position, np.abs(vec(pose.pose.position) - vec(knot.com)).max())
        worst_time = max(worst_time, abs(seconds(pose.header.stamp) - t0 - seconds(knot.time_from_start)))
    check(worst_position == 0.0, "poses are the knots' CoM exactly")
    check(worst_time < 2e-9, f"poses stamped at the knots' times (error {worst_time:.1e} s)")

    # visualization_msgs/MarkerArray
    ms = markers.markers
    check(ms[0].action == DELETEALL, "DELETEALL comes first")
    check(all(m.header.frame_id == "odom" for m in ms), "every marker in the plan's frame")
    keys = [(m.ns, m.id) for m in ms[1:]]
    check(len(keys) == len(set(keys)), "ns/id pairs are unique")
    contacts = {m.id: m for m in ms if m.ns == "contacts"}
    check(sorted(contacts) == list(range(len(plan.contacts))), f"one contact marker per contact ({sorted(contacts)})")
    for i, c in enumerate(plan.contacts):
        m = contacts[i]
        check(np.abs(vec(m.pose.position) - vec(c.pose.position)).max() == 0.0, f"contact {c.name} at its centre")
        want = LINE_STRIP if c.type == 1 else SPHERE
        check(m.type == want, f"contact {c.name}: {'LINE_STRIP' if want == LINE_STRIP else 'SPHERE'}")
        if c.type == 1:
            corners = sorted((round(p.x, 12), round(p.y, 12)) for p in m.points[:4])
            hx, hy = c.half_length_x, c.half_length_y
            check(corners == sorted([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]), f"contact {c.name}: its rectangle")
    normals = [m for m in ms if m.ns == "contact_normals"]
    check(len(normals) == len(plan.contacts) and all(m.type == ARROW for m in normals), "a normal arrow per contact")
    check(all(m.type == LINE_LIST and len(m.points) == 8 for m in ms if m.ns == "friction_cones"),
          "friction pyramids as LINE_LIST")

    times = [seconds(k.time_from_start) for k in trajectory.knots]
    j = max(i for i, tt in enumerate(times) if tt <= marker_time + 1e-9)
    weight = plan.mass * 9.81
    arrows = {m.id: m for m in ms if m.ns == "wrenches"}
    check(len(arrows) > 0, f"wrench arrows at knot {j} (t = {times[j]:.3f} s)")
    for i, m in arrows.items():
        force = vec(trajectory.knots[j].wrenches[i].force)
        base, tip = vec(m.points[0]), vec(m.points[1])
        check(np.abs(base - vec(plan.contacts[i].pose.position)).max() == 0.0, f"arrow {i} starts at the contact centre")
        err = np.abs((tip - base) - force / weight).max()
        check(err < 1e-12, f"arrow {i} = force of knot {j} / (m g) (error {err:.1e})")
    com = [m for m in ms if m.ns == "com"]
    check(len(com) == 1 and np.abs(vec(com[0].pose.position) - vec(trajectory.knots[j].com)).max() == 0.0,
          f"CoM sphere at knot {j}")

    # A late joiner (rviz2 started afterwards) gets the latched path and markers.
    dp2 = DomainParticipant(domain)
    late_paths = DataReader(dp2, Topic(dp2, "rt/centroidal/com_path", NavPath), qos=latched)
    late_markers = DataReader(dp2, Topic(dp2, "rt/centroidal/markers", MarkerArray), qos=latched)
    got_path = got_markers = None
    end = time.time() + 30
    while time.time() < end and (got_path is None or got_markers is None):
        for s in late_paths.take(N=5):
            got_path = s
        for s in late_markers.take(N=5):
            got_markers = s
        time.sleep(0.02)
    check(got_path is not None and len(got_path.poses) == len(path.poses), "a late joiner gets the latched path")
    check(got_markers is not None and len(got_markers.markers) == len(ms), "a late joiner gets the latched markers")
    print("PASS", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    cdr = sub.add_parser("cdr")
    cdr.add_argument("--rust-dir", required=True, type=FsPath)
    cdr.add_argument("--python-dir", required=True, type=FsPath)
    cdr.add_argument("--seed", type=int, default=20250101)
    p = sub.add_parser("peer")
    p.add_argument("scenario")
    p.add_argument("marker_time")
    args = parser.parse_args()
    if args.mode == "cdr":
        run_cdr(args)
    else:
        import dds_peer

        try:
            run_peer(args)
        except dds_peer.CheckFailed as error:
            print(f"FAIL: {error}", flush=True)
            sys.exit(1)


if __name__ == "__main__":
    main()
