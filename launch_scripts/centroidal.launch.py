"""ROS 2 launch file for the centroidal_planner node.

    ros2 launch launch_scripts/centroidal.launch.py [params_file:=FILE] [namespace:=/NS]
        [binary:=PATH]

The node is a plain executable (a Rust binary, not a colcon package), so it is started
with ExecuteProcess rather than launch_ros's Node action. ros2-client does not parse
`--ros-args`, hence `--params-file` (the same ROS 2 parameters YAML format). On shutdown
ros2 launch sends SIGINT, then SIGTERM; the node exits cleanly on either.
ROS_DOMAIN_ID is inherited from the environment.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)


def generate_launch_description():
    binary = LaunchConfiguration("binary")
    params_file = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "binary",
                default_value=os.environ.get(
                    "CENTROIDAL_BIN", os.path.join(REPO, "target", "release", "centroidal")
                ),
                description="the centroidal executable (cargo build --release)",
            ),
            DeclareLaunchArgument(
                "params_file",
                default_value=os.path.join(HERE, "params.yaml"),
                description="ROS 2 parameters YAML (centroidal_planner: ros__parameters: ...)",
            ),
            DeclareLaunchArgument(
                "namespace",
                default_value="/",
                description="ROS namespace of the node; the topics stay /centroidal/*",
            ),
            ExecuteProcess(
                cmd=[binary, "node", "--params-file", params_file, "--namespace", namespace],
                name="centroidal_planner",
                output="screen",
                emulate_tty=True,
                sigterm_timeout="10",
            ),
        ]
    )
