"""The granflow HTTP clients: submit jobs, follow them live, fetch run files, sweep, step sessions.

    with Client("http://127.0.0.1:8000") as client:
        job = client.submit(preset="paper-2022", t_end=0.5, config={"dx": 0.004})
        for obs in client.stream(job.id, fields=["h"]):
            print(obs.t, obs.V_pa)
        client.download(job.id, "paper.h5")

    async with AsyncClient("http://127.0.0.1:8000") as client:   # the same methods, awaited
        job = await client.submit(preset="paper-2022", t_end=0.5, config={"dx": 0.004})
        async for obs in client.stream(job.id, fields=["h"]):
            print(obs.t, obs.V_pa)

As in httpx, one base holds what both share (settings, request bodies, response parsing,
the state of waits, streams and downloads) and the two clients only do the I/O.
``transport=`` takes any httpx transport (e.g. ``httpx.ASGITransport(app)`` or a mock).
Every failure raises a :class:`clients.errors.ClientError`.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import tempfile
import time
from collections.abc import AsyncIterator, Iterator, Mapping, Sequence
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

__all__ = ["DEFAULT_URL", "AsyncClient", "Client", "Frame"]

DEFAULT_URL = "http://127.0.0.1:8000"
NDJSON = "application/x-ndjson"
IDEMPOTENCY_KEY = "Idempotency-Key"
"""Header naming a session step; the server answers a repeated key with the first answer."""

_ID = re.compile(r"[0-9a-f]{32}")


def _id(value: str, what: str) -> str:
    """``value`` if it is an id as the server makes them (32 lowercase hex digits), else
    ValueError: an id goes into a URL path, where ``../`` would reach another resource."""
    if not isinstance(value, str) or not _ID.fullmatch(value):
        raise ValueError(f"{what} must be an id as the server gives them (32 lowercase hex digits), got {value!r:.80}")
    return value


_PAGE = 500
"""Jobs asked for per page when listing."""
_FIRST_BACKOFF = 0.1
_MAX_BACKOFF = 5.0
"""Seconds between reconnection attempts of a stream: doubling from the first to the max."""


@dataclass(frozen=True)
class Frame:
    """One streamed frame: its index in the run file, the observation and its diagnostics."""

    index: int
    observation: Observation
    diagnostics: dict[str, float]
    """Diagnostics of the frame; undefined values (null on the wire) are NaN."""


class _BaseClient:
    """Settings, request bodies and response parsing shared by :class:`Client` and
    :class:`AsyncClient`.

    ``base_url`` defaults to ``$GRANFLOW_URL`` or http://127.0.0.1:8000 and ``token`` to
    ``$GRANFLOW_API_TOKEN``; ``timeout`` (s) applies to every request except the
    reading of streams, which wait for frames as long as the job runs.
    """

    def __init__(self, base_url: str | None, token: str | None, timeout: float):
        self.base_url = base_url or os.environ.get("GRANFLOW_URL", DEFAULT_URL)
        token = token if token is not None else os.environ.get("GRANFLOW_API_TOKEN")
        self.headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.timeout = timeout

    @staticmethod
    def _submit_body(
        scene: Scene | Mapping | str | Path | None,
        preset: str | None,
        solver: str,
        config: Mapping[str, Any] | None,
        t_end: float | None,
        output_interval: float | None,
        inlet_schedule: Sequence[Mapping[str, Any]] | None,
        fields: Sequence[str] | None,
    ) -> dict[str, Any]:
        body: dict[str, Any] = {"solver": solver, "config": dict(config or {})}
        if isinstance(scene, str) and scene in PRESETS and preset is None:
            scene, preset = None, scene
        if scene is not None:
            scene = scene if isinstance(scene, Mapping) else load_scene(scene).model_dump(mode="json")
            body["scene"] = dict(scene)
        if preset is not None:
            body["preset"] = preset
        for name, value in (("t_end", t_end), ("output_interval", output_interval)):
            if value is not None:
                body[name] = value
        for name, items in (("inlet_schedule", inlet_schedule), ("fields", fields)):
            if items is not None:
                body[name] = list(items)
        return body

    @staticmethod
    def _sweep_body(
        base: Mapping[str, Any],
        grid: Mapping[str, Sequence[Any]] | None,
        points: Sequence[Mapping[str, Any]] | None,
        objective: str,
    ) -> dict[str, Any]:
        body: dict[str, Any] = {"base": dict(base), "objective": objective}
        if grid is not None:
            body["grid"] = {k: list(v) for k, v in grid.items()}
        if points is not None:
            body["points"] = [dict(p) for p in points]
        return body

    @staticmethod
    def _jobs_query(status: str | None, limit: int | None) -> dict[str, Any]:
        if limit is not None and limit < 1:
            raise ValueError(f"limit must be an integer >= 1 or None, got {limit}")
        return {"limit": min(_PAGE, limit or _PAGE)} | ({"status": status} if status else {})

    @staticmethod
    def _next_page(response: httpx.Response) -> str | None:
        """The URL of the next page of a listing (its ``Link: rel="next"`` header), if any."""
        return response.links.get("next", {}).get("url")

    @staticmethod
    def _session_body(env_id: str, kwargs: Mapping[str, Any]) -> dict[str, Any]:
        return {"env_id": env_id, "kwargs": encode_value(dict(kwargs))}

    @staticmethod
    def _reset_body(seed: int | None, options: Mapping[str, Any] | None) -> dict[str, Any]:
        return {"seed": seed, "options": dict(options) if options is not None else None}

    @staticmethod
    def _step_request(action: Any, step_id: str | None) -> dict[str, Any]:
        headers = {IDEMPOTENCY_KEY: step_id} if step_id else {}
        return {"json": {"action": encode_value(action)}, "headers": headers}


class _JobWait:
    """The state of waiting for one job: a tqdm bar of simulated time and a deadline."""

    def __init__(self, job: JobStatus, progress: bool, timeout: float | None):
        self.job_id = job.id
        self.timeout = timeout
        self._deadline = None if timeout is None else time.monotonic() + timeout
        self._bar = tqdm(
            total=None if job.t_end is None else round(job.t_end, 6),  # None: an unreadable job
            unit="sim s",
            disable=not progress,
            desc=f"{job.solver} {job.scene}",
            bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]",
        )

    def over(self, job: JobStatus) -> bool:
        """Show ``job``; True once it is over, ClientError past the deadline."""
        self._bar.update(round(job.t, 6) - self._bar.n)
        self._bar.set_postfix(status=job.status)
        if job.status in TERMINAL_STATES:
            return True
        if self._deadline is not None and time.monotonic() > self._deadline:
            self._bar.close()
            raise ClientError(f"job {job.id} still {job.status} after {self.timeout} s")
        return False

    def result(self, job: JobStatus, check: bool) -> JobStatus:
        self._bar.close()
        if check and job.status != "done":
            raise JobFailedError(f"job {job.id} ended {job.status}: {job.error or 'no error text'}", status=job)
        return job


class _SweepWait:
    """The state of waiting for one sweep: a tqdm bar of finished points and a deadline."""

    def __init__(self, sweep: SweepStatus, progress: bool, timeout: float | None):
        self.timeout = timeout
        self._deadline = None if timeout is None else time.monotonic() + timeout
        self._bar = tqdm(total=len(sweep.rows), unit="point", disable=not progress, desc="sweep")

    def over(self, sweep: SweepStatus) -> bool:
        finished = sum(n for s, n in sweep.counts.items() if s in TERMINAL_STATES)
        self._bar.update(finished - self._bar.n)
        if finished == len(sweep.rows):
            self._bar.close()
            return True
        if self._deadline is not None and time.monotonic() > self._deadline:
            self._bar.close()
            raise ClientError(f"sweep {sweep.id} not finished after {self.timeout} s")
        return False


class _FrameFollower:
    """The state of following one job's frame stream across reconnections.

    It resumes after the last frame received (``Last-Event-ID``) and, once the stream
    has been open, while the server cannot be reached or the stream breaks (a restart),
    retries with a delay doubling from 0.1 s to 5 s, for at most ``reconnect_for`` s
    since the last frame arrived. A server never reached fails at once.
    """

    def __init__(
        self, job_id: str, fields: Sequence[str] | None, every: int, after: int | None, reconnect_for: float
    ):
        self.job_id = job_id
        self.path = f"/v1/jobs/{_id(job_id, 'job_id')}/stream"
        self.params: dict[str, Any] = {"every": every} | ({"fields": list(fields)} if fields is not None else {})
        self.last = after
        self.grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.reconnect_for = reconnect_for
        self.opened = False
        self._failing_since: float | None = None
        self._delay = _FIRST_BACKOFF

    def request(self, timeout: float) -> dict[str, Any]:
        """Keyword arguments of the (re)connecting GET."""
        headers = {"Accept": NDJSON} | ({"Last-Event-ID": str(self.last)} if self.last is not None else {})
        return {
            "params": self.params,
            "headers": headers,
            "timeout": httpx.Timeout(timeout, read=None),
        }

    @staticmethod
    def parse(line: str) -> FrameEvent | StreamEnd | None:
        if not line:
            return None
        item = json.loads(line)
        if "end" in item:
            return StreamEnd.model_validate(item["end"])
        return FrameEvent.model_validate(item)

    def frame(self, event: FrameEvent) -> Frame:
        self.last = event.index
        self._failing_since, self._delay = None, _FIRST_BACKOFF
        assert self.grid is not None, "the grid is read before the first frame"
        return _frame(event, self.grid)

    def backoff(self, exc: Exception | None) -> float:
        """Seconds to wait before reconnecting after ``exc`` (None: the stream ended without
        an end event); GranflowConnectionError once ``reconnect_for`` s went by without a frame."""
        if not self.opened:
            raise _connection_error(f"stream of job {self.job_id}", exc) from exc
        now = time.monotonic()
        if self._failing_since is None:
            self._failing_since = now
        if now - self._failing_since > self.reconnect_for:
            why = f"{type(exc).__name__}: {exc}" if exc is not None else "the stream kept ending without its end event"
            raise GranflowConnectionError(
                f"stream of job {self.job_id}: no frame for {self.reconnect_for} s of reconnecting ({why})",
                request=_request_of(exc),
            ) from exc
        delay, self._delay = self._delay, min(2 * self._delay, _MAX_BACKOFF)
        return delay


class _PartFile:
    """A download's destination: written to a temporary file beside ``path`` and renamed
    onto it only once complete, so ``path`` never holds a partial run file."""

    def __init__(self, path: Path):
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
        self._part = Path(name)
        self._out = os.fdopen(fd, "wb")

    def write(self, chunk: bytes) -> None:
        self._out.write(chunk)

    def __enter__(self) -> _PartFile:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._out.close()
        if exc_type is None:
            os.replace(self._part, self.path)
        else:
            self._part.unlink(missing_ok=True)


def _request_of(exc: Exception | None) -> httpx.Request | None:
    """The request an httpx error carries (httpx raises RuntimeError when it has none)."""
    try:
        return exc.request if isinstance(exc, httpx.RequestError) else None
    except RuntimeError:
        return None


def _connection_error(what: str, exc: Exception | None) -> GranflowConnectionError:
    return GranflowConnectionError(f"{what}: {type(exc).__name__}: {exc}", request=_request_of(exc))


class Client(_BaseClient):
    """A typed client of one granflow server (see :class:`_BaseClient` for the settings)."""

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 30.0,
        transport: httpx.BaseTransport | None = None,
    ):
        super().__init__(base_url, token, timeout)
        self._http = httpx.Client(base_url=self.base_url, headers=self.headers, timeout=timeout, transport=transport)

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
            raise _connection_error(f"{method} {path}", exc) from exc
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
        body = self._submit_body(scene, preset, solver, config, t_end, output_interval, inlet_schedule, fields)
        return JobStatus.model_validate(self._request("POST", "/v1/jobs", json=body).json())

    def status(self, job_id: str) -> JobStatus:
        return JobStatus.model_validate(self._request("GET", f"/v1/jobs/{_id(job_id, 'job_id')}").json())

    def jobs(self, status: str | None = None, *, limit: int | None = None) -> list[JobStatus]:
        """Jobs newest first (all, or the newest ``limit``), optionally only those in ``status``;
        pages through the listing."""
        jobs: list[JobStatus] = []
        url: str | None = "/v1/jobs"
        params: dict[str, Any] | None = self._jobs_query(status, limit)
        while url is not None and (limit is None or len(jobs) < limit):
            response = self._request("GET", url, params=params)
            jobs += [JobStatus.model_validate(j) for j in response.json()["jobs"]]
            url, params = self._next_page(response), None
        return jobs[:limit]

    def cancel(self, job_id: str) -> JobStatus:
        """Stop a job (a running one between two solver time steps; its frames are kept)."""
        return JobStatus.model_validate(self._request("POST", f"/v1/jobs/{_id(job_id, 'job_id')}/cancel").json())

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
        job = self.status(job_id)
        waiting = _JobWait(job, progress, timeout)
        while not waiting.over(job):
            time.sleep(poll)
            job = self.status(job_id)
        return waiting.result(job, check)

    def grid(self, job_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, solid) of the job's observation grid (m, m, bool mask)."""
        data = self._request("GET", f"/v1/jobs/{_id(job_id, 'job_id')}/grid").json()
        return decode_array(data["x"]), decode_array(data["y"]), decode_array(data["solid"])

    def frames(
        self,
        job_id: str,
        *,
        fields: Sequence[str] | None = None,
        every: int = 1,
        after: int | None = None,
        reconnect_for: float = 60.0,
    ) -> Iterator[Frame]:
        """The job's frames as they are computed (replayed first for frames already on disk).

        ``fields`` picks among h, u, v (others are None); ``every`` thins; ``after`` starts
        after that frame index. A dropped stream or a restarting server is resumed from
        the last frame received (``Last-Event-ID``), retrying with backoff for up to
        ``reconnect_for`` s without a frame.
        """
        follow = _FrameFollower(job_id, fields, every, after, reconnect_for)
        while True:
            failure: Exception | None = None
            try:
                with self._http.stream("GET", follow.path, **follow.request(self.timeout)) as response:
                    if response.status_code >= 400:
                        response.read()
                        raise error_for_response(response)
                    follow.opened = True
                    for line in response.iter_lines():
                        event = follow.parse(line)
                        if isinstance(event, StreamEnd):
                            return
                        if event is not None:
                            if follow.grid is None:
                                follow.grid = self.grid(job_id)
                            yield follow.frame(event)
            except httpx.TransportError as exc:
                failure = exc
            time.sleep(follow.backoff(failure))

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
        """Save the job's run file (HDF5) to ``path`` (default ``<job id>.h5``); returns it.

        The file appears complete or not at all (written beside it, then renamed)."""
        path = Path(path or f"{job_id}.h5")
        try:
            with self._http.stream("GET", f"/v1/jobs/{_id(job_id, 'job_id')}/result") as response:
                if response.status_code >= 400:
                    response.read()
                    raise error_for_response(response)
                with _PartFile(path) as out:
                    for chunk in response.iter_bytes(1 << 20):
                        out.write(chunk)
        except httpx.TransportError as exc:
            raise _connection_error(f"download of job {job_id}", exc) from exc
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
        body = self._sweep_body(base, grid, points, objective)
        return SweepStatus.model_validate(self._request("POST", "/v1/sweeps", json=body).json())

    def sweep_status(self, sweep_id: str) -> SweepStatus:
        return SweepStatus.model_validate(self._request("GET", f"/v1/sweeps/{_id(sweep_id, 'sweep_id')}").json())

    def cancel_sweep(self, sweep_id: str) -> SweepStatus:
        """Cancel every job of the sweep (running ones stop after their current frame)."""
        path = f"/v1/sweeps/{_id(sweep_id, 'sweep_id')}/cancel"
        return SweepStatus.model_validate(self._request("POST", path).json())

    def wait_sweep(
        self,
        sweep_id: str,
        *,
        progress: bool = True,
        poll: float = 0.5,
        timeout: float | None = None,
    ) -> SweepStatus:
        """Block until every point's job is over (tqdm bar of finished points)."""
        sweep = self.sweep_status(sweep_id)
        waiting = _SweepWait(sweep, progress, timeout)
        while not waiting.over(sweep):
            time.sleep(poll)
            sweep = self.sweep_status(sweep_id)
        return sweep

    # -- sessions -------------------------------------------------------------------

    def create_session(self, env_id: str, **kwargs: Any) -> SessionInfo:
        body = self._session_body(env_id, kwargs)
        return SessionInfo.model_validate(self._request("POST", "/v1/sessions", json=body).json())

    def reset_session(
        self, session_id: str, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        body = self._reset_body(seed, options)
        return self._request("POST", f"/v1/sessions/{_id(session_id, 'session_id')}/reset", json=body).json()

    def step_session(self, session_id: str, action: Any, *, step_id: str | None = None) -> dict[str, Any]:
        """One env step; a repeated ``step_id`` gets the answer of the step that first had it."""
        path = f"/v1/sessions/{_id(session_id, 'session_id')}/step"
        return self._request("POST", path, **self._step_request(action, step_id)).json()

    def close_session(self, session_id: str) -> None:
        self._request("DELETE", f"/v1/sessions/{_id(session_id, 'session_id')}")


class AsyncClient(_BaseClient):
    """:class:`Client` for asyncio: the same methods, awaited (streams are async iterators)."""

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 30.0,
        transport: httpx.AsyncBaseTransport | None = None,
    ):
        super().__init__(base_url, token, timeout)
        self._http = httpx.AsyncClient(
            base_url=self.base_url, headers=self.headers, timeout=timeout, transport=transport
        )

    # -- plumbing -------------------------------------------------------------------

    async def close(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def _request(self, method: str, path: str, **kwargs) -> httpx.Response:
        try:
            response = await self._http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise _connection_error(f"{method} {path}", exc) from exc
        if response.status_code >= 400:
            raise error_for_response(response)
        return response

    # -- jobs -----------------------------------------------------------------------

    async def health(self) -> bool:
        return (await self._request("GET", "/healthz")).json().get("status") == "ok"

    async def submit(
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
        body = self._submit_body(scene, preset, solver, config, t_end, output_interval, inlet_schedule, fields)
        return JobStatus.model_validate((await self._request("POST", "/v1/jobs", json=body)).json())

    async def status(self, job_id: str) -> JobStatus:
        return JobStatus.model_validate((await self._request("GET", f"/v1/jobs/{_id(job_id, 'job_id')}")).json())

    async def jobs(self, status: str | None = None, *, limit: int | None = None) -> list[JobStatus]:
        jobs: list[JobStatus] = []
        url: str | None = "/v1/jobs"
        params: dict[str, Any] | None = self._jobs_query(status, limit)
        while url is not None and (limit is None or len(jobs) < limit):
            response = await self._request("GET", url, params=params)
            jobs += [JobStatus.model_validate(j) for j in response.json()["jobs"]]
            url, params = self._next_page(response), None
        return jobs[:limit]

    async def cancel(self, job_id: str) -> JobStatus:
        path = f"/v1/jobs/{_id(job_id, 'job_id')}/cancel"
        return JobStatus.model_validate((await self._request("POST", path)).json())

    async def wait(
        self,
        job_id: str,
        *,
        progress: bool = True,
        poll: float = 0.5,
        timeout: float | None = None,
        check: bool = True,
    ) -> JobStatus:
        job = await self.status(job_id)
        waiting = _JobWait(job, progress, timeout)
        while not waiting.over(job):
            await asyncio.sleep(poll)
            job = await self.status(job_id)
        return waiting.result(job, check)

    async def grid(self, job_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = (await self._request("GET", f"/v1/jobs/{_id(job_id, 'job_id')}/grid")).json()
        return decode_array(data["x"]), decode_array(data["y"]), decode_array(data["solid"])

    async def frames(
        self,
        job_id: str,
        *,
        fields: Sequence[str] | None = None,
        every: int = 1,
        after: int | None = None,
        reconnect_for: float = 60.0,
    ) -> AsyncIterator[Frame]:
        follow = _FrameFollower(job_id, fields, every, after, reconnect_for)
        while True:
            failure: Exception | None = None
            try:
                async with self._http.stream("GET", follow.path, **follow.request(self.timeout)) as response:
                    if response.status_code >= 400:
                        await response.aread()
                        raise error_for_response(response)
                    follow.opened = True
                    async for line in response.aiter_lines():
                        event = follow.parse(line)
                        if isinstance(event, StreamEnd):
                            return
                        if event is not None:
                            if follow.grid is None:
                                follow.grid = await self.grid(job_id)
                            yield follow.frame(event)
            except httpx.TransportError as exc:
                failure = exc
            await asyncio.sleep(follow.backoff(failure))

    async def stream(
        self,
        job_id: str,
        *,
        fields: Sequence[str] | None = None,
        every: int = 1,
        after: int | None = None,
    ) -> AsyncIterator[Observation]:
        async for frame in self.frames(job_id, fields=fields, every=every, after=after):
            yield frame.observation

    async def download(self, job_id: str, path: str | Path | None = None) -> Path:
        path = Path(path or f"{job_id}.h5")
        try:
            async with self._http.stream("GET", f"/v1/jobs/{_id(job_id, 'job_id')}/result") as response:
                if response.status_code >= 400:
                    await response.aread()
                    raise error_for_response(response)
                with _PartFile(path) as out:
                    async for chunk in response.aiter_bytes(1 << 20):
                        out.write(chunk)
        except httpx.TransportError as exc:
            raise _connection_error(f"download of job {job_id}", exc) from exc
        return path

    # -- sweeps ---------------------------------------------------------------------

    async def sweep(
        self,
        base: Mapping[str, Any],
        *,
        grid: Mapping[str, Sequence[Any]] | None = None,
        points: Sequence[Mapping[str, Any]] | None = None,
        objective: str = "ssd_over_d",
    ) -> SweepStatus:
        body = self._sweep_body(base, grid, points, objective)
        return SweepStatus.model_validate((await self._request("POST", "/v1/sweeps", json=body)).json())

    async def sweep_status(self, sweep_id: str) -> SweepStatus:
        path = f"/v1/sweeps/{_id(sweep_id, 'sweep_id')}"
        return SweepStatus.model_validate((await self._request("GET", path)).json())

    async def cancel_sweep(self, sweep_id: str) -> SweepStatus:
        path = f"/v1/sweeps/{_id(sweep_id, 'sweep_id')}/cancel"
        return SweepStatus.model_validate((await self._request("POST", path)).json())

    async def wait_sweep(
        self,
        sweep_id: str,
        *,
        progress: bool = True,
        poll: float = 0.5,
        timeout: float | None = None,
    ) -> SweepStatus:
        sweep = await self.sweep_status(sweep_id)
        waiting = _SweepWait(sweep, progress, timeout)
        while not waiting.over(sweep):
            await asyncio.sleep(poll)
            sweep = await self.sweep_status(sweep_id)
        return sweep

    # -- sessions -------------------------------------------------------------------

    async def create_session(self, env_id: str, **kwargs: Any) -> SessionInfo:
        body = self._session_body(env_id, kwargs)
        return SessionInfo.model_validate((await self._request("POST", "/v1/sessions", json=body)).json())

    async def reset_session(
        self, session_id: str, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        body = self._reset_body(seed, options)
        return (await self._request("POST", f"/v1/sessions/{_id(session_id, 'session_id')}/reset", json=body)).json()

    async def step_session(self, session_id: str, action: Any, *, step_id: str | None = None) -> dict[str, Any]:
        request = self._step_request(action, step_id)
        return (await self._request("POST", f"/v1/sessions/{_id(session_id, 'session_id')}/step", **request)).json()

    async def close_session(self, session_id: str) -> None:
        await self._request("DELETE", f"/v1/sessions/{_id(session_id, 'session_id')}")


def _frame(event: FrameEvent, grid: tuple[np.ndarray, np.ndarray, np.ndarray]) -> Frame:
    x, y, solid = grid
    fields = {name: decode_array(value.model_dump()) for name, value in event.fields.items()}
    obs = Observation(
        t=event.t,
        h=fields.get("h"),  # type: ignore[arg-type]  # None: a field the stream did not send
        u=fields.get("u"),  # type: ignore[arg-type]  # None: a field the stream did not send
        v=fields.get("v"),  # type: ignore[arg-type]  # None: a field the stream did not send
        V_pa=float("nan") if event.V_pa is None else event.V_pa,
        x=x,
        y=y,
        solid=solid.astype(bool),
        inlet=event.inlet,
    )
    diagnostics = {k: float("nan") if v is None else v for k, v in event.diagnostics.items()}
    return Frame(index=event.index, observation=obs, diagnostics=diagnostics)
