"""The granflow command line: run, diagnose, plot."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clients.cli import main
from solvers import read_run


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(
        'name = "tiny"\nt_end = 0.06\noutput_interval = 0.02\nobs_dx = 0.004\n'
        '[chute]\nx_min = 0.15\nx_max = 0.23\ny_min = 0.0\ny_max = 0.04\n'
        '[[obstacles]]\ncenter = [0.2, 0.02]\ndiameter = 0.01\n'
    )
    return path


def test_run_diagnose_plot(tmp_path, scene_file, capsys):
    out = tmp_path / "tiny.h5"
    assert main(["run", str(scene_file), "--dx", "0.002", "--out", str(out), "--plot", "--quiet"]) == 0
    assert out.exists() and out.with_suffix(".png").stat().st_size > 10_000
    assert len(read_run(out)) == 4
    capsys.readouterr()
    assert main(["diagnose", str(out), "--json", "--t", "0.04"]) == 0
    diag = json.loads(capsys.readouterr().out)
    assert diag["t"] == pytest.approx(0.04) and diag["mass"] > 0
    png = tmp_path / "snap.png"
    assert main(["plot", str(out), "--out", str(png), "--t", "0.02"]) == 0 and png.exists()


def test_bad_input_is_a_clear_error(tmp_path, scene_file, capsys):
    assert main(["run", "--preset", "nope", "--out", str(tmp_path / "x.h5")]) == 2
    assert "paper-2022" in capsys.readouterr().err
    assert main(["run", str(scene_file), "--fidelity", "full", "--dx", "-1",
                 "--out", str(tmp_path / "y.h5"), "--quiet"]) == 2
    assert "dx" in capsys.readouterr().err


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for command in ("run", "plot", "diagnose"):
        assert command in text


@pytest.mark.parametrize(("inlet", "index"), [([True, True, False, False], 1), ([True, True], 1),
                                              ([False, False, False], 2), ([False, True, True, False], 2)])
def test_plots_default_to_the_last_frame_with_the_inlet_open(inlet, index):
    from solvers.plotting import default_snapshot

    assert default_snapshot(np.array(inlet)) == index


def test_plot_field_choices_are_the_plotting_fields():
    from clients.view_commands import FIELD_CHOICES
    from solvers.plotting import PLOT_FIELDS

    assert set(FIELD_CHOICES) == set(PLOT_FIELDS)


def test_plot_with_a_field_its_scale_and_colour_map(tmp_path, scene_file, capsys):
    out = tmp_path / "tiny.h5"
    assert main(["run", str(scene_file), "--dx", "0.002", "--out", str(out), "--quiet"]) == 0
    default, chosen = tmp_path / "h.png", tmp_path / "v.png"
    assert main(["plot", str(out), "--out", str(default)]) == 0
    assert main(["plot", str(out), "--out", str(chosen), "--field", "v", "--vmin", "-0.5", "--vmax", "0.5",
                 "--cmap", "RdBu_r"]) == 0
    from PIL import Image

    with Image.open(default) as a, Image.open(chosen) as b:
        assert np.abs(np.asarray(a.convert("RGB"), float) - np.asarray(b.convert("RGB"), float)).mean() > 1.0
    capsys.readouterr()
    assert main(["plot", str(out), "--field", "solid_fraction"]) == 2  # a continuum run has none
    assert "solid_fraction" in capsys.readouterr().err


def test_plot_frames_dir_writes_one_png_per_chosen_frame(tmp_path, scene_file, capsys):
    out = tmp_path / "tiny.h5"
    assert main(["run", str(scene_file), "--dx", "0.002", "--out", str(out), "--quiet"]) == 0
    pngs = tmp_path / "pngs"
    assert main(["plot", str(out), "--frames-dir", str(pngs), "--t-range", "0.02", "0.06", "--stride", "2"]) == 0
    assert sorted(p.name for p in pngs.iterdir()) == ["frame_00001.png", "frame_00003.png"]
    assert "wrote 2 PNG files" in capsys.readouterr().out
    assert main(["plot", str(out), "--t-range", "0.0", "0.02"]) == 2
    assert "--frames-dir" in capsys.readouterr().err
