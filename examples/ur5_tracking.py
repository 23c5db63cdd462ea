"""FTSMC + FVECDO tracking on the UR5 (example-robot-data), beyond the paper's arm.

The default robot scenario on the UR5 (also ``ftsmc-pin run --robot ur5``): the six joints
track sums of sinusoids inside the joint limits under a payload and joint friction sized to the
robot that the controller does not know, with the URDF's torque limits. See
robot_tracking.py, which this runs with ``--robot ur5``; the options are the same.

    python examples/ur5_tracking.py                       # 10 s, FTSMC only
    python examples/ur5_tracking.py --duration 4 --controller ftsmc --controller computed_torque
    python examples/ur5_tracking.py --meshcat             # also watch it live
"""

from __future__ import annotations

import runpy
import sys
from collections.abc import Sequence
from pathlib import Path

_robot_tracking = runpy.run_path(str(Path(__file__).with_name("robot_tracking.py")))


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run the tracking scenario on the UR5; returns the files written."""
    args = list(sys.argv[1:] if argv is None else argv)
    return _robot_tracking["main"](["--robot", "ur5", *args])


if __name__ == "__main__":
    main()
