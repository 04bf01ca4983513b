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


def _renamed(path, tmp_path, name):
    """A copy of the run file whose scene is called ``name``."""
    import shutil

    import h5py

    from solvers import Scene

    copy = tmp_path / "renamed.h5"
    shutil.copy(path, copy)
    with h5py.File(copy, "r+") as f:
        scene = Scene.model_validate_json(f.attrs["scene"])
        f.attrs["scene"] = scene.model_copy(update={"name": name}).model_dump_json()
    return copy


@pytest.mark.parametrize("name", [r"bad $\frac{$ name", "cost $5 and $6"])
def test_scene_names_are_drawn_literally(continuum_path, tmp_path, name):
    """A scene name with ``$`` is text, not mathtext: ``bad $\\frac{$ name`` used to crash
    the animation (ValueError), ``cost $5 and $6`` was drawn as an italic 5and6."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from solvers.plotting import plot_run

    path = _renamed(continuum_path, tmp_path, name)
    run = read_run(path)
    frames = _Frames(run, dpi=50, particles=False)
    frames.draw(0)
    title = frames.ax_map.title
    assert title.get_text().startswith(name.replace("$", r"\$"))
    # drawn exactly as the same text with mathtext off
    fig = Figure(dpi=50)
    canvas = FigureCanvasAgg(fig)
    plain = fig.subplots().set_title(name + title.get_text()[len(name.replace("$", r"\$")):], parse_math=False)
    canvas.draw()
    assert title.get_window_extent().width == pytest.approx(plain.get_window_extent().width, abs=0.5)
    assert animate_run(path, tmp_path / "named.gif", dpi=20, progress=False).is_file()
    assert plot_run(path, tmp_path / "named.png").is_file()


def test_dem_side_view_draws_the_surface_height_and_every_particle(dem_path, monkeypatch):
    """The DEM's free surface is its surface_height (h, the mass-equivalent thickness, is
    dotted); the side view's top holds every particle in the band and the surface."""
    import solvers.animation as animation

    run = read_run(dem_path)
    monkeypatch.setattr(animation, "MAP_PARTICLES", 50)
    frames = _Frames(run, dpi=50, particles=True)
    assert frames.surface.get_label() == "free surface (surface_height)"
    top = frames.ax_side.get_ylim()[1]
    for k in range(len(run)):
        frames.draw(k)
        obs = run.frame(k)
        np.testing.assert_allclose(frames.surface.get_ydata(),
                                   1e3 * np.where(run.solid[frames.j], 0.0, obs.surface_height[frames.j]))
        np.testing.assert_allclose(frames.thickness.get_ydata(),
                                   1e3 * np.where(run.solid[frames.j], 0.0, obs.h[frames.j]))
        snap = run.particle_snapshot(k)
        near = np.abs(snap["positions"][:, 1] - run.y[frames.j]) < frames.band
        assert len(frames.scatter_side.get_offsets()) == near.sum()
        if near.any():
            assert 1e3 * (snap["positions"][near, 2] + snap["radii"][near]).max() <= top
        assert 1e3 * obs.surface_height[frames.j][~run.solid[frames.j]].max() <= top
        # the map shows a thinned, translucent sample of the particles, not all of them
        n = len(snap["positions"])
        assert len(frames.scatter_map.get_offsets()) == (len(snap["positions"][:: max(1, -(-n // 50))]) if n else 0)
        assert len(frames.scatter_map.get_offsets()) <= 50
    assert frames.scatter_map.get_alpha() <= 0.3


def test_default_colour_scale_is_the_bulk_flow_not_the_shock():
    """1000 wet cells at 15 mm and a 5-cell 82 mm shock: the scale ends at 15 mm."""
    from solvers import Observation
    from solvers.plotting import colour_limits

    ny, nx = 10, 101
    h = np.full((ny, nx), 0.015)
    h[0, :5] = 0.082
    h[-1, -6:] = 0.0  # dry cells do not count
    obs = Observation(t=0.0, h=h, u=np.ones_like(h), v=np.zeros_like(h), V_pa=1.0, x=np.arange(nx) * 1e-3,
                      y=np.arange(ny) * 1e-3, solid=np.zeros((ny, nx), bool), inlet=True)
    assert colour_limits([obs], "h") == (0.0, pytest.approx(15.0))
    assert colour_limits([obs], "h", vmax=82.0) == (0.0, 82.0)
    assert colour_limits([obs], "v") == (-1.0, 1.0)  # no cross-slope flow: the empty scale
    assert colour_limits([obs], "speed", vmin=0.5) == (0.5, pytest.approx(1.0))
    with pytest.raises(ValueError, match="vmin must be below vmax"):
        colour_limits([obs], "h", vmin=20.0, vmax=10.0)


def test_cli_animate_field_scale_frames_and_pngs(continuum_path, tmp_path, capsys):
    out, pngs = tmp_path / "speed.mp4", tmp_path / "pngs"
    assert main(["animate", str(continuum_path), "--out", str(out), "--quiet", "--dpi", "40",
                 "--field", "speed", "--vmin", "0", "--vmax", "2", "--cmap", "magma",
                 "--t-range", "0.02", "0.06", "--stride", "2", "--frames-dir", str(pngs)]) == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 3
    assert sorted(p.name for p in pngs.iterdir()) == ["frame_00002.png", "frame_00004.png", "frame_00006.png"]
    from PIL import Image

    with Image.open(pngs / "frame_00004.png") as png:
        assert png.size == (512, 288)
        picture = np.asarray(png.convert("RGB"))
    with imageio.get_reader(out) as reader:  # the PNG is the video's frame (before H.264's losses)
        assert np.abs(reader.get_data(1).astype(float) - picture.astype(float)).mean() < 6.0
    for bad, message in ((["--field", "surface_height"], "surface_height"), (["--cmap", "nope"], "cmap"),
                         (["--t-range", "5", "6"], "t_range"), (["--stride", "0"], "stride"),
                         (["--vmin", "3", "--vmax", "1"], "vmin")):
        capsys.readouterr()
        assert main(["animate", str(continuum_path), "--out", str(tmp_path / "x.mp4"), "--quiet", *bad]) == 2
        assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def wedge_paths(tmp_path_factory):
    return viz_runs.wedge_runs(tmp_path_factory.mktemp("wedge"))


@pytest.mark.parametrize("solver", ["continuum", "dem"])
def test_plot_and_animation_draw_a_wedge_as_its_polygon(wedge_paths, solver):
    """The overhead maps of granflow plot and granflow animate draw the wedge as a polygon
    patch with its vertices (mm); the side views shade its chord on the centre line."""
    from matplotlib.patches import Polygon as PolygonPatch

    from solvers.geometry import span_on_line
    from solvers.plotting import centre_line_index, plot_figure

    run = read_run(wedge_paths[solver == "dem"])
    (wedge,) = run.scene.obstacles
    vertices = 1e3 * np.array(wedge.vertices)
    frames = _Frames(run, dpi=40, particles=solver == "dem")
    frames.draw(len(run) - 1)
    fig = plot_figure(run, particles=solver == "dem")
    ax_map, ax_prof = fig.subfigs[0].axes[0], fig.subfigs[1].axes[0]  # (the map, the side view)
    for ax, side in ((ax_map, ax_prof), (frames.ax_map, frames.ax_side)):
        (drawn,) = [p for p in ax.patches if isinstance(p, PolygonPatch)]
        np.testing.assert_allclose(drawn.get_xy()[:3], vertices)
        lo, hi = span_on_line(wedge, run.y[centre_line_index(run.y, run.scene)])
        assert lo > vertices[0, 0] / 1e3 and hi == pytest.approx(0.195)  # a chord off the apex line
        (span,) = [p for p in side.patches if p.get_label() == "polygon"]
        assert (span.get_bbox().x0, span.get_bbox().x1) == pytest.approx((1e3 * lo, 1e3 * hi))


def test_gif_frames_keep_the_drawn_picture(continuum_path, tmp_path):
    """The GIF's frames are the drawn frames on one 256-colour palette: every pixel within
    48 of 255 of its drawn colour in each channel, 3 on average (the per-frame palettes the
    GIF had before were 13 times larger on the paper run, docs/visualisation.md)."""
    from PIL import Image

    out = animate_run(continuum_path, tmp_path / "run.gif", dpi=60, progress=False)
    run = read_run(continuum_path)
    frames = _Frames(run, dpi=60, particles=False)
    with Image.open(out) as gif:
        assert gif.n_frames == len(run)
        errors = []
        for k in range(len(run)):
            gif.seek(k)
            drawn = frames.draw(k).astype(float)
            errors.append(np.abs(np.asarray(gif.convert("RGB"), float) - drawn).max(axis=2))
    errors = np.array(errors)
    print(f"GIF against the drawn frames: max {errors.max()}, mean {errors.mean():.2f} of 255")
    assert errors.max() <= 48 and errors.mean() <= 3.0
