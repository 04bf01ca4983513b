"""The granflow DEM: Hertz-Mindlin soft spheres in numba (the paper's Sec. II B, Appendix B).

``ParticleSystem`` is the low-level API (explicit particles, walls, gravity);
``DEMSolver`` runs a scene through the shared Solver interface; ``DEMConfig`` holds the
speed knobs.
"""

from .config import DEMConfig
from .particles import ParticleSystem
from .walls import CylinderWall, PlaneWall

__all__ = ["CylinderWall", "DEMConfig", "ParticleSystem", "PlaneWall"]
