"""Every settling time of one FTSMC parameter set: the paper's bounds and the laws' own.

[`settling_time_report`][ftsmc_pin.settling.settling_time_report] gathers the closed forms
of [`ftsmc_pin.bounds`][ftsmc_pin.bounds] (T_Obs, T'_r, T'_s, the practical bounds and
residual sets) with what the compiled laws themselves give: the exact continuous-time settling
of the observer error and of the reaching phase (`observer_settling_time`,
`reaching_settling_time`) and the periods of the implicit scheme (`implicit_periods`). It is
what ``ftsmc-pin bounds`` prints. It lives above both the bounds and the laws, so that neither
imports the other's module back.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from . import bounds
from .controllers.ftsmc import implicit_periods, reaching_settling_time
from .observer import observer_settling_time
from .params import ObserverParams, SlidingParams


@dataclass(frozen=True)
class SettlingTimeReport:
    """All bounds for one parameter set (times in s, radii in rad/s or rad).

    Attributes:
        t_obs: T_Obs, Eq. (13).
        t_obs_eq12_worst_case: the worst case over Θ̃1(0) of Eq. (12)'s comparison system
            V̇1 = −β1V1^((p1+1)/2) − β2V1 − β3V1^((Υ+1)/2), by quadrature: what T_Obs bounds.
        t_obs_true_dynamics_worst_case: the worst case over Θ̃1(0) of the observer's true
            continuous error dynamics, which Eq. (12) simplifies (drops ℓ2ℓ3's linear term).
        t_reach: T'_r, Eq. (23) (Eq. 22 law, α4).
        t_reach_true_dynamics_worst_case: the worst case over s(0) of ṡ = −R(s) with the law's
            own reaching term and α6 = α6* (`reaching_settling_time`), for the reaching
            law the parameters select.
        t_slide: T'_s derived from Eq. (29) (2/κ2 + 2/(κ1(Ω − 1))).
        t_slide_printed: T'_s as printed (2/(κ1(Ω + 1)) + 2/κ2).
        t_total: T' = T'_r + T'_s, Eq. (24) with the derived T'_s.
        t_total_printed: Eq. (24) as printed.
        delta0: δ0 used in Eq. (34)–(41).
        t_reach1_practical: T'_r1, Eq. (39) (Eq. 30 law).
        t_reach_practical: T'_r, Eq. (41) (Eq. 30 law).
        t_total_practical: Eq. (41) + derived T'_s.
        residual_s_eq38: |s| radius of Eq. (38) [rad/s].
        residual_s: |s| radius of Φ, Eq. (40) [rad/s].
        residual_xi1: |Ξ1| radius from Eq. (29) and Lemma 1 [rad].
        reaching_law: the law the parameters select.
        dt: control period of the discrete-time view [s].
        discrete_s_max: largest |s(0)| and |Θ̃1(0)| of its grid [rad/s].
        implicit_reach_periods: periods the implicit (backward-Euler) reaching law takes to
            bring s to 0 exactly on the nominal loop (s_{k+1} = z_k), worst over the grid, with
            α6 = α6* (its smallest value, Eq. 19).
        implicit_reach_worst_s0: the |s(0)| of that worst case [rad/s].
        implicit_obs_periods: periods the implicit observer correction takes to bring Θ̃1 to 0
            exactly, worst over the grid.
        implicit_obs_worst_error0: the |Θ̃1(0)| of that worst case [rad/s].
    """

    t_obs: float
    t_obs_eq12_worst_case: float
    t_obs_true_dynamics_worst_case: float
    t_reach: float
    t_reach_true_dynamics_worst_case: float
    t_slide: float
    t_slide_printed: float
    t_total: float
    t_total_printed: float
    delta0: float
    t_reach1_practical: float
    t_reach_practical: float
    t_total_practical: float
    residual_s_eq38: float
    residual_s: float
    residual_xi1: float
    reaching_law: str
    dt: float
    discrete_s_max: float
    implicit_reach_periods: int
    implicit_reach_worst_s0: float
    implicit_obs_periods: int
    implicit_obs_worst_error0: float

    def as_dict(self) -> dict[str, float | str]:
        """Plain dict (for JSON)."""
        return asdict(self)

    def format(self) -> str:
        """Readable multi-line text with equation numbers and units."""
        rows = [
            ("Observer", None, None),
            ("T_Obs, Eq. 13", self.t_obs, "s"),
            ("  worst case of Eq. 12's comparison system", self.t_obs_eq12_worst_case, "s"),
            ("  worst case of the true error dynamics", self.t_obs_true_dynamics_worst_case, "s"),
            ("Controller, Eq. 22 law (α4)", None, None),
            ("T'_r, Eq. 23", self.t_reach, "s"),
            ("  worst case of ṡ = −R(s), the law's R, α6 = α6*",
             self.t_reach_true_dynamics_worst_case, "s"),
            ("T'_s, derived from Eq. 29 (2/κ2 + 2/(κ1(Ω−1)))", self.t_slide, "s"),
            ("T'_s, as printed (2/(κ1(Ω+1)) + 2/κ2)", self.t_slide_printed, "s"),
            ("T' = T'_r + T'_s, Eq. 24 (derived T'_s)", self.t_total, "s"),
            ("T', Eq. 24 as printed", self.t_total_printed, "s"),
            (f"Controller, Eq. 30 law (ψ, tanh), δ0 = {self.delta0:g}", None, None),
            ("T'_r1, Eq. 39", self.t_reach1_practical, "s"),
            ("T'_r, Eq. 41", self.t_reach_practical, "s"),
            ("T' = T'_r (Eq. 41) + T'_s", self.t_total_practical, "s"),
            ("|s| residual, Eq. 38", self.residual_s_eq38, "rad/s"),
            ("|s| residual Φ, Eq. 40", self.residual_s, "rad/s"),
            ("|Ξ1| residual, Eq. 29 + Lemma 1", self.residual_xi1, "rad"),
            (f"Discrete time, implicit scheme at dt = {self.dt:g} s, worst over a grid of "
             f"|x(0)| up to {self.discrete_s_max:g} rad/s", None, None),
            ("reaching law to s = 0 (α6 = α6*)", self.implicit_reach_periods, "periods"),
            ("  in seconds, beside T'_r above", self.implicit_reach_periods * self.dt, "s"),
            ("  from the worst |s(0)| of the grid", self.implicit_reach_worst_s0, "rad/s"),
            ("observer to Θ̃1 = 0", self.implicit_obs_periods, "periods"),
            ("  in seconds, beside T_Obs above", self.implicit_obs_periods * self.dt, "s"),
            ("  from the worst |Θ̃1(0)| of the grid", self.implicit_obs_worst_error0, "rad/s"),
        ]  # fmt: skip
        lines = [f"Settling-time bounds (reaching law of the parameters: {self.reaching_law})"]
        for label, value, unit in rows:
            if value is None:
                lines.append(label + ":")
            else:
                lines.append(f"  {label:<52s} {value:12.6g} {unit}")
        return "\n".join(lines)


def settling_time_report(
    observer: ObserverParams, sliding: SlidingParams, delta0: float = 0.5, dt: float = 1e-3
) -> SettlingTimeReport:
    """Every bound for one parameter set (worst joint for per-joint gains), and the
    discrete-time view of the implicit scheme at the control period ``dt``
    (`implicit_periods`)."""
    bounds._check_delta0(delta0)
    s_max = 1e6
    reach, reach_at, obs, obs_at = implicit_periods(observer, sliding, dt, s_max)
    return SettlingTimeReport(
        t_obs=bounds.t_obs(observer),
        t_obs_eq12_worst_case=bounds.t_obs_quadrature(observer),
        t_obs_true_dynamics_worst_case=observer_settling_time(observer),
        t_reach=bounds.t_reach(sliding),
        t_reach_true_dynamics_worst_case=reaching_settling_time(sliding),
        t_slide=bounds.t_slide(sliding),
        t_slide_printed=bounds.t_slide_printed(sliding),
        t_total=bounds.t_total(sliding),
        t_total_printed=bounds.t_total_printed(sliding),
        delta0=delta0,
        t_reach1_practical=bounds.t_reach1_practical(sliding, delta0),
        t_reach_practical=bounds.t_reach_practical(sliding, delta0),
        t_total_practical=bounds.t_total_practical(sliding, delta0),
        residual_s_eq38=bounds.residual_s_eq38(sliding, delta0),
        residual_s=bounds.residual_s(sliding, delta0),
        residual_xi1=bounds.residual_xi1(sliding, delta0),
        reaching_law=sliding.reaching_law,
        dt=float(dt),
        discrete_s_max=s_max,
        implicit_reach_periods=reach,
        implicit_reach_worst_s0=reach_at,
        implicit_obs_periods=obs,
        implicit_obs_worst_error0=obs_at,
    )
