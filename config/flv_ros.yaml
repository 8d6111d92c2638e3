# Default parameters of the flv_ros nodes (ROS 2 parameter file layout).
#   ros2 run flv_ros plant --ros-args --params-file config/flv_ros.yaml
#   flv-ros node plant --ros-args --params-file config/flv_ros.yaml
#   flv-ros launch --params config/flv_ros.yaml
# Every value here equals the node's built-in default; ranges and meanings are in the
# parameter descriptors (`ros2 param describe /plant rate_hz`) and docs/topics.md.
/**:
  ros__parameters:
    rate_hz: 500.0          # graph rate, Hz [10, 5000]
    timing: real-time       # real-time | lockstep
    vehicle_file: ""        # empty: the packaged default vehicle
    scenario_file: ""       # empty: the packaged default scenario
    qos_depth: 1000         # queue depth of the loop topics [10, 100000]
    executor: events        # events | single
    intra_process: true     # composed graph: loop messages handed over in the process
    rt_priority: 0          # real time: SCHED_FIFO priority of the process [0, 98]; 0: off
plant:
  ros__parameters:
    duration_s: 0.0         # simulated run length, s; 0: the scenario's
    start_timeout_s: 60.0   # longest wait for the graph before tick 0, s
    settle_s: 0.2           # wait after all peers are ready, s
    exit_when_done: true
    wait_for: ins,controller
    hold_for_restarts: false  # lockstep: hold at node_restart faults (flv-ros launch sets it)
# ins, estimator: the common parameters only
controller:
  ros__parameters:
    vibration_control: none # none | proposed | notch | adaptive-notch (as registered)
