"""Contacts of DEM spheres with vertical polygonal prisms (issue 24): a face and a vertical
edge impact like today's plane wall, oblique impacts slide and spin like it, reflex corners
of concave polygons push once, a sphere rests against a face, and the bins find exactly the
contacts a search of every feature finds."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from solvers.dem import ParticleSystem, PlaneWall
from solvers.dem.contact import rayleigh_time
from solvers.dem.prism_walls import (
    PRISM_SLOTS,
    brute_force_features,
    feature_contact,
    features_near,
    polygon_gaps,
    prism_arrays,
    prism_walls_from_polygons,
)
from solvers.dem.solver import DEMSolver
from solvers.dem.walls import PrismWall
from solvers.errors import SceneNotSupportedError
from solvers.lammps.config import LammpsConfig
from solvers.lammps.system import LammpsSystem
from solvers.lammps.translate import LammpsModel, prism_regions
from solvers.scene import Material

TABLE_I = Material()
R = 0.5 * TABLE_I.diameter
E_STAR = TABLE_I.youngs_modulus / (2.0 * (1.0 - TABLE_I.poisson_ratio ** 2))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _impact(walls, start, velocity, gap_of, omega=(0.0, 0.0, 0.0), material=TABLE_I,
            steps=600):
    """One sphere from ``start`` at ``velocity`` against ``walls`` without gravity, stepped at
    a twentieth of the default step: (final velocity, final spin, contact time (s))."""
    system = ParticleSystem([start], [R], material, velocities=[velocity],
                            angular_velocities=[omega], walls=walls, dt_fraction=0.01)
    ts, gaps = [0.0], [gap_of(system.positions[0])]
    for _ in range(steps):
        system.advance(system.dt)
        ts.append(system.t)
        gaps.append(gap_of(system.positions[0]))
    gaps = np.array(gaps)
    closing = np.flatnonzero((gaps[:-1] > 0) & (gaps[1:] <= 0))[0]
    opening = np.flatnonzero((gaps[:-1] <= 0) & (gaps[1:] > 0))[0]

    def cross(k):
        return ts[k] + (ts[k + 1] - ts[k]) * gaps[k] / (gaps[k] - gaps[k + 1])

    return system.velocities[0], system.angular_velocities[0], cross(opening) - cross(closing)


# a triangle with a face whose outward normal is at 30 degrees, its apex vertex convex
TRIANGLE = np.array([[0.0, 0.0], [0.02, 0.0], [0.004, 0.015]])
FACE_A, FACE_B = TRIANGLE[1], TRIANGLE[2]
FACE_N = _unit([FACE_B[1] - FACE_A[1], -(FACE_B[0] - FACE_A[0])])  # outward (CCW polygon)


def _face_point() -> np.ndarray:
    return 0.5 * (FACE_A + FACE_B)


def test_normal_impact_on_a_face_and_on_an_edge_matches_the_plane_wall():
    speed = 0.8
    mid = _face_point()
    start = mid + (R + 2e-6) * FACE_N
    plane = [PlaneWall((*mid, 0.0), (*FACE_N, 0.0))]
    v_plane, _, tc_plane = _impact(plane, (*start, 0.0), (*(-speed * FACE_N), 0.0),
                                   lambda p: float((p[:2] - mid) @ FACE_N) - R)
    e_plane = float(v_plane[:2] @ FACE_N) / speed
    prism = [PrismWall(TRIANGLE)]
    v_face, _, tc_face = _impact(prism, (*start, 0.0), (*(-speed * FACE_N), 0.0),
                                 lambda p: float((p[:2] - mid) @ FACE_N) - R)
    e_face = float(v_face[:2] @ FACE_N) / speed
    # the apex (0.02, 0): a sphere along the outward bisector of its normal cone meets the
    # vertical edge, with the normal along the line of flight
    apex = TRIANGLE[1]
    out = _unit(_unit(apex - TRIANGLE[0]) + _unit(apex - TRIANGLE[2]))
    start_e = apex + (R + 2e-6) * out
    v_edge, _, tc_edge = _impact(prism, (*start_e, 0.0), (*(-speed * out), 0.0),
                                 lambda p: float(np.linalg.norm(p[:2] - apex)) - R)
    e_edge = float(v_edge[:2] @ out) / speed
    print(f"restitution plane {e_plane:.6f} face {e_face:.6f} edge {e_edge:.6f}; contact time "
          f"plane {tc_plane:.6e} s face {tc_face:.6e} s edge {tc_edge:.6e} s")
    assert e_plane == pytest.approx(TABLE_I.restitution, rel=0.01)
    for e, tc in ((e_face, tc_face), (e_edge, tc_edge)):
        assert e == pytest.approx(e_plane, rel=0.01)
        assert tc == pytest.approx(tc_plane, rel=0.01)
    # no sideways kick: the rebound stays on the line of flight
    assert abs(float(v_edge[:2] @ np.array([-out[1], out[0]]))) < 1e-9 * speed


def test_oblique_impact_on_a_face_slides_and_spins_like_the_plane_wall():
    """45 degrees with spin: the tangential rebound and spin (sticking, then Coulomb slip)
    equal the plane wall's."""
    mid = _face_point()
    tangent = np.array([-FACE_N[1], FACE_N[0]])
    start = mid + (R + 2e-6) * FACE_N - 3 * R * tangent
    v_in = 0.6 * (-FACE_N + tangent)
    velocity, omega = (*v_in, 0.0), (0.0, 0.0, 150.0)
    runs = []
    for walls in ([PlaneWall((*mid, 0.0), (*FACE_N, 0.0))], [PrismWall(TRIANGLE)]):
        v, w, tc = _impact(walls, (*start, 0.0), velocity,
                           lambda p: float((p[:2] - mid) @ FACE_N) - R, omega=omega)
        runs.append((float(v[:2] @ FACE_N), float(v[:2] @ tangent), w[2], tc))
    (vn_p, vt_p, w_p, tc_p), (vn_f, vt_f, w_f, tc_f) = runs
    print(f"plane: vn {vn_p:.6f} vt {vt_p:.6f} m/s spin {w_p:.4f} rad/s; "
          f"face: vn {vn_f:.6f} vt {vt_f:.6f} spin {w_f:.4f}")
    assert vt_p < 0.6 - 1e-3 and w_p != pytest.approx(150.0, rel=0.01)  # friction acted
    assert vn_f == pytest.approx(vn_p, rel=1e-6)
    assert vt_f == pytest.approx(vt_p, rel=1e-6)
    assert w_f == pytest.approx(w_p, rel=1e-6)
    assert tc_f == pytest.approx(tc_p, rel=1e-6)


# a concave "notch" polygon: vertex 3 (0.01, 0.01) is reflex, its exterior notch 90 degrees
NOTCH = np.array([[0.0, 0.0], [0.02, 0.0], [0.02, 0.02], [0.01, 0.01], [0.0, 0.02]])


def _wall_normal_forces(system) -> np.ndarray:
    return system.wall_forces()["normal_force"][0]


def _at_rest(position, walls) -> ParticleSystem:
    return ParticleSystem([position], [R], TABLE_I, walls=walls)


def _hertz(delta: float) -> float:
    return 4.0 / 3.0 * E_STAR * math.sqrt(R) * delta ** 1.5


def test_a_sphere_in_a_right_angle_notch_feels_each_face_once():
    """Centre on the notch's bisector 0.99 R from each face: two contact points, each pushing
    along its face's normal, the sum along the bisector (the corner is outside the sphere)."""
    vertex = NOTCH[3]
    d = 0.99 * R
    centre = vertex + np.array([0.0, d * math.sqrt(2.0)])
    system = _at_rest((*centre, 0.0), [PrismWall(NOTCH)])
    fn = _wall_normal_forces(system)
    assert (fn > 0).sum() == 2
    assert fn[fn > 0] == pytest.approx(_hertz(R - d), rel=1e-9)
    force = system.frc[0]
    assert force[0] == pytest.approx(0.0, abs=1e-12 * abs(force[1]))
    assert force[1] == pytest.approx(2 * _hertz(R - d) / math.sqrt(2.0), rel=1e-9)


def test_a_sphere_at_a_shallow_reflex_corner_is_pushed_once():
    """A 170 degree notch: a sphere holding the reflex vertex overlaps both faces with one
    cap; it feels one contact, along the nearer face's normal, with that face's Hertz force."""
    half = math.radians(85.0)  # half the exterior angle
    vertex = np.array([0.01, 0.01])
    left = vertex + 0.01 * np.array([-math.sin(half), math.cos(half)])
    right = vertex + 0.01 * np.array([math.sin(half), math.cos(half)])
    polygon = np.array([[left[0], 0.0], [right[0], 0.0], right, vertex, left])
    walls = [PrismWall(polygon)]
    n_right = _unit([-(vertex - right)[1], (vertex - right)[0]])  # inward normal of face 2
    centre = vertex + np.array([0.05 * R, 0.99 * R])
    gap_right = float((centre - vertex) @ -n_right)
    system = _at_rest((*centre, 0.0), walls)
    fn = _wall_normal_forces(system)
    assert (fn > 0).sum() == 1
    assert fn.max() == pytest.approx(_hertz(R - gap_right), rel=1e-9)
    force = system.frc[0, :2]
    assert force == pytest.approx(-fn.max() * n_right, rel=1e-9)
    # both faces would touch without the rule: the shallow corner is not counted twice
    pr = prism_arrays([polygon], [0.5], [0.0], R)
    gaps = [feature_contact(2 * j, *centre, R, pr.vert, pr.nxt, pr.prv, pr.face, pr.convex)[0]
            for j in range(len(polygon))]
    assert sum(g >= 0 for g in gaps) == 1


def test_a_sphere_at_a_convex_corner_of_a_concave_polygon_meets_the_edge_only():
    corner = NOTCH[2]  # (0.02, 0.02), convex
    direction = _unit([1.0, 2.0])  # inside the corner's exterior cone, off its bisector
    centre = corner + 0.98 * R * direction
    system = _at_rest((*centre, 0.0), [PrismWall(NOTCH)])
    fn = _wall_normal_forces(system)
    assert (fn > 0).sum() == 1
    assert fn.max() == pytest.approx(_hertz(0.02 * R), rel=1e-9)
    assert system.frc[0, :2] == pytest.approx(fn.max() * direction, rel=1e-9)


def test_a_sphere_off_a_wedge_apex_feels_no_extended_face_plane():
    """1.5 R upstream of a 10 degree wedge's apex, within R of both faces' extended lines:
    the apex edge is out of reach, so nothing touches (face planes would push)."""
    tan = math.tan(math.radians(10.0))
    wedge = np.array([[0.0, 0.0], [0.02, -0.02 * tan], [0.02, 0.02 * tan]])
    centre = np.array([-1.5 * R, 0.0])
    assert 1.5 * R * math.sin(math.radians(10.0)) < R  # inside the planes' reach
    pr = prism_arrays([wedge], [0.5], [0.0], R)
    assert brute_force_features(pr, *centre, R) == []
    system = _at_rest((*centre, 0.0), [PrismWall(wedge)])
    assert not _wall_normal_forces(system).any() and not system.frc[0].any()
    closer = centre + np.array([0.6 * R, 0.0])  # 0.9 R from the apex: the edge only
    assert [g for g, *_ in brute_force_features(pr, *closer, R)] == [1]


def test_a_sphere_resting_against_a_face_on_the_chute_is_stationary():
    """On a 40 degree bed with a square prism downstream: the sphere settles against its
    upstream face and stays; the face carries the downslope weight."""
    zeta = math.radians(40.0)
    g = 9.81
    square = np.array([[0.01, 0.0], [0.02, 0.0], [0.02, 0.01], [0.01, 0.01]])
    walls = [PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), PrismWall(square)]
    system = ParticleSystem([[0.01 - R - 1e-6, 0.005, R + 1e-6]], [R], TABLE_I, walls=walls,
                            gravity=(g * math.sin(zeta), 0.0, -g * math.cos(zeta)))
    system.advance(0.02)
    before = system.positions[0].copy()
    system.advance(0.01)
    moved = float(np.linalg.norm(system.positions[0] - before))
    speed = float(np.linalg.norm(system.velocities[0]))
    weight = system.masses_kg[0] * g
    fn = _wall_normal_forces(system)
    print(f"moved {moved:.3e} m in 10 ms, speed {speed:.3e} m/s, face force "
          f"{fn[1:].sum() / (weight * math.sin(zeta)):.6f} m g sin(zeta)")
    assert moved < 1e-9 and speed < 1e-6
    # at rest: the face and the bed balance gravity; the face carries the downslope weight
    # but for what the bed's static friction took on while the sphere settled
    assert np.abs(system.frc[0]).max() < 1e-3 * weight
    assert fn[1:].sum() == pytest.approx(weight * math.sin(zeta), rel=0.05)
    assert (fn[1:] > 0).sum() == 1 and fn[0] == pytest.approx(weight * math.cos(zeta), rel=0.05)


def _star(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = 0.01 * (1.0 + 0.6 * rng.uniform(-1, 1, n))
    return 0.03 + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


def test_the_bins_give_the_contacts_of_a_search_over_every_feature():
    """A 120-vertex star (concave) and a wedge, 4000 spheres around them: the same contacts,
    and the kernels' forces at rest are the Hertz forces of those contacts."""
    star, wedge = _star(120, 3), np.array([[0.06, 0.02], [0.08, 0.025], [0.06, 0.03]])
    r = 0.4e-3
    pr = prism_arrays([star, wedge], [0.5, 0.5], [0.0, 0.0], r)
    rng = np.random.default_rng(5)
    points = rng.uniform([0.01, 0.01], [0.085, 0.05], (4000, 2))
    expected, found = [], []
    for x, y in points:
        brute = brute_force_features(pr, x, y, r)
        near = features_near(pr, x, y)
        binned = [(g, *feature_contact(g, x, y, r, pr.vert, pr.nxt, pr.prv, pr.face,
                                       pr.convex)) for g in near]
        binned = sorted(c for c in binned if c[1] >= 0.0)
        assert [c[0] for c in binned] == [c[0] for c in brute], (x, y)
        expected.append(brute)
        found.append(binned)
    touching = sum(len(c) > 0 for c in expected)
    assert touching > 100 and max(len(c) for c in expected) >= 2
    assert pr.items.size < 40 * 2 * len(pr.vert)  # each feature listed in a few bins only
    system = ParticleSystem(np.column_stack([points, np.zeros(len(points))]),
                            np.full(len(points), r), TABLE_I,
                            walls=prism_walls_from_polygons([star, wedge]))
    fn = system.wall_forces()["normal_force"][np.argsort(system.ids)]  # in input order
    assert fn.shape == (len(points), PRISM_SLOTS)
    for k, contacts in enumerate(expected):
        want = sorted(4.0 / 3.0 * E_STAR * math.sqrt(r) * (r - gap) ** 1.5
                      for _, gap, _, _ in contacts)
        assert sorted(fn[k][fn[k] > 0]) == pytest.approx(want, rel=1e-9), k


def test_the_tangential_spring_is_carried_from_a_face_round_a_corner():
    """A sphere sliding along a face over a convex corner keeps its tangential displacement
    where the contact moves from the face onto the edge (one slot, re-keyed)."""
    square = np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]])
    start = (0.01 - 1.5e-6, -(R - 0.005 * R), 0.0)  # 0.5 % overlap on face 0, near the corner
    system = ParticleSystem([start], [R], TABLE_I, velocities=[(0.05, 0.0, 0.0)],
                            walls=[PrismWall(square)], dt_fraction=0.05)
    xi, keys = [], []
    for _ in range(40):
        system.advance(system.dt)
        xi.append(np.linalg.norm(system.wxi[0], axis=1))
        keys.append(system.wkey[0].copy())
    switch = next(s for s, row in enumerate(keys) if 4 in row)  # the edge at vertex 1 (id 3)
    before, after = keys[switch - 1], keys[switch]
    assert list(before).count(1) == 1 and 1 not in after  # face 0 (id 0) gave way to it
    slot = int(np.flatnonzero(after == 4)[0])
    assert before[slot] == 1  # the same slot
    old = xi[switch - 1][slot]
    growth = 0.05 * system.dt  # at most one step of sliding
    print(f"|xi| before {old:.3e} m, after {xi[switch][slot]:.3e} m, one step {growth:.1e} m")
    assert old > 3 * growth
    assert xi[switch][slot] == pytest.approx(old, abs=growth)


def test_prism_walls_from_polygons_and_the_solver_take_vertices():
    triangle = [[0.1, 0.05], [0.12, 0.05], [0.11, 0.07]]
    (wall,) = prism_walls_from_polygons([np.array(triangle)])
    assert isinstance(wall, PrismWall) and np.allclose(wall.vertices, triangle)
    strip = SimpleNamespace(lo_side="wall", hi_side="wall", lo=0.0, hi=0.2)
    fake = SimpleNamespace(strip=strip, parcel_diameter=1e-3, mirror_images=False,
                           scene=SimpleNamespace(obstacles=[SimpleNamespace(vertices=triangle)]))
    walls = DEMSolver.walls(fake)
    assert [type(w).__name__ for w in walls] == ["PlaneWall", "PlaneWall", "PlaneWall",
                                                  "PrismWall"]
    with pytest.raises(ValueError, match="zero area"):
        prism_arrays([np.array([[0, 0], [1, 1], [2, 2.0]])], [0.5], [0.0], R)


WEDGE_TAN = math.tan(math.radians(20.0))
WEDGE = np.array([[0.0, 0.0], [0.006, -0.006 * WEDGE_TAN], [0.006, 0.006 * WEDGE_TAN]])


def test_lammps_regions_of_a_convex_prism_round_its_corners_tangentially():
    lines = prism_regions("wall0", PrismWall(WEDGE, label="obstacles[0]"), R)
    assert lines[-1].startswith("region wall0 intersect 4 wall0_p0 ")  # one piece, 3 roundings
    cylinders = [ln.split() for ln in lines if " cylinder z " in ln]
    assert len(cylinders) == 3
    pr = prism_arrays([WEDGE], [0.5], [0.0], R)
    for words in cylinders:  # each rounding touches its corner's two faces
        centre = np.array([float(words[4]), float(words[5])])
        gaps = sorted(-float((centre - pr.vert[j]) @ pr.face[j, 3:5]) for j in range(3))
        assert gaps[0] == pytest.approx(R, rel=1e-9) and gaps[1] == pytest.approx(R, rel=1e-9)
    # the notch: 4 convex corners cut (9 outline vertices), 7 ear-clipping triangles
    lines = prism_regions("wall1", PrismWall(NOTCH, label="obstacles[2]"), R)
    last = lines[-1].split()
    assert last[2] == "intersect" and int(last[3]) == 4 + 7 == len(last) - 6
    assert sum(" cylinder z " in ln for ln in lines) == 4
    with pytest.raises(SceneNotSupportedError, match=r"obstacles\[0\].*face \d"):
        prism_regions("wall0", PrismWall(WEDGE, label="obstacles[0]"), 0.01)


def _lammps_impact(walls, start, velocity, gap_of, steps, material=TABLE_I, corner_radius=None):
    """LAMMPS's run of :func:`_impact`'s sphere, prisms' convex corners rounded by
    ``corner_radius`` (m, None: R): (final velocity, contact time (s))."""
    box = ((-0.01, 0.01), (-0.01, 0.01), (-0.01, 0.01))
    dt = 0.01 * rayleigh_time(R, TABLE_I.density, TABLE_I.youngs_modulus, TABLE_I.poisson_ratio)
    model = LammpsModel(material=material, walls=walls, gravity=(0.0, 0.0, 0.0), box=box,
                        periodic_y=False, x_release=None, corner_radius=corner_radius)
    system = LammpsSystem(model, dt, LammpsConfig().launch_command())
    try:
        system.add(np.array([1]), np.array([start]), np.array([velocity]), np.zeros((1, 3)),
                   np.array([R]))
        rows = system.trace(steps, ["x[1]", "y[1]", "z[1]", "vx[1]", "vy[1]", "vz[1]"])
    finally:
        system.close()
    gaps = np.array([gap_of(row[:3]) for row in rows])
    inside = np.flatnonzero(gaps <= 0)
    a, b = inside[0], inside[-1]
    t_in = a - gaps[a] / (gaps[a] - gaps[a - 1])
    t_out = b + gaps[b] / (gaps[b] - gaps[b + 1])
    return rows[-1, 3:], (t_out - t_in) * dt


def test_lammps_face_impact_matches_granflows_prism():
    """Through the lammps kind's translation a face impact is granflow's (restitution and
    contact time within 1 %)."""
    speed = 0.8
    normal = _unit([WEDGE[1, 1] - WEDGE[0, 1], -(WEDGE[1, 0] - WEDGE[0, 0])])  # face 0's, outward
    mid = 0.5 * (WEDGE[0] + WEDGE[1])
    start = (*(mid + (R + 2e-6) * normal), 0.0)
    velocity = (*(-speed * normal), 0.0)

    def face_gap(p):
        return float((np.asarray(p)[:2] - mid) @ normal) - R

    walls = [PrismWall(WEDGE, label="obstacles[0]")]
    v_g, _, tc_g = _impact(walls, start, velocity, face_gap, steps=700)
    v_l, tc_l = _lammps_impact(walls, start, velocity, face_gap, 700)
    e_g, e_l = float(v_g[:2] @ normal) / speed, float(v_l[:2] @ normal) / speed
    print(f"face: e granflow {e_g:.6f} LAMMPS {e_l:.6f}; t_c {tc_g:.6e} s vs {tc_l:.6e} s")
    assert e_l == pytest.approx(e_g, rel=0.01) and tc_l == pytest.approx(tc_g, rel=0.01)


@pytest.mark.parametrize("rounding", [1.0, 0.5, 0.25, 0.1])
def test_lammps_rounded_apex_impact_is_granflows_edge_with_lammps_curvature(rounding):
    """Head-on at the wedge's apex, rounded with radius R_c = rounding x R: LAMMPS meets the
    cylinder at its exact distance (the rebound is on the axis), takes its curvature radius
    as 2 R_c (R* = 2 R R_c / (R + 2 R_c) against granflow's edge R* = R), so the
    restitution is granflow's and the Hertz contact time longer by
    ((R + 2 R_c) / (2 R_c))^(1/5), within 1 %."""
    speed = 0.8
    rc = rounding * R
    walls = [PrismWall(WEDGE, label="obstacles[0]")]
    setback = rc * (1.0 / math.sin(math.radians(20.0)) - 1.0)
    v_g, _, tc_g = _impact(walls, (-R - 2e-6, 0.0, 0.0), (speed, 0.0, 0.0),
                           lambda p: float(np.linalg.norm(p[:2])) - R, steps=700)
    centre = np.array([rc / math.sin(math.radians(20.0)), 0.0])
    v_l, tc_l = _lammps_impact(walls, (setback - R - 2e-6, 0.0, 0.0), (speed, 0.0, 0.0),
                               lambda p: float(np.linalg.norm(np.asarray(p)[:2] - centre)) - R - rc,
                               1000, corner_radius=rc)
    e_g, e_l = -v_g[0] / speed, -v_l[0] / speed
    hertz = ((R + 2.0 * rc) / (2.0 * rc)) ** 0.2
    print(f"apex, R_c = {rounding} R: e granflow {e_g:.6f} LAMMPS {e_l:.6f}; t_c {tc_g:.6e} s "
          f"vs {tc_l:.6e} s (ratio {tc_l / tc_g:.5f}, Hertz {hertz:.5f})")
    assert e_l == pytest.approx(e_g, rel=0.01)
    assert abs(v_l[1]) < 1e-6 * speed
    assert tc_l / tc_g == pytest.approx(hertz, rel=0.01)


def test_prism_contacts_continue_bit_for_bit_from_a_saved_state():
    """The prism slots (keys and histories) are part of the state: a restored system
    continues exactly; a state saved before prism walls existed (no ``wkey``) still loads."""
    square = np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]])
    args = dict(velocities=[(0.05, 0.0, 0.0)], walls=[PrismWall(square)], dt_fraction=0.05,
                gravity=(0.0, 50.0, 0.0))
    start = [(0.01 - 3e-5, -(R - 0.002 * R), 0.0)]
    straight = ParticleSystem(start, [R], TABLE_I, **args)
    straight.advance(200 * straight.dt)
    state = straight.state()
    assert state["particles"]["wkey"].any()
    straight.advance(200 * straight.dt)
    again = ParticleSystem(start, [R], TABLE_I, **args)
    again.restore(state)
    again.advance(200 * again.dt)
    for name in ("pos", "vel", "omg", "wxi", "wkey"):
        assert np.array_equal(getattr(straight, name)[:1], getattr(again, name)[:1]), name
    old = dict(state, particles={k: v for k, v in state["particles"].items() if k != "wkey"})
    again.restore(old)
    assert not again.wkey.any()


def test_lammps_notch_impact_matches_granflows_two_face_contact():
    """A sphere driven into a concave polygon's 90-degree notch along its bisector touches
    both faces at once, in granflow and through the lammps kind's triangles. Without
    friction (the kinds' tangential laws differ by MODEL_DIFFERENCES) the two contacts act
    as one along the bisector: the rebound is e times the impact speed in both, and the
    contact times agree, within 1 %."""
    smooth = TABLE_I.model_copy(update={"friction_wall": 0.0, "rolling_friction": 0.0})
    notch = NOTCH - NOTCH[3]  # the reflex vertex at the origin, inside LAMMPS's box
    walls = [PrismWall(notch, label="obstacles[0]")]
    start, velocity = (0.0, math.sqrt(2.0) * (R + 2e-6), 0.0), (0.0, -0.8, 0.0)

    def gap(p):
        return float(np.asarray(p)[1]) / math.sqrt(2.0) - R

    v_g, _, tc_g = _impact(walls, start, velocity, gap, material=smooth, steps=700)
    v_l, tc_l = _lammps_impact(walls, start, velocity, gap, 700, material=smooth)
    print(f"notch: vy granflow {v_g[1]:.6f} LAMMPS {v_l[1]:.6f} m/s; t_c {tc_g:.6e} s vs "
          f"{tc_l:.6e} s")
    assert v_g[1] / 0.8 == pytest.approx(TABLE_I.restitution, rel=0.01) and abs(v_g[0]) < 1e-9
    assert v_l[1] == pytest.approx(v_g[1], rel=0.01) and abs(v_l[0]) < 1e-6
    assert tc_l == pytest.approx(tc_g, rel=0.01)


def test_the_lammps_overlap_check_measures_the_rounded_corner_lammps_holds():
    """A sphere resting on the rounding of a wedge's apex is not an overlap, though its
    centre is nearer the sharp apex than a radius (the LAMMPS kind rounds convex corners)."""
    from solvers.lammps.overlap import worst_overlap
    from solvers.lammps.translate import RoundedPrism

    rp = RoundedPrism.of(PrismWall(WEDGE), R)
    apex = int(np.argmin(rp.v[:, 0]))
    outward = -(rp.a[apex] + rp.b[apex]) / np.linalg.norm(rp.a[apex] + rp.b[apex])
    touching = rp.centres[apex] + 2.0 * R * outward  # touches the rounding's arc
    assert rp.gaps(touching[None])[0] == pytest.approx(R, rel=1e-9)
    sharp = polygon_gaps(touching[None], WEDGE)[0]
    assert sharp < 0.5 * R  # the sharp wedge would read an overlap of more than half a radius
    pos = np.array([[*touching, 0.01]])
    worst, _ = worst_overlap(pos, np.array([R]), [PrismWall(WEDGE)], R)
    assert worst == pytest.approx(0.0, abs=1e-9)
    # along a face, away from the corners, the rounded and the sharp gaps agree
    mid = 0.5 * (WEDGE[1] + WEDGE[2]) + np.array([0.5 * R, 0.0])
    assert rp.gaps(mid[None])[0] == pytest.approx(polygon_gaps(mid[None], WEDGE)[0], rel=1e-12)
