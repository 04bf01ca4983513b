"""Scale-out: jobs and sweeps through a Dask distributed LocalCluster, with progress and cancel."""

from __future__ import annotations

import time

import h5py
import pytest
from fastapi.testclient import TestClient
from service_cases import TINY_CONFIG, TINY_SCENE, wait_until

from server import Settings, create_app

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}
    ) as c:
        yield c


@pytest.fixture(scope="module")
def api(cluster, tmp_path_factory):
    data = tmp_path_factory.mktemp("dask") / "data"
    app = create_app(Settings(data_dir=data, dask_scheduler=cluster.scheduler_address))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        yield client, data


def test_sweep_runs_on_the_cluster(api):
    client, data = api
    grid = {"inlet.h0": [0.010, 0.015], "obstacles.0.center": [[0.185, 0.02], [0.195, 0.02]]}
    body = {"base": {"scene": TINY_SCENE, "config": TINY_CONFIG}, "grid": grid, "objective": "h1"}
    created = client.post("/v1/sweeps", json=body)
    assert created.status_code == 201, created.text
    sweep_id = created.json()["id"]

    def finished():
        sweep = client.get(f"/v1/sweeps/{sweep_id}").json()
        return sweep if sweep["counts"].get("done", 0) == 4 else None

    sweep = wait_until(finished, 240, period=0.5, what="4 sweep points done on the cluster")
    rows = sweep["rows"]
    assert [r["params"] for r in rows] == [
        {"inlet.h0": h0, "obstacles.0.center": c} for h0 in grid["inlet.h0"] for c in grid["obstacles.0.center"]
    ]
    # each point's objective is the last frame's h1 in its own run file
    for row in rows:
        with h5py.File(data / "runs" / f"{row['job_id']}.h5", "r") as f:
            assert row["objective"] == f["diagnostics/h1"][-1]
            assert f["t"].shape[0] == 11
    # physics: the flow ahead of the shock is thicker when the inlet is (h1 follows h0)
    h1 = {(r["params"]["inlet.h0"], tuple(r["params"]["obstacles.0.center"])): r["objective"] for r in rows}
    for centre in [(0.185, 0.02), (0.195, 0.02)]:
        assert h1[(0.015, centre)] > 1.2 * h1[(0.010, centre)]


def test_progress_and_cancel_on_the_cluster(api):
    """As for local workers: a frame (1 s of flow at dx = 0.5 mm) takes longer than the 1 s
    allowed for stopping."""
    client, _ = api
    scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 1.0}
    config = TINY_CONFIG | {"dx": 0.0005}
    job_id = client.post("/v1/jobs", json={"scene": scene, "config": config}).json()["id"]

    def status():
        return client.get(f"/v1/jobs/{job_id}").json()

    running = wait_until(lambda: (s := status())["frames"] >= 2 and s, 120, what="two frames")
    assert running["status"] == "running" and running["t"] >= 1.0
    assert running["progress"] == running["t"] / 5.0
    t0 = time.monotonic()
    assert client.post(f"/v1/jobs/{job_id}/cancel").status_code == 200
    final = wait_until(lambda: (s := status())["status"] == "cancelled" and s, 10, what="cancel")
    assert time.monotonic() - t0 < 1.0
    assert running["frames"] <= final["frames"] < 6 and final["t"] == final["frames"] - 1.0
