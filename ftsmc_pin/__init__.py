"""ftsmc_pin: fixed-time sliding mode control with a fixed-time disturbance observer on Pinocchio."""

__version__ = "0.1.0"
