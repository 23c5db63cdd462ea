"""Yang & Yang's finite-time SMC of Example 1 (Eq. 46–47): as printed, sign-fixed and derived."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _pendulum_loop import DT, closed_loop, reference, s_dot_along_closed_loop, settling_time

from ftsmc_pin.controllers.li_cai import smooth_reaching
from ftsmc_pin.controllers.yang_yang import YangYang, YangYangParams
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.pendulum import IV1, IV2, IV3, Pendulum


@pytest.mark.parametrize("variant", ["derived", "as_printed", "sign_fixed"])
def test_sliding_dynamics_of_each_variant(variant: str):
    """ṡ = Ξ2 A (1 − σ A^(1−b2)) + ā2b2|Ξ2|^(b2−1)(D_a − R(s)), A = 1 + ā1b1|Ξ1|^(b1−1).

    σ = +1 for the sign fix, −1 as printed (the drift of s is nearly doubled), and the
    residual is absent (0) for the term derived from Eq. 46.
    """
    plant = Pendulum()
    ctrl = YangYang(1, DT, YangYangParams(variant=variant))
    p = ctrl.params
    sigma = {"as_printed": -1.0, "sign_fixed": 1.0}
    rng = np.random.default_rng(11)
    for _ in range(25):
        # |x2| >= 0.5 away from ẏ_des keeps |Ξ2| off 0, where |Ξ2|^(b2−1) is not smooth.
        t = rng.uniform(0, 4)
        x1 = rng.uniform(-1.2, 1.2)
        x2 = reference(t).v[0] + rng.choice([-1, 1]) * rng.uniform(0.5, 3)
        fd, xi1, xi2, s, d_a = s_dot_along_closed_loop(ctrl, plant, t, x1, x2, eps=1e-7)
        slope = 1 + p.a1 * p.b1 * abs(xi1) ** (p.b1 - 1)
        residual = 0.0
        if variant in sigma:
            residual = xi2 * slope * (1 - sigma[variant] * slope ** (1 - p.b2))
        r = smooth_reaching(s, p.c1, p.c2, p.o1, p.o2, p.k, p.rho)
        expected = residual + p.a2 * p.b2 * abs(xi2) ** (p.b2 - 1) * (d_a - r)
        # Central difference, step 1e-7: truncation O(eps²) and rounding ~1e-16·|s|/eps.
        assert fd == pytest.approx(expected, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize(("iv", "before"), [(IV1, 5.0), (IV2, 5.0), (IV3, 5.0)])
def test_as_printed_diverges(iv, before: float):
    """Eq. 47 as printed blows up on the pendulum from IV1, IV2 and IV3 within 5 s.

    Measured: at 2.44 s, 0.24 s and 3.22 s. The instant is not reproducible to the digit: the
    loop runs at |h(x)| ≈ 0 (cos x1 ≈ 0) before it blows up, where h⁻¹ amplifies rounding, so
    the NumPy laws this package had before gave 2.64 s, 0.24 s and 0.42 s on one CPU and
    other instants on another. Only the divergence is asserted.
    """
    trace = closed_loop(
        YangYang(1, DT, YangYangParams(variant="as_printed")), Pendulum(), iv, before
    )
    assert trace.diverged


def test_derived_converges_from_iv1_but_slowly():
    """With the derived term the loop converges from IV1, reaching slowly (~10 s to 2e-2 rad)."""
    trace = closed_loop(YangYang(1, DT), Pendulum(), IV1, 25.0)
    assert not trace.diverged
    # Measured: |Ξ1(5 s)| = 0.25 rad, |Ξ1(10 s)| = 0.029 rad, |Ξ1| < 2e-2 from 10.2 s on, max
    # 3.4e-3 rad and RMS 1.8e-3 rad over t >= 15 s; |Ξ1| < 1e-3 is never reached under D_a.
    # The reaching rate is ṡ ≈ −ā2b2|Ξ2|^(b2−1) R(s) = −0.11|Ξ2|^0.1 R(s), slow from s(0) ≈ 6.
    k5 = round(5.0 / DT)
    assert abs(trace.xi1[k5]) > 0.1
    late = trace.t >= 15.0
    # Boundary layer: |s| ≈ 0.02 rejects |D_a| <= 2 (R(0.02) ≈ 2), and |Ξ1| <= |s| on s ≈ 0.
    assert np.max(np.abs(trace.xi1[late])) < 0.02
    assert settling_time(trace, 0.02) < 12.0
    assert math.isinf(settling_time(trace, 1e-3))


def test_sign_fixed_stays_bounded_from_iv1():
    """The one-character sign fix also converges from IV1 (measured |Ξ1(10 s)| = 1.35e-3 rad)."""
    trace = closed_loop(YangYang(1, DT, YangYangParams(variant="sign_fixed")), Pendulum(), IV1, 10)
    assert not trace.diverged
    # Measured |Ξ1| < 2e-2 from 8.3 s on; the same boundary-layer bound as above.
    assert np.max(np.abs(trace.xi1[trace.t >= 9.0])) < 0.02


def test_defaults_names_and_labels():
    """Example 1's gains (ā1 = 5), name "yang_yang", the variant in the label when not derived."""
    p = YangYangParams()
    assert (p.a1, p.a2, p.b1, p.b2, p.c1, p.c2) == (5.0, 0.1, 1.1, 1.1, 1.0, 1.0)
    assert (p.o1, p.o2, p.k, p.rho, p.variant) == (5 / 3, 5 / 9, 2.0, 100.0, "derived")
    assert (YangYang(1, DT).name, YangYang(1, DT).label) == (
        "yang_yang",
        "Yang & Yang (finite-time)",
    )
    printed = YangYang(1, DT, YangYangParams(variant="as_printed"))
    assert printed.label == "Yang & Yang (finite-time, Eq. 47 as printed)"


def test_equivalent_term_closed_forms():
    """At Ξ1 = 1, Ξ2 = 2: derived 2^0.9(1 + 5.5)/0.11, printed −(2·6.5)^0.9/0.11."""
    xi1, xi2 = np.array([1.0]), np.array([2.0])
    derived = YangYang(1, DT).equivalent_term(xi1, xi2)[0]
    printed = YangYang(1, DT, YangYangParams(variant="as_printed")).equivalent_term(xi1, xi2)[0]
    fixed = YangYang(1, DT, YangYangParams(variant="sign_fixed")).equivalent_term(xi1, xi2)[0]
    # 1e-12 relative: a few roundings.
    assert derived == pytest.approx(2**0.9 * 6.5 / 0.11, rel=1e-12)
    assert printed == pytest.approx(-(13.0**0.9) / 0.11, rel=1e-12)
    assert fixed == pytest.approx(-printed, rel=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"a1": 0.0}, "invalid a1"),
        ({"a2": -0.1}, "invalid a2"),
        ({"b1": 0.5}, "b1 = 0.5: must be >= 1"),
        ({"b2": 2.0}, r"must lie in \[1, 2\)"),
        ({"o2": 0.0}, r"o2 = 0.0: must lie in \(0, 1\)"),
        ({"k": -2.0}, r"k = -2.0: must be >= 0 \(choose k'"),
        ({"variant": "printed"}, "must be one of 'derived', 'as_printed', 'sign_fixed'"),
    ],
)
def test_invalid_params_raise(kwargs: dict, match: str):
    """Gains outside the law's constraints, or an unknown variant, are rejected."""
    with pytest.raises(InvalidParameter, match=match):
        YangYangParams(**kwargs)


def test_from_dict_rejects_unknown_keys():
    """from_dict builds known keys and rejects unknown ones, listing the valid keys."""
    assert YangYangParams.from_dict({"variant": "as_printed"}).variant == "as_printed"
    with pytest.raises(ScenarioError, match="unknown yang_yang key.*valid keys are: a1, a2"):
        YangYangParams.from_dict({"as_printed": True})
