"""The durable job store: one SQLite file holding every job and sweep.

Only the server process writes it (workers report through their run files and
futures), under a lock, in WAL mode, so a SIGKILL at any moment leaves every
committed row intact. On start-up :meth:`JobStore.recover` settles the jobs a
crash left ``running``.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from solvers.scene import TRUSTED

from .schemas import JobSpec

__all__ = ["JobRecord", "JobStore", "new_id"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT UNIQUE NOT NULL,
    status TEXT NOT NULL,
    spec TEXT NOT NULL,
    sweep_id TEXT,
    sweep_index INTEGER,
    sweep_params TEXT,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    t REAL NOT NULL DEFAULT 0,
    frames INTEGER NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    error TEXT,
    summary TEXT
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status, seq);
CREATE INDEX IF NOT EXISTS jobs_sweep ON jobs (sweep_id, sweep_index);
CREATE TABLE IF NOT EXISTS sweeps (
    id TEXT PRIMARY KEY,
    objective TEXT NOT NULL,
    created_at REAL NOT NULL
);
"""


def new_id() -> str:
    """A fresh server-generated id (32 hex digits); the only thing used in file names."""
    return uuid.uuid4().hex


@dataclass(frozen=True)
class JobRecord:
    """One row of the jobs table."""

    id: str
    status: str
    spec: JobSpec | None
    """None when the stored row is unreadable (the job is then ``failed``, ``error`` says why)."""
    sweep_id: str | None
    sweep_index: int | None
    sweep_params: dict[str, Any] | None
    created_at: float
    started_at: float | None
    finished_at: float | None
    t: float
    frames: int
    cancel_requested: bool
    error: str | None
    summary: dict[str, float | None] | None


class JobStore:
    """Jobs and sweeps in ``path`` (SQLite); safe to share between threads."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.Lock()
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def _run(self, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    # -- jobs ---------------------------------------------------------------------

    def add_jobs(
        self,
        specs: list[JobSpec],
        *,
        sweep_objective: str | None = None,
        params: list[dict[str, Any]] | None = None,
    ) -> tuple[list[str], str | None]:
        """Queue ``specs`` in one transaction, as a new sweep when ``sweep_objective`` is
        given (``params`` are its points); returns the job ids and the sweep id."""
        now = time.time()
        ids = [new_id() for _ in specs]
        sweep_id = new_id() if sweep_objective is not None else None
        rows = [
            (
                job_id,
                spec.model_dump_json(),
                sweep_id,
                k if sweep_id else None,
                json.dumps(params[k]) if params else None,
                now,
            )
            for k, (job_id, spec) in enumerate(zip(ids, specs, strict=True))
        ]
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            if sweep_id is not None:
                self._db.execute(
                    "INSERT INTO sweeps (id, objective, created_at) VALUES (?, ?, ?)", (sweep_id, sweep_objective, now)
                )
            self._db.executemany(
                "INSERT INTO jobs"
                " (id, status, spec, sweep_id, sweep_index, sweep_params, created_at)"
                " VALUES (?, 'queued', ?, ?, ?, ?, ?)",
                rows,
            )
            self._db.execute("COMMIT")
        return ids, sweep_id

    def get(self, job_id: str) -> JobRecord | None:
        rows = self._run("SELECT * FROM jobs WHERE id = ?", (job_id,))
        return _record(rows[0]) if rows else None

    def list(
        self,
        status: str | None = None,
        sweep_id: str | None = None,
        limit: int = 1000,
        before: str | None = None,
    ) -> list[JobRecord]:
        """Jobs newest first, optionally of one status, only those submitted before job
        ``before`` (a page cursor); a sweep's jobs (``sweep_id``) come in point order."""
        sql, args = "SELECT * FROM jobs WHERE 1=1", []
        if status is not None:
            sql, args = sql + " AND status = ?", [*args, status]
        if sweep_id is not None:
            sql, args = sql + " AND sweep_id = ?", [*args, sweep_id]
        if before is not None:
            sql, args = sql + " AND seq < (SELECT seq FROM jobs WHERE id = ?)", [*args, before]
        sql += " ORDER BY sweep_index, seq" if sweep_id is not None else " ORDER BY seq DESC"
        return [_record(r) for r in self._run(sql + " LIMIT ?", (*args, limit))]

    def count(self, status: str) -> int:
        return self._run("SELECT COUNT(*) FROM jobs WHERE status = ?", (status,))[0][0]

    def claim_next(self) -> JobRecord | None:
        """Move the oldest queued job to ``running`` and return it (None if the queue is empty)."""
        rows = self._run(
            "UPDATE jobs SET status = 'running', started_at = ?, t = 0, frames = 0 WHERE seq ="
            " (SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1) RETURNING *",
            (time.time(),),
        )
        return _record(rows[0]) if rows else None

    def set_progress(self, job_id: str, t: float, frames: int) -> None:
        self._run(
            "UPDATE jobs SET t = ?, frames = ? WHERE id = ? AND status = 'running'",
            (t, frames, job_id),
        )

    def record_frames(self, job_id: str, t: float, frames: int) -> None:
        """Set the complete frames of a job whatever its status (used after a crash)."""
        self._run("UPDATE jobs SET t = ?, frames = ? WHERE id = ?", (t, frames, job_id))

    def fail_settled(self, job_id: str, error: str) -> None:
        """Fail a job that :meth:`recover` settled, whose run file turned out damaged."""
        self._run("UPDATE jobs SET status = 'failed', error = ?, t = 0, frames = 0 WHERE id = ?", (error, job_id))

    def request_cancel(self, job_id: str) -> str | None:
        """Cancel a queued job at once, or flag a running one; returns the status after."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            row = self._db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            status = row["status"] if row else None
            if status == "queued":
                self._db.execute(
                    "UPDATE jobs SET status = 'cancelled', finished_at = ? WHERE id = ?",
                    (time.time(), job_id),
                )
                status = "cancelled"
            elif status == "running":
                self._db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?", (job_id,))
            self._db.execute("COMMIT")
        return status

    def finish(
        self,
        job_id: str,
        status: str,
        *,
        t: float,
        frames: int,
        error: str | None = None,
        summary: dict[str, float | None] | None = None,
    ) -> None:
        """Record the outcome of a running job."""
        self._run(
            "UPDATE jobs SET status = ?, finished_at = ?, t = ?, frames = ?, error = ?, summary = ?"
            " WHERE id = ? AND status = 'running'",
            (
                status,
                time.time(),
                t,
                frames,
                error,
                json.dumps(summary) if summary else None,
                job_id,
            ),
        )

    def recover(self, requeue: bool) -> list[str]:
        """Settle jobs left ``running`` by a crash: ``interrupted``, or back to ``queued``."""
        rows = self._run("SELECT id FROM jobs WHERE status = 'running'")
        if requeue:
            self._run(
                "UPDATE jobs SET status = 'queued', started_at = NULL, t = 0, frames = 0 WHERE status = 'running'"
            )
        else:
            self._run(
                "UPDATE jobs SET status = 'interrupted', finished_at = ?,"
                " error = 'the server stopped while this job was running'"
                " WHERE status = 'running'",
                (time.time(),),
            )
        return [r["id"] for r in rows]

    # -- sweeps -------------------------------------------------------------------

    def cancel_sweep(self, sweep_id: str) -> list[str]:
        """Cancel the sweep's queued jobs and flag its running ones, in one transaction;
        returns the ids of the running ones."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            self._db.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = ? WHERE sweep_id = ? AND status = 'queued'",
                (time.time(), sweep_id),
            )
            rows = self._db.execute(
                "UPDATE jobs SET cancel_requested = 1 WHERE sweep_id = ? AND status = 'running' RETURNING id",
                (sweep_id,),
            ).fetchall()
            self._db.execute("COMMIT")
        return [r["id"] for r in rows]

    def sweep_objective(self, sweep_id: str) -> str | None:
        rows = self._run("SELECT objective FROM sweeps WHERE id = ?", (sweep_id,))
        return rows[0]["objective"] if rows else None


def _record(row: sqlite3.Row) -> JobRecord:
    """The row as a record; a row that cannot be read (a damaged store) is a failed job
    without a spec, its error saying why, so that it never breaks a listing."""
    try:
        return JobRecord(
            id=row["id"],
            status=row["status"],
            spec=JobSpec.model_validate_json(row["spec"], context=TRUSTED),
            sweep_id=row["sweep_id"],
            sweep_index=row["sweep_index"],
            sweep_params=json.loads(row["sweep_params"]) if row["sweep_params"] else None,
            created_at=float(row["created_at"]),
            started_at=row["started_at"],
            finished_at=row["finished_at"],
            t=float(row["t"]),
            frames=int(row["frames"]),
            cancel_requested=bool(row["cancel_requested"]),
            error=row["error"],
            summary=json.loads(row["summary"]) if row["summary"] else None,
        )
    except Exception as exc:  # noqa: BLE001 - any damage to the row fails that job alone
        reason = str(exc).splitlines()[0][:200]
        return JobRecord(
            id=str(row["id"]), status="failed", spec=None, sweep_id=None, sweep_index=None, sweep_params=None,
            created_at=_number(row["created_at"]), started_at=None, finished_at=None, t=0.0, frames=0,
            cancel_requested=False, summary=None,
            error=f"the stored record of this job is unreadable ({type(exc).__name__}: {reason})",
        )


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return 0.0
