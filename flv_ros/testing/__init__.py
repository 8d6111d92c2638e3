"""Test and benchmark helpers (not imported by anything in flv_ros at run time).

``ros_procs``  isolated ROS processes for the recorder/bag/replay tests and benchmarks
``synthetic``  a synthetic publisher (``python -m flv_ros.testing.synthetic``)
``golden``     the golden bags of the regression tests (``scripts/make_golden_bags``)

Only the tests, ``scripts/make_golden_bags`` and the benchmarks (:mod:`flv_ros.bench`)
import this package; ``tests/test_import_direction.py`` holds that.
"""
