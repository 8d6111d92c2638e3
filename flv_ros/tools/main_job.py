"""What ``scripts/run`` runs: the default vehicle and scenario, results in runs/<stamp>/.

At this stage the offline closed loop (``flv-ros sim``) with the plain autopilot; the
node-graph issue switches it to the ROS 2 graph in lockstep.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from flv_ros.tools.cli import main as cli_main


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    out = Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    return cli_main(["sim", "--out", str(out), *argv])


if __name__ == "__main__":
    sys.exit(main())
