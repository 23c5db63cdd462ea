"""Typed, validated gains of the FVECDO observer (Eq. 8–10) and of the FTSMC law (Eq. 16–30).

Every gain is a scalar (the same for every joint) or a tuple with one value per joint, and
[`ObserverParams.broadcast`][ftsmc_pin.params.ObserverParams.broadcast] /
[`SlidingParams.broadcast`][ftsmc_pin.params.SlidingParams.broadcast] turn them into arrays of
length ``nv``. Each gain declares its range and why the paper's proofs need it (a
[`GainRange`][ftsmc_pin.gains.GainRange]); ``__post_init__`` checks every gain against it
([`check_ranges`][ftsmc_pin.gains.check_ranges]), then the constraints between gains
(λ1 > p1·μ1, λ2 > p2·μ2, c1 < 1/c4), and raises
[`InvalidParameter`][ftsmc_pin.errors.InvalidParameter] with a message naming the gain, the
constraint and why it matters. The checks of numbers, gains, broadcasting and unknown keys
(raising [`ScenarioError`][ftsmc_pin.errors.ScenarioError]) are those of `ftsmc_pin.validation`,
shared with the baselines' parameters.

Presets [`example1`][ftsmc_pin.params.example1] and [`example2`][ftsmc_pin.params.example2] return
the gains printed in §4 of the paper
(identical for both examples, except Ω; see [`example2`][ftsmc_pin.params.example2]).
"""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass, replace
from typing import Annotated, Any, ClassVar, Literal, TypeVar

import numpy as np

from .errors import InvalidParameter
from .gains import GainRange, check_ranges, gain_fields
from .interfaces import FloatArray
from .validation import Gain, ParamSet, broadcast, flag, is_real, reject_unknown_keys, values

ReachingLaw = Literal["eq30", "eq22"]
REACHING_LAWS: tuple[str, ...] = ("eq30", "eq22")

_P = TypeVar("_P", bound="_GainSet")

#: The range of the observer's positive gains, and why (every one enters Eq. 12).
_OBSERVER_GAIN = GainRange.positive(
    why="(Eq. 8–10): every observer gain enters the Lyapunov bound Eq. 12 with a positive sign"
)

#: The range of the sliding variable's and reaching law's positive gains, and why.
_SLIDING_GAIN = GainRange.positive(
    why="(Eq. 16–19): every gain of the sliding variable and of the reaching law enters the "
    "Lyapunov bounds Eq. 27/29 with a positive sign"
)

#: The range of ψ's rates c2, c3 (Eq. 30), and why.
_PSI_GAIN = GainRange.positive(
    why="(after Eq. 30): ψ(s) must rise from c1·c4 at s = 0 to (1 + c1)·c4 far away"
)


class _GainSet(ParamSet):
    """What the observer and sliding gains add to `ParamSet`.

    Gains that may be per joint (all of the same length), `with_overrides`,
    `as_dict` and broadcasting to arrays of shape (nv,).
    """

    #: Names of the gains that may be per joint (declared ``Gain`` with a range, found by type:
    #: [`gain_fields`][ftsmc_pin.gains.gain_fields]), so a new gain is one declared field.
    _gain_fields: ClassVar[tuple[str, ...]] = ()

    def _normalize(self) -> None:
        """Store every gain field as a `Gain`; per-joint ones agree."""
        self._gains(*self._gain_fields)
        per_joint = {
            n: len(getattr(self, n))
            for n in self._gain_fields
            if isinstance(getattr(self, n), tuple)
        }
        if len(set(per_joint.values())) > 1:
            raise InvalidParameter(
                "per-joint gains",
                per_joint,
                "every per-joint gain must have the same length (one value per joint)",
            )

    @property
    def n_joints(self) -> int | None:
        """Length of the per-joint gains, or ``None`` when every gain is a scalar."""
        for name in self._gain_fields:
            gain = getattr(self, name)
            if isinstance(gain, tuple):
                return len(gain)
        return None

    def vector(self, name: str, nv: int) -> FloatArray:
        """Gain ``name`` as an array of shape (nv,)."""
        if name not in self._gain_fields:
            raise InvalidParameter(
                "gain name", name, "valid gains are: " + ", ".join(self._gain_fields)
            )
        return broadcast(name, getattr(self, name), nv)

    def with_overrides(self: _P, **changes: Any) -> _P:
        """A copy with some fields changed (validated again).

        Raises:
            ScenarioError: a name is not a field (the valid names are listed).
            InvalidParameter: a value violates a constraint.
        """
        reject_unknown_keys(self._what, changes.keys(), self.field_names())
        return replace(self, **changes)  # type: ignore[type-var]

    def as_dict(self) -> dict[str, Any]:
        """Field values as plain Python (tuples become lists), suitable for JSON/TOML."""
        out: dict[str, Any] = {}
        for name in self.field_names():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out


@dataclass(frozen=True)
class ObserverParams(_GainSet):
    r"""Gains of the FVECDO, Eq. (8)–(10). Defaults: the values printed in §4 (both examples).

    Attributes:
        l1: ℓ1 > 0, pole of the auxiliary system Eq. (8) [1/s].
        l2: ℓ2 > 0, output gain Θ2 = ℓ2 Θ1, Eq. (9) [-].
        l3: ℓ3 > 0; ℓ2ℓ3 is the linear gain of the error dynamics [1/s].
        alpha1: α1 > 0, gain of the variable-exponent term χ(Θ̃1)^φ(Θ̃1) sign(Θ̃1) [rad/s²].
        alpha2: α2 > 0, linear gain [1/s].
        alpha3: α3 > 0, gain of sig(Θ̃1)^Υ.
        p1: p1 > 1, exponent of φ at the origin.
        lambda1: λ1 > 0 with λ1 > p1 μ1 (so φ ≥ p1; φ → λ1/μ1 far away).
        mu1: μ1 > 0.
        upsilon: Υ ∈ (0, 1), the finite-time exponent.
    """

    l1: Annotated[Gain, _OBSERVER_GAIN] = 0.03
    l2: Annotated[Gain, _OBSERVER_GAIN] = 12.0
    l3: Annotated[Gain, _OBSERVER_GAIN] = 21.0
    alpha1: Annotated[Gain, _OBSERVER_GAIN] = 1.0
    alpha2: Annotated[Gain, _OBSERVER_GAIN] = 1.0
    alpha3: Annotated[Gain, _OBSERVER_GAIN] = 1.0
    p1: Annotated[
        Gain,
        GainRange.above(
            1.0,
            symbol="p1",
            why="(after Eq. 10): the 2/(β1(p1 − 1)) term of T_Obs (Eq. 13) is the fixed-time "
            "part and is infinite for p1 ≤ 1",
        ),
    ] = 1.3
    lambda1: Annotated[Gain, _OBSERVER_GAIN] = 0.4
    mu1: Annotated[Gain, _OBSERVER_GAIN] = 0.1
    upsilon: Annotated[
        Gain,
        GainRange.between(
            0.0,
            1.0,
            symbol="Υ",
            why="(Eq. 10): the sig(Θ̃1)^Υ term gives finite-time convergence near the origin "
            "and the ln term of T_Obs (Eq. 13) requires Υ < 1",
        ),
    ] = 0.6

    _what: ClassVar[str] = "observer"

    def __post_init__(self) -> None:
        self._normalize()
        check_ranges(self)
        lam, p, mu = values(self.lambda1), values(self.p1), values(self.mu1)
        self._check(
            "lambda1",
            bool(np.all(lam > p * mu)),
            f"needs λ1 > p1·μ1 (= {np.max(p * mu):g}) (after Eq. 10): otherwise φ(Θ̃1) drops "
            "below p1 away from the origin and the step φ ≥ p1 of Eq. 12 fails",
        )

    def broadcast(self, nv: int) -> ObserverArrays:
        """All gains as arrays of shape (nv,)."""
        return ObserverArrays(**{n: self.vector(n, nv) for n in self._gain_fields})


@dataclass(frozen=True)
class SlidingParams(_GainSet):
    r"""Gains of the sliding variable (Eq. 16) and the reaching law (Eq. 18–22, 30).

    Defaults: Example 1 as printed in §4, with η = 2 (see [`example1`][ftsmc_pin.params.example1]).

    Attributes:
        theta1: ϑ1 > 0, gain of sig(Ξ1)^Ω in s (Eq. 16) [1/s].
        theta2: ϑ2 > 0, gain of tanh(Ξ1/ν1) in s [rad/s].
        omega: Ω > 1, exponent of Eq. 16.
        nu1: ν1 ∈ (0, 1), boundary-layer width of tanh in Eq. 16 and Eq. 30 [rad, rad/s].
        alpha4: α4 > 0, gain of χ(s)^φ(s) sign(s) in the Eq. 22 form only (Eq. 30 replaces
            it by ψ(s)). The paper gives none (its lists are for Eq. 30); the default 1.0 is
            a neutral unit gain like α5. Set α4 = c1·c4 (ψ's lower bound ι) to compare the
            Eq. 22 and Eq. 30 bounds like for like.
        alpha5: α5 > 0, linear gain of the reaching law [1/s].
        alpha6_star: α6* > 0, switching gain after T_Obs (Eq. 19) [rad/s²].
        p2: p2 > 1, exponent of φ(s) at the origin.
        lambda2: λ2 > 0 with λ2 > p2 μ2.
        mu2: μ2 > 0.
        c1: c1 ∈ (0, 1/c4) so that ψ(0) = c1·c4 ∈ (0, 1) (Eq. 30).
        c2: c2 > 0 (Eq. 30).
        c3: c3 > 0 (Eq. 30).
        c4: c4 > 1 (Eq. 30).
        eta: η ≥ 0, bound of the lumped disturbance |D_a| ≤ η (Assumption 2), added to α6
            before T_Obs (Eq. 19) [rad/s²]. Not given by the paper (PAPER-NOTES item 3).
        reaching_law: ``"eq30"`` (default, the law the paper simulates:
            ψ(s)χ(s)^φ(s) sign(s) + α5 s + α6 tanh(s/ν1)) or ``"eq22"`` (the form the proofs
            use: α4 χ(s)^φ(s) sign(s) + α5 s + α6 sign(s)).
        smooth_sign: with ``"eq30"``, also replace the first term's sign(s) by tanh(s/ν1)
            (PAPER-NOTES item 8: the printed law keeps a jump of ≈ 2 c1 c4 at s = 0). A
            variant offered beside the printed law; ``False`` is as printed.
        high_degree_limit: optional saturation L > 1 of χ(s)^φ(s), which grows like
            |s|^(λ2/μ2) far away and makes the sampled loop overshoot beyond some |s(0)|
            (PAPER-NOTES item 9). ``None`` (default) is as printed. Saturating keeps
            convergence but the fixed-time bounds then hold only while χ^φ ≤ L.
        allow_omega_below_one: explicit opt-in to Ω ≤ 1 (the printed Ω = 0.4 of Example 2).
    """

    theta1: Annotated[Gain, _SLIDING_GAIN] = 1.5
    theta2: Annotated[Gain, _SLIDING_GAIN] = 0.3
    omega: Annotated[
        Gain,
        GainRange.above(
            1.0,
            symbol="Ω",
            why="(after Eq. 16): the term ϑ1·Ω·|Ξ1|^(Ω−1)·Ξ2 of u_a (Eq. 21/53) is unbounded as "
            "Ξ1 → 0 when Ω < 1 (the singularity the design avoids) and the fixed-time term "
            "2/(κ1(Ω − 1)) of T'_s is infinite at Ω = 1. Use Ω > 1 (Example 1 uses 1.2); to "
            "reproduce the printed Example 2 value 0.4 anyway, set allow_omega_below_one = true",
        ),
    ] = 1.2
    nu1: Annotated[
        Gain,
        GainRange.between(
            0.0,
            1.0,
            log=True,
            symbol="ν1",
            why="(after Eq. 16): ν1 is the width of the tanh boundary layer; the residual set "
            "grows with ϑ2·ϖ·ν1 (Eq. 29) and α6·ϖ·ν1 (Eq. 31)",
        ),
    ] = 0.001
    alpha4: Annotated[Gain, _SLIDING_GAIN] = 1.0
    alpha5: Annotated[Gain, _SLIDING_GAIN] = 1.0
    alpha6_star: Annotated[Gain, _SLIDING_GAIN] = 0.6
    p2: Annotated[
        Gain,
        GainRange.above(
            1.0,
            symbol="p2",
            why="(after Eq. 18): the 2/(β4(p2 − 1)) term of T'_r (Eq. 23) is the fixed-time "
            "part and is infinite for p2 ≤ 1",
        ),
    ] = 1.25
    lambda2: Annotated[Gain, _SLIDING_GAIN] = 0.25
    mu2: Annotated[Gain, _SLIDING_GAIN] = 0.1
    c1: Annotated[
        Gain,
        GainRange.between(
            0.0,
            1.0,
            symbol="c1",
            why="(Eq. 30): ψ(0) = ι = c1·c4 must be positive, it is the gain κ3 of the bounds "
            "Eq. 33–41, and below 1 (c1 < 1/c4 with c4 > 1)",
        ),
    ] = 0.4
    c2: Annotated[Gain, _PSI_GAIN] = 5.0
    c3: Annotated[Gain, GainRange.positive(log=False, why=_PSI_GAIN.why)] = 0.5
    c4: Annotated[
        Gain,
        GainRange.above(
            1.0,
            symbol="c4",
            why="(after Eq. 30): far from s = 0, ψ → (1 + c1)·c4 > 1 speeds up the reaching phase",
        ),
    ] = 1.5
    eta: Annotated[
        Gain,
        GainRange.non_negative(
            symbol="η",
            why=": η bounds |D_a| (Assumption 2) and is added to α6 before T_Obs (Eq. 19)",
        ),
    ] = 2.0
    reaching_law: ReachingLaw = "eq30"
    smooth_sign: bool = False
    high_degree_limit: (
        Annotated[
            float,
            GainRange.above(
                1.0,
                log=True,
                why="(χ(s)^φ(s) ≥ 1 for s ≠ 0, so a limit ≤ 1 would replace the whole term by "
                "a constant); use None for the printed law",
            ),
        ]
        | None
    ) = None
    allow_omega_below_one: bool = False

    _what: ClassVar[str] = "sliding"

    def __post_init__(self) -> None:
        self._normalize()
        if self.reaching_law not in REACHING_LAWS:
            raise InvalidParameter(
                "reaching_law",
                self.reaching_law,
                "must be 'eq30' (ψ(s) and tanh, the simulated law) or 'eq22' (α4 and sign, "
                "the law of the proofs)",
            )
        for name in ("smooth_sign", "allow_omega_below_one"):
            flag(name, getattr(self, name))
        if self.high_degree_limit is not None:
            self._check(
                "high_degree_limit", is_real(self.high_degree_limit), "must be a number or None"
            )
            self._reals("high_degree_limit")
        # Ω ≤ 1 is allowed with the explicit opt-in only, which relaxes its range to Ω > 0
        check_ranges(self, skip=("omega",) if self.allow_omega_below_one else ())
        if self.allow_omega_below_one:
            self._positive(("omega",), "must be > 0 even with the opt-in")
        lam, p, mu = values(self.lambda2), values(self.p2), values(self.mu2)
        self._check(
            "lambda2",
            bool(np.all(lam > p * mu)),
            f"needs λ2 > p2·μ2 (= {np.max(p * mu):g}) (after Eq. 18): otherwise φ(s) drops "
            "below p2 away from the origin and the step φ ≥ p2 of Eq. 26/32 fails",
        )
        c1, c4 = values(self.c1), values(self.c4)
        self._check(
            "c1",
            bool(np.all(c1 < 1.0 / c4)),
            f"needs c1 < 1/c4 (= {np.min(1.0 / c4):g}) (after Eq. 30): near s = 0, "
            "ψ → ι = c1·c4 < 1 is what reduces the chattering",
        )

    def broadcast(self, nv: int) -> SlidingArrays:
        """All numeric gains as arrays of shape (nv,)."""
        return SlidingArrays(**{n: self.vector(n, nv) for n in self._gain_fields})


def _arrays_of(cls: type[_GainSet], name: str) -> type:
    """Set ``cls._gain_fields`` (its gains that may be per joint, found by type) and return the
    frozen dataclass ``name`` of those gains broadcast to arrays of shape (nv,) (what
    ``broadcast`` returns)."""
    cls._gain_fields = tuple(f.name for f in gain_fields(cls) if f.per_joint)
    arrays = make_dataclass(name, [(n, "FloatArray") for n in cls._gain_fields], frozen=True)
    arrays.__doc__ = f"`{cls.__name__}`'s gains broadcast to arrays of shape (nv,)."
    arrays.__module__ = __name__
    return arrays


ObserverArrays = _arrays_of(ObserverParams, "ObserverArrays")
SlidingArrays = _arrays_of(SlidingParams, "SlidingArrays")


def example1() -> tuple[ObserverParams, SlidingParams]:
    """Gains of Example 1 (single inverted pendulum, §4.1), as printed.

    η is not printed (PAPER-NOTES item 3). The default η = 2 rad/s² is the exact supremum
    of Example 1's lumped disturbance D_a = sin(10 x1) + cos(x2) (Eq. 42), so Assumption 2
    holds with no slack. α4 (Eq. 22 form only) keeps its neutral default 1.0.
    """
    return ObserverParams(), SlidingParams(eta=2.0)


def example2(printed_omega: bool = False) -> tuple[ObserverParams, SlidingParams]:
    """Gains of Example 2 (two-link arm, §4.2), per joint the same as Example 1.

    Ω: the paper prints Ω = 0.4, which violates its own constraint Ω > 1 (Eq. 16) and
    makes the term ϑ1·Ω·|Ξ1|^(Ω−1)·Ξ2 of Eq. 53 unbounded as Ξ1 → 0 (PAPER-NOTES item 1).
    This preset therefore uses Ω = 1.2, Example 1's value; ``printed_omega=True`` returns
    the printed 0.4 with the explicit opt-in ``allow_omega_below_one=True``.

    η is not printed (PAPER-NOTES item 3). The default η = 2 rad/s²: the external torque of
    Eq. 50 maps to |M0⁻¹ τ_d| ≤ 1.43 rad/s² (joint 1) and 1.13 rad/s² (joint 2) over all
    q2 and t (computed from Eq. 49's nominal M0), and the remaining ≈ 0.6 rad/s² is a
    margin for the model error ΔM, ΔZ, ΔG, which the paper does not give (item 4). η only
    acts before T_Obs (Eq. 19).

    Args:
        printed_omega: return Ω = 0.4 as printed (with the opt-in) instead of 1.2.
    """
    observer = ObserverParams()
    if printed_omega:
        return observer, SlidingParams(omega=0.4, eta=2.0, allow_omega_below_one=True)
    return observer, SlidingParams(omega=1.2, eta=2.0)


#: Presets by name, for the CLI and scenario files.
def example2_printed() -> tuple[ObserverParams, SlidingParams]:
    """Example 2 with Ω = 0.4 as printed, with its explicit opt-in ``allow_omega_below_one``
    ([`example2`][ftsmc_pin.params.example2] with ``printed_omega=True``; PAPER-NOTES item 1)."""
    return example2(printed_omega=True)


#: The named FTSMC presets: the one table read by scenario files (``preset = "..."``),
#: [`preset`][ftsmc_pin.params.preset] and ``FTSMC.from_preset``.
PRESETS = {"example1": example1, "example2": example2, "example2_printed": example2_printed}


def preset(name: str) -> tuple[ObserverParams, SlidingParams]:
    """Gains of a named preset (a key of `PRESETS`: ``"example1"``, ``"example2"``,
    ``"example2_printed"``)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise InvalidParameter(
            "preset", name, "unknown preset; valid names are: " + ", ".join(PRESETS)
        ) from None
