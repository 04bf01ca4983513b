"""The lammps kind through the HTTP service (a real server, 2 ranks) and the Chute env."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from clients.client import Client
from granflow_env.chute import ChuteEnv
from solvers.scene import Scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))
from service_cases import serve  # noqa: E402  (the service tests' server helper)

SCENE = {"name": "tiny-lammps", "chute": {"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.03},
         "obstacles": [{"center": [0.185, 0.015], "diameter": 0.008}], "t_end": 0.03,
         "output_interval": 0.01}


def test_http_job_runs_the_lammps_kind_on_two_ranks(tmp_path):
    with serve(tmp_path / "data", workers=1) as server, Client(server.url) as client:
        job = client.submit(scene=SCENE, solver="lammps", config={"ranks": 2})
        frames = list(client.frames(job.id))
        status = client.status(job.id)
        assert status.status == "done", status.error
        assert len(frames) == 4 and status.solver == "lammps"
        assert frames[-1].diagnostics["n_inserted"] > 100
        assert abs(frames[-1].diagnostics["mass_balance"]) < 1e-12


def test_chute_env_steps_the_lammps_kind():
    env = ChuteEnv(scene=Scene.model_validate(SCENE), solver="lammps", config={"ranks": 1}, control_dt=0.01)
    try:
        obs, info = env.reset(seed=0)
        for _ in range(2):
            obs, reward, terminated, truncated, info = env.step(1)
        assert info["t"] == 0.02 and np.isfinite(reward) and info["diagnostics"]["mass"] > 0.0
    finally:
        env.solver.close()
        env.close()
