"""flv_ros: software-in-the-loop bench for vibration control of a flexible launch vehicle.

Layers (imports go one way only):

* :mod:`flv_ros.core`  -- numerical core: numpy/scipy, never rclpy.
* :mod:`flv_ros.wire`  -- what travels on the topics (names, layouts, digests, CDR codecs,
  the per-tick input join, the node registry): no rclpy.
* :mod:`flv_ros.bags`  -- rosbag2 bags (rosbags): writing, reading, scoring; no rclpy.
* :mod:`flv_ros.ros`   -- ROS 2 adapters, one module per node.
* :mod:`flv_ros.tools` -- command line, bags, reports.
"""

import os as _os

# The loops here are many tiny matrix products: threaded BLAS only oversubscribes the
# cores (four node processes share two cores).  Effective when flv_ros is imported
# before numpy, as every entry point does; an explicit setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
