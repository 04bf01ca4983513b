"""Named scenes (the paper's benchmark, Cui et al. 2022, and its variants) and scene loading."""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable
from pathlib import Path

from .scene import CoulombFriction, InletSwitch, Material, MuIbFriction, Obstacle, Polygon, Scene

__all__ = ["PRESETS", "load_scene", "preset"]

_PAPER_CYLINDER = Obstacle(center=(0.300, 0.100), diameter=0.028)
_PAPER_RUN_OUT = [InletSwitch(t=1.0, on=False)]
BULK_SOLID_FRACTION = 0.46
"""Solid fraction of the DEM's dense flowing layer on the obstacle-free chute (default
reduced model, x = 0.28-0.32 m; ``benchmarks/dem_inlet.py``, ``docs/density.md``)."""


def _paper_2022() -> Scene:
    """Sec. II C continuum benchmark: 40 deg chute, delta = 18 deg, inlet off at 1.0 s."""
    return Scene(
        name="paper-2022",
        obstacles=[_PAPER_CYLINDER],
        inlet_schedule=_PAPER_RUN_OUT,
        friction=CoulombFriction(delta_deg=18.0),
        t_end=1.3,
    )


def _paper_2022_mu_ib() -> Scene:
    """Fig. 22: the mu(I_b) law with mu1 = 0.3939, mu2 = 0, I_b1 = 1.0, I_b2 = 1.1."""
    return _paper_2022().model_copy(
        update={"name": "paper-2022-mu-ib", "friction": MuIbFriction(), "t_end": 1.0,
                "inlet_schedule": []}
    )


def _paper_2022_tan_21_5() -> Scene:
    """Fig. 22 reference: constant mu = tan(21.5 deg) = 0.3939."""
    return _paper_2022().model_copy(
        update={"name": "paper-2022-tan-21.5", "friction": CoulombFriction(delta_deg=21.5),
                "t_end": 1.0, "inlet_schedule": []}
    )


def _paper_2022_no_obstacle() -> Scene:
    """The one-dimensional solution of the paper: no cylinder, steady inflow."""
    return _paper_2022().model_copy(
        update={"name": "paper-2022-no-obstacle", "obstacles": [], "inlet_schedule": [],
                "t_end": 1.0}
    )


def _paper_2022_bulk() -> Scene:
    """paper-2022 with rho_s = 811.54 kg/m^3 read as the bulk density of the flowing layer
    (``docs/density.md``): h is that layer's depth and the DEM's spheres are rho_s / phi
    dense, phi = ``BULK_SOLID_FRACTION``. The continuum is paper-2022's."""
    return _paper_2022().model_copy(
        update={"name": "paper-2022-bulk",
                "material": Material(solid_fraction=BULK_SOLID_FRACTION)})


def _paper_2022_wedge() -> Scene:
    """The paper's chute and inflow with the cylinder replaced by a splitting wedge: apex
    upstream at the cylinder's front point (0.286, 0.100) m, half-angle 20 deg, 40 mm long
    (its base, 29 mm, about the cylinder's diameter). Gray, Tai & Noelle (2003) studied such
    wedges on chutes: the attached oblique shocks from the apex, the dead zone and the
    particle-free region behind the base; Gray & Cui (2007) the weak, strong and detached
    shocks (at the incoming Fr ~ 5.5 a 20 deg face stays well below theta_max ~ 48 deg: a
    weak attached jump); Khan et al. (2020) rows of such wedges, whose shocks interact."""
    return _paper_2022().model_copy(update={
        "name": "paper-2022-wedge",
        "obstacles": [Polygon.wedge((0.286, 0.100), half_angle_deg=20.0, length=0.040)]})


def _paper_2022_deflecting_wall() -> Scene:
    """The paper's chute and inflow with the cylinder replaced by a straight deflecting wall,
    5 mm thick, from (0.250, 0.140) to (0.350, 0.0823) m: 30 deg to the flow, turning the
    stream below it towards the side y = 0. It models a deflecting dam: the oblique shock
    attached to the wall's upstream end and the thickened flow along it (Hakonardottir &
    Hogg 2005, cited by the paper as Ref. 17; Gray & Cui 2007), and the particle-free
    region in its lee."""
    return _paper_2022().model_copy(update={
        "name": "paper-2022-deflecting-wall",
        "obstacles": [Polygon.wall((0.250, 0.140), (0.350, 0.140 - 0.100 * math.tan(math.radians(30.0))),
                                   thickness=0.005)]})


PRESETS: dict[str, Callable[[], Scene]] = {
    "paper-2022": _paper_2022,
    "paper-2022-mu-ib": _paper_2022_mu_ib,
    "paper-2022-tan-21.5": _paper_2022_tan_21_5,
    "paper-2022-no-obstacle": _paper_2022_no_obstacle,
    "paper-2022-bulk": _paper_2022_bulk,
    "paper-2022-wedge": _paper_2022_wedge,
    "paper-2022-deflecting-wall": _paper_2022_deflecting_wall,
}


def preset(name: str) -> Scene:
    """The preset scene called ``name``; raises KeyError listing the known names."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise KeyError(f"unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}") from None


def load_scene(source: str | Path | Scene) -> Scene:
    """A Scene from a Scene, a preset name, or a ``.toml`` / ``.json`` scene file."""
    if isinstance(source, Scene):
        return source
    text = str(source)
    if text in PRESETS:
        return preset(text)
    path = Path(text)
    if not path.is_file():
        raise FileNotFoundError(
            f"scene {text!r} is neither a preset ({', '.join(sorted(PRESETS))}) nor a file"
        )
    if path.suffix.lower() == ".toml":
        data = tomllib.loads(path.read_text())
    elif path.suffix.lower() == ".json":
        data = json.loads(path.read_text())
    else:
        raise ValueError(f"scene file {path.name!r} must end in .toml or .json")
    return Scene.model_validate(data)
