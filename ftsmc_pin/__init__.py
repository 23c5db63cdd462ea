"""ftsmc_pin: fixed-time sliding mode control with a fixed-time disturbance observer.

The paper's FTSMC (Eq. 16-22, 30) fed by one FVECDO per joint (Eq. 8-10), on any robot
described by a URDF through Pinocchio, with the paper's baselines, a sampled-data simulator,
metrics, plots and a meshcat viewer.
"""

__version__ = "0.1.0"
