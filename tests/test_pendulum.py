"""The single inverted pendulum of Example 1 (Eq. 42)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftsmc_pin.errors import InvalidParameter, ScenarioError, StateError
from ftsmc_pin.interfaces import ControlModel, Plant
from ftsmc_pin.pendulum import IV1, IV2, IV3, Pendulum, PendulumParams

SQRT3 = math.sqrt(3.0)

# Eq. 42 evaluated by hand. The denominator 0.5 [4/3 − 0.1 cos² x1 / 1.1] is 41/66 at x1 = 0,
# 167/264 at π/6 (cos² = 3/4) and 173/264 at π/3 (cos² = 1/4).
#   x1 = 0:          g = 0,                              h = (1/1.1)(66/41) = 60/41
#   x1 = π/6, x2=2:  g = (4.9 − 0.05·½·(√3/2)·4/1.1)·264/167 = (4.9 − √3/22)·264/167,
#                    h = (√3/2/1.1)·264/167 = 120√3/167
#   x1 = π/3, x2=1:  g = (4.9√3 − 0.05·(√3/2)·½/1.1)·264/173 = √3 (4.9 − 1/88)·264/173,
#                    h = (½/1.1)·264/173 = 120/173
HAND_POINTS = [
    (0.0, 3.0, 0.0, 60.0 / 41.0),
    (math.pi / 6, 0.0, 4.9 * 264.0 / 167.0, 120.0 * SQRT3 / 167.0),
    (math.pi / 6, 2.0, (4.9 - SQRT3 / 22.0) * 264.0 / 167.0, 120.0 * SQRT3 / 167.0),
    (math.pi / 3, 1.0, SQRT3 * (4.9 - 1.0 / 88.0) * 264.0 / 173.0, 120.0 / 173.0),
    (-math.pi / 3, 1.0, -SQRT3 * (4.9 - 1.0 / 88.0) * 264.0 / 173.0, 120.0 / 173.0),
]


@pytest.mark.parametrize(("x1", "x2", "g_hand", "h_hand"), HAND_POINTS)
def test_drift_and_gain_match_eq42_by_hand(x1: float, x2: float, g_hand: float, h_hand: float):
    """g(x) and h(x) equal Eq. 42 computed by hand at x1 = 0, ±π/3, π/6."""
    pendulum = Pendulum()
    terms = pendulum.terms(np.array([x1]), np.array([x2]))
    # 1e-12 relative: a handful of double-precision operations separate code and hand form.
    assert terms.g[0] == pytest.approx(g_hand, rel=1e-12, abs=1e-12)
    assert terms.h[0, 0] == pytest.approx(h_hand, rel=1e-12)
    assert pendulum.drift([x1], [x2]) == pytest.approx(g_hand, rel=1e-12, abs=1e-12)
    assert pendulum.input_gain([x1]) == pytest.approx(h_hand, rel=1e-12)


def test_terms_shapes_and_inverse():
    """terms() returns shapes (1,), (1,1), (1,1) with h·h⁻¹ = 1."""
    terms = Pendulum().terms(np.array([0.7]), np.array([-1.2]))
    assert terms.g.shape == (1,)
    assert terms.h.shape == (1, 1)
    assert terms.h_inv.shape == (1, 1)
    # 1e-15: one rounding of a division.
    assert terms.h[0, 0] * terms.h_inv[0, 0] == pytest.approx(1.0, abs=1e-15)


def test_satisfies_control_model_and_plant_protocols():
    """The pendulum is both a ControlModel and a Plant with nv = 1."""
    pendulum = Pendulum()
    assert isinstance(pendulum, ControlModel)
    assert isinstance(pendulum, Plant)
    assert pendulum.nv == 1


def test_forward_dynamics_is_g_plus_h_u_plus_disturbance():
    """ẍ1 = g + h·u + D_a with D_a = sin(10 x1) + cos(x2) (Eq. 1–2, 42)."""
    pendulum = Pendulum()
    rng = np.random.default_rng(42)
    for _ in range(20):
        x1, x2, u = rng.uniform(-4, 4), rng.uniform(-5, 5), rng.uniform(-30, 30)
        terms = pendulum.terms(np.array([x1]), np.array([x2]))
        d_a = math.sin(10 * x1) + math.cos(x2)
        acc = pendulum.forward_dynamics(np.array([x1]), np.array([x2]), np.array([u]))
        assert acc.shape == (1,)
        # 1e-12 absolute: |g + h u| < 50 here, a few roundings of that size.
        assert acc[0] == pytest.approx(terms.g[0] + terms.h[0, 0] * u + d_a, abs=1e-12)
        assert pendulum.lumped_disturbance([x1], [x2])[0] == pytest.approx(d_a, abs=1e-15)


def test_disturbance_can_be_switched_off():
    """With disturbance=False the true plant is the nominal model (D_a = 0)."""
    pendulum = Pendulum(PendulumParams(disturbance=False))
    q, v, u = np.array([0.3]), np.array([0.4]), np.array([2.0])
    terms = pendulum.terms(q, v)
    assert pendulum.forward_dynamics(q, v, u)[0] == terms.g[0] + terms.h[0, 0] * 2.0
    assert pendulum.lumped_disturbance(q, v)[0] == 0.0


def test_default_constants_are_the_papers():
    """Cart 1 kg, pole 0.1 kg, half-length 0.5 m, g = 9.8 m/s², and IV1–IV3 of §4.1."""
    p = PendulumParams()
    assert (p.cart_mass, p.pole_mass, p.half_length, p.gravity) == (1.0, 0.1, 0.5, 9.8)
    assert (IV1, IV2, IV3) == ((1.0, 0.5), (3.0, 0.0), (5.0, 1.0))


def test_gain_vanishes_and_changes_sign_at_half_pi():
    """h ∝ cos x1: ~0 at π/2 (Assumption 1 fails), negative beyond, h⁻¹ huge but finite."""
    pendulum = Pendulum()
    terms = pendulum.terms(np.array([math.pi / 2]), np.array([0.0]))
    # cos(float(π/2)) ≈ 6.1e-17; h is that over 0.5·4/3·1.1.
    assert abs(terms.h[0, 0]) < 1e-16
    assert np.isfinite(terms.h_inv[0, 0])
    assert abs(terms.h_inv[0, 0]) > 1e15
    assert pendulum.input_gain([math.pi / 2 - 0.01]) > 0
    assert pendulum.input_gain([math.pi / 2 + 0.01]) < 0
    assert pendulum.input_gain([3.0]) < 0  # IV2 starts where h < 0


def test_assumption1_violation_detected_along_crossing_from_iv2():
    """Along any path from IV2's x1 = 3 rad into [−1, 1], |h| < b is flagged near π/2 only."""
    pendulum = Pendulum()
    b = 0.01
    # |h| < b ⇔ |cos x1| ≲ b·0.5·(4/3)·1.1 ≈ 0.0073: a band ≈ 0.0147 rad wide, so a 1e-3 rad
    # grid cannot step over it.
    path = np.arange(3.0, -1.0, -1e-3)
    flags = np.array([pendulum.assumption1_violated([x], b) for x in path])
    assert flags.any()
    flagged = path[flags]
    assert np.all(np.abs(flagged - math.pi / 2) < 0.01)
    # The letter of Assumption 1 (h > b) fails wherever h < b, so on all of x1 > π/2.
    strict = np.array([pendulum.assumption1_violated([x], b, strict=True) for x in path])
    assert np.all(strict[path > math.pi / 2])
    assert not np.any(strict[path < 1.5])


def test_assumption1_rejects_nonpositive_bound():
    """b must be > 0."""
    with pytest.raises(InvalidParameter, match="bound of Assumption 1 must be a finite number > 0"):
        Pendulum().assumption1_violated([0.0], 0.0)


def test_wrong_state_shape_raises():
    """A state that is not of length 1, or not finite, raises StateError."""
    with pytest.raises(StateError, match="one joint"):
        Pendulum().terms(np.zeros(2), np.zeros(2))
    with pytest.raises(StateError, match="finite"):
        Pendulum().terms(np.array([np.nan]), np.zeros(1))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cart_mass": 0.0}, "cart_mass"),
        ({"pole_mass": -0.1}, "pole_mass"),
        ({"half_length": float("inf")}, "half_length"),
        ({"gravity": float("nan")}, "gravity"),
        ({"disturbance": 1}, "disturbance"),
    ],
)
def test_invalid_params_raise(kwargs: dict, match: str):
    """Non-physical constants are rejected with the name of the offending field."""
    with pytest.raises(InvalidParameter, match=match):
        PendulumParams(**kwargs)


def test_from_dict_rejects_unknown_keys():
    """An unknown scenario key is an error that lists the valid ones."""
    assert PendulumParams.from_dict({"pole_mass": 0.2}).pole_mass == 0.2
    with pytest.raises(ScenarioError, match="unknown pendulum key.*valid keys are: cart_mass"):
        PendulumParams.from_dict({"pole_mas": 0.2})
