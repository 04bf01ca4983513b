"""/healthz latency of a real ``granflow serve`` under the loads of issue 25, finding 7.

Two loads, each on a fresh server on 127.0.0.1 with 1 local worker:

- ``steps``: 45 concurrent slow session steps (spread over 3 sessions, so 45 requests wait
  in the server at once; each step is 0.1 s of flow at dx = 0.5 mm);
- ``readers``: 50 SSE readers following one running job (0.5 s of flow at 2.5 ms frames).

/healthz is probed every 50 ms while a load runs; the table gives the probes' median, 95th
percentile and maximum latency (ms), and how long the load took. Side by side, in the same
probing loop, an empty asyncio app (uvicorn serving one constant JSON answer, no granflow
code) is probed the same way: what it suffers is the machine's scheduling and the probing
client, not granflow. Bounded: each load stops after ``--timeout`` s.

A third table times session creation (``POST /v1/sessions`` of the test chute) with no
warm session host and with one (``GRANFLOW_SESSION_WARM_HOSTS``), each creation after
``--settle`` s of rest, so a replaced host has had time to start. Usage::

    PYTHONPATH=. python benchmarks/service_liveness.py [--steps 45] [--readers 50]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
SCENE = {
    "name": "liveness-chute",
    "chute": {"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.04},
    "obstacles": [{"center": [0.19, 0.02], "diameter": 0.01}],
    "t_end": 20.0,
    "output_interval": 0.02,
    "obs_dx": 0.004,
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_CONTROL_APP = """
import sys, uvicorn
async def app(scope, receive, send):
    if scope["type"] != "http":
        return
    await send({"type": "http.response.start", "status": 200, "headers": [(b"content-type", b"application/json")]})
    await send({"type": "http.response.body", "body": b'{"status":"ok"}'})
uvicorn.run(app, host="127.0.0.1", port=int(sys.argv[1]), log_level="warning")
"""
"""An empty asyncio app: uvicorn answering every request with one constant JSON body."""


@contextmanager
def _server(data: Path, env: dict[str, str] | None = None, control: bool = False):
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("GRANFLOW_")} | {"NUMBA_NUM_THREADS": "1"} | (
        env or {})
    log = open(data.with_suffix(".log"), "w")  # noqa: SIM115 - closed below
    command = ([sys.executable, "-c", _CONTROL_APP, str(port)] if control else
               [sys.executable, "-m", "clients.cli", "serve", "--port", str(port), "--data-dir", str(data),
                "--workers", "1"])
    proc = subprocess.Popen(command, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


async def _probe(url: str, stop: asyncio.Event) -> list[float]:
    latencies = []
    async with httpx.AsyncClient(base_url=url, timeout=60) as http:
        while not stop.is_set():
            start = time.perf_counter()
            await http.get("/healthz")
            latencies.append(time.perf_counter() - start)
            await asyncio.sleep(0.05)
    return latencies


async def _probes(urls: list[str], stop: asyncio.Event) -> list[list[float]]:
    return list(await asyncio.gather(*(_probe(url, stop) for url in urls)))


async def _steps(url: str, control: str, n: int, timeout: float) -> tuple[list[list[float]], float]:
    kwargs = {"scene": SCENE, "config": {"dx": 0.0005}, "control_dt": 0.1, "report_timing": False}
    async with httpx.AsyncClient(base_url=url, timeout=timeout) as http:
        sessions = []
        for _ in range(3):
            created = await http.post("/v1/sessions", json={"env_id": "granflow/Chute-v0", "kwargs": kwargs})
            created.raise_for_status()
            sessions.append(created.json()["id"])
            (await http.post(f"/v1/sessions/{sessions[-1]}/reset", json={"seed": 0})).raise_for_status()
        stop = asyncio.Event()
        prober = asyncio.create_task(_probes([url, control], stop))
        start = time.perf_counter()
        await asyncio.wait_for(asyncio.gather(*(http.post(f"/v1/sessions/{sessions[k % 3]}/step",
                                                          json={"action": 1}) for k in range(n))), timeout)
        took = time.perf_counter() - start
        stop.set()
        return await prober, took


async def _readers(url: str, control: str, n: int, timeout: float) -> tuple[list[list[float]], float]:
    job = {"scene": SCENE | {"t_end": 0.5, "output_interval": 0.0025}, "config": {"dx": 0.001}}
    async with httpx.AsyncClient(base_url=url, timeout=timeout) as http:
        job_id = (await http.post("/v1/jobs", json=job)).json()["id"]

        async def read() -> int:
            events = 0
            async with http.stream("GET", f"/v1/jobs/{job_id}/stream", params={"fields": "h"}) as response:
                async for line in response.aiter_lines():
                    events += line.startswith("event: frame")
            return events

        stop = asyncio.Event()
        prober = asyncio.create_task(_probes([url, control], stop))
        start = time.perf_counter()
        frames = await asyncio.wait_for(asyncio.gather(*(read() for _ in range(n))), timeout)
        took = time.perf_counter() - start
        stop.set()
        assert len(set(frames)) == 1, f"readers saw different frame counts: {sorted(set(frames))}"
        return await prober, took


async def _creates(url: str, n: int, settle: float) -> list[float]:
    body = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": SCENE | {"t_end": 0.2}, "config": {"dx": 0.002}}}
    took = []
    async with httpx.AsyncClient(base_url=url, timeout=300) as http:
        for _ in range(n):
            await asyncio.sleep(settle)
            start = time.perf_counter()
            created = await http.post("/v1/sessions", json=body)
            took.append(time.perf_counter() - start)
            created.raise_for_status()
            (await http.delete(f"/v1/sessions/{created.json()['id']}")).raise_for_status()
    return took


def _row(name: str, latencies: list[float], took: float) -> str:
    ms = sorted(1000 * x for x in latencies)
    p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))]
    return (f"| {name} | {len(ms)} | {statistics.median(ms):.1f} | {p95:.1f} | {ms[-1]:.1f} | {took:.1f} |")


def _load(name: str, probed: list[list[float]], took: float) -> list[str]:
    return [_row(f"{name}: granflow /healthz", probed[0], took), _row(f"{name}: empty asyncio app", probed[1], took)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=45)
    parser.add_argument("--readers", type=int, default=50)
    parser.add_argument("--timeout", type=float, default=600.0)
    parser.add_argument("--creates", type=int, default=3, help="session creations per warm-host setting")
    parser.add_argument("--settle", type=float, default=20.0, help="s of rest before each creation")
    args = parser.parse_args()
    rows, creates = [], []
    with tempfile.TemporaryDirectory(prefix="granflow-liveness-") as tmp:
        with _server(Path(tmp) / "control", control=True) as control:
            with _server(Path(tmp) / "steps") as url:
                probed, took = asyncio.run(_steps(url, control, args.steps, args.timeout))
                rows += _load(f"{args.steps} concurrent slow session steps", probed, took)
            with _server(Path(tmp) / "readers") as url:
                probed, took = asyncio.run(_readers(url, control, args.readers, args.timeout))
                rows += _load(f"{args.readers} SSE readers of one job", probed, took)
        for warm in (0, 1) if args.creates else ():
            with _server(Path(tmp) / f"creates-{warm}", env={"GRANFLOW_SESSION_WARM_HOSTS": str(warm)}) as url:
                took = asyncio.run(_creates(url, args.creates, args.settle))
                creates.append(f"| {warm} | " + " | ".join(f"{t:.2f}" for t in took) + " |")
    print("| load | probes | median ms | p95 ms | max ms | load took s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    print("\n".join(rows))
    if not creates:
        return
    print()
    print("| warm session hosts | " + " | ".join(f"create {k + 1} s" for k in range(args.creates)) + " |")
    print("| ---: | " + " | ".join("---:" for _ in range(args.creates)) + " |")
    print("\n".join(creates))


if __name__ == "__main__":
    main()
