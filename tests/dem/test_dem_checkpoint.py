"""Checkpoint and restart of a DEM run: the continuation is bit-identical to a run that
never stopped (state, contact history, RNG, inlet conveyor and time all restored)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from clients.cli import main
from solvers import InletSwitch, Scene, make_solver, read_run
from solvers.dem import kernels as K
from solvers.dem.checkpoint import load_checkpoint, save_checkpoint
from solvers.scene import Chute, Inlet, MaterialBlock, Obstacle

CONFIG = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}
SCENE = Scene(
    name="dem-test-restart",
    chute=Chute(x_min=0.0, x_max=0.04, y_min=0.0, y_max=0.02, lateral="wall"),
    obstacles=[Obstacle(center=(0.028, 0.01), diameter=0.006)],
    inlet=Inlet(h0=0.003, u0=1.0),
    initial=[MaterialBlock(x_range=(0.01, 0.02), h=0.002, u=0.5)],
    inlet_schedule=[InletSwitch(t=0.025, on=False)],
    t_end=0.04, output_interval=0.01, obs_dx=0.0025,
)


def _snapshot(solver) -> dict[str, np.ndarray]:
    """Particle arrays, the used part of the neighbour list (contact history), counters,
    float state, RNG and time."""
    state = solver.state()["system"]
    out = {f"particles.{k}": v for k, v in state["particles"].items()}
    pairs, listed = state["pairs"], int(state["counters"][K.LISTED])
    used = int(pairs["first"][listed]) if listed >= 0 else 0
    out |= {f"pairs.{k}": pairs[k][:used] for k in ("partner", "touching", "state", "reverse")}
    out |= {name: state[name] for name in ("counters", "floats", "rng")}
    return out | {"t": np.array(solver.t)}


def test_restart_from_a_checkpoint_continues_bit_for_bit(tmp_path):
    straight = make_solver("dem", SCENE, CONFIG)
    straight.reset(seed=7)
    for _ in range(3):
        straight.step(0.01)
    first = make_solver("dem", SCENE, CONFIG)
    first.reset(seed=7)
    first.step(0.01)
    first.step(0.01)
    path = save_checkpoint(first, tmp_path / "run.ckpt.h5")
    restored = load_checkpoint(path)
    assert restored.t == first.t and restored.inlet_on == first.inlet_on
    restored.step(0.01)  # crosses the inlet switch at 0.025 s
    a, b = _snapshot(straight), _snapshot(restored)
    assert a.keys() == b.keys()
    assert straight.system.n > 50 and not restored.inlet_on
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert np.array_equal(straight.observe().h, restored.observe().h)
    assert straight.diagnostics() == pytest.approx(restored.diagnostics(), nan_ok=True, rel=0)


def test_a_checkpoint_refuses_other_files(tmp_path):
    bogus = tmp_path / "bogus.h5"
    with h5py.File(bogus, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ValueError, match="not a granflow DEM checkpoint"):
        load_checkpoint(bogus)


def test_granflow_run_resume_continues_the_run_file_as_if_never_stopped(tmp_path, capsys):
    scene_file = tmp_path / "scene.json"
    scene_file.write_text(SCENE.model_dump_json())
    config = json.dumps(CONFIG)
    whole, part, ckpt = tmp_path / "whole.h5", tmp_path / "part.h5", tmp_path / "ckpt.h5"
    common = [str(scene_file), "--solver", "dem", "--config", config, "--quiet"]
    assert main(["run", *common, "--out", str(whole)]) == 0
    assert main(["run", *common, "--t-end", "0.02", "--out", str(part), "--checkpoint",
                 str(ckpt), "--checkpoint-interval", "0.01"]) == 0
    assert main(["run", "--resume", str(ckpt), "--t-end", "0.04", "--quiet"]) == 0
    assert "resumed at t=0.02 s" in capsys.readouterr().out
    a, b = read_run(whole), read_run(part)
    assert np.array_equal(a.t, b.t) and len(a) == 5
    for k in range(len(a)):
        fa, fb = a.frame(k), b.frame(k)
        assert np.array_equal(fa.h, fb.h) and np.array_equal(fa.surface_height, fb.surface_height)
    for name, series in a.diagnostics.items():
        assert np.array_equal(series, b.diagnostics[name], equal_nan=True), name
    assert main(["run", "--resume", str(ckpt), "--config", config]) == 2


FORMAT_2 = Path(__file__).resolve().parents[1] / "data" / "dem_checkpoint_format2.ckpt"
"""A format-2 checkpoint of SCENE at t = 0.024 s written by the kernel whose neighbour list
stored each pair's force and b's torque in its ``state`` row (10 columns) and b's view as
``reverse``; beside it that kernel's 20-step continuation (positions, velocities, angular
velocities by particle id)."""


def test_a_format_2_checkpoint_of_the_earlier_list_layout_loads_and_continues():
    with h5py.File(FORMAT_2) as f:
        saved = {name: f["system/pairs"][name][()] for name in f["system/pairs"]}
        listed = int(f["system/counters"][()][K.LISTED])
    used = int(saved["first"][listed])
    touching = saved["touching"][:used] != 0
    assert touching.sum() > 20 and (saved["state"][:used, :3][touching] != 0).any()
    solver = load_checkpoint(FORMAT_2)
    system = solver.system
    again = system.state()["pairs"]  # written back in the layout it was read from
    assert again.keys() == saved.keys()
    for name in saved:
        assert np.array_equal(again[name], saved[name]), name
    earlier = np.load(FORMAT_2.with_name("dem_checkpoint_format2_continuation.npz"))
    system.advance(int(earlier["steps"]) * system.dt)
    mine, theirs = np.argsort(system.ids), np.argsort(earlier["pid"])
    # the same contact histories: the kernels' roundings differ, a lost history would move
    # particles by micrometres and spin them by tens of rad/s in these 20 steps
    np.testing.assert_allclose(system.positions[mine], earlier["pos"][theirs], rtol=0, atol=1e-12)
    np.testing.assert_allclose(system.velocities[mine], earlier["vel"][theirs], rtol=0, atol=1e-9)
    np.testing.assert_allclose(system.angular_velocities[mine], earlier["omg"][theirs], rtol=0,
                               atol=1e-6)
