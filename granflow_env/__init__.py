"""Gymnasium environments of granflow; importing this package registers them.

* ``granflow/Chute-v1`` (:class:`granflow_env.chute.ChuteEnv`): inlet control, one
  ``Discrete(2)`` action every ``control_dt`` simulated seconds; ``max_episode_steps``
  in the spec (paper-2022 at 0.01 s: 130) and a native vector env
  (``gym.make_vec(CHUTE_V1, n, vectorization_mode="vector_entry_point")``,
  :class:`granflow_env.vector.ChuteVectorEnv`).
* ``granflow/ObstaclePlacement-v1`` (:class:`granflow_env.placement.ObstaclePlacementEnv`):
  obstacle design, one step per episode, normalised actions, the objective smoothed on
  the compute grid's lattice, scored before the inlet's shut-off, every objective in info;
  a native vector env evaluating N placements together (an ask/tell batch,
  :class:`granflow_env.placement_vector.PlacementVectorEnv`).
* ``granflow/RandomInletChute-v1`` and ``granflow/TinyPlacement-v1``: benchmark tasks
  with reference scores (:mod:`granflow_env.tasks`, benchmarks/rl_tasks.py).
* ``granflow/Chute-v0`` and ``granflow/ObstaclePlacement-v0``: the first versions, as
  they were (:data:`CHUTE_ID` and :data:`PLACEMENT_ID` still name them); their dynamics
  are the solver's current defaults (cut-cell obstacles). Version history: docs/envs.md.

Both take ``solver="continuum" | "dem"``, that solver's ``config`` and ``scene=`` (a
Scene, preset name or scene file)::

    import gymnasium as gym
    import granflow_env  # noqa: F401  (registers the ids)
    env = gym.make("granflow/Chute-v1", scene="paper-2022", config={"dx": 0.004})

``gym.make_vec(ID, n, vectorization_mode="async")`` forks its workers by default; that
works also after the process has stepped an env, because granflow runs numba's
parallel kernels on the fork-safe TBB layer (:mod:`solvers.threading_layer`). Pass
``vector_kwargs={"context": "spawn"}`` (or "forkserver") only where TBB is missing
(no ``tbb`` wheel for the platform) or ``NUMBA_THREADING_LAYER=omp`` is set; spawned
workers need the script's code under ``if __name__ == "__main__":``. Full reference:
``docs/envs.md``.
"""

from gymnasium.envs.registration import register

from .chute import episode_steps
from .tasks import INLET_STEPS, INLET_TASK, INLET_TASK_ID, PLACEMENT_TASK, PLACEMENT_TASK_ID

__all__ = ["CHUTE_ID", "CHUTE_IDS", "CHUTE_V1", "IDS", "INLET_TASK_ID", "PLACEMENT_ID",
           "PLACEMENT_IDS", "PLACEMENT_TASK_ID", "PLACEMENT_V1", "TASK_IDS", "episode_steps"]

CHUTE_ID = "granflow/Chute-v0"
PLACEMENT_ID = "granflow/ObstaclePlacement-v0"
CHUTE_V1 = "granflow/Chute-v1"
PLACEMENT_V1 = "granflow/ObstaclePlacement-v1"
CHUTE_IDS = (CHUTE_ID, CHUTE_V1)
PLACEMENT_IDS = (PLACEMENT_ID, PLACEMENT_V1)
IDS = CHUTE_IDS + PLACEMENT_IDS
"""Every registered env id but the benchmark tasks (TASK_IDS)."""
TASK_IDS = (INLET_TASK_ID, PLACEMENT_TASK_ID)
"""The benchmark tasks (:mod:`granflow_env.tasks`): v1 envs with fixed settings."""

PLACEMENT_V0_KWARGS = {"normalized_actions": False, "failure_scale": None, "lattice": False,
                       "zone_weights": "centres", "stop_at_shutoff": False}
"""ObstaclePlacement-v0's behaviour in the keywords of the current class."""

register(id=CHUTE_ID, entry_point="granflow_env.chute:ChuteEnv")
register(id=PLACEMENT_ID, entry_point="granflow_env.placement:ObstaclePlacementEnv",
         kwargs=PLACEMENT_V0_KWARGS)
register(id=CHUTE_V1, entry_point="granflow_env.chute:ChuteEnv",
         vector_entry_point="granflow_env.vector:ChuteVectorEnv",
         max_episode_steps=episode_steps(1.3, 0.01))
register(id=PLACEMENT_V1, entry_point="granflow_env.placement:ObstaclePlacementEnv",
         vector_entry_point="granflow_env.placement_vector:PlacementVectorEnv",
         max_episode_steps=1)
register(id=INLET_TASK_ID, entry_point="granflow_env.chute:ChuteEnv",
         vector_entry_point="granflow_env.vector:ChuteVectorEnv", kwargs=INLET_TASK,
         max_episode_steps=INLET_STEPS)
register(id=PLACEMENT_TASK_ID, entry_point="granflow_env.placement:ObstaclePlacementEnv",
         vector_entry_point="granflow_env.placement_vector:PlacementVectorEnv",
         kwargs=PLACEMENT_TASK, max_episode_steps=1)
