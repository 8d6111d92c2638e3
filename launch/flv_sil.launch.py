"""ROS 2 launch file of the flv_ros SIL graph (for a ROS 2 install with colcon).

    ros2 launch flv_ros flv_sil.launch.py timing:=lockstep vibration_control:=proposed \\
        duration_s:=4.0 record:=true bag:=/tmp/run1 compose:=true

Arguments:

* ``timing``: ``lockstep`` | ``real-time``; every node gets it (lockstep: the nodes but
  the plant run on the plant's ``/clock``, ``use_sim_time``);
* ``vibration_control``: the controller's mode (none, proposed, notch, ...);
* ``duration_s``: simulated run length, s (0: the scenario's);
* ``record`` / ``bag``: ``record:=true`` starts the recorder, writing the bag folder
  ``bag`` (must not exist; default ``flv_bag_<time>`` in the working directory); the plant
  waits for it before tick 0; with ``compose:=true`` it runs inside the ``graph`` process
  (``graph --record``, its parameters in the override file's ``recorder:`` section);
* ``params_file``: the nodes' parameter file (default: the packaged
  ``config/flv_ros.yaml``);
* ``compose``: ``true`` runs the four nodes in one process (``graph``), same topics;
* ``rt_priority``: real time: the node processes' threads under SCHED_FIFO at this
  priority (1-98; 0, the default: the normal scheduler; needs CAP_SYS_NICE or an rtprio
  limit, else the nodes exit 2 saying so).

The run's values go to the nodes in a second, node-specific parameter file written by
:class:`flv_ros.ros.bringup.Graph` (a plain ``parameters=[{...}]`` dict is a wildcard
entry and loses against the file's ``plant:`` section: ``duration_s`` was ignored so).
When the plant (or the composed process) exits, the launch shuts down by itself
(a separate recorder closes its bag on the shutdown's SIGINT; the in-process one has
closed it before the process exits).
"""

import os
import time

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from flv_ros.wire.nodes import LOOP_NODES as NODES  # the node registry
from launch import LaunchDescription

TIMINGS = ("lockstep", "real-time")
PARAMS_FILE = os.path.join("config", "flv_ros.yaml")
TRUE = ("true", "1", "yes", "on")


def _nodes(context, *_args, **_kwargs):
    from flv_ros.bags.launch_hook import recorder_params
    from flv_ros.bags.preflight import check_output_path
    from flv_ros.ros.bringup import Graph

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    timing = arg("timing")
    if timing not in TIMINGS:
        raise RuntimeError(f"timing: expected one of {', '.join(TIMINGS)}, got {timing!r}")
    try:
        duration = float(arg("duration_s"))
    except ValueError as exc:
        raise RuntimeError(f"duration_s: expected a number, got {arg('duration_s')!r}") from exc
    try:
        rt_priority = int(arg("rt_priority"))
    except ValueError as exc:
        raise RuntimeError(f"rt_priority: expected an integer, got {arg('rt_priority')!r}") from exc
    mode, params_file = arg("vibration_control"), arg("params_file")
    compose, record = arg("compose").lower() in TRUE, arg("record").lower() in TRUE
    rec = None
    if record:
        bag = arg("bag") or f"flv_bag_{time.strftime('%Y%m%d-%H%M%S')}"
        bag = str(check_output_path(bag, source="bag"))
        rec = recorder_params(bag_dir=bag, timing=timing, vibration_control=mode,
                              duration_s=duration, params_file=params_file)
    # composed: the recorder is a node of the graph process (its recorder: section)
    graph = Graph(timing=timing, duration_s=duration, vibration_control=mode,
                  params_file=params_file, compose=compose,
                  overrides={"*": {"rt_priority": rt_priority}} if rt_priority else None,
                  wait_for_extra=["recorder"] if record else [],
                  recorder=rec if compose else None)
    files = [str(graph.params_file), str(graph._override_file())]
    actions = []
    if compose:  # no name=: a node-name remap would rename all four nodes
        main = Node(package="flv_ros", executable="graph", output="screen", parameters=files,
                    arguments=graph.node_args.get("graph", []))
        actions.append(main)
    else:
        for name in NODES:  # the plant waits for the others before tick 0
            actions.append(Node(package="flv_ros", executable=name, name=name,
                                output="screen", parameters=files))
        main = actions[NODES.index("plant")]
    if record and not compose:
        actions.insert(0, Node(package="flv_ros", executable="recorder", name="recorder",
                               output="screen", parameters=[rec]))
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=main,
        on_exit=[EmitEvent(event=Shutdown(reason="the plant finished its run"))])))
    return actions


def generate_launch_description():
    share = get_package_share_directory("flv_ros")
    args = [
        DeclareLaunchArgument("timing", default_value="real-time",
                              description="real-time | lockstep", choices=list(TIMINGS)),
        DeclareLaunchArgument("vibration_control", default_value="none",
                              description="controller's vibration-control mode"),
        DeclareLaunchArgument("duration_s", default_value="0.0",
                              description="simulated run length, s (0: the scenario's)"),
        DeclareLaunchArgument("params_file", default_value=os.path.join(share, PARAMS_FILE),
                              description="ROS 2 parameter file of the nodes"),
        DeclareLaunchArgument("record", default_value="false",
                              description="true: record every contract topic to a bag"),
        DeclareLaunchArgument("bag", default_value="",
                              description="bag folder to create with record:=true"),
        DeclareLaunchArgument("compose", default_value="false",
                              description="true: the four nodes in one process (graph)"),
        DeclareLaunchArgument("rt_priority", default_value="0",
                              description="real time: SCHED_FIFO priority of the node "
                                          "processes (0: normal scheduler)"),
    ]
    return LaunchDescription([*args, OpaqueFunction(function=_nodes)])
