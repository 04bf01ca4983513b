"""The batch path for clusters: a scene exported as a LAMMPS run, its dumps imported back.

``export_run`` drives a :class:`~solvers.lammps.solver.LammpsSolver` through the scene's
frames (and inlet schedule) with a :class:`ScriptRecorder` in place of LAMMPS: every command
the interactive driver would pipe to LAMMPS is written, in order, to ``in.granflow``, every
inlet batch to ``inlet/*.data`` and every gather becomes a ``write_dump`` into ``dumps/``.
``run.sh`` launches it (``mpirun -np N`` by default, ``LAUNCH="srun -n 256" ./run.sh`` on a
Slurm cluster). ``granflow.json`` records the scene, config, seed and the dumps' times.
``import_run`` turns the dumps into a run file with granflow's coarse-graining and
diagnostics: for the same ranks it is the file the interactive run writes, frame for frame.
"""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ..presets import load_scene
from ..runfile import RunWriter
from ..scene import Scene
from .config import LammpsConfig
from .particles import GatheredParticles
from .process import DUMP_COLUMNS, dump_command, read_dump
from .solver import LammpsSolver

__all__ = ["ScriptRecorder", "export_run", "import_run", "MANIFEST", "INPUT"]

MANIFEST = "granflow.json"
INPUT = "in.granflow"
_EMPTY = {"step": 0, "id": np.zeros(0, np.int64), "pos": np.zeros((0, 3)), "vel": np.zeros((0, 3)),
          "omg": np.zeros((0, 3)), "radius": np.zeros(0), "mass": np.zeros(0)}


class ScriptRecorder:
    """Stands in for :class:`~solvers.lammps.process.LammpsProcess`: records commands into
    an input script and files under ``directory`` instead of running them."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        (self.directory / "inlet").mkdir(parents=True, exist_ok=True)
        (self.directory / "dumps").mkdir(parents=True, exist_ok=True)
        self.commands: list[str] = []
        self.gathers: list[dict[str, Any]] = []
        self.busy_s = 0.0
        self._files = 0

    def start(self, seed: int | None) -> None:
        self.commands = [f"# granflow scene exported for LAMMPS (seed {seed}); run with run.sh"]
        self.gathers = []

    def run(self, commands) -> list[str]:
        self.commands.extend(commands)
        return []

    def write_file(self, name: str, text: str) -> str:
        self._files += 1
        rel = f"inlet/{self._files:06d}.data"
        (self.directory / rel).write_text(text)
        return rel

    def gather(self, t: float) -> dict[str, np.ndarray]:
        rel = f"dumps/frame.{len(self.gathers):06d}.txt"
        self.commands.append(dump_command(rel))
        self.gathers.append({"dump": rel, "t": t})
        return dict(_EMPTY)

    def close(self) -> None:
        pass


def _frame_times(scene: Scene, t0: float) -> list[float]:
    n = math.ceil((scene.t_end - t0) / scene.output_interval - 1e-9)
    return [min(scene.t_end, t0 + k * scene.output_interval) for k in range(1, n + 1)]


def export_run(scene: Scene | str, directory: str | Path, config: LammpsConfig | dict | None = None,
               seed: int | None = None) -> Path:
    """Write the LAMMPS run of ``scene`` (to its t_end, frames every output_interval) into
    ``directory``; returns the path of ``run.sh``."""
    scene = load_scene(scene)
    config = LammpsConfig.model_validate(dict(config or {})) if not isinstance(config, LammpsConfig) \
        else config
    out = Path(directory)
    recorder = ScriptRecorder(out)
    solver = LammpsSolver(scene, config, recorder=recorder)
    solver.reset(seed)
    inserted = [solver._ledger.inserted]
    for t in _frame_times(scene, solver.t):
        solver.step(t - solver.t)
        inserted += [solver._ledger.inserted] * (len(recorder.gathers) - len(inserted))
    for g, n in zip(recorder.gathers, inserted, strict=True):
        g["n_inserted"] = n
    (out / INPUT).write_text("\n".join(recorder.commands) + "\n")
    manifest = {"format": "granflow-lammps-export", "scene": scene.model_dump(mode="json"),
                "config": config.model_dump(mode="json"), "seed": seed,
                "columns": list(DUMP_COLUMNS), "gathers": recorder.gathers,
                "describe": solver.describe()}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1, default=str))
    launcher = config.launcher or "mpirun -np {ranks}"
    script = out / "run.sh"
    script.write_text(
        "#!/bin/sh\n# LAMMPS run of granflow scene "
        f"{shlex.quote(scene.name)} on {config.ranks} ranks; then: granflow lammps import "
        f"{shlex.quote(str(out))} --out run.h5\n"
        'cd "$(dirname "$0")"\n'
        f'LAUNCH=${{LAUNCH:-"{launcher.format(ranks=config.ranks)}"}}\n'
        'LMP=${LMP:-lmp}\n'
        f'exec $LAUNCH "$LMP" -in {INPUT} -log log.lammps -nocite\n')
    script.chmod(0o755)
    return script


def import_run(directory: str | Path, out: str | Path, progress: bool = False) -> int:
    """Turn an exported run's dumps into a run file at ``out``; returns the frames written.
    Raises FileNotFoundError naming the first missing dump (the run did not finish)."""
    directory = Path(directory)
    manifest = json.loads((directory / MANIFEST).read_text())
    if manifest.get("format") != "granflow-lammps-export":
        raise ValueError(f"{directory / MANIFEST} is not a granflow LAMMPS export")
    scene = Scene.model_validate(manifest["scene"])
    config = LammpsConfig.model_validate(manifest["config"])
    solver = LammpsSolver(scene, config, recorder=ScriptRecorder(directory / ".import"))
    solver.reset(manifest["seed"])
    outputs = {round(t, 9) for t in _frame_times(scene, 0.0)} | {0.0}
    writer = None
    frames = 0
    for g in tqdm(manifest["gathers"], disable=not progress, desc="import", unit="dump"):
        path = directory / g["dump"]
        if not path.exists():
            raise FileNotFoundError(f"dump {path} is missing: the LAMMPS run stopped before "
                                    f"t = {g['t']} s (see {directory / 'log.lammps'})")
        state = read_dump(path)
        solver._ledger.inserted = g["n_inserted"]
        solver.system = GatheredParticles(state, solver._domain, solver._ledger,
                                          solver._template,
                                          removed=g["n_inserted"] - len(state["id"]))
        if round(g["t"], 9) not in outputs:
            continue
        solver.set_clock(float(g["t"]))
        obs, diag = solver.observe(), solver.diagnostics()
        if writer is None:
            writer = RunWriter(out, solver_kind="lammps", scene=scene, config=config, x=obs.x,
                               y=obs.y, solid=obs.solid, diagnostic_names=list(diag),
                               describe=manifest["describe"])
        writer.append(obs, diag)
        frames += 1
    if writer is not None:
        writer.close()
    return frames
