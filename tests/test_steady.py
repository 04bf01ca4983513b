"""solvers.steady.run_to_steady: the steady-state loop beside run_to_file."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from solvers import InletSwitch, make_solver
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
