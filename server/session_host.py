"""A session's env in its own process: the API process never runs solver code.

numba kernels and native libraries can abort the interpreter (issue 25: an LLVM
error loading a cached parallel DEM kernel took the whole server down). Each
session's env therefore lives in a spawned host process started like a job worker
(:func:`~server.numba_process.init_numba_process`); the server talks to it over a
pipe, one request at a time. A host that dies fails only its own session, with the
reason (exit code or signal).

A host is started before it is given an env (``make`` names the env id and kwargs), so
the server can keep a few started, imported hosts ready for the next session
(``session_warm_hosts``): creating a session then skips the spawn and the imports. Before
a host says it is ready it also makes and closes :data:`WARM_UP_ENV`: numba's first
cached-kernel load in a process sets up its typing and target contexts (10.7 s of a
14.4 s first creation at load average 16), which a creation then skips.
"""

from __future__ import annotations

import contextlib
import multiprocessing.connection
from typing import Any

from solvers.errors import GranflowError

from .workers import _WorkerContext, how_it_died

__all__ = ["WARM_UP_ENV", "EnvHost", "HostDiedError", "SessionStateError"]

WARM_UP_ENV = "granflow/Chute-v1"
"""Made with its defaults (the paper scene, the continuum solver) and closed by every host
before it is ready."""


class HostDiedError(GranflowError, RuntimeError):
    """The session's host process died (the message says how); the session is gone."""


class SessionStateError(GranflowError, RuntimeError):
    """The env refused the call in its current state (e.g. a step after the episode ended)."""


_KINDS = {"value": ValueError, "type": TypeError, "state": SessionStateError}


def _host_main(conn: multiprocessing.connection.Connection, numba_threads: int) -> None:
    """The host process: start numba, import the envs and make :data:`WARM_UP_ENV`, say
    ``ready``, then answer ``(method, args)`` requests (``make`` first) until ``close``."""
    from .numba_process import init_numba_process

    init_numba_process(numba_threads)
    import gymnasium

    try:
        import granflow_env  # noqa: F401 - registers the envs and imports the solvers before any request
    except ImportError:  # without the envs, make names the missing id
        pass
    else:
        with contextlib.suppress(Exception):  # a broken env is reported by the make that needs it
            gymnasium.make(WARM_UP_ENV).close()
    from granflow_wire.encoding import encode_value
    from granflow_wire.spaces import action_from_json, space_to_json

    def make(env_id: str, kwargs: dict[str, Any]) -> dict[str, Any]:
        env = state["env"] = gymnasium.make(env_id, **kwargs)
        inner = env.unwrapped
        return {
            "observation_space": space_to_json(env.observation_space),
            "action_space": space_to_json(env.action_space),
            "metadata": encode_value(dict(env.metadata)),
            "solver_kind": inner.solver_kind,
            "base_scene": inner.base_scene,
            "config": inner.config,
        }

    def reset(seed, options) -> dict[str, Any]:
        obs, info = state["env"].reset(seed=seed, options=options)
        return {"observation": encode_value(obs), "info": encode_value(info)}

    def step(action_json) -> dict[str, Any]:
        env = state["env"]
        obs, reward, terminated, truncated, info = env.step(action_from_json(env.action_space, action_json))
        return {
            "observation": encode_value(obs),
            "reward": encode_value(float(reward)),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
            "info": encode_value(info),
        }

    state: dict[str, Any] = {}
    methods = {"make": make, "reset": reset, "step": step}
    conn.send(("ready", None))
    while True:
        try:
            method, args = conn.recv()
        except EOFError:
            return
        if method == "close":
            if "env" in state:
                state["env"].close()
            conn.send(("ok", None))
            return
        try:
            conn.send(("ok", methods[method](*args)))
        except (ValueError, KeyError) as exc:
            conn.send(("value", f"{type(exc).__name__}: {exc}" if isinstance(exc, KeyError) else str(exc)))
        except TypeError as exc:
            conn.send(("type", str(exc)))
        except RuntimeError as exc:
            conn.send(("state", str(exc)))
        except Exception as exc:  # noqa: BLE001 - the server reports it as the session's failure
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class EnvHost:
    """The parent's end of a host process; ``call`` is not thread-safe (the session locks it)."""

    def __init__(self, numba_threads: int):
        ctx = _WorkerContext()
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_host_main, args=(child, numba_threads),
                                   name="granflow-session-host", daemon=True)
        self.process.start()
        child.close()
        self._ready = False

    def ready(self, timeout: float | None = 0.0) -> bool:
        """Whether the host has started (numba up, the envs imported, :data:`WARM_UP_ENV` made),
        waiting up to ``timeout`` s for it (None: until it has, or has died)."""
        if not self._ready:
            try:
                self._ready = self._conn.poll(timeout) and self._conn.recv() == ("ready", None)
            except (EOFError, OSError):
                pass
        return self._ready

    def call(self, method: str, *args: Any) -> Any:
        """The answer of ``method(*args)`` in the host; ValueError/TypeError/SessionStateError
        as the env raised them, HostDiedError if the host died, RuntimeError for anything else;
        waits for the host to be ready first."""
        try:
            self.ready(timeout=None)
            self._conn.send((method, args))
            kind, value = self._conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            self.process.join(timeout=5.0)
            raise HostDiedError(f"the session's worker process died ({how_it_died(self.process.exitcode)}) "
                                "while running its env; the session is closed, create a new one") from None
        if kind == "ok":
            return value
        raise _KINDS.get(kind, RuntimeError)(value)

    def close(self, timeout: float = 2.0) -> None:
        """Ask the host to close its env and exit; killed if it has not within ``timeout`` s."""
        if self.process.is_alive():
            try:
                self._conn.send(("close", ()))
                if self._conn.poll(timeout):
                    self._conn.recv()
            except (EOFError, OSError):
                pass
        self.process.join(timeout=timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=timeout)
        self._conn.close()

    def kill(self) -> None:
        """End the host at once (server shutdown)."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(timeout=2.0)
        self._conn.close()
