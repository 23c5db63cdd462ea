"""Tests of ftsmc_pin.plots: every figure writes a PNG and draws exactly the Result's data."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from ftsmc_pin import plots
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.plots.style import BOUND_IN_VIEW
from ftsmc_pin.plots.torque import LIMIT_LABEL
from ftsmc_pin.result import Result

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_result(
    controller: str = "ftsmc",
    *,
    observer: bool = True,
    n: int = 2000,
    dt: float = 0.005,
    e0: tuple[float, float] = (0.5, -0.2),
    rate: float = 1.5,
    status: str = "completed",
    meta: dict | None = None,
) -> Result:
    """A synthetic two-joint run built from analytic signals.

    Reference y_des = sin(πt/2) (Example 1), error Ξ1 = e0·exp(−rate·t), true disturbance
    D_a = sin(t), and an estimate D̂a = D_a + exp(−3t) when ``observer``.
    """
    t = dt * np.arange(n)
    tt = t[:, None]
    w = np.pi / 2
    q_des = np.sin(w * tt) * np.array([1.0, 0.5])
    v_des = w * np.cos(w * tt) * np.array([1.0, 0.5])
    a_des = -(w**2) * np.sin(w * tt) * np.array([1.0, 0.5])
    err = np.array(e0) * np.exp(-rate * tt)
    q = q_des + err
    v = v_des - rate * err
    tau = np.hstack([np.cos(3 * tt), 2.0 * np.sin(tt)])
    d_true = np.hstack([np.sin(tt), 0.5 * np.cos(tt)])
    nan = np.full((n, 2), np.nan)
    d_hat = d_true + np.exp(-3 * tt) if observer else nan
    return Result(
        t=t,
        q=q,
        v=v,
        q_des=q_des,
        v_des=v_des,
        a_des=a_des,
        tau=tau,
        tau_cmd=tau.copy(),
        tau_d=np.zeros((n, 2)),
        a=a_des + rate**2 * err,
        s=nan.copy(),
        d_hat=d_hat,
        d_true=d_true,
        obs_error=nan.copy(),
        controller=controller,
        scenario="synthetic",
        joint_names=("shoulder", "elbow"),
        dt=dt,
        status=status,
        meta=meta or {},
    )


def make_diverged(controller: str = "li_cai") -> Result:
    """A run stopped early: 700 samples, the error blowing up to inf and then NaN."""
    r = make_result(controller, observer=False, n=700)
    r.q[600:, 0] = r.q_des[600:, 0] + np.geomspace(1.0, 1e12, 100)
    r.q[690:, 0] = np.inf
    r.q[695:, :] = np.nan
    r.tau[600:, :] = 1e9
    r.status = "diverged"
    r.message = "state not finite at t = 3.475 s"
    return r


def png_size(path: Path) -> tuple[int, int]:
    """Width and height of a PNG file [px], read from its IHDR chunk."""
    data = path.read_bytes()
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def assert_png(path: Path) -> None:
    """``path`` is a non-empty, well-formed PNG file of a plausible size."""
    assert path.is_file(), path
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    width, height = png_size(path)
    # At dpi 120 a 9-inch-wide figure is 1080 px; anything under 300 px would be unreadable.
    assert width >= 300 and height >= 300, (path, width, height)
    # A figure with axes, text and curves compresses to well over 10 kB; a blank one does not.
    assert len(data) > 10_000, (path, len(data))


def line_by_label(ax, label: str):
    """The unique Line2D of ``ax`` carrying ``label``."""
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, [ln.get_label() for ln in ax.get_lines()]
    return lines[0]


def span_x(patch) -> list[float]:
    """[start, end] of an axvspan patch in data x [s] (a Rectangle in matplotlib >= 3.9)."""
    if hasattr(patch, "get_width"):
        return [patch.get_x(), patch.get_x() + patch.get_width()]
    x = np.asarray(patch.get_xy())[:, 0]
    return [x.min(), x.max()]


@pytest.fixture(scope="module")
def results() -> list[Result]:
    """An FTSMC run with an observer and a baseline without one."""
    return [
        make_result("ftsmc"),
        make_result("boukattaya", observer=False, e0=(0.3, 0.4), rate=0.8),
    ]


def test_tracking_figure_draws_the_result_data(results):
    """Each joint's axes hold the reference and every controller's q, sample for sample."""
    fig = plots.tracking_figure(results, "position")
    axes = fig.axes
    assert len(axes) == 2
    for j, ax in enumerate(axes):
        assert ax.get_title(loc="left") == results[0].joint_names[j]
        assert "[rad]" in ax.get_ylabel()
        ref = line_by_label(ax, "reference")
        np.testing.assert_array_equal(ref.get_xdata(), results[0].t)
        np.testing.assert_array_equal(ref.get_ydata(), results[0].q_des[:, j])
        for r in results:
            line = line_by_label(ax, plots.DEFAULT_LABELS[r.controller])
            np.testing.assert_array_equal(line.get_ydata(), r.q[:, j])


def test_velocity_tracking_figure_draws_v_and_v_des(results):
    """The velocity variant draws v against v_des with a [rad/s] axis label."""
    fig = plots.tracking_figure(results, "velocity")
    ax = fig.axes[1]
    assert "[rad/s]" in ax.get_ylabel()
    np.testing.assert_array_equal(
        line_by_label(ax, "reference").get_ydata(), results[0].v_des[:, 1]
    )
    ftsmc = line_by_label(ax, plots.DEFAULT_LABELS["ftsmc"])
    np.testing.assert_array_equal(ftsmc.get_ydata(), results[0].v[:, 1])


def test_error_figure_linear_and_log_panels_match_xi1(results):
    """Left panels draw Ξ1 = q − q_des, right panels |Ξ1| on a log axis with the band line."""
    fig = plots.error_figure(results, "position", band=1e-3, markers={"T_Obs": 4.92})
    lin, log = fig.axes[0], fig.axes[1]
    assert log.get_yscale() == "log" and lin.get_yscale() == "linear"
    label = plots.DEFAULT_LABELS["boukattaya"]
    np.testing.assert_allclose(line_by_label(lin, label).get_ydata(), results[1].error[:, 0])
    np.testing.assert_allclose(
        line_by_label(log, label).get_ydata(), np.abs(results[1].error[:, 0])
    )
    band = line_by_label(log, "band 0.001 rad")
    np.testing.assert_array_equal(band.get_ydata(), [1e-3, 1e-3])
    marker = line_by_label(lin, "T_Obs = 4.92 s")
    np.testing.assert_array_equal(marker.get_xdata(), [4.92, 4.92])


def test_velocity_error_figure_matches_xi2(results):
    """The velocity error panels draw Ξ2 = v − v_des."""
    fig = plots.error_figure(results, "velocity", band=None)
    ax = fig.axes[2]  # joint 2, linear panel
    line = line_by_label(ax, plots.DEFAULT_LABELS["ftsmc"])
    np.testing.assert_allclose(line.get_ydata(), results[0].error_rate[:, 1])


def test_disturbance_figure_draws_d_true_d_hat_a_zoom_and_both_errors(results):
    """Top row D_a (drawn over D̂a, so visible) and D̂a; middle row the last 30 samples;
    bottom row the same-instant and the one-period-lagged errors on a log axis, per joint."""
    r = results[0]
    fig = plots.disturbance_figure(r)
    axes = np.array(fig.axes).reshape(3, 2)
    for j in range(2):
        top, mid, bottom = axes[:, j]
        true = line_by_label(top, r"$D_a$ (true)")
        est = line_by_label(top, r"$\hat{D}_a$")
        np.testing.assert_array_equal(true.get_ydata(), r.d_true[:, j])
        np.testing.assert_array_equal(est.get_ydata(), r.d_hat[:, j])
        assert true.get_zorder() >= est.get_zorder() and true.get_linewidth() < est.get_linewidth()
        zoom_true, zoom_hat = mid.get_lines()
        np.testing.assert_array_equal(zoom_true.get_xdata(), r.t[-30:])
        np.testing.assert_array_equal(zoom_hat.get_ydata(), r.d_hat[-30:, j])
        assert bottom.get_yscale() == "log"
        same = line_by_label(bottom, r"$|\hat{D}_a[k] - D_a[k]|$ (same instant)").get_ydata()
        # D̂a − D_a = exp(−3t) by construction; rounding of d_true + exp(−3t) − d_true.
        np.testing.assert_allclose(same, np.exp(-3 * r.t), rtol=0, atol=1e-15)
        lag = line_by_label(bottom, r"$|\hat{D}_a[k] - D_a[k-1]|$ (one period lag)").get_ydata()
        assert np.isnan(lag[0])
        np.testing.assert_allclose(lag[1:], np.abs(r.d_hat[1:, j] - r.d_true[:-1, j]), rtol=1e-15)


def test_disturbance_figure_rejects_a_result_without_observer(results):
    """Asking for the disturbance figure of an observer-less run is a PlotError."""
    with pytest.raises(plots.PlotError, match="no observer"):
        plots.disturbance_figure(results[1])


def test_plot_disturbance_skips_controllers_without_observer(results, tmp_path):
    """Only the controller whose d_hat is not all NaN gets a disturbance figure."""
    paths = plots.plot_disturbance(results, tmp_path)
    assert [p.name for p in paths] == ["disturbance_ftsmc.png"]
    assert_png(paths[0])
    assert plots.plot_disturbance([results[1]], tmp_path / "none") == []


def test_torque_figure_shows_commanded_only_under_saturation():
    """τ_cmd is drawn only where it differs from the applied τ (saturation)."""
    r = make_result()
    fig = plots.torque_figure(r)
    assert [ln.get_label() for ln in fig.axes[0].get_lines()] == ["applied"]
    np.testing.assert_array_equal(fig.axes[1].get_lines()[0].get_ydata(), r.tau[:, 1])
    r.tau_cmd[:, 0] = 3.0 * r.tau[:, 0]
    r.tau[:, 0] = np.clip(r.tau_cmd[:, 0], -1.0, 1.0)
    fig = plots.torque_figure(r)
    commanded = line_by_label(fig.axes[0], "commanded").get_ydata()
    differs = r.tau_cmd[:, 0] != r.tau[:, 0]
    near = differs | np.roll(differs, 1) | np.roll(differs, -1)
    np.testing.assert_array_equal(commanded[near], r.tau_cmd[near, 0])
    assert np.isnan(commanded[~near]).all() and (~near).any()  # hidden where equal
    assert "N·m" in fig.axes[0].get_ylabel()


def test_overlay_figure_holds_every_controller(results):
    """The comparison has |Ξ1| (log) and τ of every controller for every joint."""
    fig = plots.overlay_figure(results)
    axes = np.array(fig.axes).reshape(2, 2)
    for r in results:
        label = plots.DEFAULT_LABELS[r.controller]
        for j in range(2):
            err = line_by_label(axes[j, 0], label).get_ydata()
            np.testing.assert_allclose(err, np.abs(r.error[:, j]))
            np.testing.assert_array_equal(line_by_label(axes[j, 1], label).get_ydata(), r.tau[:, j])


def test_each_plot_function_writes_non_empty_pngs(results, tmp_path):
    """Every plot_* function writes the files it returns, each a real PNG."""
    ivs = {f"IV{i}": make_result("ftsmc", e0=(e, -e)) for i, e in enumerate((1.0, 3.0, 5.0), 1)}
    records = [
        {"controller": "ftsmc", "initial_error": x, "settling_time_s": 2.0 + 0.1 * k}
        for k, x in enumerate(np.geomspace(0.01, 10.0, 5))
    ]
    written = {
        "tracking": plots.plot_tracking(results, tmp_path),
        "errors": plots.plot_errors(results, tmp_path, markers={"T_Obs": 4.92}),
        "torques": plots.plot_torques(results, tmp_path),
        "overlay": plots.plot_overlay(results, tmp_path),
        "ic": plots.plot_initial_conditions(ivs, tmp_path),
        "sweep": plots.plot_sweep(records, tmp_path, bound=3.3),
    }
    counts = {key: len(paths) for key, paths in written.items()}
    assert counts == {"tracking": 2, "errors": 2, "torques": 2, "overlay": 1, "ic": 2, "sweep": 1}
    for paths in written.values():
        for p in paths:
            assert_png(p)
    width, _ = png_size(written["tracking"][0])
    assert width == round(plots.ARM_STYLE.width * plots.ARM_STYLE.dpi)


def test_plot_all_returns_every_file_it_wrote(results, tmp_path):
    """plot_all returns exactly the PNG files present in the output folder."""
    paths = plots.plot_all(results, tmp_path / "arm", kind="arm", markers={"T_Obs": 4.92})
    on_disk = sorted((tmp_path / "arm").glob("*.png"))
    assert sorted(paths) == on_disk
    assert {p.name for p in paths} == {
        "tracking_position.png",
        "tracking_velocity.png",
        "error_position.png",
        "error_velocity.png",
        "disturbance_ftsmc.png",
        "torque_ftsmc.png",
        "torque_boukattaya.png",
        "comparison.png",
        "comparison_torque.png",
    }
    for p in paths:
        assert_png(p)


def test_plot_all_pendulum_labels_the_input_as_a_force(tmp_path):
    """kind='pendulum' labels the input u [N] and adds the IV and sweep figures when given."""
    r = make_result("ftsmc")
    ivs = {"IV1": r, "IV2": make_result("ftsmc", e0=(2.0, 1.0))}
    sweep = [{"controller": "ftsmc", "initial_error": 1.0, "settling_time_s": 2.0}]
    paths = plots.plot_all([r], tmp_path, kind="pendulum", initial_conditions=ivs, sweep=sweep)
    names = {p.name for p in paths}
    assert {"ic_error_position.png", "ic_error_velocity.png", "sweep_settling_time.png"} <= names
    fig = plots.torque_figure(r, style=plots.PENDULUM_STYLE)
    assert fig.axes[0].get_ylabel() == "u [N]"


def test_plot_all_rejects_an_unknown_kind(results, tmp_path):
    """An unknown kind is an InvalidParameter naming the valid ones."""
    with pytest.raises(InvalidParameter, match="'arm'"):
        plots.plot_all(results, tmp_path, kind="hexapod")


def test_partial_diverged_result_still_plots(results, tmp_path):
    """A diverged, shorter run with inf/NaN plots; its label says where it stopped."""
    bad = make_diverged()
    mixed = [results[0], bad]
    paths = plots.plot_all(mixed, tmp_path)
    for p in paths:
        assert_png(p)
    fig = plots.tracking_figure(mixed)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert "Li & Cai (diverged at t = 3.5 s)" in labels
    line = line_by_label(fig.axes[0], "Li & Cai (diverged at t = 3.5 s)")
    assert len(line.get_xdata()) == 700
    # inf is drawn as a gap (NaN), never as an infinite coordinate.
    assert not np.isinf(line.get_ydata()).any()
    # The blown-up run does not decide the scale: the axis fits the completed run.
    lo, hi = fig.axes[0].get_ylim()
    ref = np.concatenate([results[0].q[:, 0], results[0].q_des[:, 0]])
    assert hi < 2.0 * np.abs(ref).max()


def test_mark_events_merges_consecutive_samples_into_spans():
    """Consecutive sample times become one shaded span; an isolated time becomes a line."""
    fig = Figure()
    ax = fig.add_subplot()
    dt = 0.001
    times = np.concatenate([1.0 + dt * np.arange(50), [3.0], 4.0 + dt * np.arange(10)])
    artists = plots.mark_events(ax, times, "|h(x)| < b")
    assert len(artists) == 3
    # First span: [1.0, 1.049] s; rounding of 1.0 + 49·dt.
    np.testing.assert_allclose(span_x(artists[0]), [1.0, 1.049], atol=1e-12)
    assert [a.get_label() for a in artists] == ["|h(x)| < b", "_nolegend_", "_nolegend_"]
    assert plots.mark_events(ax, [], "none") == []


def test_assumption1_violations_from_meta_are_shaded(tmp_path):
    """Times in meta['assumption1_violation_times'] appear as a shaded span on tracking axes."""
    times = list(1.0 + 0.005 * np.arange(40))
    r = make_result("ftsmc", meta={plots.ASSUMPTION1_KEY: times})
    fig = plots.tracking_figure([r])
    spans = [p for p in fig.axes[0].patches if p.get_label().startswith("|h(x)| < b")]
    assert len(spans) == 1
    np.testing.assert_allclose(span_x(spans[0]), [times[0], times[-1]], atol=1e-12)
    err = plots.error_figure([r])
    assert any(p.get_label().startswith("|h(x)| < b") for p in err.axes[1].patches)


def test_sweep_figure_puts_non_converged_runs_at_the_top():
    """Settled runs are plotted at their time, unsettled ones as crosses at the axes top."""
    records = [
        {"controller": "ftsmc", "initial_error": 10.0, "settling_time_s": None},
        {"controller": "ftsmc", "initial_error": 0.1, "settling_time_s": 2.5},
        {"controller": "ftsmc", "initial_error": 1.0, "settling_time_s": 2.8},
        {"controller": "li_cai", "initial_error": 1.0, "settling_time_s": float("nan")},
    ]
    fig = plots.sweep_figure(records, bound=3.3)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    ftsmc = line_by_label(ax, plots.DEFAULT_LABELS["ftsmc"])
    np.testing.assert_array_equal(ftsmc.get_xdata(), [0.1, 1.0])  # sorted by x, settled only
    np.testing.assert_array_equal(ftsmc.get_ydata(), [2.5, 2.8])
    # no "settled" entry for a controller with no settled run (no legend line without dots)
    assert plots.DEFAULT_LABELS["li_cai"] not in [ln.get_label() for ln in ax.get_lines()]
    crosses = line_by_label(ax, "Li & Cai: did not settle")
    np.testing.assert_array_equal(crosses.get_xdata(), [1.0])
    # Axes fraction, staggered 0.025 below the first controller's row of crosses.
    np.testing.assert_allclose(crosses.get_ydata(), [0.945], rtol=0, atol=1e-15)
    bound = line_by_label(ax, "bound T' = 3.3 s")
    np.testing.assert_array_equal(bound.get_ydata(), [3.3, 3.3])
    assert ax.get_ylim()[1] > 3.3


def test_sweep_figure_draws_unsettled_runs_at_the_duration_and_late_ones_apart():
    """Given the runs' duration, unsettled runs are crosses at that time (not above a bound
    far beyond the run), and runs in the band only at the end are open circles at their
    entry time, each with its own legend entry."""
    records = [
        {"controller": "ftsmc", "initial_error": 1.0, "settling_time_s": None},
        {
            "controller": "ftsmc",
            "initial_error": 2.0,
            "settling_time_s": None,
            "settling_inconclusive_s": 3.83,
        },
    ]
    fig = plots.sweep_figure(records, bound=21.3, duration=4.0)
    ax = fig.axes[0]
    label = plots.DEFAULT_LABELS["ftsmc"]
    crosses = line_by_label(ax, f"{label}: did not settle within 4 s")
    np.testing.assert_array_equal(crosses.get_xdata(), [1.0])
    np.testing.assert_array_equal(crosses.get_ydata(), [4.0])  # data coordinates [s]
    late = line_by_label(ax, f"{label}: inconclusive")
    np.testing.assert_array_equal(late.get_ydata(), [3.83])
    assert label not in [ln.get_label() for ln in ax.get_lines()]  # nothing settled
    with pytest.raises(InvalidParameter):
        plots.sweep_figure(records, duration=0.0)


def test_sweep_accepts_objects_and_rejects_bad_records():
    """Records may be objects with attributes; a missing key or a non-positive x is an error."""

    class Rec:
        def __init__(self, x: float) -> None:
            self.controller, self.initial_error, self.settling_time_s = "ftsmc", x, 1.0

    plots.sweep_figure([Rec(0.5), Rec(5.0)])
    with pytest.raises(plots.PlotError, match="settling_time_s"):
        plots.sweep_figure([{"controller": "ftsmc", "initial_error": 1.0}])
    with pytest.raises(plots.PlotError, match="> 0"):
        plots.sweep_figure([Rec(0.0)])


def test_results_of_different_robots_cannot_share_axes():
    """Mixing joint counts, or passing nothing, is a PlotError that says why."""
    one_joint = make_result()
    one_joint = Result(
        **{name: getattr(one_joint, name)[:, :1] for name in ("q", "v", "q_des", "v_des")},
        **{
            name: getattr(one_joint, name)[:, :1]
            for name in ("a_des", "tau", "tau_cmd", "tau_d", "a", "s", "d_hat", "d_true")
        },
        obs_error=one_joint.obs_error[:, :1],
        t=one_joint.t,
        controller="pendulum_ftsmc",
    )
    with pytest.raises(plots.PlotError, match="different joint counts"):
        plots.tracking_figure([make_result(), one_joint])
    with pytest.raises(plots.PlotError, match="at least one"):
        plots.tracking_figure([])


def test_custom_labels_and_missing_joint_names():
    """plot labels come from the style's mapping; joints without names get 'joint i'."""
    r = make_result("my_ctrl")
    r.joint_names = ()
    style = plots.PlotStyle(labels={"my_ctrl": "My controller"})
    fig = plots.tracking_figure([r], style=style)
    assert fig.axes[1].get_title(loc="left") == "joint 2"
    line_by_label(fig.axes[0], "My controller")


def test_plot_style_validates_dpi():
    """A dpi outside [20, 1200] is rejected with the valid range in the message."""
    with pytest.raises(InvalidParameter, match="1200"):
        plots.PlotStyle(dpi=5)


def test_run_that_diverged_at_its_first_step_plots_without_warnings(tmp_path):
    """A zero-sample diverged run (alone, beside another run, or as an IV) plots cleanly."""
    empty = make_result("li_cai", observer=False, n=0)
    empty.status = "diverged"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a singular axis range would warn
        paths = plots.plot_all([make_result(), empty], tmp_path / "pair")
        paths += plots.plot_all([empty], tmp_path / "alone", initial_conditions={"IV1": empty})
    # pair: 2 tracking, 2 error, 1 disturbance, 2 torque, 2 comparison; alone: no disturbance,
    # 1 torque, 2 comparison, plus 2 initial-condition figures.
    assert len(paths) == 9 + 7 + 2
    for p in paths:
        assert p.is_file() and p.read_bytes()[:8] == PNG_SIGNATURE


def make_spiky(controller: str = "ftsmc", spike: float = 500.0) -> Result:
    """A run whose torque chatters with period two around cos(3t) plus one spike at t = 1 s."""
    r = make_result(controller)
    r.tau[:, 0] = np.cos(3 * r.t) + 0.2 * (-1.0) ** np.arange(r.n_samples)
    r.tau[200, 0] = spike
    r.tau_cmd[:] = r.tau
    return r


def test_torque_figure_zooms_on_the_last_samples_and_shows_the_period_two_chatter():
    """The zoom panel holds the last 40 samples, every one marked; the alternation is there."""
    r = make_spiky()
    fig = plots.torque_figure(r)
    main, zoom = fig.axes[0], fig.axes[2]
    np.testing.assert_array_equal(main.get_lines()[0].get_ydata(), r.tau[:, 0])
    (line,) = zoom.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), r.t[-40:])
    assert line.get_marker() == "o"
    steps = np.diff(line.get_ydata())
    assert np.all(steps[:-1] * steps[1:] < 0)  # period two: every step reverses the last
    assert "zoom: last" in zoom.get_title(loc="left")


def test_torque_limits_are_drawn_on_the_torque_figures():
    """meta['torque_limit'] gives ±limit lines on the torque, overlay and panel figures, all
    with one legend label; each panel's title gives its joint's value."""
    r = make_result(meta={"torque_limit": [1.5, 3.0]})
    for fig, ax_index in (
        (plots.torque_figure(r), 0),
        (plots.overlay_figure([r]), 1),
        (plots.torque_panels_figure([r]), 0),
    ):
        ax = fig.axes[ax_index]
        ys = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if "limit" in ln.get_label())
        assert ys == [-1.5, 1.5], fig
        assert LIMIT_LABEL in [ln.get_label() for ln in ax.get_lines()]
        assert "limit ±1.5 N·m" in ax.get_title(loc="left")
    assert not any(
        "limit" in ln.get_label() for ln in plots.torque_figure(make_result()).axes[0].get_lines()
    )


def test_a_far_off_torque_limit_is_written_not_drawn():
    """A limit far beyond the torques (more than BOUND_IN_VIEW times the largest) would
    squeeze them into a thin band: no line, the title says it is off scale, and the axis
    stays within the data's range."""
    r = make_result(meta={"torque_limit": [1e4, 1e4]})
    peak = float(np.max(np.abs(r.tau[:, 0])))
    assert 1e4 > BOUND_IN_VIEW * peak
    for fig, ax_index in ((plots.torque_figure(r), 0), (plots.torque_panels_figure([r]), 0)):
        ax = fig.axes[ax_index]
        assert not any("limit" in ln.get_label() for ln in ax.get_lines())
        assert "limit ±10000 N·m, off scale" in ax.get_title(loc="left")
        lo, hi = ax.get_ylim()
        assert hi < 2 * peak and lo > -2 * peak


def test_one_controller_s_spikes_do_not_flatten_the_others():
    """A spike 100 times the others' torques is cut off the comparison's torque axes, marked
    at the edge and written out; the readable range still holds every controller's steady
    torque. Without spikes the range is matplotlib's."""
    spiky, other = make_spiky("ftsmc", spike=-500.0), make_result("boukattaya", e0=(0.3, 0.4))
    fig = plots.overlay_figure([spiky, other])
    tau_ax = fig.axes[1]
    lo, hi = tau_ax.get_ylim()
    assert -5 < lo < -1.2 and 1.2 < hi < 10  # |cos 3t| + 0.2 and cos 3t fit; -500 does not
    (note,) = tau_ax.texts
    assert "ftsmc: peak -500 N·m at t = 1 s" in note.get_text()
    markers = [ln for ln in tau_ax.get_lines() if ln.get_label() == "_peak"]
    assert len(markers) == 1 and markers[0].get_xdata()[0] == pytest.approx(1.0)
    calm = plots.overlay_figure([make_result("ftsmc"), other])
    assert len(calm.axes[1].texts) == 0 and calm.axes[1].get_autoscaley_on()


def test_torque_panels_give_each_controller_its_own_scale(results):
    """One row per controller, one column per joint, each panel with its own range."""
    runs = [make_spiky("ftsmc", spike=-500.0), results[1]]
    fig = plots.torque_panels_figure(runs)
    axes = np.array(fig.axes).reshape(2, 2)
    for i, r in enumerate(runs):
        for j in range(2):
            label = plots.DEFAULT_LABELS[r.controller]
            np.testing.assert_array_equal(line_by_label(axes[i, j], label).get_ydata(), r.tau[:, j])
    assert axes[0, 0].get_ylim()[0] > -5 and "peak -500" in axes[0, 0].texts[0].get_text()
    assert len(axes[1, 0].texts) == 0


def test_sweep_figure_x_label_names_the_mixed_norm():
    """The sweep's x axis says it is the norm of (Ξ1(0) [rad], Ξ2(0) [rad/s])."""
    fig = plots.sweep_figure([{"controller": "ftsmc", "initial_error": 1.0, "settling_time_s": 1}])
    label = fig.axes[0].get_xlabel()
    assert "Ξ1 in rad" in label and "Ξ2 in rad/s" in label and label != "initial error [rad]"


def test_a_far_off_sweep_bound_is_written_not_drawn():
    """The bound T' = 21.3 s above settling times of about 1-2 s would squeeze the points into
    the bottom tenth: no line, a note above the points says where it is, and the y-axis ends
    within the points' range (plus the room kept for the crosses). A bound within
    BOUND_IN_VIEW times the highest point is drawn."""
    records = [
        {"controller": "ftsmc", "initial_error": e, "settling_time_s": 1.0 + 0.2 * i}
        for i, e in enumerate((0.01, 0.1, 1.0, 10.0))
    ]
    fig = plots.sweep_figure(records, bound=21.3)
    ax = fig.axes[0]
    assert not any("bound" in ln.get_label() for ln in ax.get_lines())
    (note,) = ax.texts
    assert "bound T' = 21.3 s" in note.get_text() and "off scale" in note.get_text()
    assert ax.get_ylim()[1] < 1.6 / 0.85 + 1e-9
    near = plots.sweep_figure(records, bound=2.0).axes[0]
    assert any(ln.get_label() == "bound T' = 2 s" for ln in near.get_lines())
    assert near.get_ylim()[1] == pytest.approx(2.0 / 0.85) and not near.texts
