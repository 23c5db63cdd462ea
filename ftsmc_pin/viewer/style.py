"""Colors, opacities and sizes shared by the viewer's scene, bodies and pages."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    pass


#: Opacity of the ghost that shows the desired motion.
GHOST_OPACITY = 0.3
#: Color of the desired end-effector path (RGB in [0, 1]).
DESIRED_TRACE_RGB = (0.85, 0.85, 0.85)
#: Actor colors (RGB in [0, 1]), in controller order (matplotlib's tab10).
ACTOR_COLORS = (
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)
#: Vertical field of view of meshcat's default camera [deg].
_CAMERA_FOV_DEG = 75.0
#: Width / height of the window the camera framing assumes (wider windows only add margin).
CAMERA_ASPECT = 4.0 / 3.0
#: Height of an actor's label, as a fraction of the view's height.
LABEL_HEIGHT_FRACTION = 0.045
#: Seconds to wait for a meshcat server to start or to answer.
DEFAULT_TIMEOUT = 5.0
_ROOT = "ftsmc"


def actor_color(k: int) -> tuple[float, float, float]:
    """RGB [0, 1] of actor k (the plate, label, ghost and actual trace of controller k)."""
    return ACTOR_COLORS[k % len(ACTOR_COLORS)]
