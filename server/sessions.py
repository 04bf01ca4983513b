"""Interactive sessions: Gymnasium envs living in the server, stepped over HTTP.

Only envs registered under the ``granflow/`` namespace can be made (``gymnasium.make``
would otherwise import any module a request names). Each session has its own lock;
sessions unused for ``idle_timeout`` seconds are closed by :meth:`SessionManager.reap`.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium

from granflow_wire.encoding import encode_value
from granflow_wire.spaces import action_from_json, space_to_json

from .schemas import ENV_NAMESPACE, granflow_env_ids
from .store import new_id

__all__ = ["ENV_NAMESPACE", "Session", "SessionLimitError", "SessionManager"]


class SessionLimitError(Exception):
    """Too many open sessions."""


@dataclass
class Session:
    id: str
    env_id: str
    env: gymnasium.Env
    lock: threading.Lock = field(default_factory=threading.Lock)
    last_used: float = field(default_factory=time.monotonic)
    has_reset: bool = False
    last_step: tuple[str, dict[str, Any]] | None = None
    """(step id, answer) of the last step that carried an id: a retry gets the same answer."""


class SessionManager:
    """Open sessions, at most ``max_sessions``, closed after ``idle_timeout`` s without use."""

    def __init__(self, max_sessions: int, idle_timeout: float):
        self.max_sessions = max_sessions
        self.idle_timeout = idle_timeout
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def create(self, env_id: str, kwargs: dict[str, Any]) -> Session:
        """Make the env; ValueError for an unknown env or bad kwargs, SessionLimitError if full.

        ``kwargs`` come resolved and within limits (:func:`server.schemas.resolve_env_kwargs`).
        """
        known = granflow_env_ids()
        if env_id not in known:
            raise ValueError(f"env_id {env_id!r} is not a granflow env; known: {', '.join(known) or 'none'}")
        self.reap()
        with self._lock:
            if len(self._sessions) >= self.max_sessions:
                raise SessionLimitError(f"max_sessions ({self.max_sessions}) sessions are open")
        try:
            env = gymnasium.make(env_id, **kwargs)
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f"cannot make {env_id} with kwargs {sorted(kwargs)}: {exc}") from None
        session = Session(id=new_id(), env_id=env_id, env=env)
        with self._lock:
            if len(self._sessions) >= self.max_sessions:
                env.close()
                raise SessionLimitError(f"max_sessions ({self.max_sessions}) sessions are open")
            self._sessions[session.id] = session
        return session

    def get(self, session_id: str) -> Session | None:
        with self._lock:
            session = self._sessions.get(session_id)
        if session is not None:
            session.last_used = time.monotonic()
        return session

    def describe(self, session: Session) -> dict[str, Any]:
        env = session.env
        return {
            "id": session.id,
            "env_id": session.env_id,
            "observation_space": space_to_json(env.observation_space),
            "action_space": space_to_json(env.action_space),
            "metadata": encode_value(dict(env.metadata)),
            "idle_timeout": self.idle_timeout,
        }

    def reset(self, session: Session, seed: int | None, options: dict | None) -> dict[str, Any]:
        with session.lock:
            obs, info = session.env.reset(seed=seed, options=options)
            session.has_reset = True
            session.last_step = None
            session.last_used = time.monotonic()
        return {"observation": encode_value(obs), "info": encode_value(info)}

    def step(self, session: Session, action_json: Any, step_id: str | None = None) -> dict[str, Any]:
        """One env step; ValueError for a malformed action or a step before reset.

        A step with the ``step_id`` of the last step is not taken again: its answer is
        returned (a client retrying after a timeout, while or after the step ran).
        """
        with session.lock:
            if step_id is not None and session.last_step is not None and session.last_step[0] == step_id:
                session.last_used = time.monotonic()
                return session.last_step[1]
            if not session.has_reset:
                raise ValueError("reset the session before stepping it")
            action = action_from_json(session.env.action_space, action_json)
            obs, reward, terminated, truncated, info = session.env.step(action)
            session.last_used = time.monotonic()
            answer = {
                "observation": encode_value(obs),
                "reward": encode_value(float(reward)),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
                "info": encode_value(info),
            }
            if step_id is not None:
                session.last_step = (step_id, answer)
        return answer

    def close(self, session_id: str) -> bool:
        with self._lock:
            session = self._sessions.pop(session_id, None)
        if session is None:
            return False
        with session.lock:
            session.env.close()
        return True

    def reap(self) -> int:
        """Close sessions idle longer than ``idle_timeout``; returns how many."""
        now = time.monotonic()
        with self._lock:
            stale = [s.id for s in self._sessions.values() if now - s.last_used > self.idle_timeout]
        return sum(self.close(session_id) for session_id in stale)

    def close_all(self) -> None:
        with self._lock:
            ids = list(self._sessions)
        for session_id in ids:
            self.close(session_id)
