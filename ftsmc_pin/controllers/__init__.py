"""Controllers: the paper's FTSMC and the baselines, one per module, one shared base.

* `ftsmc` — the proposed FTSMC + FVECDO (Eq. 16-22, 30).
* `boukattaya` — Boukattaya et al. (Eq. 55-57), Example 2's baseline.
* `li_cai`, `yang_yang` — Example 1's baselines (Eq. 43-47).
* `variable_exponent` — a variable-exponent stand-in (not Moulay et al.'s law).
* `computed_torque` — a classical computed-torque PD, as a sanity reference.
"""

from .base import Controller, ControllerSignals

__all__ = ["Controller", "ControllerSignals"]
