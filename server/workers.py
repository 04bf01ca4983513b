"""Where jobs run: local worker processes or a Dask distributed cluster, behind one interface.

A backend takes ``submit(job_id, spec, run_path)`` and returns a future whose result
is the job's summary; ``cancel(job_id)`` raises the job's stop flag (a file for local
processes, a ``distributed.Variable`` on Dask). Both backends run :func:`execute_job`,
whose solver polls the flag between two of its time steps and stops there: the
worker is never killed, and the run file keeps every frame it finished.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import math
import multiprocessing
import multiprocessing.context
import multiprocessing.popen_spawn_posix
import os
import signal
import sys
import threading
import time
import types
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from solvers.errors import GranflowError

from .numba_process import init_numba_process
from .schemas import JobSpec

__all__ = ["Backend", "DaskBackend", "JobError", "LocalBackend", "execute_job", "make_backend"]


class JobError(GranflowError):
    """The job itself failed (bad input, a diverged solver): its run file was closed cleanly.

    Any other exception from a backend future means the worker died mid-write.
    """


class RetireWorkerError(JobError):
    """The job failed while running into its run file (a full disk, a diverged solver): the
    worker, whose HDF5 state is suspect after a failed write, must not run another job."""


_STOP_POLL = 0.1
"""Seconds between looks at a running job's stop flag."""


class _StopCheck:
    """A job's ``should_stop`` as the solver's time loop polls it (between two time steps).

    ``flag()`` may be slow (a file, a round trip to the Dask scheduler), so it is asked at
    most every ``period`` s; once it has said stop, the answer stays stop.
    """

    def __init__(self, flag: Callable[[], bool], period: float = _STOP_POLL):
        self._flag = flag
        self._period = period
        self._next_look = 0.0
        self._stop = False

    def __call__(self) -> bool:
        if not self._stop:
            now = time.monotonic()
            if now >= self._next_look:
                self._next_look = now + self._period
                self._stop = bool(self._flag())
        return self._stop


def execute_job(spec: dict[str, Any], run_path: str, should_stop: Callable[[], bool]) -> dict[str, Any]:
    """Run one job into its run file; returns the frames written, t and last-frame diagnostics.

    When ``should_stop()`` turns true the job stops within about 0.1 s plus one solver
    time step (the solver checks between its time steps), keeping the frames it finished.
    """
    from solvers import make_solver
    from solvers.run import run_to_file

    job = JobSpec.model_validate(spec)
    try:
        solver = make_solver(job.solver, job.scene, job.config)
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
        run_to_file(solver, run_path, progress=False, on_frame=on_frame, should_stop=_StopCheck(should_stop))
    except Exception as exc:
        _close_hdf5_files(run_path)
        raise RetireWorkerError(f"{type(exc).__name__}: {exc}") from None
    summary = {k: None if v is None or not math.isfinite(v) else float(v) for k, v in last.items()}
    return {"frames": frames, "t": t, "summary": summary}


def _close_hdf5_files(run_path: str) -> None:
    """Close every HDF5 file this worker still holds: a write that failed on a full disk
    leaves the run file open (HDF5 cannot close a file it cannot flush), and the worker lives
    on to run the next job. A descriptor of ``run_path`` that is still open after that is
    pointed at /dev/null, so the file is released whatever HDF5 does with it later."""
    import h5py

    for file_id in h5py.h5f.get_obj_ids(types=h5py.h5f.OBJ_FILE):
        try:
            file_id._close_open_objects(h5py.h5f.OBJ_ALL)  # its datasets and groups, then the file
            if file_id.valid:
                file_id.close()
        except Exception:  # noqa: BLE001 - closing is best effort, the job has failed already
            pass
    target = os.path.realpath(run_path)
    fds = Path("/proc/self/fd")
    for fd in fds.iterdir() if fds.is_dir() else []:
        try:
            if os.path.realpath(fd) == target:
                null = os.open(os.devnull, os.O_RDWR)
                os.dup2(null, int(fd.name))
                os.close(null)
        except OSError:
            pass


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


def how_it_died(exitcode: int | None) -> str:
    """A dead process's exit as words: ``killed by signal SIGABRT``, ``exit code 1``."""
    if exitcode is None:
        return "it stopped answering"
    if exitcode < 0:
        try:
            return f"killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


_SPAWNING = threading.Lock()


class _WorkerPopen(multiprocessing.popen_spawn_posix.Popen):
    """Spawns a worker without the parent's ``__main__``.

    A spawned child normally re-runs the parent's main script (as ``__mp_main__``), so a
    script calling ``uvicorn.run(create_app(...))`` without a ``__name__`` guard would
    start a second server in every worker. Workers need granflow's modules only: while
    the child's start-up data is taken, ``__main__`` is a bare module (no file, no spec).
    """

    def _launch(self, process_obj):
        with _SPAWNING:
            main = sys.modules["__main__"]
            sys.modules["__main__"] = types.ModuleType("__main__")
            try:
                super()._launch(process_obj)
            finally:
                sys.modules["__main__"] = main


class _WorkerProcess(multiprocessing.context.SpawnProcess):
    @staticmethod
    def _Popen(process_obj):
        return _WorkerPopen(process_obj)


class _WorkerContext(multiprocessing.context.SpawnContext):
    """The spawn start method, with workers that never import the user's main script."""

    Process = _WorkerProcess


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
        self._pool_lock = threading.Lock()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.slots,
            mp_context=_WorkerContext(),
            initializer=init_numba_process,
            initargs=(self._numba_threads,),
        )

    def _flag(self, job_id: str) -> Path:
        return self._flags / f"{job_id}.stop"

    def submit(self, job_id: str, spec: JobSpec, run_path: Path) -> cf.Future:
        """Start a job; a pool broken by a worker that died (its jobs failed) is replaced."""
        self._flag(job_id).unlink(missing_ok=True)
        with self._pool_lock:
            if self._pool._broken:
                self._pool.shutdown(wait=False)
                self._pool = self._new_pool()
            pool = self._pool
        future = pool.submit(
            _execute_local,
            spec.model_dump(mode="json"),
            str(run_path),
            str(self._flag(job_id)),
            os.getpid(),
        )
        future.add_done_callback(lambda f: self._retire_if_asked(pool, f))
        workers = list((pool._processes or {}).values())
        relayed: cf.Future = cf.Future()
        relayed.set_running_or_notify_cancel()

        def relay(done: cf.Future) -> None:
            exc = done.exception()
            if isinstance(exc, cf.process.BrokenProcessPool):
                for worker in workers:  # a broken pool's workers are all ended: wait for their exit status
                    worker.join(timeout=1.0)
                dead = {how_it_died(w.exitcode) for w in workers if w.exitcode not in (None, 0)}
                if dead:
                    exc = cf.process.BrokenProcessPool(f"{exc} (worker: {', '.join(sorted(dead))})")
            if exc is None:
                relayed.set_result(done.result())
            else:
                relayed.set_exception(exc)

        future.add_done_callback(relay)
        return relayed

    def _retire_if_asked(self, pool: cf.ProcessPoolExecutor, future: cf.Future) -> None:
        """A worker that asks to retire (:class:`RetireWorkerError`) ends with its pool: new
        jobs go to a fresh pool, the old one's other jobs run to their end."""
        if isinstance(future.exception(), RetireWorkerError):
            with self._pool_lock:
                if self._pool is pool:
                    self._pool = self._new_pool()
            pool.shutdown(wait=False)

    def cancel(self, job_id: str) -> None:
        self._flag(job_id).touch()

    def forget(self, job_id: str) -> None:
        self._flag(job_id).unlink(missing_ok=True)

    def close(self) -> None:
        """Stop the pool now: workers still running a job (one building its solver does not
        look at its stop flag) are killed; their run files are settled at the next start."""
        with self._pool_lock:
            pool = self._pool
        processes = list((pool._processes or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(timeout=0.5)
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)


# -- Dask distributed --------------------------------------------------------------


def _run_owner(job_id: str) -> str:
    """Name of the ``distributed.Variable`` holding the token of the run allowed to go on."""
    return f"granflow-run-{job_id}"


def _execute_dask(spec: dict[str, Any], run_path: str, job_id: str, token: str) -> dict[str, Any]:
    """One run of a job on a Dask worker: it goes on while the job's owner variable holds
    ``token``; a re-run of the job (a new token) first waits for this one to end."""
    from distributed import Lock, Variable, get_client

    # the variable is bound to the worker's client explicitly: it is read from the job's thread
    client = get_client()
    owner = Variable(_run_owner(job_id), client=client)

    def superseded() -> bool:
        return owner.get(timeout=_DASK_TIMEOUT) != token

    with Lock(f"granflow-job-{job_id}"):
        return execute_job(spec, run_path, superseded)


_DASK_TIMEOUT = 30.0
"""Seconds a stop check or a cancel may wait for the Dask scheduler."""


class DaskBackend(Backend):
    """Jobs as tasks on a Dask distributed cluster.

    The workers write run files straight into the server's data directory, so it must
    be mounted at the same path on every worker. Each run of a job gets a fresh token,
    kept in the ``distributed.Variable`` ``granflow-run-<job id>``: a run stops between
    two solver time steps once the variable holds anything else (a cancel clears it, a
    re-run replaces it), and holds the ``distributed.Lock`` ``granflow-job-<job id>``
    while it runs, so a job re-queued after a server crash never runs twice at once,
    even while the task of the dead server is still stopping.
    """

    def __init__(self, address: str, slots: int | None = None):
        from distributed import Client

        self._client = Client(address, set_as_default=False)
        threads = sum(w.get("nthreads", 1) for w in self._client.scheduler_info()["workers"].values())
        self.slots = slots or max(1, threads)

    def _owner(self, job_id: str):
        from distributed import Variable

        return Variable(_run_owner(job_id), client=self._client)

    def submit(self, job_id: str, spec: JobSpec, run_path: Path) -> cf.Future:
        token = uuid.uuid4().hex
        self._owner(job_id).set(token, timeout=_DASK_TIMEOUT)
        dask_future = self._client.submit(
            _execute_dask,
            spec.model_dump(mode="json"),
            str(run_path),
            job_id,
            token,
            key=f"granflow-job-{job_id}-{token}",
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
        self._owner(job_id).set("", timeout=_DASK_TIMEOUT)

    def forget(self, job_id: str) -> None:
        # the run that ended held the job's lock, so no earlier run is left to look at it
        self._owner(job_id).delete()

    def close(self) -> None:
        self._client.close()


def make_backend(settings) -> Backend:
    """The Dask backend when a scheduler address is configured, else local processes."""
    if settings.dask_scheduler:
        return DaskBackend(settings.dask_scheduler, settings.dask_slots)
    return LocalBackend(settings.workers, settings.data_dir / "stop-flags", settings.numba_threads)
