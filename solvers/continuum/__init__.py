"""Depth-averaged continuum model of the paper's Eqs. (2)-(6)."""

from .config import ContinuumConfig

__all__ = ["ContinuumConfig"]
