"""RemoteEnv: a Gymnasium env whose simulation runs in a granflow server session.

The same agent code runs locally or remotely::

    env = gymnasium.make("granflow/Chute-v0", scene="paper-2022")            # local
    env = RemoteEnv("granflow/Chute-v0", scene="paper-2022",
                    client=Client("http://workstation:8000"))                 # remote

Spaces and metadata are those of the server's env, rebuilt exactly; observations
arrive as numpy arrays of the space's dtype. Each step carries a step id, so a step
retried after a timeout is taken once; a step that gets no answer at all leaves the
env refusing to step until it is reset.
"""

from __future__ import annotations

import uuid
from typing import Any

import gymnasium
import numpy as np

from granflow_wire.encoding import decode_value
from granflow_wire.spaces import space_from_json

from .client import Client
from .errors import ConflictError, EpisodeEndedError, GranflowConnectionError, SessionStateUnknownError

__all__ = ["RemoteEnv"]


class RemoteEnv(gymnasium.Env):
    """Proxy of ``gymnasium.make(env_id, **kwargs)`` living in a server session.

    ``client`` defaults to ``Client()`` (``$GRANFLOW_URL``). A step that times out or
    loses its connection is sent again with the same step id up to ``step_retries``
    times (the server answers a repeated id with the step's answer, never stepping
    twice); after that the env raises SessionStateUnknownError until :meth:`reset`.
    The session is closed by :meth:`close`; the server also closes it after its idle
    timeout.
    """

    def __init__(self, env_id: str, *, client: Client | None = None, step_retries: int = 2, **kwargs: Any):
        self._own_client = client is None
        self.client = client or Client()
        info = self.client.create_session(env_id, **kwargs)
        self.session_id = info.id
        self.env_id = env_id
        self.observation_space = space_from_json(info.observation_space)
        self.action_space = space_from_json(info.action_space)
        self.metadata = {**info.metadata, "render_modes": []}
        self.render_mode = None
        self.step_retries = step_retries
        self._unknown_state: str | None = None
        self._closed = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        data = self.client.reset_session(self.session_id, seed=seed, options=options)
        self._unknown_state = None
        return self._observation(data["observation"]), decode_value(data["info"])

    def step(self, action):
        if self._unknown_state is not None:
            raise SessionStateUnknownError(self._unknown_state)
        step_id = uuid.uuid4().hex
        for _ in range(self.step_retries + 1):
            try:
                data = self.client.step_session(self.session_id, np.asarray(action), step_id=step_id)
                break
            except GranflowConnectionError as exc:
                failure = exc
            except ConflictError as exc:
                raise EpisodeEndedError(str(exc), request=exc.request, response=exc.response,
                                        detail=exc.detail) from None
        else:
            self._unknown_state = (
                f"step {step_id} of session {self.session_id} got no answer in {self.step_retries + 1} attempts "
                f"({failure}); the server may have taken it, so reset() the env before stepping again"
            )
            raise SessionStateUnknownError(self._unknown_state, request=failure.request) from failure
        reward = data["reward"]
        return (
            self._observation(data["observation"]),
            float("nan") if reward is None else reward,
            data["terminated"],
            data["truncated"],
            decode_value(data["info"]),
        )

    def _observation(self, value: Any):
        obs = decode_value(value)
        return _as_space(self.observation_space, obs)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.client.close_session(self.session_id)
            if self._own_client:
                self.client.close()
        super().close()


def _as_space(space: gymnasium.Space, value: Any):
    """Decoded JSON with the containers and dtypes of ``space`` (lists back to arrays, tuples)."""
    if isinstance(space, gymnasium.spaces.Dict):
        return {k: _as_space(s, value[k]) for k, s in space.spaces.items()}
    if isinstance(space, gymnasium.spaces.Tuple):
        return tuple(_as_space(s, v) for s, v in zip(space.spaces, value, strict=True))
    if isinstance(space, gymnasium.spaces.Discrete):
        return np.int64(value)
    return np.asarray(value, dtype=space.dtype)
