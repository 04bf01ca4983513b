"""The analysis of the vacuum convergence study (benchmarks/vacuum_convergence.py): the
observed order and Richardson limit of three readings on grids refined by a factor 2, on
sequences whose limit and order are known exactly."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import vacuum_convergence as vc  # noqa: E402


@pytest.mark.parametrize("order", [1.0, 2.0, 0.7])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_richardson_recovers_the_limit_and_order_of_a_power_law(order, sign):
    limit, c = 0.045, sign * 0.012
    q = [limit + c * dx**order for dx in (2.0, 1.0, 0.5)]
    r = vc.richardson(*q)
    assert r["order"] == pytest.approx(order, rel=1e-12)
    assert r["limit"] == pytest.approx(limit, rel=1e-12)
    assert r["monotone"] == 1.0


def test_richardson_with_another_refinement_ratio():
    q = [1.0 + 0.3 * dx**2 for dx in (9.0, 3.0, 1.0)]
    r = vc.richardson(*q, ratio=3.0)
    assert r["order"] == pytest.approx(2.0, rel=1e-12)
    assert r["limit"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("readings", [(26.0, 30.0, 28.0), (26.0, 30.0, 35.0), (30.0, 30.0, 30.0)])
def test_richardson_gives_no_limit_without_monotone_convergence(readings):
    r = vc.richardson(*readings)
    assert math.isnan(r["order"]) and math.isnan(r["limit"])
