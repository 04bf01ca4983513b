"""Stability sweeps of both granflow solvers beyond what CI runs: writes ``docs/stability.md``.

``tests/stability/`` checks a few points of each extreme in CI; this script walks the
parameter space on purpose, one sweep at a time from the paper's setting, and tabulates
for every point whether the run stayed sane or stopped with a clear error:

* continuum (every sweep with both schemes, muscl-hancock and kp-rk2, the obstacle
  placements also with cut cells), on a 120 x 60 mm chute with a 14 mm cylinder (dx = 2 mm
  unless swept), the inlet on for 0.2 s and then off, run out to complete rest or 2 s (below the friction
  angle, until the deceleration must have stopped it): inclination 0-85 deg,
  inlet thickness 1-50 mm x speed 0.1-5 m/s (inflow Froude numbers 0.1-50), basal
  friction angle 0-40 deg, dx 0.25-5 mm, mu(I_b) with I_b1 = I_b2 (a step change),
  obstacles touching a side or the inlet and rows of cylinders with narrow gaps;
* DEM: one sphere striking the base at 0.5-20 m/s for stiffness scales 0.01-1, a dense
  pack at rest for time steps up to the largest allowed, parcels fed at 1-10 m/s onto a
  cylinder.

A continuum point is *sane* when every frame is finite with h >= 0, the mass balance
closes to 1e-9 of the mass that came in, no speed (on the observation grid, set to the
compute grid) exceeds sqrt((u0 + 2 c0)^2 + 2 g sin(zeta) L), c0 = sqrt(g cos(zeta) h0)
and L the chute length (the dam-break front speed u0 + 2 c0 plus the fall along the
chute; friction and shocks only remove energy), and, below the friction angle, the
material comes to complete rest. A DEM parcel must stay below the same bound.

    python benchmarks/stability_sweep.py     # about 10 minutes on one core
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from pydantic import ValidationError
from speed_accuracy_report import machine_description  # same directory
from tqdm import tqdm

from solvers import (
    Chute,
    CoulombFriction,
    Inlet,
    InletSwitch,
    MuIbFriction,
    Obstacle,
    Scene,
    SolverDivergedError,
    make_solver,
)
from solvers.dem import ParticleSystem, PlaneWall
from solvers.dem.config import DT_STABILITY_FRACTION
from solvers.scene import Material

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "stability.md"

INLET_OPEN = 0.2
"""Seconds the continuum inlet delivers before it closes, s."""
T_MAX = 2.0
"""Longest continuum run, s (the run stops earlier once everything is at rest), unless the
material must stop and needs longer (see :func:`stopping_time`)."""
FRAME = 0.02
"""Seconds between the checks of a continuum run."""
MASS_TOLERANCE = 1e-9
"""Largest |mass balance| relative to the mass that came in or was there."""
CHUTE = Chute(x_min=0.150, x_max=0.270, y_min=0.0, y_max=0.060)
CYLINDER = Obstacle(center=(0.210, 0.030), diameter=0.014)


@dataclass
class Outcome:
    """One point of a sweep: its parameters, what happened and the figures measured."""

    params: dict[str, object]
    verdict: str = "sane"
    figures: dict[str, str] = field(default_factory=dict)


def small_scene(**update) -> Scene:
    """The paper's physics on the 120 x 60 mm chute, inlet closing at INLET_OPEN."""
    base = Scene(name="stability", chute=CHUTE, obstacles=[CYLINDER], t_end=T_MAX,
                 inlet_schedule=[InletSwitch(t=INLET_OPEN, on=False)], obs_dx=0.004)
    return base.model_copy(update=update)


def speed_bound(scene: Scene) -> float:
    """Bound on any speed in the chute, m/s (see the module docstring)."""
    c, inlet = scene.chute, scene.inlet
    front = inlet.u0 + 2.0 * math.sqrt(c.g * math.cos(c.zeta) * inlet.h0)
    return math.sqrt(front**2 + 2.0 * c.g * math.sin(c.zeta) * (c.x_max - c.x_min))


def stopping_time(scene: Scene) -> float | None:
    """When material below the Coulomb friction angle must be at rest, s: the inlet's closing
    plus 1.5 x the time the net deceleration g (mu cos(zeta) - sin(zeta)) takes to stop the
    fastest material (:func:`speed_bound`); None when the slope is not below the friction angle."""
    c, friction = scene.chute, scene.friction
    if not isinstance(friction, CoulombFriction) or c.inclination_deg >= friction.delta_deg:
        return None
    decel = c.g * (friction.mu * math.cos(c.zeta) - math.sin(c.zeta))
    return INLET_OPEN + 1.5 * speed_bound(scene) / decel


def continuum_point(params: dict[str, object], scene: Scene, dx: float = 2e-3,
                    numerics: dict | None = None) -> Outcome:
    """Run ``scene`` frame by frame to rest or T_MAX (longer when it must stop), checking the
    invariants at each frame; ``numerics``: continuum config entries (scheme, obstacles)."""
    out = Outcome(params)
    t_stop = stopping_time(scene)
    t_max = T_MAX if t_stop is None else max(T_MAX, t_stop)
    bound = speed_bound(scene)
    start = time.process_time()
    try:
        solver = make_solver("continuum", scene, {**(numerics or {}), "dx": dx, "threads": 1})
        worst_balance = peak_speed = 0.0
        t_rest = None
        while solver.t < t_max - 1e-9:
            obs = solver.step(FRAME)
            d = solver.diagnostics()
            if not (np.isfinite(obs.h).all() and np.isfinite(obs.u).all() and np.isfinite(obs.v).all()):
                return _fail(out, f"non-finite field at t = {solver.t:.2f} s")
            if obs.h.min() < 0.0:
                return _fail(out, f"h < 0 at t = {solver.t:.2f} s")
            worst_balance = max(worst_balance, abs(d["mass_balance"]) / d["mass_in"])
            peak_speed = max(peak_speed, float(np.hypot(obs.u, obs.v).max()))
            if not solver.inlet_on and obs.V_pa == 0.0:
                t_rest = solver.t
                break
    except SolverDivergedError as err:
        out.verdict = f"error: {err}"
        return out
    out.figures = {"t reached s": f"{solver.t:.2f}", "steps": f"{solver.steps}",
                   "max abs mass balance / mass in": f"{worst_balance:.1e}",
                   "peak speed / bound": f"{peak_speed / bound:.2f}",
                   "at rest at s": "-" if t_rest is None else f"{t_rest:.2f}",
                   "mass left / mass in": f"{solver.mass() / max(d['mass_in'], 1e-30):.3f}",
                   "CPU s": f"{time.process_time() - start:.1f}"}
    if worst_balance > MASS_TOLERANCE:
        out.verdict = "FAIL: mass balance"
    elif peak_speed > bound:
        out.verdict = "FAIL: speed above the energy bound"
    elif t_stop is not None and t_rest is None:
        out.verdict = "FAIL: still moving below the friction angle"
    return out


def _fail(out: Outcome, why: str) -> Outcome:
    out.verdict = f"FAIL: {why}"
    return out


SCHEMES = {"muscl-hancock": {"scheme": "muscl-hancock", "obstacles": "staircase"},
           "kp-rk2": {"scheme": "kp-rk2"}}
"""The continuum discretisations swept (every sweep runs for each), on staircase obstacles."""
CUT_CELLS = {"scheme": "muscl-hancock", "obstacles": "cut-cell"}


def continuum_sweeps() -> dict[str, list[tuple[dict, Callable[[], Outcome]]]]:
    """Sweep name -> points (parameters, a thunk that runs the point), for each scheme, and the
    obstacle placements with cut cells too."""
    sweeps = {}
    for scheme, numerics in SCHEMES.items():
        for name, points in _continuum_sweeps(numerics).items():
            sweeps[f"continuum {scheme}: {name}"] = points
    for name, points in _continuum_sweeps(CUT_CELLS).items():
        if name.startswith("obstacle placement"):
            sweeps[f"continuum muscl-hancock, cut cells: {name}"] = points
    return sweeps


def _continuum_sweeps(numerics: dict) -> dict[str, list[tuple[dict, Callable[[], Outcome]]]]:
    def point(params, **update):
        dx = update.pop("dx", 2e-3)
        return params, lambda: continuum_point(params, small_scene(obs_dx=dx, **update), dx, numerics)

    g_n = 9.80 * math.cos(math.radians(40.0))
    sweeps = {
        "inclination (Coulomb, delta = 18 deg)": [
            point({"zeta deg": z}, chute=CHUTE.model_copy(update={"inclination_deg": float(z)}))
            for z in (0, 5, 10, 15, 17, 19, 25, 30, 40, 50, 60, 70, 80, 85)],
        "inlet thickness x speed (40 deg)": [
            point({"h0 mm": h0 * 1e3, "u0 m/s": u0, "Fr0": round(u0 / math.sqrt(g_n * h0), 2)},
                  inlet=Inlet(h0=h0, u0=u0))
            for h0 in (0.001, 0.003, 0.015, 0.030, 0.050) for u0 in (0.1, 0.5, 1.1521, 2.5, 5.0)],
        "basal friction angle (40 deg)": [
            point({"delta deg": d, "mu": round(math.tan(math.radians(d)), 3)},
                  friction=CoulombFriction(delta_deg=d))
            for d in (0.0, 5.0, 10.0, 18.0, 21.5, 30.0, 35.0, 39.0, 40.0)],
        "grid spacing (40 deg)": [point({"dx mm": dx * 1e3}, dx=dx)
                                  for dx in (0.25e-3, 0.5e-3, 1e-3, 2e-3, 3e-3, 5e-3)],
        "mu(I_b) step and ramp (40 deg)": [
            point({"I_b1": a, "I_b2": b}, friction=MuIbFriction(mu1=0.4877, mu2=0.0, I_b1=a, I_b2=b))
            for a, b in ((0.1, 0.1), (0.3, 0.3), (0.6, 0.6), (1.0, 1.0), (1.0, 1.1), (0.0, 3.0))],
        "obstacle placement (40 deg)": [
            point({"obstacles": name}, obstacles=obstacles) for name, obstacles in _placements()],
    }
    return sweeps


def _placements() -> list[tuple[str, list[Obstacle]]]:
    d = CYLINDER.diameter
    cases = [("touching the side y = 0", [Obstacle(center=(0.210, 0.5 * d), diameter=d)]),
             ("cut by the side", [Obstacle(center=(0.210, 0.003), diameter=d)]),
             ("touching the inlet", [Obstacle(center=(0.150 + 0.5 * d, 0.030), diameter=d)]),
             ("standing in the inlet", [Obstacle(center=(0.152, 0.030), diameter=d)]),
             ("touching the outflow", [Obstacle(center=(0.270 - 0.5 * d, 0.030), diameter=d)])]
    for gap in (0.25e-3, 0.5e-3, 1e-3, 3e-3):
        pitch = d + gap
        row = [Obstacle(center=(0.200, 0.030 + k * pitch), diameter=d) for k in (-1, 0, 1)]
        cases.append((f"3 + 1 cylinders, gaps {gap * 1e3:g} mm",
                       [*row, Obstacle(center=(0.200 + pitch, 0.030 + 0.5 * pitch), diameter=d)]))
    return cases


# -- DEM ---------------------------------------------------------------------------------

TABLE_I = Material()
RADIUS = 0.5 * TABLE_I.diameter


def dem_impact(speed: float, stiffness_scale: float) -> Outcome:
    """One 1 mm sphere onto the base at ``speed``: restitution, or the overlap error."""
    out = Outcome({"speed m/s": speed, "stiffness scale": stiffness_scale})
    material = TABLE_I.model_copy(update={"youngs_modulus": stiffness_scale * TABLE_I.youngs_modulus})
    system = ParticleSystem([[0, 0, RADIUS + 1e-6]], [RADIUS], material, velocities=[[0, 0, -speed]],
                            walls=[PlaneWall((0, 0, 0), (0, 0, 1))])
    try:
        system.advance(20 * system.rayleigh_time)
    except SolverDivergedError as err:
        out.verdict = f"error: {err}"
        return out
    e = float(system.velocities[0, 2]) / speed
    out.figures = {"restitution": f"{e:.3f}", "target": f"{TABLE_I.restitution:.3f}"}
    if not abs(e - TABLE_I.restitution) <= 0.03:
        out.verdict = "FAIL: restitution"
    return out


def dem_pack(dt_fraction: float) -> Outcome:
    """A 6 x 6 x 6 cubic pack at rest in a box under gravity for 0.1 s: kinetic energy never
    above the potential energy its settling releases, no rearrangement."""
    out = Outcome({"dt / Rayleigh time": dt_fraction})
    n_side, spacing = 6, 2 * RADIUS
    k = np.arange(n_side)
    pos = (np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3) + 0.5) * spacing
    size = n_side * spacing
    walls = [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 0), (1, 0, 0)),
             PlaneWall((size, 0, 0), (-1, 0, 0)), PlaneWall((0, 0, 0), (0, 1, 0)),
             PlaneWall((0, size, 0), (0, -1, 0))]
    system = ParticleSystem(pos, np.full(len(pos), RADIUS), TABLE_I, walls=walls,
                            gravity=(0, 0, -9.80), dt_fraction=dt_fraction)
    peak = 0.0
    try:
        for _ in range(40):
            system.advance(0.0025)
            peak = max(peak, system.kinetic_energy())
    except SolverDivergedError as err:
        out.verdict = f"error: {err}"
        return out
    settled = system.positions[np.argsort(system.ids)]
    released = float((system.masses_kg * 9.80 * (pos[:, 2] - settled[:, 2])).sum())
    moved = float(np.abs(settled - pos).max()) / RADIUS
    out.figures = {"peak kinetic / released potential": f"{peak / released:.3f}",
                   "largest displacement / radius": f"{moved:.3f}"}
    if not (peak <= released and moved < 0.2):
        out.verdict = "FAIL: energy gained or pack rearranged"
    return out


def dem_stream(u0: float, stiffness_scale: float) -> Outcome:
    """Parcels (default size) fed at ``u0`` for 0.03 s onto a 14 mm cylinder on an 80 x 40 mm chute."""
    out = Outcome({"u0 m/s": u0, "stiffness scale": stiffness_scale})
    scene = Scene(chute=Chute(x_min=0.150, x_max=0.230, y_min=0.0, y_max=0.040),
                  obstacles=[Obstacle(center=(0.190, 0.020), diameter=0.014)],
                  inlet=Inlet(h0=0.006, u0=u0), t_end=0.03, obs_dx=0.004)
    try:
        solver = make_solver("dem", scene, {"stiffness_scale": stiffness_scale, "fidelity": "full",
                                            "threads": 1})
        solver.step(0.03)
    except SolverDivergedError as err:
        out.verdict = f"error: {err}"
        return out
    d = solver.diagnostics()
    speeds = np.linalg.norm(solver.particle_positions()["velocities"], axis=1)
    bound = speed_bound(scene)
    out.figures = {"parcels": f"{d['n_particles']:.0f}",
                   "abs mass balance / mass in": f"{abs(d['mass_balance']) / d['mass_in']:.1e}",
                   "peak speed / bound": f"{speeds.max() / bound:.2f}"}
    if abs(d["mass_balance"]) > MASS_TOLERANCE * d["mass_in"] or speeds.max() > bound:
        out.verdict = "FAIL: mass balance or speed"
    return out


def dem_sweeps() -> dict[str, list[tuple[dict, Callable[[], Outcome]]]]:
    return {
        "DEM: sphere onto the base": [
            ({"speed": s, "stiffness": k}, lambda s=s, k=k: dem_impact(s, k))
            for k in (0.01, 0.1, 1.0) for s in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)],
        "DEM: dense pack at rest": [
            ({"dt": f}, lambda f=f: dem_pack(f)) for f in (0.05, 0.1, 0.2, 0.3, 0.4, DT_STABILITY_FRACTION)],
        "DEM: parcels onto a cylinder": [
            ({"u0": u, "stiffness": k}, lambda u=u, k=k: dem_stream(u, k))
            for k in (0.1, 1.0) for u in (1.0, 5.0, 10.0)],
    }


# -- report ------------------------------------------------------------------------------

def table(outcomes: list[Outcome]) -> list[str]:
    params = list(outcomes[0].params)
    figures = list(dict.fromkeys(k for o in outcomes for k in o.figures))
    lines = ["| " + " | ".join([*params, "outcome", *figures]) + " |",
             "|" + "---|" * (len(params) + 1) + "---:|" * len(figures)]
    for o in outcomes:
        verdict = o.verdict.replace("|", "/").replace("\n", " ")
        lines.append("| " + " | ".join([*(f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in o.params.values()), verdict,
                                         *(o.figures.get(k, "") for k in figures)]) + " |")
    return lines


def write_report(results: dict[str, list[Outcome]], started: str, path: Path = DOC) -> None:
    every = [o for outcomes in results.values() for o in outcomes]
    failed = [o for o in every if o.verdict.startswith("FAIL")]
    errors = [o for o in every if o.verdict.startswith(("error", "refused"))]
    intro, sweeps, sane = __doc__.split("\n\n")[1:4]
    lines = ["# granflow: stability at the extremes", "",
             "Generated by `python benchmarks/stability_sweep.py`. " + intro.replace("\n", " "),
             "", sweeps, "",
             sane.replace("\n", " "), "",
             f"Measured on {machine_description()}, started {started} UTC, one numba thread.", "",
             f"**{len(every)} points: {len(every) - len(failed) - len(errors)} sane, {len(errors)} stopped "
             f"with an error, {len(failed)} failed a check.** An error is the run refusing to go on "
             "(time, place and remedy in its message); it is the documented behaviour at that "
             "extreme, not a crash.", ""]
    for name, outcomes in results.items():
        lines += [f"## {name}", "", *table(outcomes), ""]
    path.write_text("\n".join(lines))
    print(f"wrote {path}: {len(every)} points, {len(errors)} errors, {len(failed)} failed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweeps", default="", help="comma-separated words; run only the sweeps "
                                                     "whose names contain one (default all)")
    parser.add_argument("--report", type=Path, default=DOC, help="where the report goes")
    args = parser.parse_args()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    sweeps = {**continuum_sweeps(), **dem_sweeps()}
    words = [w for w in args.sweeps.split(",") if w]
    if words:
        sweeps = {k: v for k, v in sweeps.items() if any(w in k for w in words)}
    results: dict[str, list[Outcome]] = {}
    with tqdm(total=sum(len(v) for v in sweeps.values()), unit="point") as bar:
        for name, points in sweeps.items():
            results[name] = []
            for params, run in points:
                bar.set_description(f"{name[:30]} {params}")
                try:
                    results[name].append(run())
                except ValidationError as err:
                    results[name].append(Outcome(params, f"refused: {err.errors()[0]['msg']}"))
                tqdm.write(f"{name} {params}: {results[name][-1].verdict}")
                bar.update()
    write_report(results, started, args.report)


if __name__ == "__main__":
    main()
