"""The benchmark tasks' stored reference scores still reproduce (at the cheap setting)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym

import granflow_env

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import rl_tasks  # noqa: E402


def test_stored_cheap_scores_reproduce():
    """benchmarks/data/rl_tasks.json's cheap entry (2 scenes, 2 placements) recomputed: every
    score as stored, to rl_tasks.TOLERANCE (the runs are deterministic)."""
    stored = json.loads(rl_tasks.DATA.read_text())
    assert len(stored["commit"]) >= 40
    assert rl_tasks.check(stored["cheap"]) == []


def test_a_moved_score_is_named():
    stored = {"inlet": {"random": 20.0, "best_open_loop_schedule": "on"}}
    new = {"inlet": {"random": 20.0 * (1 + 1e-6), "best_open_loop_schedule": "on"}}
    assert rl_tasks.mismatches(stored, new) == ["inlet.random: stored 20.0, now 20.00002"]
    assert rl_tasks.mismatches(stored, stored) == []


def test_task_ids_are_their_v1_envs_with_fixed_settings():
    inlet = gym.make(granflow_env.INLET_TASK_ID)
    assert inlet.spec.max_episode_steps == 30
    assert inlet.unwrapped.randomize is not None
    placement = gym.make(granflow_env.PLACEMENT_TASK_ID)
    assert placement.spec.max_episode_steps == 1
    assert placement.unwrapped.lattice and placement.unwrapped.normalized_actions
