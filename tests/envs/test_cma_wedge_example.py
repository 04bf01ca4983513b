"""examples/cma_wedge_placement.py runs end to end (a coarse grid, a few evaluations)."""

from __future__ import annotations

import re
import runpy
import sys

import pytest
from env_cases import ROOT

pytest.importorskip("cma")


def test_cma_finds_a_wedge_placement_and_plots_the_landscape(monkeypatch, capsys, tmp_path):
    out = tmp_path / "wedge.png"
    monkeypatch.setattr(sys, "argv", ["cma_wedge_placement.py", "--dx", "0.01", "--budget", "8",
                                      "--popsize", "4", "--grid", "3", "--headings", "3",
                                      "--out", str(out)])
    runpy.run_path(str(ROOT / "examples" / "cma_wedge_placement.py"), run_name="__main__")
    text = capsys.readouterr().out
    found = re.search(r"best placement after (\d+) evaluations .* reward (-?[\d.]+) g .* "
                      r"heading 0\): (-?[\d.]+) g", text)
    assert found, text
    evaluations, best, start = int(found[1]), float(found[2]), float(found[3])
    assert evaluations >= 8 and best >= start, "the best design is at least the start's"
    assert out.stat().st_size > 10_000
