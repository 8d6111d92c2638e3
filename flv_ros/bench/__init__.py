"""Benchmarks (``scripts/bench [NAME ...]``): ratios against baselines of the same run.

Each benchmark is a module ``flv_ros.bench.<name>`` with ``main(argv=None) -> int``.
"""

BENCHMARKS = ("core", "estimator", "montecarlo", "batch", "graph", "recorder", "synthesis",
              "robustness")
