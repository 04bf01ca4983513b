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
