"""The DEM's half Verlet list: every close pair listed once, rebuilt only after half a
skin of relative motion, contact history kept across builds and re-sorts, and results
independent of the thread count."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.dem import ParticleSystem, PlaneWall
from solvers.dem import kernels as K
from solvers.dem.fields import allocate_particles
from solvers.dem.neighbours import SLAB
from solvers.scene import Material

TABLE_I = Material()
R = 0.5 * TABLE_I.diameter
G = 9.80


def _close_pairs(pos, rad, gap, period=None):
    """Brute force: id pairs (i < j) whose surfaces are closer than ``gap``."""
    d = pos[None, :, :] - pos[:, None, :]
    if period is not None:
        d[..., 1] -= period * np.round(d[..., 1] / period)
    dist = np.linalg.norm(d, axis=-1)
    close = dist < rad[:, None] + rad[None, :] + gap
    i, j = np.nonzero(np.triu(close, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _loose_pack(n_side, seed, spacing=2.1 * R):
    rng = np.random.default_rng(seed)
    k = np.arange(n_side)
    grid = np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)
    pos = (grid + 0.5) * spacing + rng.uniform(-0.08 * R, 0.08 * R, grid.shape)
    return pos, R * rng.uniform(0.9, 1.1, len(pos))


def _listed_ids(system):
    a, b = system.neighbour_pairs().T
    ids = system.ids
    pairs = [tuple(sorted(p)) for p in zip(ids[a].tolist(), ids[b].tolist(), strict=True)]
    return pairs


def test_the_half_list_holds_every_pair_within_the_skin_exactly_once():
    pos, rad = _loose_pack(7, seed=1)
    period = 7 * 2.1 * R
    skin = 0.3 * R
    system = ParticleSystem(pos, rad, TABLE_I, periodic_y=(0.0, period), skin=skin)
    listed = _listed_ids(system)
    assert len(listed) == len(set(listed)), "a pair is listed twice"
    by_id = np.argsort(system.ids)
    expected = _close_pairs(system.positions[by_id], system.radii[by_id], skin, period)
    assert set(listed) == expected
    a, b = system.neighbour_pairs().T
    assert (a < b).all()


def test_a_particle_with_more_pairs_than_the_slab_is_listed_whole():
    """A small sphere inside a shell of 26 large ones has more list partners than the
    one-pass build's slab holds (``SLAB``): the build scans again and loses none."""
    big = 4.0 * R
    k = np.array([-1, 0, 1])
    shell = np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)
    shell = shell[np.abs(shell).sum(axis=1) > 0] * 2.0 * big * 0.75
    pos = np.vstack([[0.0, 0.0, 0.0], shell]) + 1.0
    rad = np.concatenate([[0.5 * R], np.full(len(shell), big)])
    skin = 1.5 * big
    system = ParticleSystem(pos, rad, TABLE_I, skin=skin, resort_interval=10**6)
    listed = _listed_ids(system)
    assert sum(0 in pair for pair in listed) == len(shell)
    first, _ = system.neighbour_pairs().T
    assert np.bincount(first).max() > SLAB, "some particle lists more pairs than the slab"
    assert len(listed) == len(set(listed))
    assert set(listed) == _close_pairs(pos, rad, skin)


def test_every_contact_of_a_flowing_pile_is_in_the_list_between_rebuilds():
    pos, rad = _loose_pack(6, seed=2, spacing=2.02 * R)
    zeta = math.radians(40.0)
    system = ParticleSystem(pos, rad, TABLE_I, walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
                            gravity=(G * math.sin(zeta), 0.0, -G * math.cos(zeta)),
                            skin=0.05 * R)
    for _ in range(30):
        system.advance(20 * system.dt)
        by_id = np.argsort(system.ids)
        touching = _close_pairs(system.positions[by_id], system.radii[by_id], 0.0)
        assert touching <= set(_listed_ids(system))
        contacts = system.contacts()
        assert set(zip(contacts["i"].tolist(), contacts["j"].tolist(), strict=True)) == touching
    assert system.list_builds > 5, "the pile must move enough to rebuild the list"


def test_the_list_is_rebuilt_after_half_a_skin_of_motion_relative_to_the_mean_flow():
    """Particles far apart, no gravity: a common translation never triggers a build; one
    particle moving relative to the others does, once per half skin it covers."""
    pos, rad = _loose_pack(3, seed=3, spacing=6 * R)
    n, skin, speed = len(pos), 0.2 * R, 0.5
    together = ParticleSystem(pos, rad, TABLE_I, velocities=np.tile([speed, 0.0, 0.0], (n, 1)),
                              skin=skin)
    together.advance(2000 * together.dt)
    assert together.list_builds == 1
    moved = together.positions[np.argsort(together.ids)] - pos
    assert moved[:, 0] == pytest.approx(speed * together.t, rel=1e-9)
    vel = np.zeros((n, 3))
    vel[np.argmax(pos[:, 0]), 0] = speed  # away from the others: no collision
    one = ParticleSystem(pos, rad, TABLE_I, velocities=vel, skin=skin)
    steps = 2000
    one.advance(steps * one.dt)
    relative = speed * (1.0 - 1.0 / n) * one.dt  # per step, against the frame of the mean
    per_build = math.floor(0.5 * skin / relative) + 1
    assert one.list_builds == 1 + steps // per_build


def _sphere_over_a_fixed_sphere(skin, resort_interval):
    """A sphere rolling and sliding off a fixed one under gravity (one lasting contact)."""
    rough = TABLE_I.model_copy(update={"friction_pp": 0.8})
    tilt = math.radians(15.0)
    top = np.array([math.sin(tilt), 0.05, math.cos(tilt)]) * (2.0 * R - 1e-7)
    system = ParticleSystem([[0.0, 0.0, R], top + [0.0, 0.0, R]], [R, R], rough,
                            gravity=(0.0, 0.0, -G), fixed=[True, False],
                            velocities=[[0, 0, 0], [0.02, 0.0, 0.0]],
                            angular_velocities=[[0, 0, 0], [0.0, 30.0, 0.0]], skin=skin,
                            resort_interval=resort_interval)
    tracks = []
    for _ in range(60):
        system.advance(40 * system.dt)
        order = np.argsort(system.ids)
        tracks.append((system.positions[order], system.angular_velocities[order],
                       len(system.contacts()["i"])))
    return system, tracks


def test_contact_history_survives_list_builds_and_resorts_bit_for_bit():
    rebuilt, fast = _sphere_over_a_fixed_sphere(skin=1e-8, resort_interval=1)
    kept, slow = _sphere_over_a_fixed_sphere(skin=4 * R, resort_interval=10**6)
    assert rebuilt.list_builds > 1000 and kept.list_builds == 1
    moved = np.linalg.norm(fast[-1][0][1] - fast[0][0][1])
    assert moved > 0.2 * R, "the sphere must roll and slide a good part of a radius"
    assert sum(c for _, _, c in fast) >= 30, "in contact most of the time"
    for (p_fast, w_fast, _), (p_slow, w_slow, _) in zip(fast, slow, strict=True):
        assert np.array_equal(p_fast, p_slow)
        assert np.array_equal(w_fast, w_slow)


def _bed(threads):
    """A jittered stack of about 600 spheres on a 40 degree base, periodic across."""
    rng = np.random.default_rng(7)
    i, j, k = np.meshgrid(np.arange(12), np.arange(10), np.arange(5), indexing="ij")
    grid = np.stack([i, j, k], axis=-1).reshape(-1, 3)
    pos = (grid + 0.5) * 1.99 * R + rng.uniform(-0.005 * R, 0.005 * R, grid.shape)
    zeta = math.radians(40.0)
    walls = [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 0), (1, 0, 0)),
             PlaneWall((24 * R, 0, 0), (-1, 0, 0))]  # 12 spheres across x, a little room
    return ParticleSystem(pos, R * rng.uniform(0.995, 1.005, len(pos)), TABLE_I, walls=walls,
                          gravity=(G * math.sin(zeta), 0.0, -G * math.cos(zeta)),
                          periodic_y=(0.0, 19.9 * R), threads=threads, skin=0.02 * R,
                          resort_interval=10)


def test_a_bed_on_one_and_two_threads_is_bit_identical():
    runs = []
    for threads in (1, 2):
        bed = _bed(threads)
        bed.advance(400 * bed.dt)
        runs.append(bed)
    one, two = runs
    assert one.list_builds > 3 and one.list_builds == two.list_builds
    assert len(one.contacts()["i"]) > len(one.positions)  # a dense bed
    for field in ("positions", "velocities", "angular_velocities", "ids"):
        assert np.array_equal(getattr(one, field), getattr(two, field)), field


def test_a_list_build_fills_the_slots_of_removed_particles_from_the_end():
    """Between re-sorts, particles gone through the outlet leave their slots to the last kept
    ones: every other particle keeps its slot, every array's row moves with its particle,
    and ``origin`` maps each slot to the row it came from (for the contact history)."""
    n, walls = 40, 2
    p = allocate_particles(n + 8, walls)
    rng = np.random.default_rng(3)
    for arr in p:
        arr[:n] = rng.uniform(1.0, 2.0, arr[:n].shape).astype(arr.dtype)
    p.pid[:n] = np.arange(n)
    removed = np.zeros(n, dtype=bool)
    removed[[0, 5, 6, 17, 36, 38, 39]] = True
    p.driven[:n] = np.where(removed, K.REMOVED, 0)
    before = [arr[:n].copy() for arr in p]
    origin = np.full(n, -7, dtype=np.int64)
    kept = K._fill_holes(p, n, origin)
    assert kept == n - removed.sum()
    assert sorted(p.pid[:kept].tolist()) == np.flatnonzero(~removed).tolist()
    assert (p.driven[:kept] != K.REMOVED).all()
    moved = origin[:kept] != np.arange(kept)
    assert moved.sum() == np.count_nonzero(removed[:kept])  # one move per hole below the end
    for arr, old in zip(p, before, strict=True):
        np.testing.assert_array_equal(arr[:kept], old[origin[:kept]])
