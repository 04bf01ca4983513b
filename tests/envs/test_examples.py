"""The env examples run end to end (on coarse grids and short runs, to stay cheap)."""

from __future__ import annotations

import json
import runpy
import sys

from env_cases import ROOT


def run_example(name: str, *args: str, monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", [name, *args])
    runpy.run_path(str(ROOT / "examples" / name), run_name="__main__")


def test_chute_policy_prints_the_v_pa_history(monkeypatch, capsys):
    run_example("chute_policy.py", "--dx", "0.01", "--t-end", "0.1", "--t-off", "0.05",
                monkeypatch=monkeypatch)
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[2:]]
    assert [r[1] for r in rows] == ["on", "off"], "rows every 5 steps: inlet on, then off"
    assert all(float(r[2]) > 0.0 for r in rows), "V_pa of a moving flow"


def test_obstacle_search_reports_the_best_placements(monkeypatch, capsys, tmp_path):
    out = tmp_path / "landscape.png"
    run_example("obstacle_search.py", "--dx", "0.01", "--t-end", "0.1", "--candidates", "2",
                "--out", str(out), monkeypatch=monkeypatch)
    text = capsys.readouterr().out
    for objective in ("protect_zone", "least_peak_thickness", "largest_vacuum_area"):
        assert f"  {objective}" in text
    assert out.stat().st_size > 10_000


def test_train_ppo_scores_policies_on_held_out_scenes(monkeypatch, capsys, tmp_path):
    out = tmp_path / "ppo.json"
    run_example("train_ppo.py", "--timesteps", "2048", "--eval-at", "1024", "--seeds", "0",
                "--eval-episodes", "2", "--skip-search", "--schedule", "10" * 15,
                "--out", str(out), monkeypatch=monkeypatch)
    text = capsys.readouterr().out
    assert "always on:" in text and "PPO seed 0:" in text and "env steps/s" in text
    assert "vs best open-loop" in text
    results = json.loads(out.read_text())
    on, off = results["always on"], results["always off"]
    assert off == [0.0, 0.0], "nothing delivered, no shock"
    assert on[0] != on[1], "the two held-out scenes differ (randomised inlet)"
    assert len(results["best open-loop"]) == 2 and results["best open-loop"] != on
    assert [row["steps"] for row in results["ppo seed 0"]] == [1024, 2048]
    assert all(len(row["returns"]) == 2 for row in results["ppo seed 0"])


def test_train_ppo_task_has_no_best_schedule_for_every_scene():
    """The randomised task is built so that closed loop matters: always on is the better
    schedule for a thin inflow, 1-on/1-off pulsing by far for a thick one."""
    example = runpy.run_path(str(ROOT / "examples" / "train_ppo.py"), run_name="train_ppo")
    env = example["make_env"]()
    family = example["periodic_family"](1)
    pulsed = family["1-on/1-off"]

    def grams(h0, schedule):
        env.reset(seed=0, options={"inlet": {"h0": h0, "u0": 1.0}})
        return sum(env.step(a)[1] for a in schedule)

    thin_on, thin_pulsed = grams(0.004, family["on"]), grams(0.004, pulsed)
    thick_on, thick_pulsed = grams(0.010, family["on"]), grams(0.010, pulsed)
    env.close()
    assert thin_on > 1.5 * thin_pulsed > 0.0, (thin_on, thin_pulsed)
    assert thick_pulsed > thick_on + 50.0 and thick_pulsed > 0.0, (thick_on, thick_pulsed)


def test_train_ppo_native_training_envs_equal_dummy_vec_env():
    """--native trains on SB3VecEnv(native vector env): step for step the observations,
    rewards, dones and terminal observations of make_vec_env(make_env) with the same seeds,
    over 35 steps (an episode end and its reset included)."""
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env

    example = runpy.run_path(str(ROOT / "examples" / "train_ppo.py"), run_name="train_ppo")
    native = example["make_native_vec"](2)
    native.seed(3)
    dummy = make_vec_env(example["make_env"], n_envs=2, seed=3)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(35):
        actions = rng.integers(0, 2, size=2)
        native.step_async(actions)
        dummy.step_async(actions)
        (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = native.step_wait(), dummy.step_wait()
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        for a, b, done in zip(info_a, info_b, done_a, strict=True):
            if done:
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
        ended += int(done_a.sum())
    assert ended == 2
    native.close()
    dummy.close()
