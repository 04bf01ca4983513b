"""Every continuum test runs for each scheme of :class:`solvers.continuum.ContinuumConfig`."""

from __future__ import annotations

import pytest

from solvers.continuum.config import SCHEME_CFL


@pytest.fixture(params=list(SCHEME_CFL))
def scheme(request) -> str:
    """The continuum scheme under test."""
    return request.param
