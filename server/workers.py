"""Where jobs run: local worker processes or a Dask distributed cluster, behind one interface.

A backend takes ``submit(job_id, spec, run_path)`` and returns a future whose result
is the job's summary; ``cancel(job_id)`` raises the job's stop flag (a file for local
processes, a ``distributed.Event`` on Dask). Both backends run :func:`execute_job`,
which watches the flag and stops the solver between two of its time steps: the
worker is never killed, and the run file keeps every frame it finished.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import ctypes
import math
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .schemas import JobSpec

__all__ = ["Backend", "DaskBackend", "JobError", "LocalBackend", "execute_job", "make_backend"]


class JobStopped(Exception):
    """Raised inside a job's solver step when its stop flag goes up."""


class JobError(Exception):
    """The job itself failed (bad input, a diverged solver): its run file was closed cleanly.

    Any other exception from a backend future means the worker died mid-write.
    """


_STOP_POLL = 0.1
"""Seconds between looks at a running job's stop flag."""


class _StoppableSolver:
    """A solver whose ``step`` is aborted (JobStopped) when ``should_stop()`` turns true.

    A watcher thread polls the flag and raises JobStopped asynchronously in the thread
    running the job, but only while it is inside ``step`` (a bytecode boundary between
    two solver time steps), never while a frame is being written; the run file then
    keeps every finished frame. Everything else is the wrapped solver's.
    """

    def __init__(self, solver, should_stop: Callable[[], bool]):
        self._solver = solver
        self._should_stop = should_stop
        self._thread_id = threading.get_ident()
        self._lock = threading.Lock()
        self._in_step = False
        self._fired = False
        self._done = threading.Event()
        self._watcher = threading.Thread(target=self._watch, daemon=True, name="granflow-stop")
        self._watcher.start()

    def __getattr__(self, name: str):
        return getattr(self._solver, name)

    def step(self, duration: float, inlet: bool | None = None):
        with self._lock:
            if self._fired:
                raise JobStopped
            self._in_step = True
        try:
            return self._solver.step(duration, inlet)
        finally:
            with self._lock:
                self._in_step = False
                _raise_in_thread(self._thread_id, None)  # drop a stop that came too late

    def _watch(self) -> None:
        while not self._done.wait(_STOP_POLL):
            if self._should_stop():
                with self._lock:
                    self._fired = True
                    if self._in_step:
                        _raise_in_thread(self._thread_id, JobStopped)
                return

    def close(self) -> None:
        self._done.set()
        self._watcher.join()


def _raise_in_thread(thread_id: int, exc_type: type[BaseException] | None) -> None:
    """Raise ``exc_type`` in thread ``thread_id`` at its next bytecode (None clears it)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread_id), ctypes.py_object(exc_type) if exc_type else None
    )


def execute_job(spec: dict[str, Any], run_path: str, should_stop: Callable[[], bool]) -> dict[str, Any]:
    """Run one job into its run file; returns the frames written, t and last-frame diagnostics.

    When ``should_stop()`` turns true the job stops within about 0.1 s plus one solver
    time step, keeping the frames it finished.
    """
    from solvers import make_solver
    from solvers.run import run_to_file

    job = JobSpec.model_validate(spec)
    try:
        solver = _StoppableSolver(make_solver(job.solver, job.scene, job.config), should_stop)
    except Exception as exc:
        raise JobError(f"{type(exc).__name__}: {exc}") from None
    last: dict[str, float | None] = {}
    frames, t = 0, solver.t

    def on_frame(k, obs, diagnostics):
        nonlocal frames, t
        frames, t = k + 1, obs.t
        last.clear()
        last["V_pa"] = obs.V_pa
        last.update(diagnostics)

    try:
        run_to_file(solver, run_path, progress=False, on_frame=on_frame, should_stop=should_stop)
    except JobStopped:
        pass
    except Exception as exc:
        raise JobError(f"{type(exc).__name__}: {exc}") from None
    finally:
        solver.close()
    summary = {k: None if v is None or not math.isfinite(v) else float(v) for k, v in last.items()}
    return {"frames": frames, "t": t, "summary": summary}


class Backend(abc.ABC):
    """Runs jobs somewhere; ``slots`` is how many run at once."""

    slots: int

    @abc.abstractmethod
    def submit(self, job_id: str, spec: JobSpec, run_path: Path) -> cf.Future:
        """Start a job; the future's result is :func:`execute_job`'s return value."""

    @abc.abstractmethod
    def cancel(self, job_id: str) -> None:
        """Ask a running job to stop (within about 0.1 s plus one solver time step)."""

    @abc.abstractmethod
    def forget(self, job_id: str) -> None:
        """Drop any per-job state once the job is over."""

    @abc.abstractmethod
    def close(self) -> None:
        """Stop the workers (after the dispatcher has let running jobs stop)."""


# -- local processes ---------------------------------------------------------------


def _init_worker(numba_threads: int) -> None:
    """Worker start-up: die with the server (Linux), ignore Ctrl-C, size numba's thread pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
    except OSError:
        pass
    import numba

    numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))


def _execute_local(spec: dict[str, Any], run_path: str, stop_flag: str, parent: int) -> dict[str, Any]:
    def should_stop() -> bool:
        return os.path.exists(stop_flag) or os.getppid() != parent

    return execute_job(spec, run_path, should_stop)


class LocalBackend(Backend):
    """A pool of ``workers`` spawned processes on this machine; stop flags are files.

    Each worker runs numba kernels on ``numba_threads`` threads: more threads than
    cores makes small grids many times slower (measured 10x on 2 busy cores).
    """

    def __init__(self, workers: int, flags_dir: Path, numba_threads: int):
        self.slots = workers
        self._flags = flags_dir
        self._flags.mkdir(parents=True, exist_ok=True)
        self._numba_threads = numba_threads
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.slots,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(self._numba_threads,),
        )

    def _flag(self, job_id: str) -> Path:
        return self._flags / f"{job_id}.stop"

    def submit(self, job_id: str, spec: JobSpec, run_path: Path) -> cf.Future:
        """Start a job; a pool broken by a worker that died (its jobs failed) is replaced."""
        self._flag(job_id).unlink(missing_ok=True)
        if self._pool._broken:
            self._pool.shutdown(wait=False)
            self._pool = self._new_pool()
        return self._pool.submit(
            _execute_local,
            spec.model_dump(mode="json"),
            str(run_path),
            str(self._flag(job_id)),
            os.getpid(),
        )

    def cancel(self, job_id: str) -> None:
        self._flag(job_id).touch()

    def forget(self, job_id: str) -> None:
        self._flag(job_id).unlink(missing_ok=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


# -- Dask distributed --------------------------------------------------------------


def _stop_event_name(job_id: str) -> str:
    return f"granflow-stop-{job_id}"


def _execute_dask(spec: dict[str, Any], run_path: str, job_id: str) -> dict[str, Any]:
    from distributed import Event, get_client

    # bound to the worker's client explicitly: the stop watcher polls it from its own thread
    stop = Event(_stop_event_name(job_id), client=get_client())
    return execute_job(spec, run_path, stop.is_set)


class DaskBackend(Backend):
    """Jobs as tasks on a Dask distributed cluster; stop flags are ``distributed.Event``s.

    The workers write run files straight into the server's data directory, so it must
    be mounted at the same path on every worker.
    """

    def __init__(self, address: str, slots: int | None = None):
        from distributed import Client

        self._client = Client(address, set_as_default=False)
        threads = sum(w.get("nthreads", 1) for w in self._client.scheduler_info()["workers"].values())
        self.slots = slots or max(1, threads)

    def submit(self, job_id: str, spec: JobSpec, run_path: Path) -> cf.Future:
        self.forget(job_id)
        dask_future = self._client.submit(
            _execute_dask,
            spec.model_dump(mode="json"),
            str(run_path),
            job_id,
            key=f"granflow-job-{job_id}",
            pure=False,
            retries=0,
        )
        future: cf.Future = cf.Future()
        future.set_running_or_notify_cancel()

        def relay(done) -> None:
            try:
                future.set_result(done.result())
            except BaseException as exc:  # noqa: BLE001 - every failure is the job's outcome
                future.set_exception(exc)

        dask_future.add_done_callback(relay)
        return future

    def cancel(self, job_id: str) -> None:
        from distributed import Event

        Event(_stop_event_name(job_id), client=self._client).set()

    def forget(self, job_id: str) -> None:
        from distributed import Event

        Event(_stop_event_name(job_id), client=self._client).clear()

    def close(self) -> None:
        self._client.close()


def make_backend(settings) -> Backend:
    """The Dask backend when a scheduler address is configured, else local processes."""
    if settings.dask_scheduler:
        return DaskBackend(settings.dask_scheduler, settings.dask_slots)
    return LocalBackend(settings.workers, settings.data_dir / "stop-flags", settings.numba_threads)
