"""granflow/Chute-v0: Gymnasium conformance, determinism, vectorisation and inlet physics."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_cases import SOLVER_CONFIGS, SOLVER_KINDS, TINY_CHUTE
from gymnasium.utils.env_checker import check_env

import granflow_env
from granflow_env.chute import episode_steps
from granflow_env.overrides import SceneOverrideError
from solvers import CoulombFriction, Inlet, MuIbFriction, Scene, SolverDivergedError


@pytest.mark.parametrize("kind", SOLVER_KINDS)
def test_check_env_passes_with_the_defaults(kind):
    """paper-2022 with each solver's default config, nothing else given."""
    env = gym.make(granflow_env.CHUTE_ID, **({} if kind == "continuum" else {"solver": kind}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    gym_warnings = [str(w.message) for w in caught if "gymnasium" in w.filename]
    assert gym_warnings == []
    env.close()


@pytest.mark.parametrize("kind", SOLVER_KINDS)
def test_same_seed_same_actions_give_identical_rollouts(kind, env_kwargs):
    """50 steps of 4 ms (the whole 0.2 s episode) twice with the same seed and actions."""
    actions = np.random.default_rng(7).integers(0, 2, size=50)
    actions[:10] = 1  # material enters before the policy starts switching

    def rollout(seed, steps=50):
        env = gym.make(granflow_env.CHUTE_ID, **env_kwargs(kind, control_dt=0.004))
        obs, _ = env.reset(seed=seed)
        frames, rewards = [obs], []
        for a in actions[:steps]:
            obs, reward, terminated, truncated, _ = env.step(int(a))
            assert not terminated
            frames.append(obs)
            rewards.append(reward)
        assert truncated == (steps == 50), "50 steps of 4 ms end the 0.2 s episode"
        env.close()
        return frames, rewards

    frames_a, rewards_a = rollout(seed=42)
    frames_b, rewards_b = rollout(seed=42)
    for a, b in zip(frames_a, frames_b, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert rewards_a == rewards_b
    assert frames_a[-1]["h"].max() > 1e-3, "the rollout must carry material to be a real check"
    if kind == "dem":
        other, _ = rollout(seed=43, steps=10)
        assert not np.array_equal(other[-1]["u"], frames_a[10]["u"]), "the seed drives the DEM"


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_20_steps(mode, env_kwargs):
    """Gymnasium's default process context (fork on Linux) for the async workers."""
    envs = gym.make_vec(granflow_env.CHUTE_ID, num_envs=2, vectorization_mode=mode,
                        **env_kwargs("continuum"))
    obs, _ = envs.reset(seed=3)
    for _ in range(20):
        obs, rewards, terminated, truncated, info = envs.step(np.array([1, 0]))
    single = envs.single_observation_space
    assert obs["h"].shape == (2, *single["h"].shape)
    assert all(single.contains({k: v[i] for k, v in obs.items()}) for i in range(2))
    np.testing.assert_allclose(info["t"], [0.2, 0.2], rtol=1e-9)
    assert not terminated.any() and truncated.all(), "20 steps of 10 ms reach t_end = 0.2 s"
    assert obs["h"][0].sum() > 0.0 and obs["h"][1].sum() == 0.0, "only env 0 had its inlet on"
    assert rewards[0] > 0.0 and rewards[1] == 0.0
    envs.close()


def _mass_history(scene, fill_steps, total_steps):
    """Domain mass (kg) after each step: inlet on for ``fill_steps``, then off."""
    env = gym.make(granflow_env.CHUTE_ID, scene=scene, config=SOLVER_CONFIGS["continuum"],
                   control_dt=0.01)
    env.reset(seed=0)
    masses, speeds = [], []
    for k in range(total_steps):
        obs, _, terminated, _, info = env.step(int(k < fill_steps))
        assert not terminated, info.get("termination")
        masses.append(info["diagnostics"]["mass"])
        speeds.append(float(obs["V_pa"][0]))
    env.close()
    return np.array(masses), np.array(speeds)


def test_inlet_off_drains_a_steep_chute():
    """40 deg > delta = 18 deg: with the inlet off the chute empties, mass falling every step."""
    scene = Scene(chute=TINY_CHUTE, inlet=Inlet(h0=0.006, u0=1.0),
                  friction=CoulombFriction(delta_deg=18.0), t_end=0.4, obs_dx=0.004)
    masses, _ = _mass_history(scene, fill_steps=10, total_steps=40)
    filled = masses[9]
    assert filled > 0.5 * scene.mass_flow_rate() * 0.06, "the fill must leave the chute loaded"
    after = masses[9:]
    assert np.all(np.diff(after) <= 1e-12 * filled), "mass must fall monotonically, inlet off"
    assert after[-1] < 0.01 * filled, f"mass left after 0.3 s of run-out: {after[-1] / filled:.2%}"


def test_inlet_off_leaves_material_at_rest_on_a_flat_chute():
    """5 deg < delta = 18 deg: the deposit stops on the chute and stays there, inlet off.

    A 120 mm chute, so the slow layer (0.3 m/s, decelerating) never reaches the outflow.
    """
    chute = TINY_CHUTE.model_copy(update={"inclination_deg": 5.0, "x_max": 0.27})
    scene = Scene(chute=chute, inlet=Inlet(h0=0.004, u0=0.3),
                  friction=CoulombFriction(delta_deg=18.0), t_end=0.4, obs_dx=0.004)
    masses, speeds = _mass_history(scene, fill_steps=10, total_steps=40)
    filled = masses[9]
    assert filled == pytest.approx(scene.mass_flow_rate() * 0.1, rel=0.02), "0.1 s of inflow"
    np.testing.assert_allclose(masses[9:], filled, rtol=1e-9, err_msg="nothing may leave")
    stopped = np.nonzero(speeds < 1e-6)[0]
    assert stopped.size and stopped[0] < 35, f"the deposit is still moving: {speeds[-5:]} m/s"
    assert np.all(speeds[stopped[0]:] < 1e-6), "once at rest it stays at rest"


def test_episode_truncates_exactly_at_t_end(tiny_scene):
    scene = tiny_scene.model_copy(update={"t_end": 0.05})
    env = gym.make(granflow_env.CHUTE_ID, scene=scene, config=SOLVER_CONFIGS["continuum"],
                   control_dt=0.02)
    env.reset(seed=0)
    outcomes = [env.step(1) for _ in range(episode_steps(0.05, 0.02))]
    assert [o[3] for o in outcomes] == [False, False, True]
    assert outcomes[-1][4]["t"] == pytest.approx(0.05, abs=1e-12)
    env.close()


def test_one_truncation_follows_t_end_and_control_dt(tiny_scene):
    """No registered step limit: control_dt = 5 ms runs the whole scene, not 130 steps of it."""
    assert gym.spec(granflow_env.CHUTE_ID).max_episode_steps is None
    paper = gym.make(granflow_env.CHUTE_ID, control_dt=0.005)
    assert paper.unwrapped.max_steps == 260, "1.3 s in steps of 5 ms"
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(paper))
    paper.close()
    env = gym.make(granflow_env.CHUTE_ID, scene=tiny_scene, config=SOLVER_CONFIGS["continuum"],
                   control_dt=0.003)
    env.reset(seed=0)
    truncations = [env.step(1)[3] for _ in range(episode_steps(0.2, 0.003))]
    assert len(truncations) == 67 and truncations[-1] and not any(truncations[:-1])
    env.reset(seed=0, options={"t_end": 0.1})
    truncations = [env.step(1)[3] for _ in range(34)]
    assert truncations[-1] and not any(truncations[:-1]), "t_end from options"
    env.close()


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_solver_divergence_terminates_with_the_reason(env_kwargs, monkeypatch):
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum"))
    env.reset(seed=0)
    env.step(1)
    solver = env.unwrapped.solver

    def diverge(duration, inlet=None):
        raise SolverDivergedError("negative thickness", t=0.0123, where="cell (i=3, j=4)")

    monkeypatch.setattr(solver, "step", diverge)
    obs, reward, terminated, truncated, info = env.step(1)
    assert terminated and not truncated and reward == 0.0
    assert "negative thickness at t=0.0123 s, cell (i=3, j=4)" in info["termination"]
    assert env.observation_space.contains(obs)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(1)


def test_reset_options_override_scene_fields(env_kwargs):
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum"))
    env.reset(seed=0, options={"inlet": {"h0": 0.004}, "friction": {"law": "mu_ib"}})
    scene = env.unwrapped.scene
    assert scene.inlet.h0 == 0.004 and scene.inlet.u0 == 1.0, "nested fields merge"
    assert isinstance(scene.friction, MuIbFriction), "a new law replaces the old one"
    env.reset(seed=0)
    assert env.unwrapped.scene.inlet.h0 == 0.006, "overrides last one episode"
    with pytest.raises(SceneOverrideError, match=r"inlet\.h0"):
        env.reset(options={"inlet": {"h0": -0.01}})
    with pytest.raises(SceneOverrideError, match="nonsense"):
        env.reset(options={"nonsense": 1})
    with pytest.raises(SceneOverrideError, match="inlet_schedule"):
        env.reset(options={"inlet_schedule": [{"t": 0.1, "on": False}]})
    with pytest.raises(SceneOverrideError, match="observation grid"):
        env.reset(options={"obs_dx": 0.002})
    env.close()


def test_scene_schedule_is_replaced_by_the_agent(env_kwargs, tiny_scene):
    """A scene that switches its inlet off at t = 0 still fills when the agent says on."""
    scene = Scene.model_validate({**tiny_scene.model_dump(),
                                  "inlet_schedule": [{"t": 0.0, "on": False}]})
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", scene=scene))
    env.reset(seed=0)
    *_, info = env.step(1)
    assert info["inlet"] and info["diagnostics"]["mass"] > 0.0
    env.close()


def test_mass_delivered_reward_closes_the_mass_balance(env_kwargs, tiny_scene):
    """Inlet mass = mass still in the domain + sum of the delivered-mass rewards."""
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum"))
    env.reset(seed=0)
    delivered = 0.0
    for _ in range(20):
        _, reward, _, truncated, info = env.step(1)
        assert reward >= 0.0
        delivered += reward
    assert truncated
    d = info["diagnostics"]
    inflow = tiny_scene.mass_flow_rate() * tiny_scene.t_end
    assert d["mass_in"] == pytest.approx(inflow, rel=0.02), "the inlet delivers h0 W u0 rho_s"
    assert delivered > 0.2 * inflow, "the flow crosses the 60 mm chute in well under 0.2 s"
    assert delivered + d["mass"] == pytest.approx(d["mass_in"], rel=1e-9)
    env.close()


def test_shock_height_penalty_follows_h2(env_kwargs, tiny_scene):
    limit = 1.5 * tiny_scene.inlet.h0
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs(
        "continuum", reward="shock_height_penalty", reward_kwargs={"limit": limit}))
    env.reset(seed=0)
    for _ in range(15):
        _, reward, _, _, info = env.step(1)
    h2 = info["diagnostics"]["h2"]
    assert h2 > limit, "the cylinder raises a shock above 1.5 h0 on this chute"
    assert reward == pytest.approx(-(h2 - limit) / limit)
    env.close()


def test_observations_stay_inside_honest_bounds(env_kwargs):
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", report_timing=True))
    obs, info = env.reset(seed=0)
    assert all(np.all(v == 0) for v in obs.values()), "the chute starts empty"
    for _ in range(20):
        obs, _, _, _, info = env.step(1)
        assert info["clipped_cells"] == 0
        assert env.observation_space.contains(obs)
        assert all(np.isfinite(v).all() for v in obs.values())
    assert obs["u"].max() > 0.5 * env.unwrapped.scene.inlet.u0
    assert {"wall_time", "solver_wall_time"} <= info.keys()
    assert 0.0 < info["solver_wall_time"] <= info["wall_time"]
    env.close()


def test_render_draws_the_thickness_map(env_kwargs):
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", render_mode="rgb_array"))
    env.reset(seed=0)
    empty = env.render()
    for _ in range(10):
        env.step(1)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert np.abs(frame.astype(int) - empty.astype(int)).sum() > 0, "material changes the image"
    assert env.metadata["render_fps"] == pytest.approx(100.0)
    env.close()


def test_bad_keywords_fail_clearly(tiny_scene):
    with pytest.raises(ValueError, match="solver must be one of"):
        granflow_env.chute.ChuteEnv(scene=tiny_scene, solver="lbm")
    with pytest.raises(ValueError, match="control_dt"):
        granflow_env.chute.ChuteEnv(scene=tiny_scene, control_dt=-1.0)
    with pytest.raises(ValueError, match="reward must be one of"):
        granflow_env.chute.ChuteEnv(scene=tiny_scene, reward="most_fun")
    with pytest.raises(ValueError, match="obs_shape"):
        granflow_env.chute.ChuteEnv(scene=tiny_scene, obs_shape=(4, 5))
    env = granflow_env.chute.ChuteEnv(scene=tiny_scene, config=SOLVER_CONFIGS["continuum"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 0"):
        env.step(2)
    assert math.isclose(env.control_dt, 0.01)


def test_a_user_callable_is_the_reward(env_kwargs):
    """Any fn(outcome, **reward_kwargs) -> float: here the inflow (kg) of the step."""

    def inflow(outcome, scale):
        d, before = outcome.diagnostics, outcome.previous_diagnostics
        return scale * (d["mass_in"] - before["mass_in"])

    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs(
        "continuum", reward=inflow, reward_kwargs={"scale": 1000.0}))
    env.reset(seed=0)
    _, on, *_ = env.step(1)
    _, off, *_ = env.step(0)
    m_dot = env.unwrapped.scene.mass_flow_rate()
    assert on == pytest.approx(1000.0 * m_dot * 0.01, rel=0.05) and off == 0.0
    env.close()


def test_coarse_observations_keep_the_volume(env_kwargs, tiny_scene):
    """obs_shape=(5, 5) averages 2 x 3 blocks of the 10 x 15 grid; volume is unchanged."""
    env = gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", obs_shape=(5, 5)))
    env.reset(seed=0)
    for _ in range(8):
        obs, *_ = env.step(1)
    assert obs["h"].shape == (5, 5) and env.observation_space.contains(obs)
    fine = env.unwrapped.solver.observe().h
    c = tiny_scene.chute
    coarse_volume = float(obs["h"].astype(float).sum()) * c.length * c.width / 25
    fine_volume = float(fine.sum()) * c.length * c.width / fine.size
    assert coarse_volume == pytest.approx(fine_volume, rel=1e-6)
    env.close()


def test_default_observation_bounds_are_the_reachable_scales():
    """paper-2022 reaches h = 86 mm and |u| = 2.30 m/s (continuum): the bounds a user divides by."""
    space = gym.make(granflow_env.CHUTE_ID).observation_space
    assert 0.086 < space["h"].high.max() < 0.2, "was 3.99 m"
    assert 2.30 < space["u"].high.max() < 4.0, "was 7.7 m/s"
    assert space["V_pa"].high[0] == space["u"].high.max()
