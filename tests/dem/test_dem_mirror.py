"""Symmetry planes of mirror-image particles (solvers.dem.mirror): the half of a
mirror-symmetric system moves as the same half of the whole, to round-off.

The whole systems below are built mirror-symmetric about y = 0 (positions and velocities
reflected, angular velocities as pseudovectors, omega' = (-w_x, w_y, -w_z)) and stay so; the
half system holds the y > 0 particles with a mirror plane at y = 0.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from solvers import InletSwitch, Scene, make_solver
from solvers.dem import ParticleSystem, PlaneWall
from solvers.dem import kernels as K
from solvers.dem.checkpoint import load_checkpoint, save_checkpoint
from solvers.scene import Chute, Inlet, Material, Obstacle

HALF = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1, "fidelity": "half"}
"""2 mm parcels at the Table I stiffness on the half domain."""
OBSTACLE = Scene(
    name="dem-test-mirror-cylinder",
    chute=Chute(x_min=0.0, x_max=0.04, y_min=0.0, y_max=0.02, lateral="wall"),
    obstacles=[Obstacle(center=(0.028, 0.01), diameter=0.006)],
    inlet=Inlet(h0=0.003, u0=1.0),
    inlet_schedule=[InletSwitch(t=0.025, on=False)],
    t_end=0.04, output_interval=0.01, obs_dx=0.0025,
)
"""A cylinder on the mirror line, cut in half by the plane."""

R = 1e-3
REFLECT = np.array([1.0, -1.0, 1.0])
PSEUDO = np.array([-1.0, 1.0, -1.0])
BASE = PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
SIDE = 6 * R
"""The half system's side wall y = SIDE (the whole's at -SIDE too)."""


def _pair(half_pos, half_vel, half_omg, threads=1, **kw):
    """(half system with a mirror plane at y = 0, the mirror-symmetric whole), on a
    frictional base under a chute's gravity between side walls at y = -/+ SIDE."""
    n = len(half_pos)
    common = {"material": Material(), "threads": threads, "gravity": (3.0, 0.0, -9.0), **kw}
    side = PlaneWall((0.0, SIDE, 0.0), (0.0, -1.0, 0.0))
    half = ParticleSystem(half_pos, np.full(n, R), velocities=half_vel,
                          angular_velocities=half_omg, mirrors=[(0.0, 1.0)],
                          walls=[BASE, side], **common)
    whole = ParticleSystem(np.vstack([half_pos, half_pos * REFLECT]), np.full(2 * n, R),
                           velocities=np.vstack([half_vel, half_vel * REFLECT]),
                           angular_velocities=np.vstack([half_omg, half_omg * PSEUDO]),
                           walls=[BASE, side, PlaneWall((0.0, -SIDE, 0.0), (0.0, 1.0, 0.0))],
                           **common)
    return half, whole


def _by_id(system, n):
    """Positions, velocities, angular velocities of ids 0..n-1."""
    order = np.argsort(system.ids)[:n]
    return (system.positions[order], system.velocities[order],
            system.angular_velocities[order])


def _pack(n, seed=1):
    rng = np.random.default_rng(seed)
    points = []
    while len(points) < n:
        p = rng.uniform([0.0, 0.97 * R, R], [10 * R, 4.9 * R, 9 * R])
        if all(np.linalg.norm(p - q) > 2.02 * R for q in points):
            points.append(p)
    vel = rng.normal(0.0, 0.1, (n, 3))
    vel[:, 1] -= 0.1  # towards the plane
    return np.array(points), vel, rng.normal(0.0, 30.0, (n, 3))


def test_a_particle_against_the_plane_feels_exactly_its_mirror_partners_force():
    """One sliding, spinning sphere hits the plane obliquely: its image's contact is its
    mirror partner's (normal along y only: the spin terms cancel by the pseudovector rule)."""
    pos = np.array([[0.0, 1.2 * R, R]])
    vel = np.array([[0.3, -0.4, 0.0]])
    omg = np.array([[40.0, -25.0, 60.0]])
    half, whole = _pair(pos, vel, omg)
    touched = 0
    for _ in range(40):
        half.advance(1e-4)
        whole.advance(1e-4)
        touched += half.worst[0] > 0.0 and half.pos[0, 1] < R
        for a, b in zip(_by_id(half, 1), _by_id(whole, 1), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    assert touched > 0  # it did bounce off its image
    assert half.velocities[0, 1] > 0.0 and whole.n == 2 and half.n == 1


@pytest.mark.parametrize("threads", [1, 2])
def test_a_falling_pack_moves_as_the_half_of_its_symmetric_whole(threads):
    """30 spheres thrown towards the plane and falling onto the base, 20 ms: real-image
    contacts, list rebuilds and re-sorts (contact history carried through both)."""
    half, whole = _pair(*_pack(30), threads=threads, resort_interval=7)
    image_contacts = 0
    for _ in range(100):
        half.advance(2e-4)
        whole.advance(2e-4)
        pairs = half.neighbour_pairs()
        image_contacts += int((half.pairs.touching[:len(pairs)][pairs[:, 1] >= half.n] != 0).sum())
        # round-off only: the force passes fuse multiply-adds (kernels.SAFE_FASTMATH), which
        # round a pair and its mirror pair differently when their roles a, b differ, and the
        # contacts of the pack amplify that to ~4e-12 of the largest value in 20 ms; a wrong
        # image force moves the pack by order one
        for a, b in zip(_by_id(half, 30), _by_id(whole, 30), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1.0, np.abs(b).max()))
    assert image_contacts >= 10 and half.list_builds >= 10
    assert half.n == 30 and half.n_images > 0
    assert (half.positions[:, 1] > 0.5 * R).all()  # no particle crossed the plane
    # the whole stays symmetric and the half is the same mass as its half
    mine, theirs = _by_id(whole, 30)[0], _by_id(whole, 60)[0][30:]
    np.testing.assert_allclose(mine, theirs * REFLECT, rtol=0, atol=1e-12)
    assert half.masses_kg.sum() == pytest.approx(0.5 * whole.masses_kg.sum(), rel=1e-15)


def test_the_pack_is_bit_identical_on_one_and_two_threads():
    runs = []
    for threads in (1, 2):
        half, _ = _pair(*_pack(30), threads=threads, resort_interval=7)
        half.advance(0.01)
        runs.append((half.positions, half.velocities, half.angular_velocities))
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)


def test_images_are_not_simulated_counted_or_listed_as_contacts():
    half, _ = _pair(*_pack(30))
    half.advance(0.01)
    n, k = half.n, half.n_images
    assert k > 0
    assert (half.in_domain[n:n + k] == 0).all()
    assert len(half.positions) == n and half.counts()["n_inserted"] == 0
    assert (half.contacts()["j"] < n).all()
    # images are refilled at each force evaluation, before the second half kick of their
    # sources: positions, radii and masses are the sources' at the end of a step
    sources = half.images[:k, 0]
    np.testing.assert_array_equal(half.pos[n:n + k], half.pos[sources] * REFLECT)
    np.testing.assert_array_equal(half.rad[n:n + k], half.rad[sources])
    np.testing.assert_array_equal(half.mass[n:n + k], half.mass[sources])


def test_mirror_planes_are_checked():
    pos, vel, omg = _pack(4)
    with pytest.raises(ValueError, match="sides must be"):
        ParticleSystem(pos, np.full(4, R), Material(), mirrors=[(0.0, 2.0)])
    with pytest.raises(ValueError, match="closer than the image halo"):
        ParticleSystem(pos, np.full(4, R), Material(), mirrors=[(0.0, 1.0), (0.001, -1.0)])


def test_half_domain_chute_closes_its_mass_balance_and_counts_no_image():
    solver = make_solver("dem", OBSTACLE, HALF)
    assert solver.describe()["sides"] == ["mirror", "wall"]
    assert not any(w.friction == 0.0 for w in solver.system.walls)  # no mirror wall
    for _ in range(4):
        solver.step(0.0125)
        d = solver.diagnostics()
        sys_ = solver.system
        assert sys_.n_images > 0
        assert d["n_simulated"] == sys_.n
        assert d["n_particles"] == d["n_entered"] - d["n_left"]
        assert abs(d["mass_balance"]) <= 1e-12 * d["mass_in"]
        # the whole scene's mass: twice the simulated half's
        assert d["mass"] == pytest.approx(2.0 * sys_.masses_kg[sys_.in_domain_mask].sum(),
                                          rel=1e-14)


def test_half_domain_chute_is_bit_identical_on_one_and_two_threads():
    runs = []
    for threads in (1, 2):
        solver = make_solver("dem", OBSTACLE, {**HALF, "threads": threads})
        solver.reset(seed=3)
        solver.step(0.03)
        assert solver.system.n_images > 0
        runs.append((solver.system.positions, solver.system.velocities))
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)


def _snapshot(solver) -> dict[str, np.ndarray]:
    """The saved state's arrays (the list's used part), counters and time."""
    state = solver.state()["system"]
    out = {f"particles.{k}": v for k, v in state["particles"].items()}
    pairs = state["pairs"]
    used = int(pairs["first"][int(state["counters"][K.LISTED])])
    out |= {f"pairs.{k}": pairs[k][:used] for k in ("partner", "touching", "state", "reverse")}
    out |= {name: state[name] for name in ("counters", "floats", "rng", "images")}
    return out | {"t": np.array(solver.t)}


def test_restart_with_images_continues_bit_for_bit(tmp_path):
    straight = make_solver("dem", OBSTACLE, HALF)
    straight.reset(seed=7)
    for _ in range(3):
        straight.step(0.01)
    first = make_solver("dem", OBSTACLE, HALF)
    first.reset(seed=7)
    first.step(0.01)
    first.step(0.01)
    assert first.system.n_images > 0
    path = save_checkpoint(first, tmp_path / "half.ckpt.h5")
    restored = load_checkpoint(path)
    assert restored.system.n_images == first.system.n_images
    restored.step(0.01)
    a, b = _snapshot(straight), _snapshot(restored)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert int(a["counters"][K.N_IMAGES]) > 0 and not restored.inlet_on
    assert np.array_equal(straight.observe().h, restored.observe().h)


def test_a_checkpoint_written_before_mirror_images_existed_still_loads(tmp_path):
    """A format-2 checkpoint of the whole width from before the images (13 counters, no
    ``images``) continues bit for bit."""
    config = {**HALF, "fidelity": "full"}
    straight = make_solver("dem", OBSTACLE, config)
    straight.reset(seed=5)
    straight.step(0.01)
    straight.step(0.01)
    first = make_solver("dem", OBSTACLE, config)
    first.reset(seed=5)
    first.step(0.01)
    path = save_checkpoint(first, tmp_path / "old.ckpt.h5")
    with h5py.File(path, "r+") as f:
        del f["system/images"]
        counters = f["system/counters"][()]
        del f["system/counters"]
        f["system/counters"] = counters[:K.N_IMAGES]
    restored = load_checkpoint(path)
    restored.step(0.01)
    a, b = _snapshot(straight), _snapshot(restored)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
