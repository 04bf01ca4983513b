"""Messages users get: a failed job's grid, the CLI's progress and solver errors."""

from __future__ import annotations

import httpx
from service_cases import TINY_SCENE, wait_until

from clients import cli
from solvers import SolverDivergedError


def test_failed_job_grid_says_it_ended_and_why(live_server):
    # the DEM's strip (lateral_width about the centre line) misses the inlet: the solver refuses to start
    scene = TINY_SCENE | {"inlet": {"y_range": [0.0, 0.01]}}
    body = {"scene": scene, "solver": "dem", "config": {"lateral_width": 0.01}}
    with httpx.Client(base_url=live_server.url, timeout=60) as api:
        job = api.post("/v1/jobs", json=body)
        assert job.status_code == 201, job.text
        job_id = job.json()["id"]
        wait_until(lambda: api.get(f"/v1/jobs/{job_id}").json()["status"] == "failed", timeout=120,
                   what="job failed")
        response = api.get(f"/v1/jobs/{job_id}/grid")
    assert response.status_code == 409
    detail = response.json()["detail"]
    assert "ended (failed) without a run file" in detail and "misses the inlet span" in detail
    assert "yet" not in detail


def _tiny_scene_file(tmp_path):
    path = tmp_path / "tiny.json"
    path.write_text(httpx.Response(200, json=TINY_SCENE | {"obstacles": [], "t_end": 0.04}).text)
    return path


def test_run_prints_each_progress_update_once(tmp_path, capsys):
    assert cli.main(["run", str(_tiny_scene_file(tmp_path)), "--out", str(tmp_path / "run.h5"),
                     "--output-interval", "0.01"]) == 0
    lines = [u for u in capsys.readouterr().err.replace("\r", "\n").splitlines() if "s simulated" in u]
    progress = [line.split("|")[2].split(" s simulated")[0] for line in lines]  # e.g. " 0.010/0.040"
    assert progress, "no progress shown"
    assert len(progress) == len(set(progress)), "\n".join(lines)


def test_diverged_run_prints_the_granflow_error_not_a_traceback(tmp_path, capsys, monkeypatch):
    def diverge(*args, **kwargs):
        raise SolverDivergedError("negative thickness", t=0.0123, where="cell (i=3, j=4) at x=0.16 m, y=0.02 m")

    monkeypatch.setattr("solvers.run.run_to_file", diverge)
    assert cli.main(["run", str(_tiny_scene_file(tmp_path)), "--out", str(tmp_path / "run.h5")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("granflow run: error: negative thickness at t=0.0123 s, cell (i=3, j=4) at "
                           "x=0.16 m, y=0.02 m")
