"""Benchmark tasks of granflow: registered ids with fixed settings and reference scores.

* ``granflow/RandomInletChute-v1``: Chute-v1 on a 60 x 40 mm chute with a 10 mm cylinder
  (continuum, dx = 2 mm), 0.3 s episodes of 30 decisions, reward
  ``delivery_with_shock_limit`` with a 12 mm limit (kg per step), the inlet drawn anew at
  every reset (h0 uniform in [2, 12] mm, u0 in [0.5, 1.5] m/s): examples/train_ppo.py's task.
* ``granflow/TinyPlacement-v1``: ObstaclePlacement-v1 on the same chute with its inlet shut
  off at 0.12 s (scored before it, steady test every 0.02 s, 0.02 s window), one 10 mm
  cylinder in the default region, protect_zone on the default zone.

Reference scores (random, best open-loop re-searched) and the solver commit they were
computed at: benchmarks/data/rl_tasks.json, regenerated and checked by
benchmarks/rl_tasks.py (docs/rl.md).
"""

from __future__ import annotations

from typing import Any

from solvers import Chute, CoulombFriction, Inlet, Obstacle, Scene
from solvers.scene import InletSwitch

__all__ = ["INLET_STEPS", "INLET_TASK", "INLET_TASK_ID", "PLACEMENT_TASK", "PLACEMENT_TASK_ID",
           "TASK_SCENE"]

TASK_SCENE = Scene(
    name="tiny-chute",
    chute=Chute(x_min=0.15, x_max=0.21, y_min=0.0, y_max=0.04),
    obstacles=[Obstacle(center=(0.18, 0.02), diameter=0.01)],
    inlet=Inlet(h0=0.006, u0=1.0), friction=CoulombFriction(delta_deg=18.0),
    t_end=0.3, output_interval=0.01, obs_dx=0.004,
)
"""The tasks' chute: 60 x 40 mm, 40 degrees, delta = 18 degrees, a 10 mm cylinder."""
INLET_TASK: dict[str, Any] = {
    "scene": TASK_SCENE, "config": {"dx": 0.002}, "control_dt": 0.01,
    "reward": "delivery_with_shock_limit", "reward_kwargs": {"limit": 0.012},
    "randomize": {"h0": (0.002, 0.012), "u0": (0.5, 1.5)},
}
"""Keywords of ``gym.make(granflow_env.CHUTE_V1, ...)`` for the randomised inlet task."""
INLET_STEPS = 30
"""Decisions per inlet-task episode: t_end / control_dt."""
PLACEMENT_TASK: dict[str, Any] = {
    "scene": TASK_SCENE.model_copy(update={"t_end": 0.15,
                                           "inlet_schedule": [InletSwitch(t=0.12, on=False)]}),
    "config": {"dx": 0.002}, "check_interval": 0.02, "steady_window": 0.02,
}
"""Keywords of ``gym.make(granflow_env.PLACEMENT_V1, ...)`` for the placement task."""
INLET_TASK_ID = "granflow/RandomInletChute-v1"
PLACEMENT_TASK_ID = "granflow/TinyPlacement-v1"
