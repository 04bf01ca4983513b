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

``gym.make_vec(..., vectorization_mode="async")`` forks its workers by default. Once a
process has run a solver's parallel numba code, numba's OpenMP threading layer is no
longer fork-safe: then pass ``vector_kwargs={"context": "spawn"}`` (or "forkserver").
"""

from gymnasium.envs.registration import register

from solvers import preset

from .chute import episode_steps

__all__ = ["CHUTE_ID", "PLACEMENT_ID", "episode_steps"]

CHUTE_ID = "granflow/Chute-v0"
PLACEMENT_ID = "granflow/ObstaclePlacement-v0"

register(
    id=CHUTE_ID,
    entry_point="granflow_env.chute:ChuteEnv",
    max_episode_steps=episode_steps(preset("paper-2022").t_end, 0.01),
)
register(id=PLACEMENT_ID, entry_point="granflow_env.placement:ObstaclePlacementEnv")
