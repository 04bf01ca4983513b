"""Animations of run files: one video frame per run frame, pictures that follow the flow,
particles overlaid for DEM runs, clear errors for bad requests."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import viz_runs

from clients.cli import main
from solvers import read_run
from solvers.animation import _Frames, animate_run

imageio = pytest.importorskip("imageio.v2")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")


@pytest.fixture(scope="module")
def continuum_path(tmp_path_factory):
    return viz_runs.continuum_run(tmp_path_factory.mktemp("animate") / "run.h5")


@pytest.fixture(scope="module")
def dem_path(tmp_path_factory):
    return viz_runs.dem_run(tmp_path_factory.mktemp("animate-dem") / "dem.h5")[0]


def test_mp4_has_one_video_frame_per_run_frame(continuum_path, tmp_path):
    out = animate_run(continuum_path, tmp_path / "run.mp4", progress=False)
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == len(read_run(continuum_path)) == 11
    with imageio.get_reader(out) as reader:
        first = reader.get_data(0)
        last = reader.get_data(frames - 1)
    assert first.shape == (720, 1280, 3)
    # the flow fills the empty chute: the picture changes (mean absolute difference, 0-255)
    assert np.abs(first.astype(float) - last.astype(float)).mean() > 2.0


def test_gif_has_one_frame_per_run_frame(continuum_path, tmp_path):
    from PIL import Image

    out = animate_run(continuum_path, tmp_path / "run.gif", dpi=40, progress=False)
    with Image.open(out) as gif:
        assert gif.n_frames == len(read_run(continuum_path))
        assert gif.size == (512, 288)


def test_frames_show_the_run_frame_they_are_drawn_from(continuum_path):
    """The h map's pixels at the inlet track h of that frame: empty at t = 0, covered later."""
    run = read_run(continuum_path)
    frames = _Frames(run, dpi=50, particles=False)
    images = [frames.draw(k) for k in range(len(run))]
    assert frames.time_line.get_xdata()[0] == pytest.approx(run.t[-1])
    changes = [np.abs(a.astype(float) - b.astype(float)).mean() for a, b in zip(images, images[1:], strict=False)]
    assert min(changes) > 0.0, "every frame differs from the one before (time marker, title, field)"
    assert frames.surface.get_ydata().max() == pytest.approx(
        1e3 * np.where(run.solid[frames.j], 0, run.frame(-1).h[frames.j]).max())


def test_dem_particles_are_overlaid(dem_path, tmp_path):
    run = read_run(dem_path)
    out = animate_run(dem_path, tmp_path / "dem.mp4", dpi=40, progress=False)  # particles by default
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == len(run)
    k = len(run) - 2
    n = len(run.particle_snapshot(k)["positions"])
    assert n > 100
    plain = _Frames(run, dpi=50, particles=False).draw(k)
    overlaid = _Frames(run, dpi=50, particles=True)
    image = overlaid.draw(k)
    assert len(overlaid.scatter_map.get_offsets()) == n
    assert 0 < len(overlaid.scatter_side.get_offsets()) < n
    assert np.abs(image.astype(float) - plain.astype(float)).mean() > 0.1


def test_bad_requests_name_what_is_wrong(continuum_path, tmp_path):
    with pytest.raises(ValueError, match=r"\.mp4"):
        animate_run(continuum_path, tmp_path / "run.avi")
    with pytest.raises(ValueError, match="fps"):
        animate_run(continuum_path, tmp_path / "run.mp4", fps=0)
    with pytest.raises(ValueError, match="stores no particles"):
        animate_run(continuum_path, tmp_path / "run.mp4", particles=True)


def test_cli_animate(continuum_path, tmp_path, capsys):
    out = tmp_path / "cli.mp4"
    assert main(["animate", str(continuum_path), "--out", str(out), "--quiet", "--dpi", "40"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == len(read_run(continuum_path))


def test_cli_names_the_viz_extra_when_a_library_is_missing(continuum_path, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    assert main(["animate", str(continuum_path), "--out", str(tmp_path / "x.mp4"), "--quiet"]) == 2
    assert "granflow[viz]" in capsys.readouterr().err
