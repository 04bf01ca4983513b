"""The continuum kernels' parameters are packed by name into the slots the kernels read."""

from __future__ import annotations

import pytest

from solvers.continuum import params as P


def test_each_name_lands_in_its_named_slot():
    floats = P.pack_floats(**{name: float(k) for k, name in enumerate(P.FLOAT_NAMES)})
    ints = P.pack_ints(**{name: k for k, name in enumerate(P.INT_NAMES)})
    for name, value in zip(P.FLOAT_NAMES, floats, strict=True):
        assert getattr(P, name.upper()) == int(value)
    for name, value in zip(P.INT_NAMES, ints, strict=True):
        assert getattr(P, name.upper()) == value
    assert len(floats) == P.N_FLOATS and len(ints) == P.N_INTS


def test_a_missing_or_unknown_name_is_refused():
    values = {name: 1.0 for name in P.FLOAT_NAMES}
    with pytest.raises(ValueError, match="missing \\['cfl'\\]"):
        P.pack_floats(**{k: v for k, v in values.items() if k != "cfl"})
    with pytest.raises(ValueError, match="unknown \\['courant'\\]"):
        P.pack_floats(**values, courant=0.5)
