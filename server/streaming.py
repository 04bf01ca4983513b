"""Live streams of a job's frames, followed from its run file: SSE or NDJSON.

Each frame is read from the run file (SWMR) as stored, so streamed arrays equal the
file bit for bit. A stream replays the frames on disk, then follows new ones until
the job ends, then sends an end event. Frame ``k`` carries SSE id ``k``; a client
reconnecting with ``Last-Event-ID: k`` continues at the next frame it asked for.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable, Sequence
from pathlib import Path
from typing import Any

import anyio
from fastapi.sse import format_sse_event

from .runfiles import RunReaders
from .schemas import TERMINAL_STATES

__all__ = ["NDJSON", "SSE", "follow_frames", "ndjson_lines", "sse_events"]

SSE = "text/event-stream"
NDJSON = "application/x-ndjson"

_POLL = 0.05
"""Seconds between looks at the run file while following a running job."""


async def follow_frames(
    readers: RunReaders,
    path: Path,
    job_status: Callable[[], tuple[str, str | None, int]],
    fields: Sequence[str],
    every: int,
    start: int,
) -> AsyncIterator[dict[str, Any]]:
    """Frames ``start, start+every, ...`` of the run at ``path``, then ``{"end": ...}``.

    ``job_status()`` returns the job's (status, error, frames) from the store; once the
    job is over the stream sends the ``frames`` the store recorded as complete, then ends.
    When the server shuts down (``readers.closing``) the stream ends without an end
    event; a client resumes it with ``Last-Event-ID`` once the server is back.
    """
    k = start
    while True:
        with readers.open(path) as run:
            while True:
                status, error, recorded = await anyio.to_thread.run_sync(job_status)
                over = status in TERMINAL_STATES
                n = 0 if run is None else await anyio.to_thread.run_sync(run.refresh, not over)
                if over:
                    n = min(n, recorded)
                while k < n and not readers.closing.is_set():
                    yield await anyio.to_thread.run_sync(run.frame, k, fields)
                    k += every
                if readers.closing.is_set():
                    return
                if over:
                    yield {"end": {"status": status, "frames": n, "error": error}}
                    return
                await asyncio.sleep(_POLL)
                if run is None:
                    break  # not created yet: look for the file again


async def sse_events(frames: AsyncIterator[dict[str, Any]]) -> AsyncIterator[bytes]:
    """Frames as SSE: ``event: frame`` with ``id: k``, then ``event: end``."""
    async for item in frames:
        if "end" in item:
            yield format_sse_event(data_str=json.dumps(item["end"]), event="end")
        else:
            yield format_sse_event(data_str=json.dumps(item), event="frame", id=str(item["index"]))


async def ndjson_lines(frames: AsyncIterator[dict[str, Any]]) -> AsyncIterator[bytes]:
    """Frames as NDJSON, one object per line; the last line is ``{"end": {...}}``."""
    async for item in frames:
        yield (json.dumps(item) + "\n").encode()
