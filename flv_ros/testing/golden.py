"""The golden bags of the regression tests (``scripts/make_golden_bags``).

``tests/data/golden_<mode>/``: the default scenario, shortened to :data:`DURATION_S`
(settle 5 s + 1 s scored, the size limit of 2 MB allows no more), run by the graph in
lockstep with the recorder (mcap, zstd chunks), one bag per mode of :data:`MODES`.
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

DURATION_S = 6.0
MODES = ("none", "proposed")
DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
MAX_BYTES = 2_000_000


def golden_path(mode: str) -> Path:
    return DATA / f"golden_{mode}"


def make(mode: str) -> Path:
    """(Re)record the golden bag of ``mode``; returns its folder."""
    from flv_ros.ros.record_run import new_domain_id, record_graph_run, ros_env

    bag = golden_path(mode)
    if bag.exists():
        shutil.rmtree(bag)
    DATA.mkdir(parents=True, exist_ok=True)
    logs = DATA.parent / ".golden_logs" / mode
    shutil.rmtree(logs, ignore_errors=True)
    env = ros_env(new_domain_id(), shm=True)
    out = record_graph_run(bag, duration_s=DURATION_S, vibration_control=mode, env=env,
                           log_dir=logs, recorder_extra={"compression": "zstd"})
    shutil.rmtree(logs.parent, ignore_errors=True)
    size = sum(f.stat().st_size for f in bag.iterdir())
    print(f"golden {mode}: {bag} {size / 1e6:.2f} MB, wall {out['wall_s']:.1f} s",
          flush=True)
    if size > MAX_BYTES:
        raise SystemExit(f"golden bag {bag} is {size} bytes > {MAX_BYTES}")
    return bag


def main(argv: Sequence[str] | None = None) -> int:
    from flv_ros.core.controller import VIBRATION_MODES

    modes = list(argv if argv is not None else sys.argv[1:]) or [
        m for m in MODES if m in VIBRATION_MODES]
    for mode in modes:
        if mode not in VIBRATION_MODES:
            print(f"make_golden_bags: unknown mode {mode!r}", file=sys.stderr)
            return 2
        make(mode)
    return 0


if __name__ == "__main__":
    sys.exit(main())
