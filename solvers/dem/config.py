"""Numerical settings (the speed knobs) of the granflow DEM solver.

The defaults are a *reduced* model of the paper's scene that runs the 1.3 s
``paper-2022`` preset in a few minutes on two cores: parcels four times the particle
diameter (``particle_scale = 4``, about 25 000 parcels on the whole width at 0.5 s), a
Young's modulus ten times softer (``stiffness_scale = 0.1``), the half domain for
mirror-symmetric scenes (the whole width when an obstacle sits on the mirror line), and
fields coarse-grained with a Gaussian of half a parcel diameter (``cg_width = 0.5``). The
cost goes as particle_scale^-4 (count s^-3, time step s): ``particle_scale = 3`` took
9.7 min (5.6 CPU min) on a shared two-core machine. Set ``particle_scale = 1``,
``stiffness_scale = 1`` and ``fidelity = "full"`` for the paper's particles themselves: at
the scene's mass flow about 1.6-1.9 million 1 mm spheres in the domain
(``benchmarks/dem_reference.py``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["DEMConfig", "DT_STABILITY_FRACTION"]

DT_STABILITY_FRACTION = 0.5
"""Largest time step, as a fraction of the Rayleigh time, the explicit integrator accepts."""


class DEMConfig(BaseModel):
    """Speed/accuracy knobs of the DEM solver (see the module docstring for the defaults)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    particle_scale: Annotated[float, Field(ge=1.0, le=10.0)] = 4.0
    """Parcel diameter / particle diameter s, in [1, 10]: parcels of diameter s*d and the
    material's particle density, inserted at the scene's mass flow rate (so s^3 times
    fewer)."""
    stiffness_scale: Annotated[float, Field(gt=0.0, le=1.0)] = 0.1
    """Factor on the Young's modulus E, in (0, 1]: softer contacts allow a time step
    larger by 1/sqrt(stiffness_scale) but overlap more (overlap ~ E^(-2/5))."""
    dt_fraction: Annotated[float, Field(gt=0.0, le=DT_STABILITY_FRACTION)] = 0.2
    """Time step as a fraction of the Rayleigh time of the smallest parcel, in (0, 0.5]."""
    fidelity: Literal["auto", "half", "full"] = "auto"
    """half: simulate the half domain whenever the scene is mirror-symmetric
    (``Scene.mirror_line()``), the parcels within 2 r_max + skin of the mirror line
    interacting with their mirror images (``solvers.dem.mirror``); auto: the same, except
    when an obstacle lies on the mirror line: no parcel centre comes closer to the plane
    than its radius (it would overlap its own image), which thins the centre-line layer
    the obstacle's shock is read on (paper scene: h2, h1, u1 and the vacuum below the whole
    width's beyond the seeds' spread, ``docs/dem-reference.md``); full: always the whole
    domain. The ``lammps`` kind has no images: its half domain ends at a
    frictionless mirror wall."""
    lateral_width: Annotated[float, Field(gt=0.0, le=10.0)] | None = None
    """Simulate only a cross-slope strip of this width (m) centred on the domain's centre
    line; None for the full width. For one-dimensional scenes the strip is periodic and its
    fields stand for the whole width; otherwise the scene's lateral boundary moves in."""
    cg_width: Annotated[float, Field(ge=0.0, le=5.0)] = 0.5
    """Coarse-graining width, in parcel diameters, in [0, 5]: the standard deviation of the
    Gaussian kernel that spreads each parcel over the observation cells
    (``solvers.dem.coarse_grain``); 0 spreads it over the cells its sphere overlaps. The
    default is the narrowest width that keeps the paper run's fields free of parcel noise
    (``benchmarks/dem_fields.py``, ``docs/validation.md``)."""
    size_spread: Annotated[float, Field(ge=0.0, le=0.5)] = 0.0
    """Half-width of a uniform distribution of parcel diameters relative to the mean, in
    [0, 0.5]: parcels drawn from d (1 -/+ size_spread) at the scene's mass flow; used when
    wider than the scene's own ``material.size_dispersity``. A small spread keeps parcels
    from ordering into lattice layers."""
    inlet_solid_fraction: Annotated[float, Field(gt=0.0, le=0.5)] | None = None
    """Solid fraction at which the inlet stream enters, in (0, 0.5] (None: the loose
    conveyor, about 0.32 for one size, several h0 deep, collapsing down the chute): a
    settled stream of rows 1.01 d_max apart filled to this fraction (at most about 0.48 for
    one size; :mod:`solvers.dem.inlet`). ``docs/density.md`` gives the dense flowing
    layer's measured value on the obstacle-free chute."""
    inlet_jam_release: bool = True
    """True: an inlet-zone parcel a free parcel touches is released at once and a layer
    whose entry free parcels occupy skips its rows, so a jam backing up into the zone is not
    rammed and a choked inlet delivers less than m_dot. False: the conveyor keeps its
    schedule whatever the flow does and releases at x_min only (the ``lammps`` kind's inlet:
    both kinds then insert the same parcels at the same steps)."""
    air_drag: bool = False
    """Still-air drag on every particle (Schiller-Naumann), off by default."""
    air_density: Annotated[float, Field(gt=0.0, le=10.0)] = 1.204
    """Air density for the drag, kg/m^3."""
    air_viscosity: Annotated[float, Field(gt=0.0, le=1e-3)] = 1.81e-5
    """Air dynamic viscosity for the drag, Pa s."""
    max_overlap_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    """Largest overlap / radius tolerated before the run stops with an error, in (0, 1]."""
    max_particles: Annotated[int, Field(ge=1, le=50_000_000)] = 200_000
    """Refuse configurations expected to hold more simulated particles than this."""
    threads: Annotated[int, Field(ge=1, le=256)] | None = None
    """numba threads for the particle loops; None: one below 4000 particles, else the cores
    left idle by the machine's load. Trajectories are bit-identical whatever the count."""
    resort_interval: Annotated[int, Field(ge=1, le=100_000)] = 50
    """Steps between re-sorts of the particle arrays by cell (memory locality)."""
