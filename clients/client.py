"""The granflow HTTP client: submit jobs, follow them live, fetch run files, sweep, step sessions.

    with Client("http://127.0.0.1:8000") as client:
        job = client.submit(preset="paper-2022", t_end=0.5, config={"dx": 0.004})
        for obs in client.stream(job.id, fields=["h"]):
            print(obs.t, obs.V_pa)
        client.download(job.id, "paper.h5")

``transport=`` takes any httpx transport (e.g. ``httpx.ASGITransport(app)`` or a mock).
Every failure raises a :class:`clients.errors.ClientError`.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from tqdm.auto import tqdm

from granflow_wire.encoding import decode_array, encode_value
from granflow_wire.schemas import TERMINAL_STATES, FrameEvent, JobStatus, SessionInfo, StreamEnd, SweepStatus
from solvers import PRESETS, Observation, Scene, load_scene

from .errors import ClientError, GranflowConnectionError, JobFailedError, error_for_response

__all__ = ["DEFAULT_URL", "Client", "Frame"]

DEFAULT_URL = "http://127.0.0.1:8000"
NDJSON = "application/x-ndjson"


@dataclass(frozen=True)
class Frame:
    """One streamed frame: its index in the run file, the observation and its diagnostics."""

    index: int
    observation: Observation
    diagnostics: dict[str, float]
    """Diagnostics of the frame; undefined values (null on the wire) are NaN."""


class Client:
    """A typed client of one granflow server.

    ``base_url`` defaults to ``$GRANFLOW_URL`` or http://127.0.0.1:8000 and ``token`` to
    ``$GRANFLOW_API_TOKEN``; ``timeout`` (s) applies to every request except the
    reading of streams, which wait for frames as long as the job runs.
    """

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 30.0,
        transport: httpx.BaseTransport | None = None,
    ):
        base_url = base_url or os.environ.get("GRANFLOW_URL", DEFAULT_URL)
        token = token if token is not None else os.environ.get("GRANFLOW_API_TOKEN")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.timeout = timeout
        self._http = httpx.Client(base_url=base_url, headers=headers, timeout=timeout, transport=transport)

    # -- plumbing -------------------------------------------------------------------

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _request(self, method: str, path: str, **kwargs) -> httpx.Response:
        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise GranflowConnectionError(f"{method} {path}: {exc}", request=exc.request) from exc
        if response.status_code >= 400:
            raise error_for_response(response)
        return response

    # -- jobs -----------------------------------------------------------------------

    def health(self) -> bool:
        """True when the server answers ``/healthz``."""
        return self._request("GET", "/healthz").json().get("status") == "ok"

    def submit(
        self,
        scene: Scene | Mapping | str | Path | None = None,
        *,
        preset: str | None = None,
        solver: str = "continuum",
        config: Mapping[str, Any] | None = None,
        t_end: float | None = None,
        output_interval: float | None = None,
        inlet_schedule: Sequence[Mapping[str, Any]] | None = None,
        fields: Sequence[str] | None = None,
    ) -> JobStatus:
        """Queue a job; ``scene`` is a Scene, a dict, a preset name or a local scene file."""
        body: dict[str, Any] = {"solver": solver, "config": dict(config or {})}
        if isinstance(scene, str) and scene in PRESETS and preset is None:
            scene, preset = None, scene
        if scene is not None:
            scene = scene if isinstance(scene, Mapping) else load_scene(scene).model_dump(mode="json")
            body["scene"] = dict(scene)
        if preset is not None:
            body["preset"] = preset
        for name, value in (
            ("t_end", t_end),
            ("output_interval", output_interval),
            ("inlet_schedule", inlet_schedule),
            ("fields", fields),
        ):
            if value is not None:
                body[name] = list(value) if name in ("inlet_schedule", "fields") else value
        return JobStatus.model_validate(self._request("POST", "/v1/jobs", json=body).json())

    def status(self, job_id: str) -> JobStatus:
        return JobStatus.model_validate(self._request("GET", f"/v1/jobs/{job_id}").json())

    def jobs(self, status: str | None = None) -> list[JobStatus]:
        """All jobs in submission order, or only those in ``status``."""
        params = {"status": status} if status else {}
        data = self._request("GET", "/v1/jobs", params=params).json()
        return [JobStatus.model_validate(j) for j in data["jobs"]]

    def cancel(self, job_id: str) -> JobStatus:
        """Stop a job (a running one after its current frame; its frames are kept)."""
        return JobStatus.model_validate(self._request("POST", f"/v1/jobs/{job_id}/cancel").json())

    def wait(
        self,
        job_id: str,
        *,
        progress: bool = True,
        poll: float = 0.5,
        timeout: float | None = None,
        check: bool = True,
    ) -> JobStatus:
        """Block until the job is over, with a tqdm bar of simulated time; returns its last status.

        With ``check`` (default) a job that did not end ``done`` raises JobFailedError.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        job = self.status(job_id)
        with tqdm(
            total=round(job.t_end, 6),
            unit="sim s",
            disable=not progress,
            desc=f"{job.solver} {job.scene}",
            bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]",
        ) as bar:
            while True:
                bar.update(round(job.t, 6) - bar.n)
                bar.set_postfix(status=job.status)
                if job.status in TERMINAL_STATES:
                    break
                if deadline is not None and time.monotonic() > deadline:
                    raise ClientError(f"job {job_id} still {job.status} after {timeout} s")
                time.sleep(poll)
                job = self.status(job_id)
        if check and job.status != "done":
            raise JobFailedError(f"job {job_id} ended {job.status}: {job.error or 'no error text'}", status=job)
        return job

    def grid(self, job_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, solid) of the job's observation grid (m, m, bool mask)."""
        data = self._request("GET", f"/v1/jobs/{job_id}/grid").json()
        return decode_array(data["x"]), decode_array(data["y"]), decode_array(data["solid"])

    def frames(
        self,
        job_id: str,
        *,
        fields: Sequence[str] | None = None,
        every: int = 1,
        after: int | None = None,
        reconnects: int = 5,
    ) -> Iterator[Frame]:
        """The job's frames as they are computed (replayed first for frames already on disk).

        ``fields`` picks among h, u, v (others are None); ``every`` thins; ``after`` starts
        after that frame index. A dropped connection is resumed from the last frame
        received (``Last-Event-ID``), up to ``reconnects`` times.
        """
        params: dict[str, Any] = {"every": every}
        if fields is not None:
            params["fields"] = list(fields)
        grid = None
        last = after
        retries = 0
        while True:
            headers = {"Accept": NDJSON}
            if last is not None:
                headers["Last-Event-ID"] = str(last)
            try:
                with self._http.stream(
                    "GET",
                    f"/v1/jobs/{job_id}/stream",
                    params=params,
                    headers=headers,
                    timeout=httpx.Timeout(self.timeout, read=None),
                ) as response:
                    if response.status_code >= 400:
                        response.read()
                        raise error_for_response(response)
                    for line in response.iter_lines():
                        if not line:
                            continue
                        item = json.loads(line)
                        if "end" in item:
                            StreamEnd.model_validate(item["end"])
                            return
                        frame = FrameEvent.model_validate(item)
                        if grid is None:
                            grid = self.grid(job_id)
                        last = frame.index
                        yield _frame(frame, grid)
            except (httpx.RemoteProtocolError, httpx.ReadError) as exc:
                retries += 1
                if retries > reconnects:
                    raise GranflowConnectionError(f"stream of job {job_id} broke: {exc}", request=exc.request) from exc
            except httpx.TransportError as exc:
                raise GranflowConnectionError(f"stream of job {job_id}: {exc}", request=exc.request) from exc

    def stream(
        self,
        job_id: str,
        *,
        fields: Sequence[str] | None = None,
        every: int = 1,
        after: int | None = None,
    ) -> Iterator[Observation]:
        """The job's frames as :class:`solvers.Observation` (numpy arrays); see :meth:`frames`."""
        for frame in self.frames(job_id, fields=fields, every=every, after=after):
            yield frame.observation

    def download(self, job_id: str, path: str | Path | None = None) -> Path:
        """Save the job's run file (HDF5) to ``path`` (default ``<job id>.h5``); returns it."""
        path = Path(path or f"{job_id}.h5")
        try:
            with self._http.stream("GET", f"/v1/jobs/{job_id}/result") as response:
                if response.status_code >= 400:
                    response.read()
                    raise error_for_response(response)
                path.parent.mkdir(parents=True, exist_ok=True)
                with path.open("wb") as out:
                    for chunk in response.iter_bytes(1 << 20):
                        out.write(chunk)
        except httpx.TransportError as exc:
            raise GranflowConnectionError(f"download of job {job_id}: {exc}", request=exc.request) from exc
        return path

    # -- sweeps ---------------------------------------------------------------------

    def sweep(
        self,
        base: Mapping[str, Any],
        *,
        grid: Mapping[str, Sequence[Any]] | None = None,
        points: Sequence[Mapping[str, Any]] | None = None,
        objective: str = "ssd_over_d",
    ) -> SweepStatus:
        """Queue one job per point; ``base`` is a job request (scene or preset, solver, config)."""
        body: dict[str, Any] = {"base": dict(base), "objective": objective}
        if grid is not None:
            body["grid"] = {k: list(v) for k, v in grid.items()}
        if points is not None:
            body["points"] = [dict(p) for p in points]
        return SweepStatus.model_validate(self._request("POST", "/v1/sweeps", json=body).json())

    def sweep_status(self, sweep_id: str) -> SweepStatus:
        return SweepStatus.model_validate(self._request("GET", f"/v1/sweeps/{sweep_id}").json())

    def wait_sweep(
        self,
        sweep_id: str,
        *,
        progress: bool = True,
        poll: float = 0.5,
        timeout: float | None = None,
    ) -> SweepStatus:
        """Block until every point's job is over (tqdm bar of finished points)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        sweep = self.sweep_status(sweep_id)
        with tqdm(total=len(sweep.rows), unit="point", disable=not progress, desc="sweep") as bar:
            while True:
                over = sum(n for s, n in sweep.counts.items() if s in TERMINAL_STATES)
                bar.update(over - bar.n)
                if over == len(sweep.rows):
                    return sweep
                if deadline is not None and time.monotonic() > deadline:
                    raise ClientError(f"sweep {sweep_id} not finished after {timeout} s")
                time.sleep(poll)
                sweep = self.sweep_status(sweep_id)

    # -- sessions -------------------------------------------------------------------

    def create_session(self, env_id: str, **kwargs: Any) -> SessionInfo:
        body = {"env_id": env_id, "kwargs": encode_value(kwargs)}
        return SessionInfo.model_validate(self._request("POST", "/v1/sessions", json=body).json())

    def reset_session(
        self, session_id: str, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        body = {"seed": seed, "options": dict(options) if options is not None else None}
        return self._request("POST", f"/v1/sessions/{session_id}/reset", json=body).json()

    def step_session(self, session_id: str, action: Any) -> dict[str, Any]:
        body = {"action": encode_value(action)}
        return self._request("POST", f"/v1/sessions/{session_id}/step", json=body).json()

    def close_session(self, session_id: str) -> None:
        self._request("DELETE", f"/v1/sessions/{session_id}")


def _frame(event: FrameEvent, grid: tuple[np.ndarray, np.ndarray, np.ndarray]) -> Frame:
    x, y, solid = grid
    fields = {name: decode_array(value.model_dump()) for name, value in event.fields.items()}
    obs = Observation(
        t=event.t,
        h=fields.get("h"),
        u=fields.get("u"),
        v=fields.get("v"),
        V_pa=float("nan") if event.V_pa is None else event.V_pa,
        x=x,
        y=y,
        solid=solid.astype(bool),
        inlet=event.inlet,
    )
    diagnostics = {k: float("nan") if v is None else v for k, v in event.diagnostics.items()}
    return Frame(index=event.index, observation=obs, diagnostics=diagnostics)
