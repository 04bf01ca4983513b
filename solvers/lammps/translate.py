"""granflow's DEM model as LAMMPS commands: contact law, walls, box, gravity, inlet zone.

The contact law is granflow's Hertz-Mindlin (:mod:`solvers.dem.contact`) in LAMMPS's
``pair_style granular`` / ``fix wall/gran granular``, term by term:

* normal: ``hertz/material E e_L nu`` gives f = 4/3 E* sqrt(R* delta) delta with
  E* = E / (2 (1 - nu^2)) for particle pairs and for walls, as in granflow;
* damping ``coeff_restitution`` adds 2 sqrt(5/6) beta(e_L) sqrt(m* S_n) v_n with
  beta(e) = -ln e / sqrt(ln^2 e + pi^2). granflow's damping is c(e) sqrt(m* S_n) v_n with
  c(e) solved exactly for the restitution e, so LAMMPS is given the e_L for which
  2 sqrt(5/6) beta(e_L) = c(e) (:func:`lammps_restitution`): the damping forces are
  identical (LAMMPS's own e -> beta formula is the linear-spring one: given e = 0.55 it
  gives 0.5495 with the clamp below, 0.4992 for e_L = 0.4996 without it); ``limit_damping``
  clamps the normal force at zero like granflow (never attractive) - without it the
  dashpot pulls the spheres together at the end of the contact and e drops by 10 %;
* tangential ``mindlin NULL x_t mu``: S_t = 8 G* sqrt(R* delta) from E and nu, Coulomb limit
  mu |f_n|; x_t scales the normal damping prefactor, granflow's eta_t = c sqrt(m* S_t) needs
  x_t = sqrt(S_t / S_n) = sqrt(4 G* / E*);
* rolling: granflow's constant torque mu_r |f_n| R (R the particle radius, not R*) becomes
  the slider of ``rolling sds k_r gamma_r mu_L``, whose torque limit is mu_L |f_n| R*: so
  mu_L = mu_r R / R* = 2 mu_r between equal spheres, mu_r at a plane and
  mu_r (R_c + r) / R_c at a cylinder of radius R_c. The rolling spring k_r and dashpot
  gamma_r are LAMMPS regularisations granflow does not have (:func:`rolling_spring`).

What LAMMPS cannot be told (no keyword of ``pair_style granular`` or ``fix wall/gran``
changes it; read in LAMMPS's GRANULAR source, ``granular_model.cpp`` and the tangential and
rolling sub-models, and checked on LAMMPS 22 Jul 2025) is listed in :data:`MODEL_DIFFERENCES`:
the lever arms of wall contacts and of the contact-point velocity between spheres, the
tangential displacement kept after Coulomb slip, and the rolling resistance.
``tests/lammps/test_lammps_contact.py`` steps granflow's contact law with LAMMPS's choices and
reproduces LAMMPS's oblique impacts to 1e-9, so each difference is computed, not bounded
by a constant (up to 4 % on the spin and tangential rebound of a 45 degree wall impact at
an overlap of 4 % of the radius; normal restitution and contact time agree to 1e-5).

The inlet zone upstream of x_min is a dynamic group whose summed force (gravity, contacts,
walls) ``fix setforce`` zeroes every step, so its particles move at their inlet velocity
and push free ones, like granflow's kinematic inlet zone; LAMMPS's ``nve/noforce`` would be
exact but refuses dynamic groups. Differences: a free particle touching a zone particle
gives it a torque (granflow releases a touched zone particle at the next step instead,
unless ``inlet_jam_release`` is off), and
the split is decided by position (a free particle thrown back upstream of x_min moves on
kinematically; granflow keeps it free).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dem.contact import damping_coefficient, effective_moduli
from ..dem.prism_walls import polygon_gaps
from ..dem.walls import CylinderWall, PlaneWall, PrismWall
from ..errors import SceneNotSupportedError
from ..scene import Material

__all__ = ["LammpsModel", "lammps_restitution", "rolling_spring", "atoms_data",
           "Box", "ZONE_GROUP", "MODEL_DIFFERENCES", "PRISM_CORNERS", "prism_regions"]

ZONE_GROUP = "inlet_zone"
"""The dynamic group of particles upstream of x_min (moved kinematically)."""
_ROOT_5_6 = 2.0 * math.sqrt(5.0 / 6.0)

MODEL_DIFFERENCES = {
    "wall_lever_arm": "wall contacts: LAMMPS takes the lever arm R for the contact-point velocity "
                      "and the tangential torque; granflow R - delta, the distance to the contact "
                      "point on the wall surface (Eqs. B4, B7-B8)",
    "contact_velocity_arm": "sphere-sphere contacts: LAMMPS's contact-point velocity uses R_i omega_i, "
                            "granflow's (R_i - delta/2) omega_i; the torque arm R_i - delta/2 is the same",
    "slip_displacement": "after Coulomb slip LAMMPS keeps the tangential displacement whose spring "
                         "plus dashpot force is mu f_n, granflow the one whose spring force alone is",
    "rolling_resistance": "LAMMPS's rolling sds is a spring-dashpot-slider on the relative rolling "
                          "displacement (omega_i - omega_j) with its torque limit at the arm R; "
                          "granflow's is the paper's Eq. B8, a constant torque mu_r |f_n| |R_i| "
                          "against each particle's own omega parallel to the contact plane",
}
"""What the lammps kind cannot translate of granflow's contact law (no LAMMPS keyword
changes it), by name; ``describe()["model_differences"]``."""

PRISM_CORNERS = (
    "polygon prisms: LAMMPS's region walls miss the convex edges that an intersection of "
    "planes makes (its fix wall/gran/region documentation), so each convex corner is rounded "
    "by a vertical cylinder of radius R_c = corner_rounding x r (r the parcel radius), whose "
    "distance LAMMPS computes exactly for any R_c > 0: a corner of interior angle theta is cut "
    "back by R_c (1/sin(theta/2) - 1). LAMMPS takes a cylinder region's radius of curvature "
    "as twice its radius, so the rounded edge has R* = 2 r R_c / (r + 2 R_c) where granflow's "
    "sharp edge has R* = r: an impact there lasts ((r + 2 R_c) / (2 R_c))^(1/5) times "
    "granflow's at the same restitution, and a sphere sliding from a face onto the rounding "
    "sees its normal force change by sqrt(R*/r) at the tangent point; the rolling limit is "
    "the faces' (R* = r); a concave polygon is written as the triangles of its cut outline")
"""How the lammps kind's polygon prisms differ from granflow's (:func:`prism_regions`,
``LammpsConfig.corner_rounding``); ``describe()["prism_corners"]`` of a scene holding
polygons."""


def _ears(poly: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (vertex indices, counter-clockwise) of the simple counter-clockwise polygon
    ``poly`` by ear clipping, O(n^2)."""
    left = list(range(len(poly)))

    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    out = []
    while len(left) > 3:
        for k in range(len(left)):
            i, j, m = left[k - 1], left[k], left[(k + 1) % len(left)]
            a, b, c = poly[i], poly[j], poly[m]
            if cross(a, b, c) <= 0.0:
                continue
            if any(cross(a, b, poly[q]) >= 0.0 and cross(b, c, poly[q]) >= 0.0
                   and cross(c, a, poly[q]) >= 0.0 for q in left if q not in (i, j, m)):
                continue
            out.append((i, j, m))
            del left[k]
            break
        else:
            raise ValueError("ear clipping found no ear: the polygon is not simple")
    out.append(tuple(left))
    return out


@dataclass(frozen=True)
class RoundedPrism:
    """A prism's cross-section with its convex corners rounded by ``corner_radius`` (m), as
    the LAMMPS kind builds it: counter-clockwise vertices ``v`` (straight ones dropped),
    ``convex`` corners, their ``setback`` along each face, the unit directions to the
    previous (``a``) and next (``b``) vertex, and the roundings' ``centres``."""

    v: np.ndarray
    convex: np.ndarray
    setback: np.ndarray
    a: np.ndarray
    b: np.ndarray
    centres: np.ndarray
    corner_radius: float

    @classmethod
    def of(cls, wall: PrismWall, corner_radius: float) -> RoundedPrism:
        """Raises :class:`SceneNotSupportedError` naming the obstacle for a face too short
        for the rounding of its corners."""
        v = np.asarray(wall.vertices, dtype=np.float64)
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        v = v if area2 > 0.0 else v[::-1]
        to_next, to_prev = np.roll(v, -1, axis=0) - v, np.roll(v, 1, axis=0) - v
        turn = to_prev[:, 0] * to_next[:, 1] - to_prev[:, 1] * to_next[:, 0]
        v = v[turn != 0.0]  # straight vertices change nothing
        to_next, to_prev = np.roll(v, -1, axis=0) - v, np.roll(v, 1, axis=0) - v
        turn = to_prev[:, 0] * to_next[:, 1] - to_prev[:, 1] * to_next[:, 0]
        length = np.hypot(to_next[:, 0], to_next[:, 1])
        a = to_prev / np.roll(length, 1)[:, None]
        b = to_next / length[:, None]
        half = 0.5 * np.arccos(np.clip((a * b).sum(axis=1), -1.0, 1.0))
        corner = turn < 0.0  # convex (counter-clockwise: the path turns left)
        setback = np.where(corner, corner_radius / np.tan(np.where(corner, half, 1.0)), 0.0)
        short = setback + np.roll(setback, -1) > length * (1.0 - 1e-9)
        if short.any():
            k = int(np.flatnonzero(short)[0])
            raise SceneNotSupportedError(
                f"face {k} ({length[k]:.4g} m) is shorter than the rounding of its corners with "
                f"radius {corner_radius:.4g} m in LAMMPS (lower corner_rounding)",
                field=wall.label)
        centres = v + (a + b) / np.linalg.norm(a + b, axis=1)[:, None] * (
            corner_radius / np.sin(np.where(corner, half, 0.5 * np.pi)))[:, None]
        return cls(v, corner, setback, a, b, centres, corner_radius)

    def gaps(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) of each of ``points`` ((m, 2) x, y) outside the rounded
        cross-section to it: the trimmed faces and the corner arcs; negative inside the
        sharp polygon but outside a rounding only where the arc is nearer."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        v, nxt = self.v, np.roll(self.v, -1, axis=0)
        start = v + self.setback[:, None] * self.b
        end = nxt - np.roll(self.setback, -1)[:, None] * self.b
        e = end - start
        rel = p[:, None, :] - start[None, :, :]
        t = np.clip((rel * e).sum(axis=2) / (e * e).sum(axis=1), 0.0, 1.0)
        faces = np.hypot(*np.moveaxis(rel - t[..., None] * e, 2, 0)).min(axis=1)
        sharp = polygon_gaps(p, v)
        gap = np.where(sharp >= 0.0, faces, -faces)
        for k in np.flatnonzero(self.convex):
            rel_c = p - self.centres[k]
            # the arc spans the corner's exterior between the two tangent points
            beyond = ((rel_c @ -self.a[k]) >= 0.0) & ((rel_c @ -self.b[k]) >= 0.0)
            arc = np.hypot(rel_c[:, 0], rel_c[:, 1]) - self.corner_radius
            gap = np.where(beyond, arc, gap)
        return gap


def prism_regions(name: str, wall: PrismWall, corner_radius: float) -> list[str]:
    """``region`` commands whose last one, ``name``, is the space outside the prism ``wall``
    with its convex corners rounded by ``corner_radius`` (m). Each convex corner is cut by a
    chord through the rounding's tangent points and covered by a vertical cylinder; the cut
    polygon is one piece (the intersection of its edges' planes) when convex, else its
    ear-clipping triangles. The solid is the union of the pieces and the cylinders, so its
    only convex edges are the cylinders' own, which LAMMPS's region walls compute exactly
    (its fix wall/gran/region page warns that convex edges made by an intersection are
    missed; the pieces meet at the polygon's reflex corners, concave from outside, which it
    computes). The outside is written as an ``intersect`` of ``side out`` pieces:
    ``union ... side out`` gave no wall contacts at all in LAMMPS 22 Jul 2025 (two cylinders,
    a sphere driven through them). Raises :class:`SceneNotSupportedError` naming the
    obstacle for a face too short for the rounding of its corners."""
    rp = RoundedPrism.of(wall, corner_radius)
    v = rp.v
    cut, out, pieces = [], [], []
    for k in range(len(v)):
        if rp.convex[k]:
            cut += [v[k] + rp.setback[k] * rp.a[k], v[k] + rp.setback[k] * rp.b[k]]
            centre = rp.centres[k]
            out.append(f"region {name}_r{k} cylinder z {centre[0]:.17g} {centre[1]:.17g} "
                       f"{corner_radius:.17g} INF INF side out units box")
            pieces.append(f"{name}_r{k}")
        else:
            cut.append(v[k])
    cut = np.array(cut)
    hull = np.roll(cut, -1, axis=0) - cut
    convex = bool((np.roll(hull, 1, axis=0)[:, 0] * hull[:, 1]
                   - np.roll(hull, 1, axis=0)[:, 1] * hull[:, 0] >= 0.0).all())
    triangles = [tuple(range(len(cut)))] if convex else _ears(cut)
    for t, tri in enumerate(triangles):
        planes = []
        for e in range(len(tri)):
            p, q = cut[tri[e]], cut[tri[(e + 1) % len(tri)]]
            d = (q - p) / np.linalg.norm(q - p)
            out.append(f"region {name}_p{t}e{e} plane {p[0]:.17g} {p[1]:.17g} 0 {-d[1]:.17g} "
                       f"{d[0]:.17g} 0 units box")
            planes.append(f"{name}_p{t}e{e}")
        out.append(f"region {name}_p{t} intersect {len(planes)} {' '.join(planes)} side out "
                   "units box")
        pieces.insert(t, f"{name}_p{t}")
    out.append(f"region {name} intersect {len(pieces)} {' '.join(pieces)} units box")
    return out


def lammps_restitution(restitution: float) -> float:
    """e_L for which LAMMPS's ``coeff_restitution`` damping equals granflow's for ``restitution``."""
    c = damping_coefficient(restitution)
    if c == 0.0:
        return 1.0
    beta = c / _ROOT_5_6
    if beta >= 1.0:
        raise ValueError(f"restitution {restitution} needs damping beyond what LAMMPS's "
                         "coeff_restitution model expresses (beta >= 1)")
    return math.exp(-beta * math.pi / math.sqrt(1.0 - beta * beta))


def rolling_spring(material: Material, radius: float) -> tuple[float, float]:
    """(k_r N/m, gamma_r N s/m) of LAMMPS's rolling spring-dashpot for parcels of ``radius``:
    the normal Hertz stiffness at an overlap of 1 % of the radius, critically damped."""
    e_star, _ = effective_moduli(material.youngs_modulus, material.poisson_ratio)
    r_star = 0.5 * radius
    k = 2.0 * e_star * math.sqrt(r_star * 0.01 * radius)
    mass = material.density * 4.0 / 3.0 * math.pi * radius**3
    return k, 2.0 * math.sqrt(k * 0.5 * mass)


Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class LammpsModel:
    """Everything LAMMPS needs besides the particles: material, walls, gravity, box, inlet zone.

    ``material`` is the parcel material (diameter = parcel diameter, scaled E);
    ``walls`` granflow's :class:`PlaneWall` / :class:`CylinderWall` / :class:`PrismWall`
    list (prisms' convex corners rounded by ``corner_radius`` (m, None: the parcel radius):
    :func:`prism_regions`); ``box`` the simulation box (particles leaving it are deleted:
    the outflow); ``periodic_y`` whether y is periodic; ``x_release`` the end of the inlet
    zone (None: no inlet zone).
    """

    material: Material
    walls: Sequence[PlaneWall | CylinderWall | PrismWall]
    gravity: tuple[float, float, float]
    box: Box
    periodic_y: bool
    x_release: float | None
    ranks: int = 1
    corner_radius: float | None = None

    @property
    def rounding(self) -> float:
        """The radius (m) rounding prisms' convex corners."""
        return 0.5 * self.material.diameter if self.corner_radius is None else self.corner_radius

    def _contact(self, friction: float, rolling: float) -> str:
        m = self.material
        e_star, g_star = effective_moduli(m.youngs_modulus, m.poisson_ratio)
        k_r, gamma_r = rolling_spring(m, 0.5 * m.diameter)
        return (f"hertz/material {m.youngs_modulus:.17g} {lammps_restitution(m.restitution):.17g} "
                f"{m.poisson_ratio:.17g} tangential mindlin NULL "
                f"{math.sqrt(4.0 * g_star / e_star):.17g} {friction:.17g} "
                f"rolling sds {k_r:.17g} {gamma_r:.17g} {rolling:.17g} damping coeff_restitution limit_damping")

    def pair_model(self) -> str:
        """``pair_coeff`` model between particles (rolling limit x R / R* = 2)."""
        m = self.material
        return self._contact(m.friction_pp, 2.0 * m.rolling_friction)

    def wall_commands(self) -> list[str]:
        m = self.material
        r = 0.5 * m.diameter
        out = []
        for k, w in enumerate(self.walls):
            mu = m.friction_wall if w.friction is None else w.friction
            mu_r = m.rolling_friction if w.rolling_friction is None else w.rolling_friction
            name = f"wall{k}"
            if isinstance(w, PrismWall):
                out += prism_regions(name, w, self.rounding)
                out.append(f"fix {name} all wall/gran/region granular "
                           f"{self._contact(mu, mu_r)} region {name}")
                continue
            if isinstance(w, CylinderWall):
                (cx, cy), rc = w.center, w.radius
                out.append(f"region {name} cylinder z {cx:.17g} {cy:.17g} {rc:.17g} INF INF "
                           "side out units box")
                out.append(f"fix {name} all wall/gran/region granular "
                           f"{self._contact(mu, mu_r * (rc + r) / rc)} region {name}")
                continue
            normal = np.asarray(w.normal, float)
            normal = normal / np.linalg.norm(normal)
            axis = int(np.argmax(np.abs(normal)))
            if abs(abs(normal[axis]) - 1.0) > 1e-12 or axis == 0:
                raise ValueError(f"wall {k}: a plane with normal {w.normal} has no LAMMPS "
                                 "zplane/yplane equivalent (only bed-normal and cross-slope planes)")
            at = float(np.dot(normal, w.point)) * float(np.sign(normal[axis]))
            bounds = f"{at:.17g} NULL" if normal[axis] > 0 else f"NULL {at:.17g}"
            style = "zplane" if axis == 2 else "yplane"
            out.append(f"fix {name} all wall/gran granular {self._contact(mu, mu_r)} "
                       f"{style} {bounds}")
        return out

    def setup_commands(self, dt: float) -> list[str]:
        """The input up to (not including) the first particles and ``run``."""
        (x0, x1), (y0, y1), (z0, z1) = self.box
        g = np.asarray(self.gravity, float)
        g_norm = float(np.linalg.norm(g))
        m = self.material
        skin = 0.2 * m.diameter
        cmds = [
            "units si", "atom_style sphere", "atom_modify map yes", "dimension 3",
            f"boundary f {'p' if self.periodic_y else 'f'} fm", "newton off",
            "comm_modify vel yes",
            f"region box block {x0:.17g} {x1:.17g} {y0:.17g} {y1:.17g} {z0:.17g} {z1:.17g} units box",
            "create_box 1 box",
            "pair_style granular",
            f"pair_coeff * * {self.pair_model()}",
            f"neighbor {skin:.17g} bin", "neigh_modify delay 0 every 1 check yes",
            "thermo_style custom step atoms", "thermo_modify lost ignore norm no", "thermo 0",
        ]
        if self.ranks > 1:
            cmds.insert(7, "processors * * 1")
        if self.x_release is not None:
            xr = f"{self.x_release:.17g}"
            cmds += [f"region {ZONE_GROUP} block INF {xr} INF INF INF INF units box",
                     f"group {ZONE_GROUP} dynamic all region {ZONE_GROUP} every 1"]
        cmds.append("fix integrate all nve/sphere")
        if g_norm > 0.0:
            d = g / g_norm
            cmds.append(f"fix gravity all gravity {g_norm:.17g} vector {d[0]:.17g} {d[1]:.17g} "
                        f"{d[2]:.17g}")
        cmds += self.wall_commands()
        if self.x_release is not None:
            # after gravity and the walls: the zone's forces are zeroed once all are summed
            cmds.append(f"fix convey {ZONE_GROUP} setforce 0.0 0.0 0.0")
        cmds.append(f"timestep {dt:.17g}")
        return cmds


def atoms_data(ids, pos, vel, omg, rad, density: float, box: Box) -> str:
    """A LAMMPS data file (atom style sphere) of these particles, ids as given (>= 1)."""
    n = len(ids)
    (x0, x1), (y0, y1), (z0, z1) = box
    head = (f"granflow particles\n\n{n} atoms\n1 atom types\n\n{x0:.17g} {x1:.17g} xlo xhi\n"
            f"{y0:.17g} {y1:.17g} ylo yhi\n{z0:.17g} {z1:.17g} zlo zhi\n")
    atoms = np.column_stack([ids, np.ones(n), 2.0 * np.asarray(rad), np.full(n, density), pos])
    vels = np.column_stack([ids, vel, omg])
    fmt_a = "%d %d" + " %.17g" * 5
    fmt_v = "%d" + " %.17g" * 6
    a = "\n".join(fmt_a % tuple(row) for row in atoms)
    v = "\n".join(fmt_v % tuple(row) for row in vels)
    return f"{head}\nAtoms # sphere\n\n{a}\n\nVelocities\n\n{v}\n"
