"""Session hosts outlive the request thread that started them.

A host dies with the server through Linux's parent-death signal, which the kernel sends
when the *thread* that forked the host exits, not the process; the API's request threads
(anyio's worker threads) exit after 10 s idle. Hosts are therefore started from one thread
that lives as long as the session manager."""

from __future__ import annotations

import threading
import time

import pytest
from service_cases import TINY_CONFIG, TINY_SCENE

from server.schemas import resolve_env_kwargs

pytest.importorskip("granflow_env")


@pytest.mark.parametrize("warm_hosts", [0, 1])
def test_a_session_and_its_replacement_host_outlive_the_thread_that_created_them(warm_hosts):
    from server.sessions import SessionManager

    kwargs, _ = resolve_env_kwargs("granflow/Chute-v0", {"scene": TINY_SCENE, "config": TINY_CONFIG})
    manager = SessionManager(max_sessions=2, idle_timeout=600.0, warm_hosts=warm_hosts)
    try:
        made = []
        request = threading.Thread(target=lambda: made.append(manager.create("granflow/Chute-v0", kwargs)))
        request.start()
        request.join()
        (session,) = made
        time.sleep(1.0)  # the parent-death signal of an exited thread arrives at once
        assert session.host.process.is_alive(), session.host.process.exitcode
        assert all(host.process.is_alive() for host in manager._spare)
        assert len(manager._spare) == warm_hosts
        assert manager.reset(session, 0, None)["observation"] is not None
    finally:
        manager.close_all()
