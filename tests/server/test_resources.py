"""Small requests cannot exhaust the server: each refusal costs the server process under
0.1 s of CPU and under 50 MB of peak memory, measured on a real ``granflow serve``.

CPU time is the server process's user + system time (``/proc``), robust to the machine's
load; peak memory is its high-water resident set (``VmHWM``), reset before each request.
"""

from __future__ import annotations

import math
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until

pytestmark = pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")

LIMITS = {
    "GRANFLOW_MAX_CELLS": "20000",
    "GRANFLOW_MAX_T_END": "2.0",
    "GRANFLOW_MAX_PARTICLES": "100000",
    "GRANFLOW_MAX_SWEEP_POINTS": "1000",
}
CPU_BUDGET = 0.1
"""Server CPU seconds a refusal may cost."""
MEMORY_BUDGET = 50e6
"""Peak resident memory a refusal may add, bytes."""
TICK = 1.0 / 100  # clock ticks of /proc/<pid>/stat (USER_HZ is 100 on Linux)


class ServerUsage:
    """CPU seconds and peak memory growth of process ``pid`` over a block."""

    def __init__(self, pid: int):
        self.proc = Path(f"/proc/{pid}")

    def _cpu(self) -> float:
        fields = (self.proc / "stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) * TICK

    def _kb(self, key: str) -> int:
        line = next(x for x in (self.proc / "status").read_text().splitlines() if x.startswith(key))
        return int(line.split()[1]) * 1024

    @contextmanager
    def measure(self):
        (self.proc / "clear_refs").write_text("5")  # reset the high-water mark to the current RSS
        rss, cpu, wall = self._kb("VmRSS:"), self._cpu(), time.monotonic()
        yield self
        self.wall = time.monotonic() - wall
        self.cpu = self._cpu() - cpu
        self.memory = self._kb("VmHWM:") - rss


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("resources") / "data", workers=1, env=LIMITS) as server:
        with httpx.Client(base_url=server.url, timeout=60) as api:
            api.get("/v1/jobs")  # warm the routes
        yield server


@pytest.fixture(scope="module")
def api(server):
    with httpx.Client(base_url=server.url, timeout=60) as client:
        yield client


@pytest.fixture(scope="module")
def usage(server):
    return ServerUsage(server.process.pid)


def refused(api, usage, method: str, path: str, says: str, status: int = 422, **kwargs) -> ServerUsage:
    """Send the request, check it is refused with ``status`` naming ``says``, within budget."""
    with usage.measure() as used:
        response = api.request(method, path, **kwargs)
    assert response.status_code == status, response.text[:2000]
    assert says in response.text
    assert used.cpu < CPU_BUDGET, f"{path}: {used.cpu:.3f} s of server CPU"
    assert used.memory < MEMORY_BUDGET, f"{path}: peak memory grew {used.memory / 1e6:.1f} MB"
    assert used.wall < 1.0, f"{path}: answered after {used.wall:.2f} s"
    return used


def obstacle_field(n: int, diameter: float = 0.001, pitch: float = 0.003) -> list[dict]:
    """``n`` pins on a square lattice inside the default chute (x from 0.16 m, y from 0.01 m)."""
    side = math.ceil(math.sqrt(n))
    return [{"center": [0.16 + pitch * (k % side), 0.01 + pitch * (k // side)], "diameter": diameter}
            for k in range(n)]


# -- item 1: the sweep's size is counted before any point is built ---------------------


@pytest.mark.parametrize("keys", [7, 8])
def test_huge_sweep_grid_is_refused_before_it_is_built(api, usage, keys):
    fields = ["inlet.h0", "inlet.u0", "inlet.v0", "t_end", "obs_dx", "output_interval", "material.density",
              "inlet.basal_velocity_ratio"]
    grid = {field: [0.01 + 1e-4 * j for j in range(10)] for field in fields[:keys]}
    body = {"base": {"scene": TINY_SCENE, "config": TINY_CONFIG}, "grid": grid}
    assert len(str(body)) < 2000
    refused(api, usage, "POST", "/v1/sweeps", f"1e+{keys:02d} points, over the server limit max_sweep_points",
            json=body)


# -- item 2: sessions, jobs and sweep points pass the solver's own cost estimate ------------


@pytest.mark.parametrize("dx", [0.001, 1e-9])
def test_session_grid_over_max_cells_is_refused(api, usage, dx):
    body = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": "paper-2022", "config": {"dx": dx},
                                                      "control_dt": 1.3}}
    refused(api, usage, "POST", "/v1/sessions", "continuum cells, over the server limit max_cells = 20000", json=body)


def test_session_reset_options_pass_the_limits(api, usage):
    body = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "config": TINY_CONFIG}}
    session = api.post("/v1/sessions", json=body)
    assert session.status_code == 201, session.text
    path = f"/v1/sessions/{session.json()['id']}/reset"
    try:
        refused(api, usage, "POST", path, "max_cells", json={"options": {"chute": {"x_max": 900.0}}})
    finally:
        api.delete(f"/v1/sessions/{session.json()['id']}")


def test_dem_job_counts_parcels_with_particle_scale(api, usage):
    # paper-2022 at particle_scale 1: 64 x the default's 29 544 expected parcels
    body = {"preset": "paper-2022", "solver": "dem", "config": {"particle_scale": 1.0}}
    refused(api, usage, "POST", "/v1/jobs", "particles with config.particle_scale = 1, over the server limit "
            "max_particles = 100000", json=body)


def test_continuum_job_defaults_to_the_solvers_own_dx(api, usage):
    # no dx given: the solver's default 1 mm gives 330 x 200 cells (not obs_dx's 165 x 100)
    refused(api, usage, "POST", "/v1/jobs", "config.dx = 0.001 m (330 x 200 cells)", json={"preset": "paper-2022"})


def test_sweep_point_over_a_limit_is_refused(api, usage):
    body = {"base": {"scene": TINY_SCENE, "config": TINY_CONFIG}, "points": [{}, {"chute.x_max": 900.0}]}
    refused(api, usage, "POST", "/v1/sweeps", "point 1: ", json=body)


# -- item 3: obstacles are capped, checked in O(N log N), never re-validated on listing -----


def test_too_many_obstacles_are_refused(api, usage):
    scene = {"name": "forest", "obstacles": obstacle_field(4000)}
    refused(api, usage, "POST", "/v1/scenes/validate", "at most 1000 items", json=scene)


def test_overlap_check_of_many_obstacles_keeps_the_server_responsive(api, usage):
    """Each check stays within the CPU budget (``refused``) while /healthz keeps answering;
    /healthz's latency under load is measured in benchmarks/service_liveness.py, not here
    (a wall-clock bound flaked on a loaded machine, issue 26)."""
    scene = {"name": "forest", "obstacles": obstacle_field(1000)}
    scene["obstacles"][-1]["center"] = scene["obstacles"][-2]["center"]
    answers: list[int] = []
    done = threading.Event()

    def probe():
        with httpx.Client(base_url=str(api.base_url), timeout=60) as client:
            while True:
                answers.append(client.get("/healthz").status_code)
                if done.is_set():
                    return

    prober = threading.Thread(target=probe)
    prober.start()
    try:
        for _ in range(5):
            used = refused(api, usage, "POST", "/v1/scenes/validate", "obstacles[999] overlaps obstacles[998]",
                           json=scene)
    finally:
        done.set()
        prober.join()
    assert answers and set(answers) == {200}
    print(f"1000 obstacles: {used.cpu:.3f} s server CPU, {used.wall:.3f} s wall; {len(answers)} /healthz probes")


def polygon_field(n: int, vertices: int = 3, size: float = 0.001, pitch: float = 0.003) -> list[dict]:
    """``n`` regular ``vertices``-gons of circumradius ``size`` (m) on :func:`obstacle_field`'s lattice."""
    turn = 2.0 * math.pi / vertices
    return [{"shape": "polygon", "vertices": [[x + size * math.cos(k * turn), y + size * math.sin(k * turn)]
                                               for k in range(vertices)]}
            for x, y in (ob["center"] for ob in obstacle_field(n, pitch=pitch))]


def test_bad_polygons_at_the_limits_are_refused_within_budget(api, usage):
    """Issue 24: a polygon scene's checks (self-crossing, overlap of 1000 polygons, the vertex
    limits) refuse as cheaply as a cylinder's."""
    crossing = polygon_field(1, vertices=512, size=0.004)
    ring = crossing[0]["vertices"]
    ring[100], ring[300] = ring[300], ring[100]
    used = refused(api, usage, "POST", "/v1/scenes/validate", "intersects itself",
                   json={"name": "star", "obstacles": crossing})
    print(f"a 512-gon crossing itself: {used.cpu:.3f} s server CPU")
    overlapping = polygon_field(1000)
    overlapping[-1] = overlapping[-2]
    used = refused(api, usage, "POST", "/v1/scenes/validate", "obstacles[999] overlaps obstacles[998]",
                   json={"name": "prisms", "obstacles": overlapping})
    print(f"1000 triangles, the last two overlapping: {used.cpu:.3f} s server CPU")
    refused(api, usage, "POST", "/v1/scenes/validate", "polygon vertices in all, more than 20000",
            json={"name": "prisms", "obstacles": polygon_field(40, vertices=512, size=0.001, pitch=0.0025)})
    refused(api, usage, "POST", "/v1/scenes/validate", "at most 512",
            json={"name": "prisms", "obstacles": polygon_field(1, vertices=513)})


def test_listing_does_not_revalidate_stored_obstacles(api, usage):
    scene = {"name": "forest", "obstacles": obstacle_field(1000), "t_end": 0.02, "output_interval": 0.01}
    job = api.post("/v1/jobs", json={"scene": scene, "config": {"dx": 0.004}})
    assert job.status_code == 201, job.text
    with usage.measure() as used:
        for _ in range(5):
            assert api.get("/v1/jobs").status_code == 200
    assert used.cpu / 5 < CPU_BUDGET, f"one listing took {used.cpu / 5:.3f} s of server CPU"


# -- item 4: strings are bounded, the download's name comes from the id alone --------------


def test_huge_body_is_refused_before_it_is_read(api, usage):
    body = '{"name": "' + "x" * 10_000_000 + '"}'
    refused(api, usage, "POST", "/v1/scenes/validate", "max_request_bytes", status=413, content=body,
            headers={"Content-Type": "application/json"})


def test_long_scene_name_is_refused(api, usage):
    refused(api, usage, "POST", "/v1/scenes/validate", "at most 100 characters", json={"name": "x" * 101})


def test_download_name_comes_from_the_id(api):
    job = api.post("/v1/jobs", json={"scene": TINY_SCENE | {"name": "../../../../x"}, "config": TINY_CONFIG})
    assert job.status_code == 201, job.text
    job_id = job.json()["id"]
    wait_until(lambda: api.get(f"/v1/jobs/{job_id}").json()["status"] == "done", timeout=180, what="job done")
    response = api.get(f"/v1/jobs/{job_id}/result")
    assert response.status_code == 200
    assert response.headers["content-disposition"] == f'attachment; filename="granflow-{job_id}.h5"'
