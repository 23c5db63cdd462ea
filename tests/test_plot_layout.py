"""Figures scale with the number of joints: for 2, 7 and 17 joints no two visible text boxes
of any figure overlap, as matplotlib's renderer lays them out."""

from __future__ import annotations

import itertools
import re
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
        canvas.draw()  # the figure's layout engine runs at draw time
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


@pytest.mark.parametrize(
    "nv", [pytest.param(nv, marks=pytest.mark.slow) if nv > 10 else nv for nv in sorted(NAMES)]
)  # the 17-joint figures take about 20 s to lay out: slow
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


# ---------------------------------------------------------------------------------------------
# Figures of any robot: one legend entry per kind of line, units by joint type, no offset text
# ---------------------------------------------------------------------------------------------

#: The figures plot_all writes for a robot run, the velocity variants included (they carry
#: other units), drawn with a given style.
STYLED = {
    "tracking_position": lambda runs, style: plots.tracking_figure(runs, "position", style=style),
    "tracking_velocity": lambda runs, style: plots.tracking_figure(runs, "velocity", style=style),
    "error_position": lambda runs, style: plots.error_figure(runs, "position", style=style),
    "error_velocity": lambda runs, style: plots.error_figure(runs, "velocity", style=style),
    "disturbance_ftsmc": lambda runs, style: plots.disturbance_figure(runs[0], style=style),
    "torque_ftsmc": lambda runs, style: plots.torque_figure(runs[0], style=style),
    "comparison": lambda runs, style: plots.overlay_figure(runs, style=style),
    "comparison_torque": lambda runs, style: plots.torque_panels_figure(runs, style=style),
}


def legend_labels(fig) -> list[str]:
    """The entries of the figure's legend(s), in order."""
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def offset_texts(fig) -> list[str]:
    """Every non-empty offset text (``1e-8``, ``+1.549e1``) of every axis, after a draw."""
    FigureCanvasAgg(fig).draw()
    return [
        axis.get_offset_text().get_text()
        for ax in fig.axes
        for axis in (ax.xaxis, ax.yaxis)
        if axis.get_offset_text().get_visible() and axis.get_offset_text().get_text()
    ]


def joint_axes_labels(fig, joint: str) -> list[str]:
    """The y labels of the axes whose title names ``joint`` (the panel shows that joint)."""
    out = []
    for ax in fig.axes:
        title = ax.get_title(loc="left")
        if re.search(rf"(^|\n|, ){re.escape(joint)}(\b|$)", title):
            out.append(ax.get_ylabel())
    return out


def check_robot_figures(runs, style, prismatic: set[str]) -> None:
    """Every figure of ``runs``: legend entries unique (one per kind of line), no offset text,
    and each labelled joint panel in m / m/s / N for the ``prismatic`` joints, rad / rad/s /
    N·m for the others."""
    names = runs[0].joint_names
    problems = []
    for name, make in STYLED.items():
        fig = make(runs, style)
        labels = legend_labels(fig)
        if len(labels) != len(set(labels)):
            problems.append((name, "repeated legend entries", labels))
        if sum("torque limit" in lab for lab in labels) > 1:
            problems.append((name, "several torque-limit entries", labels))
        offsets = offset_texts(fig)
        if offsets:
            problems.append((name, "offset text", offsets))
        for joint in names:
            for label in joint_axes_labels(fig, joint):
                if not label:
                    continue
                units = re.findall(r"\[([^\]]+)\]", label)
                if not units:
                    continue
                unit = units[-1]
                if joint in prismatic:
                    ok = unit in ("m", "m/s", "m/s²", "N")
                else:
                    ok = unit in ("rad", "rad/s", "rad/s²", "N·m")
                if not ok:
                    problems.append((name, joint, label))
    assert not problems, problems[:10]


def test_prismatic_joints_get_m_and_n_in_every_figure():
    """A synthetic 7-joint run whose first joint is prismatic (the style says so): that
    joint's panels read m, m/s, m/s² and N, the others rad and N·m; one legend entry per kind
    of line (one torque limit entry for all joints); no offset text."""
    runs = [synthetic_run(7, "ftsmc", True, 1), synthetic_run(7, "computed_torque", False, 2)]
    style = plots.PlotStyle(prismatic=(True,) + (False,) * 6)
    check_robot_figures(runs, style, {NAMES[7][0]})
    torque = plots.torque_figure(runs[0], style=style)
    assert torque.axes[0].get_ylabel() == r"$\tau$ [N]"
    assert torque.axes[1].get_ylabel() == r"$\tau$ [N·m]"


def test_zoom_panels_and_small_errors_have_no_offset_text():
    """The torque zoom spans a few ms at t ≈ 2 s and the errors are ~1e-8: matplotlib would
    write '+1.998' and '1e-8' apart; every tick label carries its own value instead."""
    run = synthetic_run(2, "ftsmc", True, 1)
    tiny = Result(**{**run.__dict__, "q": run.q_des + 1e-8 * np.sin(run.t)[:, None]})
    for fig in (plots.torque_figure(tiny), plots.error_figure([tiny], "position")):
        assert offset_texts(fig) == []
    zoom = plots.torque_figure(tiny).axes[2]
    FigureCanvasAgg(zoom.figure).draw()
    labels = [t.get_text() for t in zoom.get_xticklabels() if t.get_text()]
    values = [float(lab.replace("\N{MINUS SIGN}", "-")) for lab in labels]
    lo, hi = zoom.get_xlim()  # the last 78 ms of the run: each label is a time in it
    assert len(set(labels)) == len(labels) >= 2 and all(1.8 < v < 2.1 for v in values)
    assert hi - lo < 0.1


@pytest.fixture(scope="module", params=["tiago", "panda"])
def robot_runs(request):
    """Both default controllers on the robot's default scenario, 0.3 s, with the style the
    runner gives its figures."""
    from ftsmc_pin.runner import joint_is_prismatic, plot_style
    from ftsmc_pin.scenario import prepare, run_prepared
    from ftsmc_pin.scenario.robot_default import robot_scenario

    prep = prepare(robot_scenario(request.param, duration=0.3))
    runs = [run_prepared(prep, name) for name in prep.controllers]
    return request.param, runs, plot_style(prep), joint_is_prismatic(prep)


@pytest.mark.slow
def test_tiago_and_panda_figures_follow_the_figure_rules(robot_runs):
    """tiago (prismatic torso_lift_joint, many joints) and the Panda (revolute joints): one
    legend entry per kind of line, units by joint type, no offset text, no overlapping text."""
    robot, runs, style, prismatic = robot_runs
    names = runs[0].joint_names
    flagged = {n for n, p in zip(names, prismatic, strict=True) if p}
    assert flagged == ({"torso_lift_joint"} if robot == "tiago" else set())
    check_robot_figures(runs, style, flagged)
    for name in FIGURES:
        assert not overlapping_texts(STYLED[name](runs, style)), (robot, name)
