"""Warm session hosts: ``session_warm_hosts`` started host processes wait for the next session
creations; each one taken is replaced, a dead one is never handed out, and shutdown ends
them all. A host is ready once numba's per-process start-up is done, so a creation only
builds its env."""

from __future__ import annotations

import psutil
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, wait_until

from server.schemas import resolve_env_kwargs

pytest.importorskip("granflow_env")


def _kwargs() -> dict:
    kwargs, _ = resolve_env_kwargs("granflow/Chute-v0", {"scene": TINY_SCENE, "config": TINY_CONFIG})
    return kwargs


def test_a_session_takes_a_waiting_host_which_is_replaced_and_shutdown_ends_them_all():
    from server.sessions import SessionManager

    manager = SessionManager(max_sessions=2, idle_timeout=600.0, warm_hosts=1)
    manager.start_warm_hosts()
    (waiting,) = manager._spare
    session = manager.create("granflow/Chute-v0", _kwargs())
    assert session.host is waiting
    (replacement,) = manager._spare
    assert replacement is not waiting and replacement.process.is_alive()
    assert manager.reset(session, 0, None)["observation"] is not None
    manager.close_all()
    for host in (waiting, replacement):
        assert not host.process.is_alive()
    manager.start_warm_hosts()  # after shutdown no host is started again
    assert manager._spare == []


def test_a_dead_waiting_host_is_not_handed_out():
    from server.sessions import SessionManager

    manager = SessionManager(max_sessions=1, idle_timeout=600.0, warm_hosts=1)
    manager.start_warm_hosts()
    (waiting,) = manager._spare
    waiting.process.kill()
    wait_until(lambda: not waiting.process.is_alive(), 10.0, what="host dead")
    session = manager.create("granflow/Chute-v0", _kwargs())
    assert session.host is not waiting and session.host.process.is_alive()
    manager.close_all()


def test_no_waiting_host_when_disabled():
    from server.sessions import SessionManager

    manager = SessionManager(max_sessions=1, idle_timeout=600.0, warm_hosts=0)
    manager.start_warm_hosts()
    assert manager._spare == []


def _cpu_seconds(pid: int) -> float:
    times = psutil.Process(pid).cpu_times()
    return times.user + times.system


def test_a_ready_host_makes_an_env_without_numbas_first_load():
    """numba's first cached-kernel load in a process sets up its typing and target contexts:
    0.37 s of CPU (8.8 s of wall time at load average 14) where a later make takes 0.05 s.
    A host does it before it says it is ready, so its first make takes under 0.15 s of CPU."""
    from server.session_host import EnvHost

    host = EnvHost(numba_threads=1)
    try:
        assert host.ready(timeout=600.0)
        before = _cpu_seconds(host.process.pid)
        host.call("make", "granflow/Chute-v0", _kwargs())
        assert _cpu_seconds(host.process.pid) - before < 0.15
    finally:
        host.close()


def test_a_ready_waiting_host_is_taken_before_one_still_starting():
    from server.sessions import SessionManager

    manager = SessionManager(max_sessions=1, idle_timeout=600.0, warm_hosts=2)
    manager.start_warm_hosts()
    starting, ready = manager._spare
    psutil.Process(starting.process.pid).suspend()  # held before it can say it is ready
    try:
        assert ready.ready(timeout=600.0) and not starting.ready()
        assert manager.create("granflow/Chute-v0", _kwargs()).host is ready
    finally:
        psutil.Process(starting.process.pid).resume()
        manager.close_all()
