"""solvers.steady.run_to_steady: the steady-state loop beside run_to_file."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from solvers import InletSwitch, Observation, make_solver
from solvers.steady import run_to_steady

sys.path.insert(0, str(Path(__file__).parent / "envs"))
from env_cases import SOLVER_CONFIGS, tiny_scene  # noqa: E402


def solver_for(**update):
    return make_solver("continuum", tiny_scene().model_copy(update=update),
                       SOLVER_CONFIGS["continuum"])


def test_a_steady_flow_is_detected_and_is_steady():
    solver = solver_for(t_end=1.0)
    obs, steady = run_to_steady(solver, check_interval=0.05, steady_tol=0.01)
    assert steady and 0.1 < obs.t < 0.6, obs.t
    later = solver.step(0.05).h
    assert np.abs(later - obs.h).sum() < 0.01 * obs.h.sum(), "the next interval changes < 1 %"


def test_a_run_too_short_for_steady_ends_at_t_end():
    obs, steady = run_to_steady(solver_for(t_end=0.06), check_interval=0.05, steady_tol=0.01)
    assert not steady and obs.t == pytest.approx(0.06, abs=1e-12)


def test_an_empty_chute_is_never_steady():
    solver = solver_for(t_end=0.2, inlet_schedule=[InletSwitch(t=0.0, on=False)])
    obs, steady = run_to_steady(solver, check_interval=0.05, steady_tol=0.01)
    assert not steady and obs.t == pytest.approx(0.2) and obs.h.sum() == 0.0


@pytest.mark.parametrize("name", ["check_interval", "steady_tol"])
def test_bad_settings_fail_by_name(name):
    settings = {"check_interval": 0.05, "steady_tol": 0.01, name: -1.0}
    with pytest.raises(ValueError, match=name):
        run_to_steady(solver_for(), **settings)


class RelaxingFlow:
    """A stand-in solver whose thickness relaxes as 1 + A exp(-(t - t0) / tau) (tau: a factor
    4 per 0.05 s, as the paper scene's placement runs at dx = 2 mm)."""

    def __init__(self, t0: float, amplitude: float = 1.0, tau: float = 0.05 / np.log(4.0)):
        self.scene = tiny_scene().model_copy(update={"t_end": 2.0})
        self.t, self.t0, self.amplitude, self.tau = 0.0, t0, amplitude, tau

    def observe(self):
        h = np.full((2, 3), 1.0 + self.amplitude * np.exp(-(self.t - self.t0) / self.tau))
        zero = np.zeros_like(h)
        return Observation(t=self.t, h=h, u=zero, v=zero, V_pa=0.0, x=np.arange(3.0),
                           y=np.arange(2.0), solid=np.zeros(h.shape, dtype=bool))

    def step(self, dt):
        self.t += dt
        return self.observe()


def objective_along_a_line(window: float) -> tuple[np.ndarray, list[float]]:
    """h.sum() at the end of run_to_steady for transients shifted by t0 (a design parameter
    moving the detection from one check to the next), and the stop times."""
    values, stops = [], []
    for t0 in np.linspace(0.0, 0.1, 81):
        obs, steady = run_to_steady(RelaxingFlow(t0), check_interval=0.05, steady_tol=0.01,
                                    window=window)
        assert steady
        values.append(obs.h.sum())
        stops.append(round(obs.t, 6))
    return np.array(values), stops


def test_the_windowed_objective_does_not_jump_with_the_stopping_check():
    point, point_stops = objective_along_a_line(window=0.0)
    mean, _ = objective_along_a_line(window=0.1)
    assert len(set(point_stops)) >= 2, "the line crosses a change of the detecting check"
    # read at the detecting check the objective jumps by 3/4 of the remainder e = steady_tol / 3
    # there where the check changes; averaged over the next two checks by (e/4 - e/64) / 2
    jump_point = np.abs(np.diff(point)).max() / point.mean()
    jump_mean = np.abs(np.diff(mean)).max() / mean.mean()
    assert jump_point > 2e-3, jump_point
    assert jump_mean < 0.2 * jump_point, (jump_mean, jump_point)
    # and the windowed value is closer to the steady one (6) everywhere
    assert (np.abs(mean - 6.0) < np.abs(point - 6.0)).all()


def test_the_window_is_the_mean_of_the_samples_after_the_steady_check():
    solver = solver_for(t_end=1.0)
    seen = []
    obs, steady = run_to_steady(solver, check_interval=0.05, steady_tol=0.01, window=0.1,
                                on_sample=seen.append)
    assert steady and len(seen) == 2 and obs.t == pytest.approx(seen[-1].t)
    assert seen[1].t - seen[0].t == pytest.approx(0.05)
    np.testing.assert_allclose(obs.h, 0.5 * (seen[0].h + seen[1].h))
    momentum = 0.5 * (seen[0].h * seen[0].u + seen[1].h * seen[1].u)
    np.testing.assert_allclose(obs.h * obs.u, momentum, atol=1e-15)


def test_a_negative_window_fails_by_name():
    with pytest.raises(ValueError, match="window"):
        run_to_steady(solver_for(), check_interval=0.05, steady_tol=0.01, window=-0.1)
