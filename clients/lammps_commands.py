"""``granflow lammps export|import``: the batch path of the lammps kind for clusters."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_commands"]


def _cmd_export(args: argparse.Namespace) -> int:
    from solvers import load_scene
    from solvers.lammps.batch import export_run

    scene = load_scene(args.scene or args.preset)
    updates = {k: v for k, v in (("t_end", args.t_end), ("output_interval", args.output_interval))
               if v is not None}
    if updates:
        scene = scene.model_validate(scene.model_dump() | updates)
    config = dict(json.loads(args.config)) if args.config else {}
    config["ranks"] = args.ranks
    if args.launcher is not None:
        config["launcher"] = args.launcher
    script = export_run(scene, args.out, config, seed=args.seed)
    print(f"wrote {script.parent} (LAMMPS input, inlet batches, {script.name}); run {script}, "
          f"then: granflow lammps import {script.parent} --out run.h5")
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from solvers.lammps.batch import import_run

    frames = import_run(args.dumps, args.out, progress=not args.quiet)
    print(f"wrote {frames} frames to {args.out}")
    return 0


def add_commands(sub) -> None:
    """Add the ``lammps`` command group to the ``granflow`` subcommands."""
    lam = sub.add_parser("lammps", help="export a scene as a LAMMPS run for a cluster, import its dumps")
    cmds = lam.add_subparsers(dest="lammps_command", required=True, metavar="ACTION")
    p = cmds.add_parser("export", help="write the LAMMPS input, inlet batches and a launcher script")
    src = p.add_mutually_exclusive_group()
    src.add_argument("scene", nargs="?", help="scene file (.toml or .json)")
    src.add_argument("--preset", default="paper-2022", help="preset scene name (default paper-2022)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks (default 1)")
    p.add_argument("--launcher", help="launch command with {ranks}, e.g. 'srun -n {ranks}' "
                                      "(default: mpirun -np {ranks})")
    p.add_argument("--out", required=True, help="directory to write")
    p.add_argument("--seed", type=int, help="seed of the inlet (default: as granflow run)")
    p.add_argument("--t-end", type=float, help="end time, s (default: the scene's)")
    p.add_argument("--output-interval", type=float, help="time between dumps, s")
    p.add_argument("--config", help="lammps kind config as JSON, e.g. '{\"particle_scale\": 2}'")
    p.set_defaults(func=_cmd_export)
    p = cmds.add_parser("import", help="turn an exported run's dumps into a run file (HDF5)")
    p.add_argument("dumps", help="the exported directory (holding granflow.json and dumps/)")
    p.add_argument("--out", required=True, help="run file path (.h5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_import)
