"""Stopping a job: a cooperative ``should_stop`` the solver polls between two time steps."""

from __future__ import annotations

import math
import time

import h5py
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE

from server.schemas import JobRequest
from server.workers import _StopCheck, execute_job
from solvers import Scene, SolverStopped, make_solver
from solvers.scene import Chute, Inlet

DEM_STRIP = Scene(
    name="dem-stop-strip",
    chute=Chute(x_min=0.0, x_max=0.04, y_min=0.0, y_max=0.012, lateral="periodic"),
    inlet=Inlet(h0=0.004, u0=1.0),
    t_end=0.2,
    output_interval=0.01,
    obs_dx=0.004,
)


def _true_after(calls: int):
    """A stop check that says stop on its ``calls``-th call; counts its calls."""
    seen = {"calls": 0}

    def should_stop() -> bool:
        seen["calls"] += 1
        return seen["calls"] >= calls

    return should_stop, seen


def test_a_continuum_step_stops_between_two_time_steps_in_a_valid_state():
    solver = make_solver("continuum", Scene.model_validate(TINY_SCENE), TINY_CONFIG)
    should_stop, seen = _true_after(6)
    solver.stop_when(should_stop)
    with pytest.raises(SolverStopped) as stopped:
        solver.step(1.0)
    # checked before each time step: five steps were taken, at their own (CFL) times
    assert solver.steps == 5 and seen["calls"] == 6
    assert 0.0 < solver.t == stopped.value.t < 1.0
    solver.stop_when(None)
    obs = solver.step(0.05)  # the state is a valid one: it continues from there
    assert obs.t == pytest.approx(stopped.value.t + 0.05, abs=1e-12)
    assert math.isfinite(obs.V_pa) or math.isnan(obs.V_pa)
    assert (obs.h >= 0).all()


def test_a_dem_step_stops_between_batches_of_time_steps():
    solver = make_solver("dem", DEM_STRIP, {"particle_scale": 2.0, "threads": 1})
    should_stop, _ = _true_after(3)
    solver.stop_when(should_stop)
    with pytest.raises(SolverStopped) as stopped:
        solver.step(0.1)
    # stopped after some batches of resort_interval steps, far from the end of the step
    assert 0.0 < stopped.value.t < 0.05
    assert solver.t == stopped.value.t == pytest.approx(solver.system.t, abs=1e-15)
    solver.stop_when(None)
    assert solver.step(0.01).t == pytest.approx(stopped.value.t + 0.01, abs=1e-12)


def test_the_stop_check_asks_a_slow_flag_at_most_every_period():
    flag, seen = _true_after(10**9)
    check = _StopCheck(flag, period=0.05)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.3:
        assert check() is False
    assert 4 <= seen["calls"] <= 8  # 0.3 s / 0.05 s, not once per call


def test_a_job_stops_within_a_fraction_of_a_second_mid_frame_keeping_its_frames(tmp_path):
    """A frame of this job (1 s of flow at dx = 0.5 mm) takes several seconds: stopping
    between frames only would take that long."""
    request = JobRequest(
        scene=TINY_SCENE | {"t_end": 5.0, "output_interval": 1.0},
        config=TINY_CONFIG | {"dx": 0.0005},
    )
    spec = request.resolve().model_dump(mode="json")
    path = tmp_path / "run.h5"
    execute_job(spec | {"scene": spec["scene"] | {"t_end": 0.01, "output_interval": 0.01}}, str(path), lambda: False)
    started = time.monotonic()
    result = execute_job(spec, str(path), lambda: time.monotonic() - started > 0.5)
    elapsed = time.monotonic() - started
    assert elapsed < 1.2, elapsed
    assert result["frames"] == 1 and result["t"] == 0.0  # frame 0 only: frame 1 was under way
    with h5py.File(path, "r") as f:
        assert f["t"].shape[0] == 1
