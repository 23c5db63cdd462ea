"""The controller interface shared by the FTSMC and every baseline.

A controller sees only a :class:`~ftsmc_pin.interfaces.Measurement`, a
:class:`~ftsmc_pin.interfaces.ReferenceSample` and the nominal
:class:`~ftsmc_pin.interfaces.ControlModel`; it never sees the simulator or the true plant,
so the same object can run on a simulated plant, a recorded log or a real robot.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample

#: The parameter class of a :class:`StatelessController`.
P = TypeVar("P")


@dataclass
class ControllerSignals:
    """Internal signals a controller exposes for logging after each :meth:`Controller.update`.

    Arrays have shape (nv,); a signal a controller does not have is all NaN.

    Attributes:
        s: sliding variable (Eq. 16 for the FTSMC).
        d_hat: estimate of the lumped disturbance D̂a (Eq. 10) [rad/s²].
        obs_error: observer error Θ̃1 = Θ1 − Θ̂1 (Eq. 10) [rad/s].
    """

    s: FloatArray
    d_hat: FloatArray
    obs_error: FloatArray

    @classmethod
    def empty(cls, nv: int) -> ControllerSignals:
        """All-NaN signals for ``nv`` joints."""
        nan = np.full(nv, np.nan)
        return cls(s=nan.copy(), d_hat=nan.copy(), obs_error=nan.copy())


class Controller(ABC):
    """Base class: ``reset()`` then one ``update()`` per control period.

    Subclasses set :attr:`name` (a short identifier used in file names and metrics) and fill
    :attr:`signals` in :meth:`update`.

    Args:
        nv: number of controlled joints.
        dt: control period [s].
    """

    name: str = "controller"
    label: str = "controller"

    def __init__(self, nv: int, dt: float) -> None:
        if nv < 1:
            raise ValueError(f"nv must be >= 1, got {nv}")
        if not dt > 0:
            raise ValueError(f"control period dt must be > 0 s, got {dt}")
        self.nv = int(nv)
        self.dt = float(dt)
        self.signals = ControllerSignals.empty(self.nv)

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial internal state (observer states, adaptive gains...)."""

    @abstractmethod
    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """Compute the joint torque command for this control period.

        Args:
            measurement: measured state at time ``measurement.t``.
            reference: desired motion at the same instant.
            model: the nominal model (g(x), h(x)).

        Returns:
            Torque command, shape (nv,) [N·m].
        """


class StatelessController(Controller, Generic[P]):
    """A static control law u(measurement, reference, model): no state besides its gains.

    Subclasses set :attr:`params_type`, the frozen parameter class whose defaults are used
    when ``params`` is ``None``.

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains; ``params_type()`` by default.
    """

    #: Parameter class; ``params_type()`` gives the default gains.
    params_type: type[P]

    def __init__(self, nv: int, dt: float, params: P | None = None) -> None:
        super().__init__(nv, dt)
        self.params: P = params if params is not None else self.params_type()

    def reset(self) -> None:
        """No internal state: only clears the logged signals."""
        self.signals.s[:] = np.nan
