"""Every scheme, obstacle geometry, grid reduction, lateral rule and friction law reproduces the
recorded final states bit for bit (``tests/data/continuum_states.npz``, written by
:mod:`regression_cases` before the kernels took bundles): a refactoring of the kernels must not
change a single bit; a change of the physics or numerics regenerates the file on purpose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from regression_cases import CASES, run

RECORDED = Path(__file__).parents[1] / "data" / "continuum_states.npz"


@pytest.mark.parametrize("name", list(CASES))
def test_final_state_is_the_recorded_one_bit_for_bit(name):
    with np.load(RECORDED) as recorded:
        expected = recorded[name]
    state = run(name)
    assert state.shape == expected.shape
    differs = state != expected
    assert not differs.any(), (f"{name}: {int(differs.sum())} of {state.size} values differ, "
                               f"largest by {np.abs(state - expected).max():.3e}")
