"""flv_ros: software-in-the-loop bench for vibration control of a flexible launch vehicle.

Layers (imports go one way only):

* :mod:`flv_ros.core`  -- numerical core: numpy/scipy, never rclpy.
* :mod:`flv_ros.ros`   -- ROS 2 adapters, one module per node.
* :mod:`flv_ros.tools` -- command line, bags, reports.
"""

__version__ = "0.1.0"
