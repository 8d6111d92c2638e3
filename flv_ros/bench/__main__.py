"""Dispatch ``python -m flv_ros.bench [NAME ...] [-- ARGS]`` to the benchmark modules."""

from __future__ import annotations

import importlib
import importlib.util
import sys

from flv_ros.bench import BENCHMARKS


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    names = argv or [b for b in BENCHMARKS if importlib.util.find_spec(f"flv_ros.bench.{b}")]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        print(f"bench: error: unknown benchmark {unknown[0]!r}; choose from "
              f"{', '.join(BENCHMARKS)}", file=sys.stderr)
        return 2
    status = 0
    for name in names:
        if importlib.util.find_spec(f"flv_ros.bench.{name}") is None:
            print(f"bench: {name}: not available in this version", file=sys.stderr)
            status = status or 1
            continue
        print(f"=== bench {name} ===", flush=True)
        status = importlib.import_module(f"flv_ros.bench.{name}").main(extra) or status
    return status


if __name__ == "__main__":
    sys.exit(main())
