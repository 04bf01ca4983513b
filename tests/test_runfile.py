"""Run files: the DESIGN.md layout, frames equal to the solver's, readable after a crash."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from solvers import Chute, InletSwitch, Obstacle, Scene, make_solver, preset, read_run
from solvers.run import run_to_file

SCENE = Scene(
    name="runfile",
    chute=Chute(x_min=0.15, x_max=0.23, y_min=0.0, y_max=0.04),
    obstacles=[Obstacle(center=(0.2, 0.02), diameter=0.01)],
    inlet_schedule=[InletSwitch(t=0.06, on=False)],
    t_end=0.1, output_interval=0.02, obs_dx=0.004,
)


def test_layout_and_frames_round_trip(tmp_path):
    solver = make_solver("continuum", SCENE, {"dx": 2e-3})
    path = tmp_path / "run.h5"
    seen = []
    frames = run_to_file(solver, path, progress=False,
                         on_frame=lambda k, obs, diag: seen.append((obs, diag)))
    assert frames == 6
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "granflow-run" and f.attrs["format_version"] == 1
        assert f.attrs["solver"] == "continuum"
        assert json.loads(f.attrs["config"])["dx"] == 2e-3
        assert json.loads(f.attrs["describe"])["mode"] == "half"
        ny, nx = SCENE.obs_shape()
        assert f["h"].shape == (6, ny, nx) and f["h"].dtype == np.float32
        assert f["h"].chunks == (1, ny, nx) and f["h"].compression == "gzip"
        assert f["x"].shape == (nx,) and f["solid"].shape == (ny, nx)
        assert set(f["diagnostics"]) >= {"h1", "h2", "ssd_over_d", "mass", "V_pa_wet"}
    run = read_run(path)
    assert run.scene == SCENE and len(run) == 6
    np.testing.assert_allclose(run.t, [0, 0.02, 0.04, 0.06, 0.08, 0.1])
    assert list(run.inlet) == [True, True, True, False, False, False]
    for k, (obs, diag) in enumerate(seen):
        stored = run.frame(k)
        np.testing.assert_array_equal(stored.h, obs.h.astype(np.float32))
        assert stored.V_pa == obs.V_pa and run.diagnostics["mass"][k] == diag["mass"]


KILLED_SCENE = "preset('paper-2022').model_copy(update={'t_end': 1.3, 'output_interval': 0.005})"
"""The killed writer's scene, as source for its subprocess (and eval'd by the resume test)."""


def _kill_writer_after(path, frames: int) -> None:
    """Run the paper scene at dx = 4 mm into ``path`` and SIGKILL it after ``frames`` frames."""
    code = (
        "import sys; from solvers import make_solver, preset; from solvers.run import run_to_file\n"
        f"s = {KILLED_SCENE}\n"
        f"run_to_file(make_solver('continuum', s, {{'dx': 4e-3}}), {str(path)!r}, progress=False,\n"
        "            on_frame=lambda k, o, d: print(k, flush=True))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line and int(line) >= frames:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def test_killed_run_leaves_every_finished_frame_readable(tmp_path):
    path = tmp_path / "killed.h5"
    _kill_writer_after(path, 5)
    run = read_run(path)
    assert len(run) >= 6
    last = run.frame(-1)
    assert np.isfinite(last.h).all() and last.t == pytest.approx(0.005 * (len(run) - 1))


def test_killed_run_file_resumes_for_writing(tmp_path):
    """A writer killed in SWMR mode leaves the file flagged open for writing; resuming from a
    checkpoint must still reopen it, keep the frames before the resume time and append."""
    path = tmp_path / "killed.h5"
    _kill_writer_after(path, 5)
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r+")
    kept = read_run(path).frame(2)
    solver = make_solver("continuum", eval(KILLED_SCENE, {"preset": preset}), {"dx": 4e-3})
    solver_at_resume_h = solver.step(0.015).h.astype(np.float32)
    assert run_to_file(solver, path, t_end=0.03, progress=False, resume=True) == 7
    run = read_run(path)
    np.testing.assert_allclose(run.t, np.arange(7) * 0.005, atol=1e-12)
    np.testing.assert_array_equal(run.frame(2).h, kept.h)
    np.testing.assert_array_equal(run.frame(3).h, solver_at_resume_h)
    assert run.diagnostics["mass"].shape == (7,)
    with h5py.File(path, "r+") as f:
        assert f["h"].compression == "gzip" and f["h"].maxshape[0] is None


def test_non_run_file_is_rejected(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = [1.0]
    with pytest.raises(ValueError, match="not a granflow run file"):
        read_run(path)
