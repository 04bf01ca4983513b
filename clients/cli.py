"""The ``granflow`` command line: local runs, plots and diagnostics, plus remote commands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from solvers.errors import GranflowError

from . import lammps_commands, remote_commands, view_commands
from .arguments import scene_arguments

__all__ = ["main", "build_parser"]


def _checkpointing(args: argparse.Namespace, solver, out: Path):
    """An on_frame callback writing DEM checkpoints every ``--checkpoint-interval`` s."""
    if not args.checkpoint:
        return None
    from solvers.dem.checkpoint import Checkpointer

    return Checkpointer(solver, args.checkpoint, args.checkpoint_interval, run_file=out)


def _resumed(args: argparse.Namespace):
    """(solver, run file) restored from ``--resume``'s checkpoint."""
    given = [flag for flag, value in (("--config", args.config), ("--dx", args.dx),
                                      ("--fidelity", args.fidelity), ("scene", args.scene))
             if value is not None]
    if given:
        raise ValueError(f"--resume takes the scene and config from the checkpoint; drop {given}")
    from solvers.dem.checkpoint import load_checkpoint, read_checkpoint_info

    info = read_checkpoint_info(args.resume)
    solver = load_checkpoint(args.resume)
    out = Path(args.out or info["run_file"] or f"runs/{solver.scene.name}-dem.h5")
    return solver, out


def _cmd_run(args: argparse.Namespace) -> int:
    from solvers import config_model, load_scene, make_solver
    from solvers.overrides import override_scene
    from solvers.run import run_to_file

    if args.resume:
        solver, out = _resumed(args)
        info_t = solver.t
        frames = run_to_file(solver, out, t_end=args.t_end, output_interval=args.output_interval,
                             progress=not args.quiet, particles=args.particles, resume=True,
                             on_frame=_checkpointing(args, solver, out))
        print(f"resumed at t={info_t:.6g} s; {frames} frames in {out}")
        return _plot(args, out)
    scene = override_scene(load_scene(args.scene or args.preset),
                           {k: v for k, v in (("t_end", args.t_end), ("output_interval", args.output_interval))
                            if v is not None}, "--t-end / --output-interval")
    config = dict(json.loads(args.config)) if args.config else {}
    fields = config_model(args.solver).model_fields
    if args.dx is not None:
        if "dx" not in fields:
            raise ValueError(f"--dx is a continuum option; the {args.solver} solver has no grid")
        config["dx"] = args.dx
    if args.fidelity is not None:
        config["fidelity"] = args.fidelity
    solver = make_solver(args.solver, scene, config)
    out = Path(args.out or f"runs/{scene.name}-{args.solver}.h5")
    frames = run_to_file(solver, out, progress=not args.quiet, particles=args.particles,
                         on_frame=_checkpointing(args, solver, out))
    print(f"wrote {frames} frames to {out}")
    return _plot(args, out)


def _plot(args: argparse.Namespace, out: Path) -> int:
    if args.plot:
        from solvers.plotting import plot_run

        png = plot_run(out, args.plot if args.plot != "auto" else out.with_suffix(".png"),
                       particles=args.particles)
        print(f"wrote {png}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from solvers.plotting import plot_run

    if not args.frames_dir and (args.t_range is not None or args.stride != 1):
        raise ValueError("--t-range and --stride choose the frames of --frames-dir (one PNG per frame); "
                         "for one picture use --t")
    if args.frames_dir:
        from solvers.plotting import plot_frames

        pngs = plot_frames(args.run, args.frames_dir, t_range=args.t_range, stride=args.stride,
                           particles=args.particles, **view_commands.map_options(args))
        print(f"wrote {len(pngs)} PNG files to {args.frames_dir}")
        return 0
    png = plot_run(args.run, args.out, t=args.t, particles=args.particles, **view_commands.map_options(args))
    print(f"wrote {png}")
    return 0


def _cmd_diagnose(args: argparse.Namespace) -> int:
    from solvers import read_run

    run = read_run(args.run)
    k = len(run) - 1 if args.t is None else run.index_at(args.t)
    diag = {"t": float(run.t[k]), "V_pa": float(run.V_pa[k]), "inlet": bool(run.inlet[k])}
    diag |= run.diagnostics_at(k)
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v)
                          for k, v in diag.items()}, indent=2))
    else:
        width = max(map(len, diag))
        for name, value in diag.items():
            print(f"{name:<{width}}  {value:.6g}" if isinstance(value, float) else f"{name:<{width}}  {value}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="granflow", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", parents=[scene_arguments()], help="run a scene and write a run file (HDF5)")
    p.add_argument("--fidelity", choices=("auto", "half", "full"),
                   help="auto: reduce to what the scene needs (default); full: no reductions; "
                        "half (DEM): the half domain of a mirror-symmetric scene even with an "
                        "obstacle on the mirror line")
    p.add_argument("--out", help="run file path (default runs/<scene>-<solver>.h5)")
    p.add_argument("--plot", nargs="?", const="auto", help="also write a PNG (optional path)")
    p.add_argument("--particles", action="store_true", help="DEM: store particle positions per frame")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--checkpoint", help="DEM: write a restart checkpoint (HDF5) to this path "
                                        "every --checkpoint-interval simulated seconds")
    p.add_argument("--checkpoint-interval", type=float, default=0.1,
                   help="simulated seconds between checkpoints (default 0.1)")
    p.add_argument("--resume", metavar="CHECKPOINT",
                   help="DEM: continue the run saved in CHECKPOINT (scene and config from it) "
                        "to --t-end, appending to its run file (or --out); the continuation "
                        "is bit-identical to an uninterrupted run")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("plot", help="draw a run file: overhead map (h or --field), centre-line free surface, "
                                   "V_pa history")
    p.add_argument("run", help="run file (.h5)")
    p.add_argument("--out", help="PNG path (default: beside the run file)")
    p.add_argument("--t", type=float,
                   help="time of the snapshot, s (default: the last frame with the inlet open)")
    p.add_argument("--particles", action="store_true", help="DEM runs: overlay stored particles")
    view_commands.add_map_arguments(p)
    view_commands.add_frame_arguments(p, "plot", "instead of one PNG, write")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("diagnose", help="print the diagnostics of a run file")
    p.add_argument("run", help="run file (.h5)")
    p.add_argument("--t", type=float, help="time, s (default: last frame)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_diagnose)

    view_commands.add_commands(sub)
    remote_commands.add_commands(sub)
    lammps_commands.add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, KeyError, FileNotFoundError, GranflowError) as exc:
        print(f"granflow {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
