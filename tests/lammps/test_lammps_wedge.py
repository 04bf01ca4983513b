"""A wedge scene in the lammps kind: its translation and the mass ledgers of both kinds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import make_solver
from solvers.dem.walls import PrismWall
from solvers.lammps.config import LammpsConfig
from solvers.lammps.particles import DomainLedger
from solvers.lammps.translate import RoundedPrism, prism_regions
from solvers.scene import Polygon, Scene

HALF_ANGLE = 20.0
WEDGE = Scene.model_validate({
    "name": "tiny-wedge", "chute": {"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.03},
    "obstacles": [Polygon.wedge((0.180, 0.015), half_angle_deg=HALF_ANGLE, length=0.012).model_dump()],
    "t_end": 0.08, "output_interval": 0.01})


def test_the_wedge_scene_translates_to_one_piece_and_three_corner_cylinders():
    dem = make_solver("dem", WEDGE)
    prisms = [w for w in dem.walls() if isinstance(w, PrismWall)]
    assert len(prisms) == 1 and prisms[0].label == "obstacles[0]"
    r = 0.5 * dem.parcel_diameter
    cmds = prism_regions("wall1", prisms[0], r)
    cylinders = [c for c in cmds if " cylinder z " in c]
    planes = [c for c in cmds if " plane " in c]
    assert len(cylinders) == 3 and len(planes) == 6  # 3 faces + 3 corner chords
    assert cmds[-1] == "region wall1 intersect 4 wall1_p0 wall1_r0 wall1_r1 wall1_r2 units box"
    rp = RoundedPrism.of(prisms[0], r)
    apex = int(np.argmin(rp.v[:, 0]))
    # the apex rounding's centre lies on the axis, r / sin(half angle) behind the apex
    centre = rp.centres[apex]
    assert centre[1] == pytest.approx(0.015, abs=1e-12)
    assert centre[0] - 0.180 == pytest.approx(r / math.sin(math.radians(HALF_ANGLE)), rel=1e-9)
    # the rounded outline starts r (1/sin - 1) behind the sharp apex on the axis
    setback = r * (1.0 / math.sin(math.radians(HALF_ANGLE)) - 1.0)
    assert rp.gaps(np.array([[0.180, 0.015]]))[0] == pytest.approx(setback, rel=1e-9)


def test_the_lammps_kind_refuses_the_dem_kinds_jam_release():
    with pytest.raises(ValueError, match="inlet_jam_release"):
        LammpsConfig(inlet_jam_release=True)
    assert LammpsConfig().inlet_jam_release is False


def test_the_domain_ledger_counts_every_entry_and_exit_like_the_dem():
    ledger = DomainLedger()
    ids, mass = np.array([0, 1, 2]), np.array([1.0, 2.0, 4.0])
    for inside in ([True, False, False], [True, True, False], [False, True, True],
                   [True, True, True]):
        ledger.record(ids, mass, np.array(inside))
    # 0 entered twice and left once, 1 and 2 entered once
    assert ledger.flows() == (1.0 + 2.0 + 4.0 + 1.0, 1.0)
    assert (ledger.n_entered, ledger.n_left) == (4, 1)


def test_both_kinds_insert_the_same_parcels_and_close_their_ledgers_past_a_wedge():
    """With the dem kind's inlet_jam_release off (the lammps kind's inlet) both kinds place
    the same rows at the same steps: the mass in agrees frame by frame while the stream
    reaches the wedge and turns, and each ledger closes to rounding."""
    dem = make_solver("dem", WEDGE, {"inlet_jam_release": False})
    lam = make_solver("lammps", WEDGE)
    try:
        dem.reset(seed=1)
        lam.reset(seed=1)
        for _ in range(6):
            dem.step(0.01)
            lam.step(0.01)
            d_d, d_l = dem.diagnostics(), lam.diagnostics()
            assert d_l["n_inserted"] == d_d["n_inserted"]
            assert d_l["n_entered"] == d_d["n_entered"]
            # LAMMPS's masses come back at the dump's 10 significant digits
            assert d_l["mass_in"] == pytest.approx(d_d["mass_in"], rel=1e-9)
            for d in (d_d, d_l):
                assert abs(d["mass_balance"]) < 1e-12 * max(d["mass_in"], 1e-9)
        assert d_l["mass_out"] > 0.0 and d_l["n_inserted"] > 800
        assert "rounded" in lam.describe()["prism_corners"]
        bare = make_solver("lammps", WEDGE.model_copy(update={"obstacles": []}))
        assert "prism_corners" not in bare.describe()
        bare.close()
    finally:
        lam.close()
