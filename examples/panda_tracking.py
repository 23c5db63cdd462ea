"""FTSMC + FVECDO tracking on the Franka Panda (example-robot-data), beyond the paper's arm.

The default robot scenario on the Franka Panda (also ``ftsmc-pin run --robot panda``): the
seven arm joints (fingers locked) track sums of sinusoids inside the joint limits under a
payload and joint friction sized to the robot that the controller does not know, with the
URDF's torque limits. See robot_tracking.py, which this runs with ``--robot panda``; the
options are the same.

    python examples/panda_tracking.py                       # 10 s, FTSMC only
    python examples/panda_tracking.py --duration 4 --controller ftsmc --controller computed_torque
    python examples/panda_tracking.py --meshcat             # also watch it live
"""

from __future__ import annotations

import runpy
import sys
from collections.abc import Sequence
from pathlib import Path

_robot_tracking = runpy.run_path(str(Path(__file__).with_name("robot_tracking.py")))


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run the tracking scenario on the Franka Panda; returns the files written."""
    args = list(sys.argv[1:] if argv is None else argv)
    return _robot_tracking["main"](["--robot", "panda", *args])


if __name__ == "__main__":
    main()
