"""Command-line commands that turn run files into what other programs show: animate, export."""

from __future__ import annotations

import argparse
import functools
import sys

__all__ = ["EXPORT_CHOICES", "FIELD_CHOICES", "add_commands", "add_frame_arguments", "add_map_arguments",
           "map_options"]

EXPORT_CHOICES = ("netcdf", "xdmf")
"""The formats of ``solvers.export.EXPORT_FORMATS`` (listed here so the parser does not import solvers)."""
FIELD_CHOICES = ("h", "surface_height", "u", "v", "speed", "solid_fraction")
"""The fields of ``solvers.plotting.PLOT_FIELDS`` (listed here so the parser does not import solvers)."""


def add_map_arguments(p: argparse.ArgumentParser) -> None:
    """The overhead map's options of ``granflow plot`` and ``granflow animate``."""
    p.add_argument("--field", choices=FIELD_CHOICES, default="h",
                   help="field on the map (default h; surface_height and solid_fraction: DEM runs)")
    p.add_argument("--vmin", type=float, help="colour scale minimum, in the field's unit (mm, m/s or 1)")
    p.add_argument("--vmax", type=float, help="colour scale maximum (default: the 99th percentile over "
                                              "the wet cells, h >= 1 mm, of the frames shown)")
    p.add_argument("--cmap", help="matplotlib colour map (default viridis; RdBu_r for v)")


def add_frame_arguments(p: argparse.ArgumentParser, verb: str, frames_dir: str) -> None:
    """The frame choice of ``granflow animate`` and ``granflow plot --frames-dir``."""
    p.add_argument("--t-range", type=float, nargs=2, metavar=("T_START", "T_END"),
                   help=f"{verb} only the frames with T_START <= t <= T_END, s")
    p.add_argument("--stride", type=int, default=1, help=f"{verb} every STRIDE-th frame (default 1)")
    p.add_argument("--frames-dir", metavar="DIR",
                   help=f"{frames_dir} each frame as DIR/frame_NNNNN.png (NNNNN: the run frame)")


def map_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`add_map_arguments` for plot_run / animate_run."""
    return {"field": args.field, "vmin": args.vmin, "vmax": args.vmax, "cmap": args.cmap}


def _needing_viz_extra(command):
    """Turn a missing optional library into a one-line error naming the ``viz`` extra."""

    @functools.wraps(command)
    def run(args: argparse.Namespace) -> int:
        try:
            return command(args)
        except ModuleNotFoundError as exc:
            print(f"granflow {args.command}: error: {exc.name} is not installed; "
                  "install granflow's viz extra: pip install 'granflow[viz]'", file=sys.stderr)
            return 2

    return run


@_needing_viz_extra
def _cmd_animate(args: argparse.Namespace) -> int:
    from solvers.animation import animate_run

    particles = True if args.particles else (False if args.no_particles else None)
    out = animate_run(args.run, args.out, fps=args.fps, dpi=args.dpi, particles=particles,
                      progress=not args.quiet, t_range=args.t_range, stride=args.stride,
                      frames_dir=args.frames_dir, **map_options(args))
    print(f"wrote {out}")
    return 0


@_needing_viz_extra
def _cmd_export(args: argparse.Namespace) -> int:
    from solvers.export import export_run

    particles = True if args.particles else (False if args.no_particles else None)
    for path in export_run(args.run, args.to, args.out, particles=particles):
        print(f"wrote {path}")
    return 0


def _particle_flags(p: argparse.ArgumentParser, what: str) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--particles", action="store_true",
                       help=f"{what} the stored DEM particles (an error if the run has none; default: if it has)")
    group.add_argument("--no-particles", action="store_true", help="leave the stored particles out")


def add_commands(sub) -> None:
    """Add ``animate`` and ``export`` to the ``granflow`` subcommand parser ``sub``."""
    p = sub.add_parser("animate", help="animate a run file (MP4 or GIF): overhead h map, side view, V_pa history")
    p.add_argument("run", help="run file (.h5)")
    p.add_argument("--out", help="animation path, .mp4 or .gif (default: beside the run file, .mp4)")
    p.add_argument("--fps", type=float, default=10.0, help="video frames per second (default 10)")
    p.add_argument("--dpi", type=float, default=100.0, help="resolution of the 12.8 x 7.2 in frame (default 100)")
    _particle_flags(p, "overlay")
    add_map_arguments(p)
    add_frame_arguments(p, "animate", "also write")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_animate)

    p = sub.add_parser("export", help="export a run file for xarray/ParaView (netCDF, XDMF) and OVITO (particles)")
    p.add_argument("run", help="run file (.h5)")
    p.add_argument("--to", required=True, choices=EXPORT_CHOICES,
                   help="netcdf: CF-1.8 netCDF-4 (xarray, ParaView); xdmf: XDMF + HDF5 (ParaView)")
    p.add_argument("--out", help="output path (default: RUN.nc or RUN.fields.xdmf beside the run file)")
    _particle_flags(p, "beside the output OUT, also write OUT.particles.xyz (extended XYZ: OVITO, ASE) and "
                       "OUT.particles.pvd + OUT.geometry.vtu (ParaView) from")
    p.set_defaults(func=_cmd_export)
