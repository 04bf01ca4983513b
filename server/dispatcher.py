"""The dispatcher: moves queued jobs from the store onto a backend and records what happens.

One thread claims the oldest queued job whenever a backend slot is free, refreshes
the progress of running jobs from their run files twice a second, and forwards
cancel requests. Outcomes arrive through the backend futures.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import threading
import time
from pathlib import Path

from .limits import DiskSpaceError, check_disk_space, disk_free_bytes
from .runfiles import RunFileError, RunReaders, check_run_file, seal
from .settings import Settings
from .store import JobRecord, JobStore
from .workers import Backend, JobError

__all__ = ["Dispatcher"]

log = logging.getLogger("granflow.server")

_PROGRESS_PERIOD = 0.5


class Dispatcher:
    """Runs the jobs of ``store`` on ``backend``, writing run files to ``runs_dir/<id>.h5``."""

    def __init__(self, store: JobStore, backend: Backend, runs_dir: Path, readers: RunReaders,
                 settings: Settings | None = None):
        self.store = store
        self.readers = readers
        self.backend = backend
        self.runs_dir = runs_dir
        self.settings = settings
        """When given, free disk is checked before a job starts and while jobs run."""
        self._fail_reasons: dict[str, str] = {}
        """Jobs stopped by the dispatcher (the disk filled up): their error."""
        self._unrecorded: list[tuple] = []
        """Outcomes the store could not take yet (a full disk): (job id, status, kwargs)."""
        self._last_error: str | None = None
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self._running: dict[str, cf.Future] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._exit = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="granflow-dispatcher", daemon=True)

    def run_path(self, job_id: str) -> Path:
        """The run file of a job; ``job_id`` must come from the store."""
        return self.runs_dir / f"{job_id}.h5"

    def start(self) -> None:
        self._thread.start()

    def stop(self, grace: float = 1.5) -> None:
        """Stop taking jobs; running ones stop after their current solver step (recorded as
        ``interrupted``, frames kept), waiting at most ``grace`` s before the workers go
        (a job still running then stays ``running`` and is settled at the next start).

        The dispatcher thread outlives the workers: local workers are spawned from it and
        die with it (parent-death signal).
        """
        self._stopping.set()
        with self._lock:
            running = dict(self._running)
        for job_id in running:
            self.backend.cancel(job_id)
        cf.wait(running.values(), timeout=grace)
        self.backend.close()
        self._exit.set()
        self._wake.set()
        self._thread.join(timeout=grace)

    def shutting_down(self) -> None:
        """Stop taking jobs and stop the running ones now (safe from a signal handler: it only
        raises flags; the dispatcher thread does the rest within 0.1 s)."""
        self._stopping.set()
        self._wake.set()

    def wake(self) -> None:
        """Look at the queue now (a job was submitted or cancelled)."""
        self._wake.set()

    def cancel(self, job_id: str) -> None:
        with self._lock:
            running = job_id in self._running
        if running:
            self.backend.cancel(job_id)

    def _loop(self) -> None:
        last_progress = 0.0
        cancelled_all = False
        while not self._exit.is_set():
            self._wake.clear()
            try:
                if not self._stopping.is_set():
                    self._fill_slots()
                elif not cancelled_all:
                    cancelled_all = True
                    with self._lock:
                        running = list(self._running)
                    for job_id in running:
                        self.backend.cancel(job_id)
                if time.monotonic() - last_progress >= _PROGRESS_PERIOD:
                    last_progress = time.monotonic()
                    self._refresh_progress()
                self._record_pending()
                self._last_error = None
            except Exception as exc:  # the loop must survive anything a job or the disk throws at it
                # logged once while it repeats (a full disk fails every iteration)
                if repr(exc) != self._last_error:
                    self._last_error = repr(exc)
                    log.exception("dispatcher iteration failed (logged once while it repeats)")
            self._wake.wait(0.1)

    def _fill_slots(self) -> None:
        while True:
            with self._lock:
                if len(self._running) >= self.backend.slots:
                    return
            job = self.store.claim_next()
            if job is None:
                return
            self._start(job)

    def _start(self, job: JobRecord) -> None:
        if job.spec is None:  # its stored record is unreadable
            self.store.finish(job.id, "failed", t=0.0, frames=0, error=job.error)
            return
        if self.settings is not None:
            try:
                check_disk_space(job.spec.scene, self.settings)
            except DiskSpaceError as exc:
                self.store.finish(job.id, "failed", t=0.0, frames=0, error=f"could not start: {exc}")
                log.warning("job %s failed: %s", job.id, exc)
                return
        path = self.run_path(job.id)
        path.unlink(missing_ok=True)
        try:
            future = self.backend.submit(job.id, job.spec, path)
        except Exception as exc:
            self.store.finish(job.id, "failed", t=0.0, frames=0, error=f"could not start: {exc}")
            return
        with self._lock:
            self._running[job.id] = future
        log.info("job %s started (%s, %s)", job.id, job.spec.solver, job.spec.scene.name)
        future.add_done_callback(lambda f, job_id=job.id: self._finished(job_id, f))

    def _refresh_progress(self) -> None:
        with self._lock:
            running = list(self._running)
        if running and self.settings is not None:
            free = disk_free_bytes(self.settings)
            if free < self.settings.disk_reserve_bytes:
                reason = (f"stopped: the data directory's disk is full ({free / 2**20:.3g} MiB free, under the "
                          f"reserve disk_reserve_bytes = {self.settings.disk_reserve_bytes})")
                for job_id in running:
                    if self._fail_reasons.setdefault(job_id, reason) is reason:
                        log.error("job %s %s", job_id, reason)
                        self.backend.cancel(job_id)
        for job_id in running:
            frames, t = self.readers.frames_on_disk(self.run_path(job_id), writer_active=True)
            self.store.set_progress(job_id, t, frames)
            job = self.store.get(job_id)
            if job is not None and job.cancel_requested:
                self.backend.cancel(job_id)

    def _finished(self, job_id: str, future: cf.Future) -> None:
        """Record the outcome of a job; its slot is freed whatever happens (an outcome the
        store cannot take now, on a full disk, is recorded once it can)."""
        try:
            self._record_outcome(job_id, future)
        except Exception:
            log.exception("job %s: recording its outcome failed", job_id)
        finally:
            with self._lock:
                self._running.pop(job_id, None)
            self._fail_reasons.pop(job_id, None)
            self.backend.forget(job_id)
            self._wake.set()

    def _finish(self, job_id: str, status: str, *, retry: bool = False, **kwargs) -> None:
        """``store.finish``; an outcome the store cannot take now is kept and retried by the
        loop (logged the first time only)."""
        try:
            self.store.finish(job_id, status, **kwargs)
        except Exception as exc:  # e.g. sqlite3.OperationalError: database or disk is full
            if not retry:
                log.error("job %s: the store cannot record %s now (%s); retrying", job_id, status, exc)
            with self._lock:
                self._unrecorded.append((job_id, status, kwargs))

    def _record_pending(self) -> None:
        with self._lock:
            pending, self._unrecorded = self._unrecorded, []
        for job_id, status, kwargs in pending:
            self._finish(job_id, status, retry=True, **kwargs)

    def _record_outcome(self, job_id: str, future: cf.Future) -> None:
        path = self.run_path(job_id)
        job = self.store.get(job_id)
        reason = self._fail_reasons.get(job_id)
        try:
            result = future.result()
        except JobError as exc:
            frames, t = self.readers.frames_on_disk(path, writer_active=False)
            error = str(exc) if reason is None else f"{reason}; {exc}"
            self._finish(job_id, "failed", t=t, frames=frames, error=error)
            log.info("job %s failed: %s", job_id, error)
        except Exception as exc:
            # the worker died: its last frame may be unfinished and the file marked open
            error = f"{type(exc).__name__}: {exc}"
            try:
                if path.is_file():
                    check_run_file(path)
                frames, t = self.readers.frames_on_disk(path, writer_active=True)
                if path.is_file():
                    seal(path, frames)
            except (RunFileError, OSError) as bad:
                frames, t, error = 0, 0.0, f"{error}; {bad}"
            self._finish(job_id, "failed", t=t, frames=frames, error=error)
            log.info("job %s failed: %s", job_id, error)
        else:
            if reason is not None:
                self._finish(job_id, "failed", t=result["t"], frames=result["frames"], error=reason,
                             summary=result["summary"])
                log.info("job %s failed: %s", job_id, reason)
            else:
                self._record_result(job_id, job, path, result)

    def _record_result(self, job_id: str, job: JobRecord | None, path: Path, result: dict) -> None:
        """The outcome of a job whose worker returned: done, cancelled or interrupted, or
        failed when the run file it reports is not where the store points."""
        if not path.is_file():
            error = (
                f"the worker reported {result['frames']} frames, but the run file {path} does not exist "
                "(do the workers see the data directory at the same absolute path?)"
            )
            self._finish(job_id, "failed", t=result["t"], frames=0, error=error)
            log.error("job %s failed: %s", job_id, error)
            return
        stopped_early = result["t"] < (job.spec.scene.t_end if job and job.spec else 0.0) - 1e-9
        if not stopped_early:
            outcome = "done"
        elif job is not None and job.cancel_requested:
            outcome = "cancelled"
        else:
            outcome = "interrupted"
        self._finish(
            job_id,
            outcome,
            t=result["t"],
            frames=result["frames"],
            summary=result["summary"],
            error="the server shut down" if outcome == "interrupted" else None,
        )
        log.info("job %s %s after %d frames", job_id, outcome, result["frames"])
