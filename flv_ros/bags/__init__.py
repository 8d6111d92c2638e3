"""rosbag2 bags of flv_ros runs: writing, reading back, scoring, export and recovery.

Tools layer: imports :mod:`rosbags` and :mod:`flv_ros.wire`, never rclpy nor
:mod:`flv_ros.ros` (the rclpy QoS conversions live in :mod:`flv_ros.ros.bag_qos`, one
recorded graph run in :mod:`flv_ros.ros.record_run`); the numerical core never imports
this package.

Modules
-------
``types``       message definitions and RIHS01 type hashes (rosbags typestore)
``writer``      :class:`~flv_ros.bags.writer.BagWriter`, a threaded, chunk-flushing writer
``preflight``   output-path checks done before a run starts
``runinfo``     what a bag stores about its run (``custom_data`` and the run-info topic)
``contract``    the topic list of ``msg_schemas/topics.yaml``
``reader``      a bag's topics as numpy arrays
``result``      a bag rebuilt into the core's ``SimResult`` (for ``summarize``)
``export``      CSV per topic
``recover``     salvage of an unfinished (killed) mcap bag
``launch_hook`` the recorder command line for ``flv-ros launch --bag`` / ``scripts/run``
"""
