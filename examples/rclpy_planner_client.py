#!/usr/bin/env python3
"""A minimal rclpy client of the centroidal planner node (copy and adapt it).

It publishes the ContactPlan and the CentroidalState of a scenario YAML (the files in
scenarios/: a `plan:` and a `state:` mapping with the message field names) and prints
every CentroidalTrajectory the node publishes: status, cost, iteration, knots.

Build the message package first (once). With a pip-installed ROS 2 Jazzy (the
ros-jazzy-* wheels, CPython 3.11), scripts/rclpy-env.sh does it with cmake and make into a
venv, .venv-ros (README "rclpy"); run this script with its interpreter. In a colcon
workspace of an apt-installed ROS 2:

    mkdir -p ~/centroidal_ws/src
    # The repository's msg/ folder is the package (package.xml, CMakeLists.txt, *.msg).
    ln -s /path/to/centroidal/msg ~/centroidal_ws/src/centroidal_msgs
    cd ~/centroidal_ws
    source /opt/ros/jazzy/setup.bash        # or humble / kilted: then build the node for it,
    #   cargo build --release --no-default-features --features humble   (or kilted)
    colcon build --packages-select centroidal_msgs
    source install/setup.bash

Then, with the node running (`centroidal node`, same ROS_DOMAIN_ID):

    python3 rclpy_planner_client.py scenarios/capture_double_support.yaml

QoS, as the node's topics (docs/topics.md): the plan and the trajectory are reliable,
transient local, keep last 1 (latched: a late subscriber still gets the last one); the
state is best effort (the node's reader accepts best-effort and reliable writers). A
real robot publishes its estimated state at its own rate instead of once per second.
"""

import signal
import sys
import threading

import rclpy
import yaml
from centroidal_msgs.msg import CentroidalState, CentroidalTrajectory, Contact, ContactPhase, ContactPlan
from geometry_msgs.msg import Point, Vector3
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

LATCHED = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
STATE = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
STATUS = {
    CentroidalTrajectory.CONVERGED: "CONVERGED",
    CentroidalTrajectory.ITERATION_LIMIT: "ITERATION_LIMIT",
    CentroidalTrajectory.INFEASIBLE: "INFEASIBLE",
    CentroidalTrajectory.INVALID_PLAN: "INVALID_PLAN",
    CentroidalTrajectory.SOLVER_ERROR: "SOLVER_ERROR",
}


def xyz(cls, d):
    d = d or {}
    return cls(x=float(d.get("x", 0.0)), y=float(d.get("y", 0.0)), z=float(d.get("z", 0.0)))


def plan_from_yaml(p):
    plan = ContactPlan()
    plan.header.frame_id = "world"  # stamp zero: the plan starts at the state's time
    plan.plan_id = p.get("plan_id", "rclpy_client")
    plan.mass = float(p["mass"])
    for c in p["contacts"]:
        contact = Contact()
        contact.name = c["name"]
        contact.type = int(c.get("type", Contact.POINT))
        pose = c.get("pose", {})
        contact.pose.position = xyz(Point, pose.get("position"))
        q = pose.get("orientation", {})
        contact.pose.orientation.x = float(q.get("x", 0.0))
        contact.pose.orientation.y = float(q.get("y", 0.0))
        contact.pose.orientation.z = float(q.get("z", 0.0))
        contact.pose.orientation.w = float(q.get("w", 1.0))
        contact.half_length_x = float(c.get("half_length_x", 0.0))
        contact.half_length_y = float(c.get("half_length_y", 0.0))
        contact.friction_coefficient = float(c.get("friction_coefficient", 0.0))
        contact.max_normal_force = float(c.get("max_normal_force", 0.0))
        plan.contacts.append(contact)
    for ph in p["phases"]:
        plan.phases.append(ContactPhase(duration=float(ph["duration"]), active_contacts=list(ph["active_contacts"])))
    plan.final_condition = int(p.get("final_condition", ContactPlan.FINAL_AT_REST))
    plan.final_com = xyz(Point, p.get("final_com"))
    plan.com_lower_bound = xyz(Point, p.get("com_lower_bound"))
    plan.com_upper_bound = xyz(Point, p.get("com_upper_bound"))
    return plan


class PlannerClient(Node):
    def __init__(self, scenario):
        super().__init__("centroidal_planner_client")
        self.plan = plan_from_yaml(scenario["plan"])
        self.state_yaml = scenario["state"]
        self.plan_pub = self.create_publisher(ContactPlan, "/centroidal/contact_plan", LATCHED)
        self.state_pub = self.create_publisher(CentroidalState, "/centroidal/state", STATE)
        self.create_subscription(CentroidalTrajectory, "/centroidal/trajectory", self.on_trajectory, LATCHED)
        self.plan_pub.publish(self.plan)
        self.get_logger().info(f"published plan '{self.plan.plan_id}' ({len(self.plan.phases)} phases)")
        # Best effort: a state sent before the node's reader matched is lost, so keep
        # publishing it (at 1 Hz here; the node replans from each, at most replan_rate/s).
        self.create_timer(1.0, self.publish_state)
        self.publish_state()

    def publish_state(self):
        state = CentroidalState()
        state.header.stamp = self.get_clock().now().to_msg()
        state.header.frame_id = "world"
        state.com = xyz(Point, self.state_yaml.get("com"))
        state.com_velocity = xyz(Vector3, self.state_yaml.get("com_velocity"))
        state.angular_momentum = xyz(Vector3, self.state_yaml.get("angular_momentum"))
        self.state_pub.publish(state)

    def on_trajectory(self, msg):
        end = msg.knots[-1].time_from_start if msg.knots else None
        horizon = f"{end.sec + end.nanosec * 1e-9:.3f} s" if end else "-"
        print(
            f"plan '{msg.plan_id}' at {msg.header.stamp.sec}.{msg.header.stamp.nanosec:09d}: "
            f"{STATUS.get(msg.status, msg.status)} iteration {msg.iteration}, "
            f"cost {msg.angular_momentum_cost:.4e}, {len(msg.knots)} knots over {horizon}, "
            f"solve {msg.solve_time * 1e3:.1f} ms"
            + (f" ({msg.message})" if msg.message else ""),
            flush=True,
        )


def main():
    if len(sys.argv) != 2:
        sys.exit(f"usage: {sys.argv[0]} SCENARIO.yaml")
    with open(sys.argv[1]) as f:
        scenario = yaml.safe_load(f)
    # Ctrl-C (SIGINT) and SIGTERM end the loop below; then the node is destroyed and
    # rclpy shut down, and the script exits 0. rclpy's own handlers are left out: they
    # shut the context down from the signal, under a running spin(), which then ends
    # with ExternalShutdownException or, when the signal falls between two of its
    # steps, an RCLError ("the given context is not valid").
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = PlannerClient(scenario)
    try:
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
