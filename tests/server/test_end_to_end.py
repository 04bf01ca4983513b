"""End to end over a real uvicorn: submit, stream, download; streamed frames equal the file bit for bit."""

from __future__ import annotations

import importlib.util
import json
import math
import time

import h5py
import httpx
import numpy as np
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, wait_until

from clients.client import Client
from clients.errors import ConflictError, NotFoundError
from granflow_wire.encoding import decode_array

FIELDS = ("h", "u", "v")


def assert_frames_equal_file(frames, path) -> None:
    """Every streamed frame equals its run-file frame exactly (float32 bits, t, V_pa, diagnostics)."""
    with h5py.File(path, "r") as f:
        nt = f["t"].shape[0]
        assert [fr.index for fr in frames] == list(range(nt))
        for fr in frames:
            k, obs = fr.index, fr.observation
            for name in FIELDS:
                streamed = getattr(obs, name)
                stored = f[name][k]
                assert streamed.dtype == np.float32 and streamed.shape == stored.shape
                assert streamed.tobytes() == stored.tobytes(), f"{name} of frame {k} differs"
            assert obs.t == f["t"][k]
            assert obs.V_pa == f["V_pa"][k]
            assert obs.inlet == bool(f["inlet"][k])
            for name, ds in f["diagnostics"].items():
                stored = float(ds[k])
                if math.isnan(stored):
                    assert math.isnan(fr.diagnostics[name])
                else:
                    assert fr.diagnostics[name] == stored


def run_and_compare(server, tmp_path, job_body) -> None:
    with Client(server.url) as client:
        job = client.submit(**job_body)
        assert job.status in ("queued", "running") and len(job.id) == 32  # the dispatcher polls every 0.1 s
        frames = list(client.frames(job.id))
        status = client.status(job.id)
        assert status.status == "done", status.error
        assert status.progress == pytest.approx(1.0)
        assert status.frames == len(frames)
        path = client.download(job.id, tmp_path / "run.h5")
    assert_frames_equal_file(frames, path)
    # the summary is the last frame's diagnostics, undefined values as null
    last = frames[-1]
    assert status.summary["V_pa"] == last.observation.V_pa
    for name, value in last.diagnostics.items():
        assert status.summary[name] == (None if math.isnan(value) else value)


def test_continuum_job_stream_equals_run_file(live_server, tmp_path):
    run_and_compare(live_server, tmp_path, {"scene": TINY_SCENE, "config": TINY_CONFIG})


@pytest.mark.skipif(
    importlib.util.find_spec("solvers.dem.solver") is None,
    reason="the DEM solver (solvers/dem/solver.py) has not landed",
)
def test_dem_job_stream_equals_run_file(live_server, tmp_path):
    scene = TINY_SCENE | {"t_end": 0.04, "output_interval": 0.01}
    run_and_compare(live_server, tmp_path, {"scene": scene, "solver": "dem"})


def parse_sse(text: str) -> list[dict]:
    events = []
    for block in text.strip().split("\n\n"):
        event = {}
        for line in block.splitlines():
            key, _, value = line.partition(": ")
            event[key] = value
        events.append(event)
    return events


def test_sse_and_ndjson_carry_the_same_frames_and_resume(live_server):
    with Client(live_server.url) as client:
        job = client.submit(TINY_SCENE, config=TINY_CONFIG)
        client.wait(job.id, progress=False, timeout=120)
    url = f"{live_server.url}/v1/jobs/{job.id}/stream"
    sse = parse_sse(httpx.get(url, timeout=30).text)
    assert [e["event"] for e in sse] == ["frame"] * 11 + ["end"]
    assert [e["id"] for e in sse[:-1]] == [str(k) for k in range(11)]
    assert json.loads(sse[-1]["data"]) == {"status": "done", "frames": 11, "error": None}
    lines = httpx.get(url, headers={"Accept": "application/x-ndjson"}, timeout=30).text.splitlines()
    assert [json.loads(e["data"]) for e in sse[:-1]] == [json.loads(x) for x in lines[:-1]]
    # fields and thinning: every third frame, only h; resume after frame 3 -> 6, 9
    thinned = parse_sse(
        httpx.get(url, params={"every": 3, "fields": "h"}, headers={"Last-Event-ID": "3"}, timeout=30).text
    )
    assert [e.get("id") for e in thinned] == ["6", "9", None]
    frame = json.loads(thinned[0]["data"])
    assert set(frame["fields"]) == {"h"} and frame["fields"]["h"]["dtype"] == "<f4"
    assert decode_array(frame["fields"]["h"]).shape == (10, 15)


def test_reconnect_to_running_job_has_no_gaps_or_duplicates(live_server):
    """Read a few live frames, drop the connection, resume with Last-Event-ID."""
    scene = TINY_SCENE | {"t_end": 0.6, "output_interval": 0.01}
    with Client(live_server.url) as client:
        job = client.submit(scene, config=TINY_CONFIG)
        first = []
        for frame in client.frames(job.id, fields=["h"]):
            first.append(frame.index)
            if len(first) == 4:
                break
        assert client.status(job.id).status in ("running", "done")
        rest = [f.index for f in client.frames(job.id, fields=["h"], after=first[-1])]
        status = client.wait(job.id, progress=False, timeout=120)
    assert first + rest == list(range(status.frames)) == list(range(61))


def test_cancel_stops_a_running_job_within_a_second_and_keeps_its_frames(live_server, tmp_path):
    """Frames of 1 s of flow at dx = 0.5 mm take seconds to compute: only a stop inside the
    solver's step loop (not at the next frame) meets the deadline."""
    scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 1.0}
    with Client(live_server.url) as client:
        job = client.submit(scene, config=TINY_CONFIG | {"dx": 0.0005})
        wait_until(lambda: client.status(job.id).frames >= 1, 120, what="a frame on disk")
        t0 = time.monotonic()
        client.cancel(job.id)
        final = wait_until(lambda: (s := client.status(job.id)).status == "cancelled" and s, 5, what="cancelled")
        elapsed = time.monotonic() - t0
        assert elapsed < 1.0, f"cancel took {elapsed:.2f} s"
        path = client.download(job.id, tmp_path / "cancelled.h5")
        assert client.cancel(job.id).status == "cancelled"  # idempotent on a finished job
    with h5py.File(path, "r") as f:
        nt = f["t"].shape[0]
        assert list(f["t"][:]) == [float(k) for k in range(nt)]
    assert 2 <= nt < 6 and nt == final.frames
    assert final.t == nt - 1.0


def test_result_of_unfinished_and_unknown_jobs(live_server):
    scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 0.01}
    with Client(live_server.url) as client:
        job = client.submit(scene, config=TINY_CONFIG)
        with pytest.raises(ConflictError, match="available once it is over"):
            client.download(job.id, "/nonexistent/never-written.h5")
        client.cancel(job.id)
        with pytest.raises(NotFoundError, match="no job with id"):
            client.status("0" * 32)


def test_inlet_schedule_override_reaches_the_solver(live_server):
    """Inlet off at 0.1 s: the streamed inlet flags switch there, and the mass that came in
    is the inlet's m_dot = h0 W u0 rho_s (Eq. 15) times 0.1 s, then stays constant."""
    with Client(live_server.url) as client:
        job = client.submit(TINY_SCENE, config=TINY_CONFIG, inlet_schedule=[{"t": 0.1, "on": False}])
        frames = list(client.frames(job.id, fields=["h"]))
    assert [f.observation.inlet for f in frames] == [True] * 5 + [False] * 6
    m_dot = 0.015 * 0.04 * 1.1521 * 811.54
    mass_in = [f.diagnostics["mass_in"] for f in frames]
    assert mass_in[5] == pytest.approx(m_dot * 0.1, rel=0.01)
    assert mass_in[-1] == pytest.approx(mass_in[5], rel=1e-9)
