"""Gymnasium environments of granflow; importing this package registers them.

* ``granflow/Chute-v0`` (:class:`granflow_env.chute.ChuteEnv`): inlet control, one
  ``Discrete(2)`` action every ``control_dt`` simulated seconds.
* ``granflow/ObstaclePlacement-v0`` (:class:`granflow_env.placement.ObstaclePlacementEnv`):
  obstacle design, one step per episode.

Both take ``solver="continuum" | "dem"``, that solver's ``config`` and ``scene=`` (a
Scene, preset name or scene file)::

    import gymnasium as gym
    import granflow_env  # noqa: F401  (registers the ids)
    env = gym.make("granflow/Chute-v0", scene="paper-2022", config={"dx": 0.004})

``gym.make_vec(ID, n, vectorization_mode="async")`` forks its workers by default; that
works also after the process has stepped an env, because granflow runs numba's
parallel kernels on the fork-safe TBB layer (:mod:`solvers.threading_layer`). Pass
``vector_kwargs={"context": "spawn"}`` (or "forkserver") only where TBB is missing
(no ``tbb`` wheel for the platform) or ``NUMBA_THREADING_LAYER=omp`` is set; spawned
workers need the script's code under ``if __name__ == "__main__":``.

Episodes of Chute-v0 end at the scene's ``t_end`` (``truncated``), whatever the scene
and ``control_dt``: no ``max_episode_steps`` is registered. Full reference:
``docs/envs.md``.
"""

from gymnasium.envs.registration import register

from .chute import episode_steps

__all__ = ["CHUTE_ID", "PLACEMENT_ID", "episode_steps"]

CHUTE_ID = "granflow/Chute-v0"
PLACEMENT_ID = "granflow/ObstaclePlacement-v0"

register(id=CHUTE_ID, entry_point="granflow_env.chute:ChuteEnv")
register(id=PLACEMENT_ID, entry_point="granflow_env.placement:ObstaclePlacementEnv")
