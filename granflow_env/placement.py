"""``granflow/ObstaclePlacement-v1`` (and ``-v0``): where to put obstacles, as a one-step episode.

The action places ``n_obstacles`` cylinders: ``[x_1, y_1, x_2, y_2, ...]`` inside the
admissible ``region = (x_lo, x_hi, y_lo, y_hi)`` (m), or ``[x_1, y_1, d_1, ...]`` with
diameters in ``diameter_range`` (m) when it is given (otherwise every obstacle has
``diameter``). ``structure`` places another shape instead (:mod:`.placement_shapes`):
"wedge", "wall", "v_deflector" or a polygon template, each obstacle's share of the
action then ``[x, y, heading_deg, *free dimensions]``: its reference point (m), its
heading in ``heading_range`` (degrees, default -45 to 45) and the dimensions given a
range in ``dimension_ranges`` (the others fixed by ``dimensions``, else the defaults of
:data:`~granflow_env.placement_shapes.DEFAULT_DIMENSIONS`). The action space is the
``Box(-1, 1)`` that RL libraries expect, mapped affinely onto the region and ranges (-1:
x_lo, y_lo, d_lo, ...; +1: x_hi, y_hi, d_hi, ...), the default; or
with ``normalized_actions=False`` (v0's default) a float32 ``Box`` in metres. The step
replaces the scene's obstacles with that placement, runs the scene (its inlet schedule
included) from an empty chute until the thickness field is steady or t_end
(:func:`solvers.steady.run_to_steady`), and returns the objective of the final state.
Every episode is that one step (``terminated``), a contextual bandit: black-box
optimisers call ``reset(); step(x)`` per candidate, RL agents learn as usual.

Admissible actions: an action outside the Box is **clipped** onto it
(``info["clipped"]`` says so, ``info["placement"]`` gives the obstacles actually run);
the region's bounds themselves, in float64 or rounded to the Box's float32, are inside.
A non-finite action or one of the wrong shape raises ``ValueError``.

Designs that cannot run end the episode with ``reward = failure_reward`` (finite),
``terminated`` and ``info["failure"]`` with the reason in ``info["termination"]``:

* ``"infeasible"``: the obstacles touch or overlap, or reach out of the domain (the Scene
  schema's message), or, with ``region_contains="footprint"``, out of the region;
* ``"diverged"``: the solver could not finish the run
  (:class:`~solvers.SolverDivergedError`, naming time and place).

``failure_reward`` defaults to ``r_ref - failure_scale * |r_ref|`` (``failure_scale``
default 1: a failure scores one objective range below the reference design, the range
taken as |r_ref|, from the reference to zero): ``r_ref`` is the objective of the
*reference design* on the base scene (its own obstacles when it has ``n_obstacles`` of
them, else the obstacles spread along the region's diagonal), run once when the
first failure happens (protect_zone on paper-2022: twice the reference's mass in the
zone, about -30 g where v0's worst case was -3.65 kg). With ``failure_scale=None`` (v0)
it is the worst value of the named reward on the scene
(:data:`~granflow_env.rewards.PLACEMENT_WORST`), and a callable reward needs it given.

Lattice smoothing (``lattice``, default on for the continuum): the continuum's obstacle
geometry is a function of the obstacle's position relative to the compute grid, and cut
cells merge small cells with a neighbour in discrete events as the cylinder moves, so a
single run's objective jumps by up to ~1 % between placements 0.1 mm apart (with 1 um
apart it moves by 1e-4 %; benchmarks/placement_ripple.py). Placements that differ by
whole cells have the same geometry relative to the grid, so the env runs the placements
whose centres lie on the compute cells' centres around the requested one (up to 4 per
obstacle: both neighbours along x and along y) and returns the multilinear interpolation
of their objectives: continuous, exact on the lattice, smooth within a cell. Runs are
cached (the last ``LATTICE_CACHE`` lattice designs of a scene), so an optimiser
converging within a few cells pays about one run per evaluation. ``info["lattice"]``
lists the designs run and their weights; the observation, ``last_outcome`` and
``info["diagnostics"]`` are the heaviest one's. A polygon structure's lattice designs move
its reference point onto the nodes and keep its heading and dimensions, which are not
interpolated: a turn changes the geometry relative to the grid, and the reward of a wedge
ripples along the heading by far more than along a line of positions (measured in
docs/envs.md, Structures: the cut cells' small-cell merging changes discretely).

Default continuum config: the solver's own, whose obstacles are cut cells (with the
default muscl-hancock scheme): the reward moves smoothly with the obstacles' positions
(the staircase of whole cells ripples with the cell size) and slip walls at an angle to
the grid converge to the exact solutions (docs/speed-accuracy.md, obstacle representation).

Default DEM config: ``particle_scale = 8`` (parcels of 8 particle diameters). A design
study runs the scene once per candidate, and at the DEM's own default (4) a paper-2022
candidate costs about 16 times more (the cost goes as particle_scale^-4): about 2 CPU
minutes instead of 7 CPU seconds here. Pass ``config={}`` for the DEM's own defaults.
The DEM's parcel noise keeps its h from settling to ``steady_tol``, so its runs go to
the scoring window's end (lattice smoothing is off: the DEM has no grid geometry).

Scoring window: the run stops at the scene's first inlet shut-off (paper-2022: 1.0 s,
not its t_end of 1.3 s), since after it the chute drains and every design scores the
run-out; ``stop_at_shutoff=False`` (v0) runs to t_end. Steady state: every
``check_interval`` s (default 0.05) the relative L1 change of h, sum|h(t) - h(t -
check_interval)| / sum h(t), is compared with ``steady_tol`` (default 0.01);
``info["steady"]`` says whether the run got steady or ended. The reward is
then read from the time mean over the next ``steady_window`` s (default 0.1, sampled every
``check_interval``; :func:`solvers.steady.run_to_steady`): the observation averaged, the
diagnostics the mean of the samples'. A run not steady ``steady_window`` s before its
end (the DEM, whose parcel noise keeps h from settling) is scored over the last
``steady_window`` s before the shut-off, [t_stop - steady_window, t_stop] (v0: the final
state at t_end). Read at the detecting check itself (``steady_window =
0``) the reward jumps where that check moves from one to the next along a line of
placements: on the paper scene at dx = 2 mm the protect-zone reward is still 2.2 % from
its steady value at the detecting check, 0.6 % one check later and 0.13 % two checks later.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pydantic import BaseModel

from solvers import Scene, SolverDivergedError, make_solver
from solvers.geometry import bounding_box
from solvers.scene import Obstacle, Polygon
from solvers.steady import check_steady_settings, mean_observation, run_to_steady

from .overrides import SceneOverrideError, override_scene
from .placement_shapes import Structure, centroid, make_structure
from .randomization import SceneRandomization
from .rewards import (
    PLACEMENT_REWARDS,
    PLACEMENT_WORST,
    RewardFn,
    StepOutcome,
    placement_objectives,
    resolve_reward,
)
from .solver_env import SolverEnv

__all__ = ["FAILURE_SCALE", "REGION_CONTAINS", "ObstaclePlacementEnv", "default_region",
           "scoring_end"]

DEFAULT_DIAMETER = 0.028
"""Obstacle diameter, m, when neither the keyword nor the scene gives one (the paper's)."""
DEM_PARTICLE_SCALE = 8.0
"""The env's default DEM parcel size, in particle diameters (a screening model)."""
FAILURE_SCALE = 1.0
"""Default ``failure_scale``: a failed design scores |r_ref| below the reference design."""
LATTICE_CACHE = 64
"""Lattice designs (runs) kept per env for reuse."""
REGION_CONTAINS = ("reference", "footprint")
"""What ``region`` bounds: each obstacle's reference point (the action's Box), or also its
whole cross-section (a design reaching out of the region is infeasible)."""
LATTICE_SNAP = 1e-9
"""A coordinate this close to a cell centre (in cells, i.e. ~1e-12 m) is on it: round-off."""


def scoring_end(scene: Scene) -> float:
    """The scene's first inlet shut-off (the inlet on before it), else its t_end, s."""
    on = scene.inlet.on_at_start
    for switch in sorted(scene.inlet_schedule, key=lambda sw: sw.t):
        if on and not switch.on:
            return min(switch.t, scene.t_end)
        on = switch.on
    return scene.t_end


def _multilinear(values: list[float], shape: tuple[int, ...], fractions: list[float]) -> float:
    """Interpolate corner values (C order over ``shape``, each axis 1 or 2 nodes) by nested
    lerps v0 + f (v1 - v0), exact where the corners agree."""
    v = np.asarray(values, dtype=float).reshape(shape)
    for f in reversed(fractions):
        v = v[..., 0] + f * (v[..., 1] - v[..., 0]) if v.shape[-1] == 2 else v[..., 0]
    return float(v)


def _lattice_nodes(centres: np.ndarray, value: float) -> list[tuple[float, float]]:
    """(node, weight) pairs interpolating ``value`` linearly between the two cell centres
    around it (one node of weight 1 on a centre, within ``LATTICE_SNAP`` cells of it;
    clamped to the outermost pair)."""
    spacing = float(centres[1] - centres[0])
    s = (value - float(centres[0])) / spacing
    if abs(s - round(s)) < LATTICE_SNAP:
        s = float(round(s))
    k = min(max(math.floor(s), 0), len(centres) - 2)
    w = min(max(s - k, 0.0), 1.0)
    return [(float(centres[k + i]), wi) for i, wi in ((0, 1.0 - w), (1, w)) if wi > 0.0]


def _reference_point(ob) -> tuple[float, float]:
    """A scene obstacle's reference point: a cylinder's centre, a polygon's centroid, m."""
    if ob.shape == "cylinder":
        return ob.center
    x, y = centroid(np.asarray(ob.vertices, dtype=np.float64))
    return float(x), float(y)


def _mean_diagnostics(samples: list[dict[str, float]]) -> dict[str, float]:
    """Per diagnostic, its mean over the samples that define it (NaN where none does)."""
    out = {}
    for key in samples[-1]:
        values = np.array([s.get(key, math.nan) for s in samples], dtype=float)
        out[key] = float(np.mean(values[np.isfinite(values)])) if np.isfinite(values).any() else math.nan
    return out


def default_region(scene: Scene, diameter: float) -> tuple[float, float, float, float]:
    """From 15 % to 60 % of the chute length, one ``diameter`` (m; for a polygon structure
    the diameter of the circle about its reference point that holds it at every heading)
    clear of the side edges, m."""
    c = scene.chute
    return (c.x_min + 0.15 * c.length, c.x_min + 0.60 * c.length,
            c.y_min + diameter, c.y_max - diameter)


class ObstaclePlacementEnv(SolverEnv[np.ndarray]):
    """Obstacle-placement design as a one-step episode (see the module docstring).

    Reward: ``reward`` names one of :data:`~granflow_env.rewards.PLACEMENT_REWARDS`
    (default "protect_zone", whose ``zone`` goes in ``reward_kwargs``) or is a callable
    ``fn(outcome) -> float``. Info after the step: ``t``, ``inlet``, ``diagnostics``,
    ``clipped_cells``, ``placement`` (per obstacle (x, y, diameter), m, or a polygon
    structure's (x, y, heading_deg, *dimensions)), ``obstacles`` (the scene obstacles
    placed, as mappings: a polygon's vertices), ``clipped``,
    ``steady`` (runs that finished), ``objectives`` (every placement objective by name,
    interpolated as the reward), ``lattice`` (the designs run and their weights),
    ``failure`` and ``termination`` (designs that could not run) and, with
    ``report_timing``, ``wall_time`` (s). v1's keywords (``-v0`` registers the
    others): ``normalized_actions``, ``failure_scale``, ``lattice``, ``zone_weights``,
    ``stop_at_shutoff`` (module docstring). Structures: ``structure``, ``dimensions``,
    ``dimension_ranges``, ``heading_range``, ``region_contains``. Other keywords:
    :class:`SolverEnv`.

    ``last_outcome`` keeps the :class:`~granflow_env.rewards.StepOutcome` of the last
    finished run, so other objectives of the same run can be evaluated without rerunning.
    """

    default_configs = {"dem": {"particle_scale": DEM_PARTICLE_SCALE}}

    def __init__(self, scene: Scene | str | Path = "paper-2022", solver: str = "continuum",
                 config: BaseModel | Mapping | None = None, n_obstacles: int = 1,
                 region: tuple[float, float, float, float] | None = None,
                 diameter: float | None = None,
                 diameter_range: tuple[float, float] | None = None,
                 structure: str | Polygon | list = "cylinder",
                 dimensions: Mapping[str, float] | None = None,
                 dimension_ranges: Mapping[str, tuple[float, float]] | None = None,
                 heading_range: tuple[float, float] | None = None,
                 region_contains: str = "reference",
                 normalized_actions: bool = True,
                 reward: str | RewardFn = "protect_zone",
                 reward_kwargs: Mapping[str, Any] | None = None,
                 steady_tol: float = 0.01, check_interval: float = 0.05,
                 steady_window: float = 0.1, failure_reward: float | None = None,
                 failure_scale: float | None = FAILURE_SCALE, lattice: bool | None = None,
                 zone_weights: str = "area", stop_at_shutoff: bool = True,
                 obs_shape: tuple[int, int] | None = None, h_max: float | None = None,
                 speed_max: float | None = None,
                 randomize: SceneRandomization | Mapping | None = None,
                 report_timing: bool = False, render_mode: str | None = None):
        if zone_weights not in ("area", "centres"):
            raise ValueError(f"zone_weights must be 'area' or 'centres', got {zone_weights!r}")
        reward_kwargs = dict(reward_kwargs or {})
        if reward == "protect_zone":
            reward_kwargs.setdefault("weights", zone_weights)
        self._zone = (reward_kwargs.get("zone"), reward_kwargs.get("weights", zone_weights))
        self._reward = resolve_reward(reward, PLACEMENT_REWARDS, reward_kwargs)
        super().__init__(scene=scene, solver=solver, config=config, obs_shape=obs_shape,
                         h_max=h_max, speed_max=speed_max, randomize=randomize,
                         report_timing=report_timing, render_mode=render_mode)
        if lattice is None:
            lattice = solver == "continuum"
        if lattice and solver != "continuum":
            raise ValueError("lattice smoothing needs the continuum solver (its grid), "
                             f"not solver={solver!r}")
        self.lattice = bool(lattice)
        self.stop_at_shutoff = bool(stop_at_shutoff)
        self._runs: OrderedDict[str, tuple] = OrderedDict()
        if not (isinstance(n_obstacles, int) and n_obstacles >= 1):
            raise ValueError(f"n_obstacles must be an integer >= 1, got {n_obstacles!r}")
        check_steady_settings(check_interval, steady_tol, steady_window)
        base = self.base_scene
        if region_contains not in REGION_CONTAINS:
            raise ValueError(f"region_contains must be one of {REGION_CONTAINS}, got "
                             f"{region_contains!r}")
        self.region_contains = region_contains
        if failure_scale is not None and not (math.isfinite(failure_scale) and failure_scale > 0):
            raise ValueError(f"failure_scale must be a finite number > 0 or None, got "
                             f"{failure_scale!r}")
        self.failure_scale = failure_scale
        if failure_reward is None and failure_scale is None:
            if not isinstance(reward, str):
                raise ValueError("failure_reward must be given with a callable reward: the "
                                 "(finite) score of a design that cannot run")
            failure_reward = PLACEMENT_WORST[reward](self.extreme_scene)
        if failure_reward is not None and not math.isfinite(failure_reward):
            raise ValueError(f"failure_reward must be a finite number, got {failure_reward!r}")
        self.n_obstacles = n_obstacles
        self.structure = self._structure(structure, diameter, diameter_range, dimensions,
                                         dimension_ranges, heading_range)
        cylinder = self.structure.kind == "cylinder"
        self.diameter = self.structure.dimensions["diameter"] if cylinder else None
        self.diameter_range = self.structure.ranges.get("diameter") if cylinder else None
        size = self.diameter if cylinder else 2.0 * self.structure.radius()
        self.region = tuple(map(float, region or default_region(base, size)))
        self._check_region()
        self.steady_tol = float(steady_tol)
        self.check_interval = float(check_interval)
        self.steady_window = float(steady_window)
        self._failure_reward = None if failure_reward is None else float(failure_reward)
        self.normalized_actions = bool(normalized_actions)
        per_low, per_high = self.structure.bounds(self.region)
        self._low = np.array(per_low * n_obstacles, dtype=np.float64)
        self._high = np.array(per_high * n_obstacles, dtype=np.float64)
        if self.normalized_actions:
            self.action_space = spaces.Box(-1.0, 1.0, shape=self._low.shape, dtype=np.float32)
        else:
            self.action_space = spaces.Box(self._low.astype(np.float32),
                                           self._high.astype(np.float32), dtype=np.float32)
        self._seed = 0
        self._ended = True
        self.last_outcome: StepOutcome | None = None

    def _structure(self, structure, diameter, diameter_range, dimensions, dimension_ranges,
                   heading_range) -> Structure:
        """The structure placed; a cylinder's ``diameter`` defaults to the scene's first
        cylinder's, else the paper's 28 mm."""
        if structure == "cylinder":
            dimensions = dict(dimensions or {})
            dimension_ranges = dict(dimension_ranges or {})
            if diameter_range is not None:
                d_lo, d_hi = diameter_range
                if not 0.0 < d_lo <= d_hi:
                    raise ValueError(f"diameter_range {diameter_range} must be (d_lo, d_hi) "
                                     "with 0 < d_lo <= d_hi (m)")
                dimension_ranges["diameter"] = diameter_range
            cylinders = [ob for ob in self.base_scene.obstacles if ob.shape == "cylinder"]
            if diameter is None:
                diameter = dimensions.get("diameter", cylinders[0].diameter if cylinders
                                          else DEFAULT_DIAMETER)
            dimensions["diameter"] = diameter
        elif diameter is not None or diameter_range is not None:
            raise ValueError("diameter and diameter_range are a cylinder's; give the "
                             f"{structure if isinstance(structure, str) else 'polygon'}'s "
                             "sizes in dimensions and dimension_ranges")
        return make_structure(structure, dimensions, dimension_ranges, heading_range)

    def _check_region(self) -> None:
        c = self.base_scene.chute
        x_lo, x_hi, y_lo, y_hi = self.region
        if not (c.x_min <= x_lo < x_hi <= c.x_max and c.y_min <= y_lo < y_hi <= c.y_max):
            raise ValueError(
                f"region {self.region} must be (x_lo, x_hi, y_lo, y_hi) with {c.x_min} <= "
                f"x_lo < x_hi <= {c.x_max} and {c.y_min} <= y_lo < y_hi <= {c.y_max} (m)"
            )

    def placement(self, action) -> tuple[list[tuple[float, ...]], bool]:
        """The obstacles an action places, and whether it was clipped: per obstacle (x, y,
        diameter), m, for cylinders, (x, y, heading_deg, *dimensions) for polygon
        structures (:meth:`~granflow_env.placement_shapes.Structure.design`).

        An action within float32 rounding of the Box's bounds is on the bound, not clipped.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            unit = "in [-1, 1]" if self.normalized_actions else "(m)"
            raise ValueError(f"action must be a finite array of shape {self.action_space.shape} "
                             f"{unit}, got {action!r}")
        space_low = self.action_space.low.astype(np.float64)
        space_high = self.action_space.high.astype(np.float64)
        exact_low, exact_high = ((-1.0, 1.0) if self.normalized_actions
                                 else (self._low, self._high))
        inside = np.clip(a, np.minimum(space_low, exact_low), np.maximum(space_high, exact_high))
        clipped = not np.array_equal(inside, a)
        inside = np.clip(inside, exact_low, exact_high)
        if self.normalized_actions:
            inside = self._low + 0.5 * (inside + 1.0) * (self._high - self._low)
        per = inside.reshape(self.n_obstacles, -1)
        return [self.structure.design(p) for p in per], clipped

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """Empty chute at t = 0 of the base scene (``options`` override its fields)."""
        self._seed = self._start_episode(seed, options)
        self._ended = False
        observation, clipped = self._adapter(self._obs)
        return observation, self._info(self._obs, self._diagnostics, clipped)

    @property
    def failure_reward(self) -> float:
        """The reward of a design that cannot run (see the module docstring); with
        ``failure_scale`` it is computed on first use, from one run of the reference design."""
        if self._failure_reward is None:
            self._failure_reward = self._reference_failure()
        return self._failure_reward

    def reference_design(self) -> list[tuple[float, ...]]:
        """The base scene's obstacles if it has ``n_obstacles`` cylinders and the env places
        cylinders; else the structure, at the middle of its heading and dimension ranges,
        with its reference points on the base scene's obstacles' (centres, centroids) if it
        has ``n_obstacles``, else on the region's diagonal at fractions (k + 1/2) / n of it
        (designs as :meth:`placement` gives them)."""
        base, n = self.base_scene.obstacles, self.n_obstacles
        cylinders = [ob for ob in base if isinstance(ob, Obstacle)]
        if len(cylinders) == len(base) == n and self.structure.kind == "cylinder":
            return [(ob.center[0], ob.center[1], ob.diameter) for ob in cylinders]
        x_lo, x_hi, y_lo, y_hi = self.region
        points = ([_reference_point(ob) for ob in base] if len(base) == n else
                  [(x_lo + (k + 0.5) * (x_hi - x_lo) / n, y_lo + (k + 0.5) * (y_hi - y_lo) / n)
                   for k in range(n)])
        middle = self.structure.design(0.5 * (self._low + self._high)[:len(self._low) // n])
        return [self.structure.moved(middle, x, y) for x, y in points]

    def _reference_failure(self) -> float:
        """r_ref - failure_scale * |r_ref| for the reference design's objective r_ref."""
        kept = self._solver
        try:
            scene = self._placed(self.base_scene, self.reference_design())
            first, obs, diagnostics, _ = self._run(scene, seed=0)
        except (SceneOverrideError, SolverDivergedError) as err:
            raise RuntimeError("the reference design (for the default failure_reward) could not "
                               f"run: {err}; give failure_reward explicitly") from err
        finally:
            self._solver = kept
        r_ref = float(self._reward(StepOutcome(obs, diagnostics, first, {}, scene)))
        assert self.failure_scale is not None  # the scaled failure reward is asked for only then
        return r_ref - self.failure_scale * abs(r_ref)

    def _placed(self, scene: Scene, obstacles) -> Scene:
        """``scene`` with its obstacles replaced (SceneOverrideError if they cannot be)."""
        return override_scene(scene, {"obstacles": [self.structure.obstacle(design)
                                                    for design in obstacles]},
                              source="the placement")

    def _outside_region(self, scene: Scene) -> str | None:
        """With ``region_contains="footprint"``, why an obstacle of ``scene`` reaches out of
        the region (None if none does)."""
        if self.region_contains == "reference":
            return None
        x_lo, x_hi, y_lo, y_hi = self.region
        for k, ob in enumerate(scene.obstacles):
            x0, y0, x1, y1 = bounding_box(ob)
            if not (x_lo <= x0 and x1 <= x_hi and y_lo <= y0 and y1 <= y_hi):
                return (f"obstacles[{k}] spans x [{x0:.6g}, {x1:.6g}], y [{y0:.6g}, {y1:.6g}] m: "
                        f"outside the region {self.region} (region_contains='footprint')")
        return None

    def _lattice_designs(self, obstacles) -> tuple[list, tuple[int, ...], list[float]]:
        """The designs on the compute grid's cell centres around ``obstacles`` (C order over
        the coordinates x_1, y_1, x_2, ...), the shape of that product and, per coordinate,
        the interpolation fraction towards its second node (0 with one node)."""
        grid = self._solver.grid
        per_coordinate = []
        for x, y, *_ in obstacles:
            per_coordinate += [_lattice_nodes(grid.x, x), _lattice_nodes(grid.full_y, y)]
        designs = [[self.structure.moved(design, corner[2 * k][0], corner[2 * k + 1][0])
                    for k, design in enumerate(obstacles)]
                   for corner in itertools.product(*per_coordinate)]
        shape = tuple(len(nodes) for nodes in per_coordinate)
        fractions = [nodes[-1][1] if len(nodes) == 2 else 0.0 for nodes in per_coordinate]
        return designs, shape, fractions

    def _settle(self, solver) -> tuple[Any, dict[str, float], bool]:
        """Run ``solver`` to the scoring window and average over it: (observation,
        diagnostics, steady)."""
        window: list[dict[str, float]] = []

        def sample(_) -> None:
            window.append(solver.diagnostics())

        if not self.stop_at_shutoff:
            obs, steady = run_to_steady(solver, self.check_interval, self.steady_tol,
                                        window=self.steady_window, on_sample=sample)
        else:
            t_stop = scoring_end(solver.scene)
            obs, steady = run_to_steady(solver, self.check_interval, self.steady_tol,
                                        t_end=max(t_stop - self.steady_window, 0.0))
            samples = []
            t_stop = min(obs.t + self.steady_window, t_stop)
            while obs.t < t_stop - 1e-9:
                obs = solver.step(min(self.check_interval, t_stop - obs.t))
                samples.append(obs)
                sample(obs)
            obs = mean_observation(samples) if samples else obs
        diagnostics = _mean_diagnostics(window) if window else solver.diagnostics()
        return obs, diagnostics, steady

    def _run(self, scene: Scene, seed: int):
        """One run of ``scene`` from an empty chute: (first observation, observation,
        diagnostics, steady); the solver becomes the env's."""
        self._solver = make_solver(self.solver_kind, scene, self.config)
        first = self._solver.reset(seed=seed)
        return (first, *self._settle(self._solver))

    def _run_cached(self, scene: Scene):
        """:meth:`_run` with the episode's seed, reused for a design run before (lattice)."""
        if not self.lattice:
            return self._run(scene, self._seed)[1:]
        key = scene.model_dump_json()
        if key in self._runs:
            self._runs.move_to_end(key)
            return self._runs[key]
        result = self._run(scene, self._seed)[1:]
        self._runs[key] = result
        if len(self._runs) > LATTICE_CACHE:
            self._runs.popitem(last=False)
        return result

    def _failed(self, failure: str, err: Exception, extra: dict[str, Any]):
        """The step result of a design that cannot run: failure_reward, the reason in info."""
        observation, clipped = self._adapter(self._obs)
        info = self._info(self._obs, self._diagnostics, clipped) | extra
        info.update(failure=failure, termination=str(err))
        return observation, self.failure_reward, True, False, info

    def step(self, action):
        self._check_open()
        if self._ended:
            raise RuntimeError("each placement is one episode: call reset() before the next step")
        obstacles, was_clipped = self.placement(action)
        self._ended = True
        start = time.perf_counter()
        extra: dict[str, Any] = {"placement": obstacles, "clipped": was_clipped}
        episode_scene = self.scene
        try:
            requested = self._placed(episode_scene, obstacles)
        except SceneOverrideError as err:
            return self._failed("infeasible", err, extra)
        extra["obstacles"] = [ob.model_dump() for ob in requested.obstacles]
        outside = self._outside_region(requested)
        if outside is not None:
            return self._failed("infeasible", ValueError(outside), extra)
        designs, shape, fractions = (self._lattice_designs(obstacles) if self.lattice
                                     else ([obstacles], (), []))
        previous_obs, previous_diagnostics = self._obs, self._diagnostics
        runs = []
        for design in designs:
            try:
                scene = self._placed(episode_scene, design)
            except SceneOverrideError as err:
                return self._failed("infeasible", err, extra)
            try:
                obs, diagnostics, steady = self._run_cached(scene)
                observation, clipped = self._adapter(obs)
            except SolverDivergedError as err:
                return self._failed("diverged", err, extra)
            outcome = StepOutcome(obs, diagnostics, previous_obs, previous_diagnostics, scene)
            runs.append((outcome, steady, observation, clipped, design))
        weights = [math.prod(f if i else 1.0 - f for f, i in zip(fractions, index, strict=True))
                   for index in itertools.product(*(range(n) for n in shape))]
        k_max = int(np.argmax(weights))
        self.last_outcome, _, observation, clipped, _ = runs[k_max]
        self._keep(self.last_outcome.obs, self.last_outcome.diagnostics)
        reward = _multilinear([float(self._reward(run[0])) for run in runs], shape, fractions)
        objectives = [placement_objectives(run[0], *self._zone) for run in runs]
        extra["objectives"] = {name: _multilinear([obj[name] for obj in objectives], shape,
                                                  fractions) for name in objectives[0]}
        extra["steady"] = all(run[1] for run in runs)
        if self.lattice:
            extra["lattice"] = [(run[4], w) for run, w in zip(runs, weights, strict=True)]
        info = self._info(self._obs, self._diagnostics, clipped,
                          {"wall_time": time.perf_counter() - start})
        return observation, reward, True, False, info | extra
