"""Tests of ftsmc_pin.reference: exact derivatives, paper closed forms, limits, splines, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftsmc_pin.errors import FtsmcError, InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Reference
from ftsmc_pin.reference import (
    ConstantReference,
    CsvTrajectory,
    QuinticWaypoints,
    SineTerm,
    Sinusoids,
    TrajectoryError,
    TrajectoryFileNotFound,
    default_home,
    reference_from_dict,
    signal_from_dict,
    sinusoids_within_limits,
)

# Central-difference step [s]. Truncation error of (f(t+h) − f(t−h))/2h is h²/6·|f'''| ≈ 1.7e-9
# ·|f'''|; rounding adds about ε|f|/h ≈ 2e-12·|f|. Every trajectory below has |f'''| < 200 and
# |f| < 10, so 1e-6 bounds both with a margin of 3.
FD_STEP = 1e-4
FD_TOL = 1e-6

EQ51_TERMS = [
    {"joint": 0, "amplitude": 0.2, "omega": 0.7, "kind": "cos"},
    {"joint": 0, "amplitude": 0.2, "omega": 0.5, "phase": -0.2, "kind": "cos"},
    {"joint": 1, "amplitude": 0.2, "omega": 0.5, "phase": -0.2, "kind": "cos"},
    {"joint": 1, "amplitude": -0.2, "omega": 0.7, "kind": "cos"},
]


def _eq51_closed_form(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 51 and its derivatives, typed independently of the class."""
    c7, s7 = np.cos(0.7 * t), np.sin(0.7 * t)
    c5, s5 = np.cos(0.5 * t - 0.2), np.sin(0.5 * t - 0.2)
    q = np.stack([0.2 * c7 + 0.2 * c5, 0.2 * c5 - 0.2 * c7], axis=-1)
    v = np.stack([-0.14 * s7 - 0.1 * s5, -0.1 * s5 + 0.14 * s7], axis=-1)
    a = np.stack([-0.098 * c7 - 0.05 * c5, -0.05 * c5 + 0.098 * c7], axis=-1)
    return q, v, a


def _csv_of_eq51(tmp_path, step: float = 0.25, duration: float = 20.0) -> CsvTrajectory:
    nodes = np.arange(0.0, duration + 1e-9, step)
    path = Sinusoids.paper_eq51().to_csv(tmp_path / "eq51.csv", nodes, joint_names=["j1", "j2"])
    return CsvTrajectory.from_csv(path)


def _all_references(tmp_path) -> dict[str, object]:
    return {
        "eq51": Sinusoids.paper_eq51(),
        "example1": Sinusoids.paper_example1(),
        "within_limits": sinusoids_within_limits(
            [0.3, 0.0, 1.0], [-1.0, -np.inf, 0.5], [1.0, np.inf, 1.2], amplitude=0.8
        ),
        "quintic": QuinticWaypoints(
            [0.0, 1.0, 2.5, 4.0], [[0, 0], [1.0, -0.5], [0.2, 0.3], [0, 0]]
        ),
        "csv": _csv_of_eq51(tmp_path),
        "constant": ConstantReference([0.1, -0.2]),
    }


def _knots(ref) -> np.ndarray:
    """Times where the jerk of a piecewise trajectory jumps (none for analytic ones)."""
    return np.asarray(getattr(ref, "times", []), dtype=float)


# --------------------------------------------------------------------------------------------
# exact derivatives


@pytest.mark.parametrize(
    "name", ["eq51", "example1", "within_limits", "quintic", "csv", "constant"]
)
def test_derivatives_match_central_differences(name, tmp_path):
    """ẏ and ÿ equal central differences of y and ẏ (away from knots where the jerk jumps)."""
    ref = _all_references(tmp_path)[name]
    rng = np.random.default_rng(0)
    times = rng.uniform(0.05, 4.0, size=200)
    knots = _knots(ref)
    if knots.size:  # across a knot the jerk jumps: the difference quotient errs by O(h·Δjerk)
        times = times[np.min(np.abs(times[:, None] - knots[None, :]), axis=1) > 2 * FD_STEP]
    assert times.size > 100
    for t in times:
        s = ref.sample(t)
        plus, minus = ref.sample(t + FD_STEP), ref.sample(t - FD_STEP)
        np.testing.assert_allclose((plus.q - minus.q) / (2 * FD_STEP), s.v, rtol=0, atol=FD_TOL)
        np.testing.assert_allclose((plus.v - minus.v) / (2 * FD_STEP), s.a, rtol=0, atol=FD_TOL)


@pytest.mark.parametrize(
    "name", ["eq51", "example1", "within_limits", "quintic", "csv", "constant"]
)
def test_sample_many_equals_sample_and_shapes(name, tmp_path):
    """sample_many(t)[i] equals sample(t[i]) (to rounding), shapes (N, nv) and (nv,)."""
    ref = _all_references(tmp_path)[name]
    assert isinstance(ref, Reference)
    times = np.linspace(-1.0, 25.0, 301)  # includes before-start and after-end holds
    q, v, a = ref.sample_many(times)
    assert q.shape == v.shape == a.shape == (times.size, ref.nv)
    for i, t in enumerate(times):
        s = ref.sample(float(t))
        assert s.q.shape == s.v.shape == s.a.shape == (ref.nv,)
        assert s.q.dtype == np.float64
        # Same formulas evaluated as a matrix product vs a loop: rounding only.
        np.testing.assert_allclose(np.stack([s.q, s.v, s.a]), [q[i], v[i], a[i]], atol=1e-13)
    assert isinstance(ref.describe(), str) and ref.describe()


def test_sample_returns_fresh_arrays():
    """Mutating a returned sample does not change the reference."""
    for ref in (ConstantReference([1.0]), QuinticWaypoints([0, 1], [[0.0], [1.0]])):
        s = ref.sample(5.0)
        s.q[:] = 99.0
        assert ref.sample(5.0).q[0] == 1.0


# --------------------------------------------------------------------------------------------
# paper closed forms


def test_eq51_hand_computed_values():
    """Eq. 51 at t = 0 and t = 0.4 s (where 0.5t − 0.2 = 0) matches hand-computed values."""
    ref = Sinusoids.paper_eq51()
    s0 = ref.sample(0.0)
    # y(0) = [0.2 + 0.2cos 0.2, 0.2cos 0.2 − 0.2], ẏ(0) = [0.1 sin 0.2, 0.1 sin 0.2].
    np.testing.assert_allclose(s0.q, [0.396013315568248, -0.003986684431752], atol=1e-14)
    np.testing.assert_allclose(s0.v, [0.019866933079506, 0.019866933079506], atol=1e-14)
    # ÿ(0) = [−0.098 − 0.05 cos 0.2, −0.05 cos 0.2 + 0.098].
    np.testing.assert_allclose(s0.a, [-0.147003328892, 0.048996671108], atol=1e-11)
    s = ref.sample(0.4)
    # y(0.4) = [0.2cos 0.28 + 0.2, 0.2 − 0.2cos 0.28].
    np.testing.assert_allclose(s.q, [0.392211087662154, 0.007788912337846], atol=1e-14)


def test_eq51_matches_closed_form_on_grid():
    """Eq. 51's y, ẏ, ÿ match their closed forms on [0, 60] s to rounding."""
    t = np.linspace(0.0, 60.0, 2001)
    for got, want in zip(Sinusoids.paper_eq51().sample_many(t), _eq51_closed_form(t), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-14)  # |values| < 0.5: rounding ~1e-16


def test_eq50_disturbance_hand_computed_values():
    """τ_d of Eq. 50 at t = 0, 0.5, 1 s matches hand-computed values [N·m]."""
    tau = Sinusoids.paper_eq50_disturbance()
    np.testing.assert_allclose(tau.value(0.0), [2.0, 5.0], atol=1e-14)
    # [6 sin 1 + 2 cos(π/2), 5 cos 1 + sin(π/2)]
    np.testing.assert_allclose(tau.value(0.5), [5.048825908847379, 3.701511529340699], atol=1e-13)
    # [6 sin 2 + 2 cos π, 5 cos 2 + sin π]
    np.testing.assert_allclose(tau.value(1.0), [3.45578456095409, -2.080734182735712], atol=1e-13)
    t = np.linspace(0.0, 30.0, 1001)
    want = np.stack(
        [6 * np.sin(2 * t) + 2 * np.cos(np.pi * t), 5 * np.cos(2 * t) + np.sin(np.pi * t)], -1
    )
    np.testing.assert_allclose(tau.sample_many(t)[0], want, atol=1e-13)  # |τ| ≤ 8: rounding
    for ti in t[::50]:
        np.testing.assert_array_equal(tau.value(ti), tau.sample(ti).q)


def test_example1_reference():
    """Example 1: y = sin(πt/2), ẏ = (π/2)cos(πt/2), ÿ = −(π/2)² sin(πt/2)."""
    ref = Sinusoids.paper_example1()
    assert ref.nv == 1
    s = ref.sample(1.0)
    np.testing.assert_allclose([s.q[0], s.v[0], s.a[0]], [1.0, 0.0, -(np.pi**2) / 4], atol=1e-15)
    s = ref.sample(2.0)
    np.testing.assert_allclose([s.q[0], s.v[0], s.a[0]], [0.0, -np.pi / 2, 0.0], atol=1e-15)


def test_from_dict_cos_kind_reproduces_eq51():
    """A TOML-style table with kind = "cos" gives exactly the Eq. 51 preset."""
    ref = Sinusoids.from_dict({"terms": EQ51_TERMS})
    t = np.linspace(0.0, 20.0, 501)
    for got, want in zip(ref.sample_many(t), Sinusoids.paper_eq51().sample_many(t), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-15)


def test_from_dict_offset_nv_and_zero():
    """Offsets add a constant, nv may come from 'nv' or the robot, 'zero' gives zeros."""
    ref = Sinusoids.from_dict(
        {"offset": [1.0, 2.0], "terms": [{"joint": 1, "amplitude": 3.0, "omega": 1.0}]}
    )
    s = ref.sample(math.pi / 2)
    np.testing.assert_allclose(s.q, [1.0, 5.0], atol=1e-15)
    assert Sinusoids.from_dict({"terms": []}, nv=3).nv == 3
    assert Sinusoids.from_dict({"nv": 4}).nv == 4
    np.testing.assert_array_equal(Sinusoids.zero(3).value(1.7), np.zeros(3))


# --------------------------------------------------------------------------------------------
# within joint limits


def test_within_limits_stays_inside_limits_on_dense_grid():
    """Random limits (finite, one-sided, infinite, Pinocchio's max-float): y stays in bounds."""
    rng = np.random.default_rng(42)
    big = np.finfo(float).max  # what Pinocchio stores for continuous joints
    t = np.linspace(0.0, 200.0, 200_001)  # 1 ms grid over many periods of every term
    for _ in range(10):
        nv = 6
        lower = rng.uniform(-3.0, -0.2, nv)
        upper = rng.uniform(0.2, 3.0, nv)
        lower[0], upper[0] = -big, big
        lower[1], upper[1] = -np.inf, np.inf
        upper[2] = np.inf
        lower[3] = -big
        margin = 0.05
        home = default_home(lower, upper, amplitude=1.0, margin=margin)
        home[4] = lower[4] + margin + 0.01  # close to a limit: amplitude must shrink to 0.01
        ref = sinusoids_within_limits(home, lower, upper, amplitude=1.0, margin=margin)
        q, _, _ = ref.sample_many(t)
        finite_lo, finite_up = np.isfinite(lower) & (lower > -1e10), upper < 1e10
        # Rounding of a sum of two sines near the bound: a few ulps.
        assert np.all(q[:, finite_lo] >= lower[finite_lo] + margin - 1e-12)
        assert np.all(q[:, finite_up] <= upper[finite_up] - margin + 1e-12)
        np.testing.assert_array_equal(ref.sample(0.0).q, home)
        swing = np.max(np.abs(q - home), axis=0)
        # The bound is nearly attained (not a trivially tiny motion) where the room allows it.
        assert np.all(swing[:2] > 0.9)
        assert swing[4] <= 0.01 + 1e-12


def test_within_limits_amplitude_is_the_requested_one_when_room_allows():
    """With wide limits the per-joint sum of amplitudes equals the requested amplitude."""
    ref = sinusoids_within_limits([0.0, 0.0], [-5.0, -5.0], [5.0, 5.0], amplitude=[0.4, 0.2])
    sums = [sum(abs(tm.amplitude) for tm in joint) for joint in ref.terms]
    np.testing.assert_allclose(sums, [0.4, 0.2], rtol=1e-15)


def test_within_limits_rejects_home_outside_limits():
    """Home outside the limits, or closer than the margin, is a clear error."""
    with pytest.raises(InvalidParameter, match=r"joints \[1\] are outside their limits"):
        sinusoids_within_limits([0.0, 2.0], [-1.0, -1.0], [1.0, 1.0])
    with pytest.raises(InvalidParameter, match="closer than margin"):
        sinusoids_within_limits([0.0, 0.99], [-1.0, -1.0], [1.0, 1.0], margin=0.05)
    with pytest.raises(InvalidParameter, match="lower > upper"):
        sinusoids_within_limits([0.0], [1.0], [-1.0])
    with pytest.raises(InvalidParameter, match="one limit per joint"):
        sinusoids_within_limits([0.0, 0.0], [-1.0], [1.0])
    with pytest.raises(InvalidParameter, match="periods"):
        sinusoids_within_limits([0.0], [-1.0], [1.0], periods=[0.0])


# --------------------------------------------------------------------------------------------
# quintic waypoints


def test_quintic_passes_through_waypoints_at_rest():
    """At every waypoint y = waypoint, ẏ = 0, ÿ = 0; before/after it holds the ends."""
    times = [0.0, 1.0, 2.5, 4.0]
    points = np.array([[0.0, 0.0], [1.0, -0.5], [0.2, 0.3], [-0.1, 0.0]])
    ref = QuinticWaypoints(times, points)
    for t, p in zip(times, points, strict=True):
        s = ref.sample(t)
        np.testing.assert_array_equal(s.q, p)
        np.testing.assert_array_equal(s.v, 0.0)
        np.testing.assert_array_equal(s.a, 0.0)
    np.testing.assert_array_equal(ref.sample(-3.0).q, points[0])
    np.testing.assert_array_equal(ref.sample(10.0).q, points[-1])
    # Half-way through a segment the minimum-jerk profile is half-way, at its peak speed
    # 15/8 · Δp / T, with zero acceleration.
    s = ref.sample(0.5)
    np.testing.assert_allclose(s.q, 0.5 * points[1], atol=1e-15)
    np.testing.assert_allclose(s.v, 15.0 / 8.0 * points[1], atol=1e-14)
    np.testing.assert_allclose(s.a, 0.0, atol=1e-14)


def test_quintic_is_c2_at_waypoints():
    """y, ẏ, ÿ are continuous across waypoints (left and right limits agree)."""
    ref = QuinticWaypoints([0.0, 1.0, 2.5, 4.0], [[0.0], [1.0], [0.2], [0.0]])
    eps = 1e-7
    # Near a waypoint y − p = O(eps³), ẏ = O(eps²), ÿ = O(eps)·60|Δp|/T² ≤ 6e-5·eps/1e-7.
    for t in ref.times:
        left, right = ref.sample(t - eps), ref.sample(t + eps)
        assert abs(left.q[0] - right.q[0]) < 1e-12
        assert abs(left.v[0] - right.v[0]) < 1e-10
        assert abs(left.a[0] - right.a[0]) < 1e-4


def test_quintic_rejects_bad_inputs():
    """Non-increasing times, wrong shapes, one waypoint and NaN are rejected."""
    with pytest.raises(InvalidParameter, match="strictly increasing"):
        QuinticWaypoints([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]])
    with pytest.raises(InvalidParameter, match=r"shape \(len\(times\), nv\)"):
        QuinticWaypoints([0.0, 1.0], [[0.0], [1.0], [2.0]])
    with pytest.raises(InvalidParameter, match=r"shape \(len\(times\), nv\)"):
        QuinticWaypoints([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(InvalidParameter, match="ConstantReference"):
        QuinticWaypoints([0.0], [[0.0]])
    with pytest.raises(InvalidParameter, match="finite"):
        QuinticWaypoints([0.0, 1.0], [[0.0], [np.nan]])


# --------------------------------------------------------------------------------------------
# CSV trajectory


def test_csv_round_trip_is_exact_on_nodes(tmp_path):
    """write → read gives the written positions bit for bit at every node."""
    nodes = np.arange(0.0, 20.0 + 1e-9, 0.25)
    ref = Sinusoids.paper_eq51()
    written, _, _ = ref.sample_many(nodes)
    csv_ref = CsvTrajectory.from_csv(ref.to_csv(tmp_path / "a.csv", nodes))
    np.testing.assert_array_equal(csv_ref.times, nodes)
    for t, q in zip(nodes, written, strict=True):
        np.testing.assert_array_equal(csv_ref.sample(t).q, q)
    np.testing.assert_array_equal(csv_ref.sample_many(nodes)[0], written)
    # And a CSV trajectory written at its own nodes reads back as the same spline.
    again = CsvTrajectory.from_csv(csv_ref.to_csv(tmp_path / "b.csv", nodes))
    t = np.linspace(-1.0, 21.0, 997)
    for x, y in zip(again.sample_many(t), csv_ref.sample_many(t), strict=True):
        np.testing.assert_array_equal(x, y)


def test_csv_interpolation_error_within_spline_bounds(tmp_path):
    """Between nodes the error obeys the cubic-spline bounds C_r h^(4−r) max|y⁗| (Hall–Meyer)."""
    h = 0.25
    csv_ref = _csv_of_eq51(tmp_path, step=h)
    # Interior only: the not-a-knot end condition adds an error that decays by ~0.27 per node,
    # negligible 8 nodes (2 s) from the ends, where the classical bounds then apply.
    t = np.linspace(2.0, 18.0, 4001)
    fourth = 0.2 * 0.7**4 + 0.2 * 0.5**4  # max |y⁗| of Eq. 51 per joint
    bounds = [5 / 384 * h**4 * fourth, 1 / 24 * h**3 * fourth, 3 / 8 * h**2 * fourth]
    for got, want, bound in zip(csv_ref.sample_many(t), _eq51_closed_form(t), bounds, strict=True):
        assert np.max(np.abs(got - want)) <= bound


def test_csv_position_error_is_fourth_order(tmp_path):
    """Halving the node spacing divides the position error by about 2⁴ = 16."""
    t = np.linspace(0.0, 20.0, 8001)
    want = _eq51_closed_form(t)[0]
    errors = []
    for h in (0.5, 0.25):
        ref = _csv_of_eq51(tmp_path, step=h)
        errors.append(np.max(np.abs(ref.sample_many(t)[0] - want)))
    assert 12.0 < errors[0] / errors[1] < 20.0  # 16 asymptotically


def test_csv_joint_names_comments_and_holds(tmp_path):
    """Columns are selected by name, comments/blank lines skipped, ends held at rest."""
    path = tmp_path / "named.csv"
    rows = ["# recorded by hand", "t,elbow,shoulder", ""]
    rows += [f"{t},{2 * t},{-t}" for t in range(6)]
    path.write_text("\n".join(rows) + "\n")
    ref = CsvTrajectory.from_csv(path, joint_names=["shoulder", "elbow"], nv=2)
    assert ref.joint_names == ("shoulder", "elbow")
    s = ref.sample(2.5)  # data are linear: a not-a-knot spline reproduces them exactly
    np.testing.assert_allclose(s.q, [-2.5, 5.0], atol=1e-14)
    np.testing.assert_allclose(s.v, [-1.0, 2.0], atol=1e-14)
    np.testing.assert_allclose(s.a, [0.0, 0.0], atol=1e-13)
    after = ref.sample(9.0)
    np.testing.assert_array_equal(after.q, [-5.0, 10.0])
    np.testing.assert_array_equal(after.v, 0.0)
    extrapolated = CsvTrajectory.from_csv(path, outside="extrapolate").sample(9.0)
    np.testing.assert_allclose(extrapolated.q, [18.0, -9.0], atol=1e-12)


def _write(tmp_path, text: str):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,a\n0,0\n1,1\n1,2\n3,3\n", r"strictly increasing.*t = 1\.0 follows t = 1\.0"),
        ("t,a\n0,0\n2,1\n1,2\n3,3\n", "strictly increasing"),
        ("t,a\n0,0\n1,nan\n2,2\n3,3\n", r"NaN or inf on line\(s\) \[3\]"),
        ("t,a\n0,0\n1,1\n2,2\n", "too few rows"),
        ("t,a\n0,0\n1,1,5\n2,2\n3,3\n", "bad.csv:3: wrong column count"),
        ("t,a\n0,0\n1,x\n2,2\n3,3\n", "bad.csv:3: non-numeric"),
        ("0,0\n1,1\n2,2\n3,3\n", "first column is 't'"),
        ("", "empty file"),
        ("t\n0\n1\n2\n3\n", "no joint columns"),
    ],
)
def test_csv_rejects_bad_content(tmp_path, text, match):
    """Malformed CSV content raises TrajectoryError naming the line and the problem."""
    with pytest.raises(TrajectoryError, match=match):
        CsvTrajectory.from_csv(_write(tmp_path, text))


def test_csv_rejects_missing_file_and_wrong_joints(tmp_path):
    """A missing file is a FileNotFoundError; wrong nv or unknown names are TrajectoryErrors."""
    with pytest.raises(TrajectoryFileNotFound, match="not found") as info:
        CsvTrajectory.from_csv(tmp_path / "nope.csv")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, FtsmcError)
    path = _write(tmp_path, "t,a,b\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n")
    with pytest.raises(TrajectoryError, match="wrong column count.*nv = 3"):
        CsvTrajectory.from_csv(path, nv=3)
    with pytest.raises(TrajectoryError, match=r"\['c'\] not in the header; columns are: a, b"):
        CsvTrajectory.from_csv(path, joint_names=["a", "c"])
    with pytest.raises(TrajectoryError, match="bc_type"):
        CsvTrajectory.from_csv(path, bc_type="periodic-ish")


# --------------------------------------------------------------------------------------------
# factories


def test_reference_from_dict_builds_every_type(tmp_path):
    """Each 'type' builds the right class; csv paths resolve against base_dir."""
    Sinusoids.paper_eq51().to_csv(tmp_path / "traj.csv", np.linspace(0, 5, 21))
    tables = {
        "sinusoids": ({"type": "sinusoids", "terms": EQ51_TERMS}, Sinusoids),
        "paper_eq51": ({"type": "paper_eq51"}, Sinusoids),
        "within_limits": ({"type": "within_limits", "amplitude": 0.1}, Sinusoids),
        "quintic": (
            {"type": "quintic", "times": [0, 1], "waypoints": [[0, 0], [1, 1]]},
            QuinticWaypoints,
        ),
        "csv": ({"type": "csv", "path": "traj.csv"}, CsvTrajectory),
        "constant": ({"type": "constant", "q": [0.1, 0.2]}, ConstantReference),
    }
    limits = ([-1.0, -np.inf], [1.0, np.inf])
    for table, cls in tables.values():
        ref = reference_from_dict(table, nv=2, robot_limits=limits, base_dir=tmp_path)
        assert isinstance(ref, cls) and ref.nv == 2
    example1 = reference_from_dict({"type": "paper_example1"}, nv=1)
    assert example1.nv == 1
    constant = reference_from_dict({"type": "constant"}, nv=2, home=[0.3, 0.4])
    np.testing.assert_array_equal(constant.sample(0.0).q, [0.3, 0.4])


def test_reference_from_dict_rejects_bad_tables():
    """Unknown type or key, nv mismatch and bad values raise ScenarioError listing options."""
    with pytest.raises(ScenarioError, match="valid types: sinusoids, paper_eq51"):
        reference_from_dict({"type": "spiral"})
    with pytest.raises(ScenarioError, match="needs a 'type' key"):
        reference_from_dict({"q": [0.0]})
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'amplitud'.*valid keys are: home"):
        reference_from_dict({"type": "within_limits", "amplitud": 0.1}, robot_limits=([0], [1]))
    with pytest.raises(ScenarioError, match=r"'speed'.*valid keys are: joint, amplitude"):
        reference_from_dict({"type": "sinusoids", "terms": [{"joint": 0, "speed": 1}]})
    with pytest.raises(ScenarioError, match="drives 2 joint.*nv = 3"):
        reference_from_dict({"type": "paper_eq51"}, nv=3)
    with pytest.raises(ScenarioError, match="len\\(offset\\) = 2 but robot nv = 3"):
        reference_from_dict({"type": "sinusoids", "offset": [0, 0]}, nv=3)
    with pytest.raises(ScenarioError, match="joint limits unknown"):
        reference_from_dict({"type": "within_limits"})
    with pytest.raises(ScenarioError, match="outside their limits"):
        reference_from_dict({"type": "within_limits", "home": [5.0]}, robot_limits=([0], [1]))
    with pytest.raises(ScenarioError, match="term for joint 2 but there are only 2 joints"):
        reference_from_dict(
            {"type": "sinusoids", "terms": [{"joint": 2, "amplitude": 1, "omega": 1}]}, nv=2
        )
    with pytest.raises(ScenarioError, match="kind = 'tan'"):
        Sinusoids.from_dict({"terms": [{"joint": 0, "amplitude": 1, "omega": 1, "kind": "tan"}]})
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'q'.*valid keys are: times"):
        reference_from_dict({"type": "quintic", "q": 1})


def test_signal_from_dict():
    """'paper_eq50' is Eq. 50, 'zero' is zeros of the robot's size, errors list the options."""
    tau = signal_from_dict({"type": "paper_eq50"}, nv=2)
    np.testing.assert_allclose(tau.value(0.0), [2.0, 5.0], atol=1e-15)
    np.testing.assert_array_equal(signal_from_dict({"type": "zero"}, nv=3).value(2.0), 0.0)
    custom = signal_from_dict(
        {"type": "sinusoids", "terms": [{"joint": 0, "amplitude": 2.0, "omega": 1.0}]}, nv=1
    )
    np.testing.assert_allclose(custom.value(math.pi / 2), [2.0], atol=1e-15)
    with pytest.raises(ScenarioError, match="valid types: sinusoids, paper_eq50, zero"):
        signal_from_dict({"type": "white_noise"})
    with pytest.raises(ScenarioError, match="has 2 channel.*nv = 6"):
        signal_from_dict({"type": "paper_eq50"}, nv=6)
    with pytest.raises(ScenarioError, match="give 'nv'"):
        signal_from_dict({"type": "zero"})


def test_sine_term_and_constructor_validation():
    """Non-finite term values and mismatched offsets are rejected with the parameter's name."""
    with pytest.raises(InvalidParameter, match="invalid omega"):
        SineTerm(1.0, math.nan)
    with pytest.raises(InvalidParameter, match="one entry per joint"):
        Sinusoids([[], []], offset=[0.0])
    with pytest.raises(InvalidParameter, match="one \\(possibly empty\\) list per joint"):
        Sinusoids([])
    with pytest.raises(InvalidParameter, match="finite"):
        ConstantReference([0.0, np.inf])
