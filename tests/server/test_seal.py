"""Sealing the run file of a DEM writer that died keeps every per-frame dataset to the same
complete frames: the extra fields and the particles as well as h, u, v and the diagnostics."""

from __future__ import annotations

import h5py
import numpy as np

from server.runfiles import seal
from solvers import Chute, Scene, read_run
from solvers.observation import Observation
from solvers.runfile import RunWriter

SCENE = Scene(name="seal", chute=Chute(x_min=0.15, x_max=0.17, y_min=0.0, y_max=0.012),
              t_end=0.03, output_interval=0.01, obs_dx=0.004)


def _dem_like_file(path, frames: int) -> None:
    ny, nx = SCENE.obs_shape()
    x = 0.152 + 0.004 * np.arange(nx)
    y = 0.002 + 0.004 * np.arange(ny)
    solid = np.zeros((ny, nx), bool)
    with RunWriter(path, solver_kind="dem", scene=SCENE, config={}, x=x, y=y, solid=solid,
                   diagnostic_names=["mass"], particles=True,
                   extra_fields=("surface_height", "solid_fraction")) as writer:
        for k in range(frames):
            field = np.full((ny, nx), 0.001 * (k + 1))
            obs = Observation(t=0.01 * k, h=field, u=field, v=field, V_pa=1.0, x=x, y=y,
                              solid=solid, inlet=True, surface_height=2 * field,
                              solid_fraction=0.5 + 0 * field)
            n = 3 + k  # particles in frame k
            writer.append(obs, {"mass": float(k)}, positions=np.full((n, 3), k, float),
                          velocities=np.zeros((n, 3)), radii=np.full(n, 5e-4),
                          ids=np.arange(n), angular_velocities=np.zeros((n, 3)))


def test_seal_cuts_extra_fields_and_particles_to_the_complete_frames(tmp_path):
    path = tmp_path / "dem.h5"
    _dem_like_file(path, frames=4)
    seal(path, 2)
    with h5py.File(path, "r") as f:
        for name in ("t", "inlet", "V_pa", "h", "u", "v", "surface_height", "solid_fraction",
                     "diagnostics/mass"):
            assert f[name].shape[0] == 2, name
        assert list(f["particles/start"][:]) == [0, 3, 7]
        for name in ("positions", "velocities", "radii", "ids", "angular_velocities"):
            assert f["particles"][name].shape[0] == 7, name
    run = read_run(path)
    assert len(run) == 2
    np.testing.assert_allclose(run.frame(1).surface_height, 0.004, rtol=1e-6)
    assert run.particle_snapshot(1)["ids"].tolist() == [0, 1, 2, 3]
