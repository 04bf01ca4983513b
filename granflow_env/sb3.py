"""stable-baselines3's ``VecEnv`` over a Gymnasium vector env (e.g. granflow's native one).

SB3 has its own vector API: ``reset()`` returns the observation only, ``step`` returns
``dones`` and a list of per-env info dicts, and a sub-env whose episode ends is reset
within that step, its last observation in ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` saying whether it was truncated. :class:`SB3VecEnv` gives
that API to a Gymnasium 1.x ``VectorEnv`` made with ``autoreset_mode="same_step"``, as
``DummyVecEnv`` does for a list of envs (the same observations, rewards, dones and infos
for the same seeds and actions: ``tests/envs/test_native_vector.py``)::

    envs = gym.make_vec("granflow/Chute-v1", num_envs=8, vectorization_mode="vector_entry_point",
                        autoreset_mode="same_step", **kwargs)
    model = PPO("MultiInputPolicy", SB3VecEnv(envs))

Needs ``stable-baselines3`` (the ``dev`` extra).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

__all__ = ["SB3VecEnv", "unbatch_infos"]


def unbatch_infos(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Per-env info dicts from a Gymnasium vector info (arrays with ``_key`` masks)."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, dtype=bool))
        per = unbatch_infos(value, n) if isinstance(value, dict) else None
        for i in np.flatnonzero(mask):
            out[i][key] = per[i] if per is not None else value[i]
    return out


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` view of a same-step-autoreset Gymnasium ``VectorEnv`` (module docstring)."""

    def __init__(self, venv: VectorEnv):
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnv needs a vector env with autoreset_mode='same_step' (SB3 "
                             f"resets within the ending step); got {venv.metadata.get('autoreset_mode')!r}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self):
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = unbatch_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        per = unbatch_infos(infos, self.num_envs)
        out = []
        for i, info in enumerate(per):
            if dones[i]:
                self.reset_infos[i] = {k: v for k, v in info.items()
                                       if k not in ("final_obs", "final_info")}
                info = dict(info["final_info"])
                info["terminal_observation"] = per[i]["final_obs"]
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def _sub_envs(self, indices) -> list:
        envs = getattr(self.venv.unwrapped, "envs", None)
        if envs is None:
            raise AttributeError(f"{type(self.venv).__name__} does not expose its sub-envs")
        return [envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._sub_envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for env in self._sub_envs(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs)
                for env in self._sub_envs(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
