"""The paper's building blocks, shared by the observer and every controller.

Each block is written once, as a scalar function compiled into a NumPy ufunc
(`ftsmc_pin._jit.ufunc`): from Python it broadcasts over arrays like any ufunc, and
inside the compiled control laws it is an ordinary scalar function. These are the only places
where sig, χ, φ, χ^φ and ψ are written.

`backward_euler_start` and `backward_euler_step` are the one solver of the implicit
discretization: they sample ṡ = −R(s) by backward Euler for whatever R the caller evaluates,
and both implicit solves (the FTSMC's reaching law, the FVECDO's error correction) evaluate the
very function their explicit form calls. The solver needs R's values only, no slope, so an
edit of R is all there is to edit.
"""

from __future__ import annotations

import math
from collections import namedtuple

from ._jit import jit, ufunc

#: The smallest positive normal float: R(TINY) is R(0⁺) to rounding.
TINY = 2.2250738585072014e-308


@ufunc
def sign(x):
    """sign(x) ∈ {−1, 0, 1} (NaN for NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x * 0.0  # 0 for ±0, NaN for NaN


@ufunc
def sig(x, a):
    r"""sig(x)^a = |x|^a · sign(x) (notation of §2.2).

    Args:
        x: input.
        a: positive exponent.
    """
    return abs(x) ** a * sign(x)


@ufunc
def chi(x):
    r"""χ(x) = |x + sign(x)| (after Eq. 10 and Eq. 18): χ(0) = 0, χ(x) = |x| + 1 otherwise."""
    return abs(x + sign(x))


@ufunc
def phi(x, p, lam, mu):
    r"""Variable exponent φ(x) = (p + λx²) / (1 + μx²) (after Eq. 10 and Eq. 18).

    With p > 1 and λ > pμ, φ(x) ≥ p and φ → λ/μ as |x| → ∞.
    """
    x2 = x * x
    return (p + lam * x2) / (1.0 + mu * x2)


@ufunc
def chi_pow_phi(x, p, lam, mu):
    r"""χ(x)^φ(x), the variable-exponent magnitude of Eq. 10, 18, 22 and 30."""
    return chi(x) ** phi(x, p, lam, mu)


@ufunc
def chi_pow_phi_sign(x, p, lam, mu):
    r"""χ(x)^φ(x) · sign(x), the variable-exponent term of Eq. 10, 18, 22 and 30."""
    return chi_pow_phi(x, p, lam, mu) * sign(x)


@ufunc
def psi(s, c1, c2, c3, c4):
    r"""Variable gain ψ(s) = [1 + c1 − 1/(1 + c2|s|^c3)] · c4 (Eq. 30).

    ψ(0) = c1·c4 and ψ → (1 + c1)·c4 as |s| → ∞.
    """
    return (1.0 + c1 - 1.0 / (1.0 + c2 * abs(s) ** c3)) * c4


@ufunc
def smooth_sign(x, width):
    r"""tanh(x/ε), the boundary-layer sign used by every smoothed law; sign(x) when ε = 0."""
    if width > 0.0:
        return math.tanh(x / width)
    return sign(x)


#: The state of one `backward_euler_step` solve: ``x`` is where R is wanted next (or, once
#: ``done``, the signed solution z); the rest is the bracket (lo, hi) and the secant's memory.
BackwardEuler = namedtuple(
    "BackwardEuler", ("done", "x", "s", "dt", "phase", "lo", "hi", "x_prev", "g_prev", "last")
)


@jit
def backward_euler_start(s, dt):
    r"""Start the backward-Euler step of ṡ = −R(s) from ``s``: the z with z + dt·R(z) ∋ s.

    The caller evaluates R where the state asks (``state.x``) and hands the value to
    `backward_euler_step` until ``state.done``; then ``state.x`` is z::

        st = backward_euler_start(s, dt)
        while not st.done:
            st = backward_euler_step(st, R(st.x))
        z = st.x

    so the solve evaluates the very R of the explicit law, and no slope of it. R must be odd
    and increasing, with a possible jump at 0 read as the set-valued Sgn
    (R(0) = [−R(0⁺), R(0⁺)]); z is then unique, has the sign of s and |z| < |s|.

    Args:
        s: the state of the last instant (s_k, or Θ̃1[k−1]).
        dt: the step [s].
    """
    return BackwardEuler(False, TINY, s, dt, 0, 0.0, abs(s), 0.0, 0.0, math.inf)


@jit
def backward_euler_step(st, r):
    r"""One step of the solve started by `backward_euler_start`; ``r`` = R(``st.x``).

    R(0⁺) is R(`TINY`): when |s| ≤ dt·R(0⁺), z = 0. Otherwise |z| + dt·R(|z|) = |s|
    is solved inside the bracket (0, |s|): the first trial point is |s| − dt·R(0⁺) (the root
    for a constant R, and above the root since R increases), the second the chord through
    (0⁺, dt·R(0⁺)) and that point; then secant steps on the last two iterates, in
    (log x, log(x + dt·R)) while the map is more than a factor 2 from |s| (far away R is a
    power law, on which that step is exact) and in x near the root; a bisection whenever a
    step leaves the bracket or the residual fails to halve. It stops when the residual is
    zero to 4 ulp of |s|, the bracket is 1e-13 relative, or a step moves by less than 1e-11
    relative (the secant's superlinear convergence then leaves the iterate much closer:
    measured within 2e-15·|s| of the root), after 200 evaluations at most.
    """
    s, dt, x = st.s, st.dt, st.x
    a = abs(s)
    if st.phase == 0:  # r = R(0⁺)
        if not a > dt * r:  # the Sgn case (NaN in, NaN out)
            return BackwardEuler(True, s * 0.0, s, dt, 0, 0.0, 0.0, 0.0, 0.0, 0.0)
        top = a - dt * r  # the root if R were R(0⁺) everywhere; R increasing: z ≤ top
        return BackwardEuler(False, top, s, dt, 1, dt * r, top, 0.0, 0.0, math.inf)
    if st.phase == 1:  # r = R(top); lo holds dt·R(0⁺) until the chord is drawn
        g = x + dt * r
        if abs(g - a) <= 8.9e-16 * a:
            return BackwardEuler(True, x if s > 0.0 else -x, s, dt, 0, 0.0, x, 0.0, 0.0, 0.0)
        chord = x * (a - st.lo) / (g - st.lo)
        return BackwardEuler(False, chord, s, dt, 2, 0.0, x, x, g, math.inf)
    lo, hi, last = st.lo, st.hi, st.last
    g = x + dt * r
    res = g - a
    done = abs(res) <= 8.9e-16 * a or st.phase >= 200  # zero to rounding: x is the root
    if res > 0.0:
        hi = x
    else:
        lo = x
    done = done or hi - lo <= 1e-13 * hi
    x_prev, g_prev = st.x_prev, st.g_prev
    if g == g_prev:
        nxt = 0.5 * (lo + hi)
    elif 0.5 * a < g < 2.0 * a and 0.5 * a < g_prev < 2.0 * a:
        nxt = x - res * (x - x_prev) / (g - g_prev)
    else:
        nxt = x * math.exp(math.log(a / g) * math.log(x / x_prev) / math.log(g / g_prev))
    if abs(res) > 0.5 * last:
        nxt = 0.5 * (lo + hi)
        last = math.inf
    else:
        last = abs(res)
    inside = lo < nxt < hi
    if not done and inside and abs(nxt - x) <= 1e-11 * x:
        x, done = nxt, True
    elif not done:
        x = nxt if inside else 0.5 * (lo + hi)
    if done:
        return BackwardEuler(True, x if s > 0.0 else -x, s, dt, 0, lo, hi, 0.0, 0.0, 0.0)
    return BackwardEuler(False, x, s, dt, st.phase + 1, lo, hi, st.x, g, last)
