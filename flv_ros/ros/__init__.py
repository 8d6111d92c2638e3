"""ROS 2 adapters: one module per node (parameters in, messages in, core, messages out)."""
