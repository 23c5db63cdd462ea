"""Controllers: the paper's FTSMC and the baselines, one per module, one shared base."""

from .base import Controller, ControllerSignals

__all__ = ["Controller", "ControllerSignals"]
