"""Numerical core of flv_ros: vehicle model, plant, INS, estimator, controllers.

Pure numpy/scipy; this package must never import rclpy (``tests/test_layers.py``).
"""
