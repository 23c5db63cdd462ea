"""A plain NumPy transcription of the paper's laws: the oracle of the compiled ones.

Written from the equations (paper §3–4 and the baselines' papers as the paper prints them),
vectorized over the joints, in the form the equations are printed in, not in the rearranged
form the compiled code uses:

* the FVECDO keeps Θ2 = ℓ2 Θ1, ℓ2⁻¹ Θ̇2 and d̂* = ℓ2⁻¹(ℓ1ℓ2 Θ̂1 + Θ̇2) of Eq. (9)–(10) (the
  linear correction grouped on Θ̃1, see `OracleFVECDO`);
* the FTSMC writes ψ, χ, φ and the sliding variable inline (Eq. 16, 19–21, 22, 30);
* Li & Cai keep k'(e^(ρ̄s) − 1)/(e^(ρ̄s) + 1) of Eq. (44);
* Boukattaya et al. keep M0 ÿ_d + C0 q̇ + G0 as −M0 (g − ÿ_d) (Eq. 56) and Eq. (57) per joint.

The sampled-data conventions are the package's documented ones (observer: explicit Euler for
Eq. 8, Θ̂1 integrates Θ̇1 exactly over the period, D̂a from the last period's difference;
Boukattaya's adaptation: forward Euler after the torque).
"""

from __future__ import annotations

import numpy as np


def _sign(x):
    return np.sign(x)


def _sig(x, a):
    return np.abs(x) ** a * np.sign(x)


def _chi(x):
    return np.abs(x + np.sign(x))


def _phi(x, p, lam, mu):
    return (p + lam * x**2) / (1.0 + mu * x**2)


class OracleFVECDO:
    """Eq. (8)–(10), sampled; ``g`` holds arrays of the observer gains (nv,)."""

    def __init__(self, g, dt, measured=False, xi2_hat0=None, theta1_hat0=None, implicit=False):
        self.g, self.dt, self.measured, self.implicit = g, dt, measured, implicit
        self.xi2_hat0, self.theta1_hat0 = xi2_hat0, theta1_hat0
        self.k = 0

    def update(self, xi2, drift, h, tau, xi2_dot=None):
        g, dt = self.g, self.dt
        if self.k == 0:
            self.xi2_hat = xi2.copy() if self.xi2_hat0 is None else self.xi2_hat0.copy()
            self.theta1 = xi2 - self.xi2_hat  # Eq. 9
            self.theta1_hat = (
                np.zeros_like(xi2) if self.theta1_hat0 is None else self.theta1_hat0.copy()
            )
            d_hat = np.zeros_like(xi2)
            if self.measured:
                theta1_dot = xi2_dot - (-g.l1 * self.xi2_hat + h @ tau)
                theta2_dot = g.l2 * theta1_dot
                d_star = (g.l1 * g.l2 * self.theta1_hat + theta2_dot) / g.l2
                d_hat = d_star - g.l1 * xi2 - drift
        else:
            theta1_old = self.theta1
            theta1_hat_old = self.theta1_hat
            tilde_old = theta1_old - theta1_hat_old
            # Eq. 8 by explicit Euler with h(x) and u of the previous instant.
            self.xi2_hat = self.xi2_hat + dt * (-g.l1 * self.xi2_hat + self.h_old @ tau)
            self.theta1 = xi2 - self.xi2_hat
            # Eq. 10: the ℓ2⁻¹ Θ̇2 = Θ̇1 term integrates to the change of Θ1; the others by Euler.
            # −ℓ2ℓ3Θ̂1 + ℓ3Θ2 (Θ2 = ℓ2Θ1, Eq. 9) is grouped as ℓ2ℓ3(Θ1 − Θ̂1) = ℓ2ℓ3Θ̃1: in the
            # printed grouping rounding leaves Θ̃1 ≈ 1e-17 where it is exactly 0, and the
            # discontinuous sign(Θ̃1) then kicks it to ±α1·dt — two exact transcriptions would
            # disagree by 1e-3 rad/s from rounding alone.
            rest = (
                g.l2 * g.l3 * tilde_old
                + g.alpha1 * _chi(tilde_old) ** _phi(tilde_old, g.p1, g.lambda1, g.mu1)
                * _sign(tilde_old)
                + g.alpha2 * tilde_old
                + g.alpha3 * _sig(tilde_old, g.upsilon)
            )  # fmt: skip
            if self.implicit:  # Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1], joint by joint
                z = np.array([
                    oracle_implicit(x, lambda y, gi=gi: oracle_error_rate(y, gi), gi.alpha1, dt)
                    for x, gi in zip(tilde_old, _joints(g, tilde_old.size), strict=True)
                ])  # fmt: skip
                self.theta1_hat = theta1_hat_old + (self.theta1 - theta1_old) + (tilde_old - z)
            else:
                self.theta1_hat = theta1_hat_old + (self.theta1 - theta1_old) + dt * rest
            if self.measured:
                theta1_dot = xi2_dot - (-g.l1 * self.xi2_hat + h @ tau)
                d_star = (g.l1 * g.l2 * self.theta1_hat + g.l2 * theta1_dot) / g.l2
                d_hat = d_star - g.l1 * xi2 - drift
            else:  # Eq. 10 at the previous instant with Θ̇2 ≈ ℓ2 ΔΘ1/dt
                theta2_dot = g.l2 * (self.theta1 - theta1_old) / dt
                d_star = (g.l1 * g.l2 * theta1_hat_old + theta2_dot) / g.l2
                d_hat = d_star - g.l1 * self.xi2_old - self.drift_old
        self.h_old, self.xi2_old, self.drift_old = h.copy(), xi2.copy(), drift.copy()
        self.k += 1
        self.d_hat = d_hat
        self.theta1_tilde = self.theta1 - self.theta1_hat
        return d_hat


class OracleFTSMC:
    """Eq. (16)–(22), (30) with the FVECDO; ``og``, ``sg`` hold observer and sliding gains
    (arrays (nv,)), ``sp`` the SlidingParams (law and options)."""

    def __init__(self, og, sg, sp, dt, t_obs, measured=False, theta1_hat0=None, implicit=False):
        self.sg, self.sp, self.t_obs, self.dt, self.implicit = sg, sp, t_obs, dt, implicit
        self.obs = OracleFVECDO(og, dt, measured, theta1_hat0=theta1_hat0, implicit=implicit)
        self.t0 = None

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        sg, sp = self.sg, self.sp
        e1, e2 = q - ref_q, v - ref_v  # Ξ1, Ξ2
        G = g_x - ref_a
        xi2_dot = None if a_meas is None else a_meas - ref_a
        d_hat = self.obs.update(e2, G, h, tau_applied, xi2_dot)
        if self.t0 is None:
            self.t0 = t
        s = e2 + sg.theta1 * _sig(e1, sg.omega) + sg.theta2 * np.tanh(e1 / sg.nu1)  # Eq. 16
        u_a = (
            G
            + d_hat
            + sg.theta1 * sg.omega * np.abs(e1) ** (sg.omega - 1) * e2
            + sg.theta2 / sg.nu1 * (1 - np.tanh(e1 / sg.nu1) ** 2) * e2
        )  # Eq. 21
        if t - self.t0 <= self.t_obs:  # Eq. 19
            alpha6 = sg.alpha6_star + np.abs(d_hat) + sg.eta
        else:
            alpha6 = sg.alpha6_star
        power = _chi(s) ** _phi(s, sg.p2, sg.lambda2, sg.mu2)
        if sp.high_degree_limit is not None:
            power = np.minimum(power, sp.high_degree_limit)
        if sp.reaching_law == "eq22":  # Eq. 22
            u_b = sg.alpha4 * power * _sign(s) + sg.alpha5 * s + alpha6 * _sign(s)
        else:  # Eq. 30
            psi = (1 + sg.c1 - 1 / (1 + sg.c2 * np.abs(s) ** sg.c3)) * sg.c4
            first = np.tanh(s / sg.nu1) if sp.smooth_sign else _sign(s)
            u_b = psi * power * first + sg.alpha5 * s + alpha6 * np.tanh(s / sg.nu1)
        if self.implicit:  # u_b = (s − z)/dt with z + dt·R(z) ∋ s, joint by joint
            z = np.array([
                oracle_implicit(
                    si, lambda x, a6=a6, gi=gi: oracle_reaching(x, a6, gi, sp),
                    oracle_reaching_at_zero(a6, gi, sp), self.dt,
                )
                for si, a6, gi in zip(s, alpha6, _joints(sg, s.size), strict=True)
            ])  # fmt: skip
            u_b = (s - z) / self.dt
        self.s = s
        return -h_inv @ (u_a + u_b)  # Eq. 20


class OracleBoukattaya:
    """Eq. (55)–(57); ``p`` is a BoukattayaParams."""

    def __init__(self, p, nv, dt):
        self.p, self.dt = p, dt
        self.b = np.array([[p.b0_init] * nv, [p.b1_init] * nv, [p.b2_init] * nv], dtype=float)

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        p = self.p
        e1, e2 = q - ref_q, v - ref_v
        s = e1 + p.b1 * _sig(e1, p.alpha) + p.b2 * _sig(e2, p.beta)  # Eq. 55
        nq, nv2 = np.linalg.norm(q), float(np.sum(v * v))
        K = self.b[0] + self.b[1] * nq + self.b[2] * nv2 + p.xi
        sw = np.tanh(s / p.boundary_layer) if p.boundary_layer > 0 else np.sign(s)
        # Eq. 56: M0 ÿ_d + C0 q̇ + G0 = M0 (ÿ_d − g) since C0 q̇ + G0 = −M0 g.
        eq = (
            np.abs(e2) ** (2 - p.beta) * np.sign(e2)
            * (1 + p.b1 * p.alpha * np.abs(e1) ** (p.alpha - 1)) / (p.b2 * p.beta)
        )  # fmt: skip
        u = h_inv @ (ref_a - g_x) - h_inv @ eq - h_inv @ (p.k * s + K * sw)
        rate = np.abs(s) * np.abs(e2) ** (p.beta - 1)  # Eq. 57
        self.b = self.b + self.dt * np.array(
            [p.lambda0 * rate, p.lambda1 * rate * nq, p.lambda2 * rate * nv2]
        )
        self.s = s
        return u


def _reaching_li(s, p):
    x = np.clip(p.rho * s, -700.0, 700.0)  # e^x overflows beyond; the fraction is ±1 there
    return p.c1 * _sig(s, p.o1) + p.c2 * _sig(s, p.o2) + p.k * (np.exp(x) - 1) / (np.exp(x) + 1)


class OracleLiCai:
    """Eq. (43)–(45); ``p`` is a LiCaiParams."""

    def __init__(self, p):
        self.p = p

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        p = self.p
        e1, e2 = q - ref_q, v - ref_v
        z = e2 + p.a1 * _sig(e1, p.b1)
        s = _sig(e1, p.b1) + p.a2 * p.b2 / (2 * p.b2 - 1) * _sig(z, 2 - 1 / p.b2)  # Eq. 43
        phi_bar = _sig(z, 1 / p.b2) / p.a2 + p.a1 * p.b2 / (2 * p.b2 - 1) * z  # Eq. 45
        G = g_x - ref_a
        inner = G + p.a1 * p.b1 * np.abs(e1) ** (p.b1 - 1) * (phi_bar / p.a1 + e2)
        self.s = s
        return -h_inv @ (inner + _reaching_li(s, p))  # Eq. 44


class OracleYangYang:
    """Eq. (46)–(47) with the variant's equivalent term; ``p`` is a YangYangParams."""

    def __init__(self, p):
        self.p = p

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        p = self.p
        e1, e2 = q - ref_q, v - ref_v
        s = e1 + p.a1 * _sig(e1, p.b1) + p.a2 * _sig(e2, p.b2)  # Eq. 46
        d = 1 + p.a1 * p.b1 * np.abs(e1) ** (p.b1 - 1)
        if p.variant == "as_printed":
            eq = -_sig(e2 * d, 2 - p.b2) / (p.a2 * p.b2)
        elif p.variant == "sign_fixed":
            eq = _sig(e2 * d, 2 - p.b2) / (p.a2 * p.b2)
        else:  # derived: ṡ = 0 without the reaching part
            eq = d * e2 / (p.a2 * p.b2 * np.abs(e2) ** (p.b2 - 1) + (e2 == 0))
        self.s = s
        return -h_inv @ (g_x - ref_a + eq + _reaching_li(s, p))


class OracleStandIn:
    """The variable-exponent stand-in: s = Ξ2 + cΞ1, u = −h⁻¹[G + cΞ2 + R(s)]."""

    def __init__(self, p):
        self.p = p

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        p = self.p
        e1, e2 = q - ref_q, v - ref_v
        s = e2 + p.c * e1
        a = (p.p + p.lam * s**2) / (1 + p.mu * s**2)
        reach = p.k1 * _sig(s, a) + p.k2 * _sig(s, p.b) + p.k * np.tanh(p.rho * s / 2)
        self.s = s
        return -h_inv @ (g_x - ref_a + p.c * e2 + reach)


class OracleComputedTorque:
    """τ = M0 (ÿ_d − Kp Ξ1 − Kd Ξ2) + C0 q̇ + G0 with C0 q̇ + G0 = −M0 g."""

    def __init__(self, kp, kd):
        self.kp, self.kd = kp, kd

    def update(self, t, q, v, ref_q, ref_v, ref_a, g_x, h, h_inv, tau_applied, a_meas=None):
        self.s = np.full(q.shape, np.nan)
        return h_inv @ (ref_a - self.kp * (q - ref_q) - self.kd * (v - ref_v)) - h_inv @ g_x


# --- implicit (backward-Euler) discretization ------------------------------------------------
# Written from the inclusion z + dt·R(z) ∋ s with R the printed reaching term (Eq. 30 or 22)
# and F of the observer error (Eq. 9–10), Sgn(0) = [−1, 1], solved by scipy's brentq: an
# independent check of the compiled secant solve (functions.backward_euler_step) that
# ftsmc.implicit_sliding and observer.implicit_error_step share.


def oracle_reaching(s, alpha6, sg, sp):
    """R(s) of Eq. (30) (or Eq. 22) for one joint, s ≠ 0; ``sg`` holds scalar gains."""
    power = _chi(s) ** _phi(s, sg.p2, sg.lambda2, sg.mu2)
    if sp.high_degree_limit is not None:
        power = min(power, sp.high_degree_limit)
    if sp.reaching_law == "eq22":
        return sg.alpha4 * power * _sign(s) + sg.alpha5 * s + alpha6 * _sign(s)
    psi = (1 + sg.c1 - 1 / (1 + sg.c2 * abs(s) ** sg.c3)) * sg.c4
    first = np.tanh(s / sg.nu1) if sp.smooth_sign else _sign(s)
    return psi * power * first + sg.alpha5 * s + alpha6 * np.tanh(s / sg.nu1)


def oracle_reaching_at_zero(alpha6, sg, sp):
    """R(0⁺), the half-height of Sgn's jump of R at 0: c1c4 (Eq. 30), α4 + α6 (Eq. 22), 0
    with smooth_sign (χ(0⁺)^φ(0) = 1, ψ(0) = c1c4, tanh(0) = 0)."""
    if sp.reaching_law == "eq22":
        return sg.alpha4 + alpha6
    return 0.0 if sp.smooth_sign else sg.c1 * sg.c4


def oracle_error_rate(x, g):
    """F(x) of the observer error (dΘ̃1/dt = −F), x ≠ 0, scalar gains ``g``."""
    return (
        g.l2 * g.l3 * x
        + g.alpha1 * _chi(x) ** _phi(x, g.p1, g.lambda1, g.mu1) * _sign(x)
        + g.alpha2 * x
        + g.alpha3 * _sig(x, g.upsilon)
    )


def _joints(gains, nv):
    """Per-joint scalar views of a gains object whose fields are arrays (nv,)."""
    from types import SimpleNamespace

    names = [n for n in vars(gains) if not n.startswith("_")]
    return [SimpleNamespace(**{n: float(np.asarray(getattr(gains, n))[i]) for n in names})
            for i in range(nv)]  # fmt: skip


def oracle_implicit(s, rate, rate0, dt):
    """The z with z + dt·rate(z) ∋ s, rate odd and increasing with rate(0⁺) = rate0."""
    from scipy.optimize import brentq

    a = abs(s)
    if a <= dt * rate0:
        return 0.0
    x = brentq(lambda x: x + dt * rate(x) - a, 0.0, a, xtol=1e-300, rtol=4 * np.finfo(float).eps,
               maxiter=500)  # fmt: skip
    return x if s > 0 else -x
