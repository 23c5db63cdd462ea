"""Figures scale with the number of joints: for 2, 7 and 17 joints no two visible text boxes
of any figure overlap, as matplotlib's renderer lays them out."""

from __future__ import annotations

import itertools
from unittest import mock

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from ftsmc_pin import plots
from ftsmc_pin.result import Result

#: Joint names as long as real robots' (tiago_dual, the Panda).
NAMES = {
    2: ("shoulder", "elbow"),
    7: tuple(f"panda_joint{i}" for i in range(1, 8)),
    17: (
        "torso_lift_joint",
        *(f"arm_left_{i}_joint" for i in range(1, 8)),
        *(f"arm_right_{i}_joint" for i in range(1, 8)),
        "head_1_joint",
        "head_2_joint",
    ),
}


def synthetic_run(nv: int, controller: str, observer: bool, seed: int) -> Result:
    """A run of ``nv`` joints: decaying errors, torques with one spike far off scale (so the
    off-scale note is drawn), a torque limit, and an observer estimate when ``observer``."""
    rng = np.random.default_rng(seed)
    dt, n = 2e-3, 1000
    t = dt * np.arange(n)[:, None]
    scale = rng.uniform(0.2, 1.5, nv)
    q_des = 0.3 * np.sin(2 * np.pi * t / 3.0) * scale
    v_des = 0.3 * 2 * np.pi / 3.0 * np.cos(2 * np.pi * t / 3.0) * scale
    err = 0.1 * np.exp(-8.0 * t) * np.cos(3 * t + rng.uniform(0, 3, nv))
    tau = 40.0 * scale * np.sin(t + rng.uniform(0, 3, nv)) + rng.normal(0, 0.5, (n, nv))
    tau[150, :] = 5e3  # a spike: the panels cut it off and write it out
    d_true = np.sin(2 * t) * scale
    nan = np.full((n, nv), np.nan)
    return Result(
        t=t[:, 0], q=q_des + err, v=v_des - 8.0 * err, q_des=q_des, v_des=v_des,
        a_des=np.zeros((n, nv)), tau=tau, tau_cmd=tau.copy(), tau_d=np.zeros((n, nv)),
        a=np.zeros((n, nv)), s=nan.copy(), d_hat=d_true + np.exp(-3 * t) if observer else nan,
        d_true=d_true, obs_error=nan.copy(), controller=controller, scenario="layout",
        joint_names=NAMES[nv], dt=dt, status="completed",
        meta={"torque_limit": [60.0] * nv},
    )  # fmt: skip


def overlapping_texts(fig) -> list[tuple[str, str]]:
    """Pairs of texts drawn on ``fig`` whose boxes intersect (in pixels, shrunk by 0.5 px for
    anti-aliasing: touching boxes are not an overlap). Only the texts the renderer draws count
    (an axis keeps tick labels outside its view limits, not drawn)."""
    drawn: dict[int, Text] = {}
    original = Text.draw

    def recording_draw(self, renderer):
        original(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn[id(self)] = self

    canvas = FigureCanvasAgg(fig)  # the canvas the PNG writers use
    with mock.patch.object(Text, "draw", recording_draw):
        canvas.draw()  # the constrained layout runs at draw time
    renderer = canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(renderer).padded(-0.5)) for t in drawn.values()]
    return [
        (a, b) for (a, box_a), (b, box_b) in itertools.combinations(boxes, 2)
        if box_a.overlaps(box_b)
    ]  # fmt: skip


#: One figure of each layout plot_all writes (the velocity variants, and the torque figure of
#: the second run, share their function's layout); rendering the 17-joint ones dominates the
#: test's time.
FIGURES = {
    "tracking_position": lambda runs: plots.tracking_figure(runs, "position"),
    "error_position": lambda runs: plots.error_figure(runs, "position"),
    "disturbance_ftsmc": lambda runs: plots.disturbance_figure(runs[0]),
    "torque_ftsmc": lambda runs: plots.torque_figure(runs[0]),
    "comparison": lambda runs: plots.overlay_figure(runs),
    "comparison_torque": lambda runs: plots.torque_panels_figure(runs),
}


@pytest.mark.parametrize("nv", sorted(NAMES))
def test_no_text_overlaps_in_any_figure(nv):
    """Every figure layout ``plot_all`` writes for a robot run (two controllers, one with an
    observer) has no overlapping text, for 2, 7 and 17 joints."""
    runs = [synthetic_run(nv, "ftsmc", True, 1), synthetic_run(nv, "computed_torque", False, 2)]
    found = {name: overlapping_texts(make(runs)) for name, make in FIGURES.items()}
    found = {name: pairs for name, pairs in found.items() if pairs}
    assert not found, {name: (len(pairs), pairs[:3]) for name, pairs in found.items()}


def test_the_check_sees_an_overlap():
    """The check itself: two texts drawn at the same place are reported."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    ax = fig.add_subplot()
    ax.text(0.5, 0.5, "first label")
    ax.text(0.52, 0.5, "second label")
    assert ("first label", "second label") in overlapping_texts(fig)


def test_many_joints_get_a_row_each():
    """Beyond MAX_JOINT_COLUMNS joints, the disturbance figure and the torque panels give each
    joint a row (panels as wide as a third and a half of the figure), not a column."""
    runs = [synthetic_run(7, "ftsmc", True, 1), synthetic_run(7, "computed_torque", False, 2)]
    disturbance = plots.disturbance_figure(runs[0])
    panels = plots.torque_panels_figure(runs)
    assert len(disturbance.axes) == 3 * 7 and len(panels.axes) == 2 * 7
    width = disturbance.get_figwidth()
    for fig, columns in ((disturbance, 3), (panels, 2)):
        lefts = {round(ax.get_position().x0, 3) for ax in fig.axes}
        assert len(lefts) == columns, (width, lefts)
