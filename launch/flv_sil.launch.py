"""ROS 2 launch file of the flv_ros SIL graph (for a ROS 2 install with colcon).

    ros2 launch flv_ros flv_sil.launch.py timing:=lockstep vibration_control:=proposed

Starts plant, ins, estimator and controller (executables under lib/flv_ros) with the
packaged ``config/flv_ros.yaml``.  The pip equivalent is ``flv-ros launch``, which also
cleans up FastDDS shared memory and scores lockstep runs.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from flv_ros.wire.nodes import LOOP_NODES as NODES  # the node registry
from launch import LaunchDescription

PARAMS_FILE = os.path.join("config", "flv_ros.yaml")


def generate_launch_description():
    share = get_package_share_directory("flv_ros")
    params = os.path.join(share, PARAMS_FILE)
    timing = LaunchConfiguration("timing")
    sim_time = PythonExpression(["'", timing, "' == 'lockstep'"])
    args = [
        DeclareLaunchArgument("timing", default_value="real-time",
                              description="real-time | lockstep"),
        DeclareLaunchArgument("vibration_control", default_value="none",
                              description="controller's vibration-control mode"),
        DeclareLaunchArgument("duration_s", default_value="0.0",
                              description="simulated run length, s (0: the scenario's)"),
        DeclareLaunchArgument("params_file", default_value=params,
                              description="ROS 2 parameter file of the nodes"),
    ]
    nodes = []
    for name in NODES:
        extra = {"timing": timing}
        if name == "plant":
            extra["duration_s"] = LaunchConfiguration("duration_s")
        else:
            extra["use_sim_time"] = sim_time
        if name == "controller":
            extra["vibration_control"] = LaunchConfiguration("vibration_control")
        nodes.append(Node(
            package="flv_ros", executable=name, name=name, output="screen",
            parameters=[LaunchConfiguration("params_file"), extra],
        ))
    return LaunchDescription(args + nodes)
