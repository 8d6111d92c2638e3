"""Baseline designs of issue 13 (``oracle``, ``classical``, ``robust``).

Each module holds the numerics of one design; :mod:`flv_ros.core.controller` holds one
thin streaming class per mode and :mod:`flv_ros.core.linear_loop` one dispatch branch.
"""
