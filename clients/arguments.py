"""Command-line arguments shared by the local (``run``) and remote (``submit``) commands."""

from __future__ import annotations

import argparse

from solvers.registry import SOLVER_KINDS

__all__ = ["scene_arguments"]


def scene_arguments() -> argparse.ArgumentParser:
    """A parent parser: the scene (file or preset), solver, times, grid and solver config."""
    parent = argparse.ArgumentParser(add_help=False)
    src = parent.add_mutually_exclusive_group()
    src.add_argument("scene", nargs="?", help="scene file (.toml or .json)")
    src.add_argument("--preset", default="paper-2022", help="preset scene name (default paper-2022)")
    parent.add_argument("--solver", choices=SOLVER_KINDS, default="continuum")
    parent.add_argument("--t-end", type=float, help="end time, s (default: the scene's)")
    parent.add_argument("--output-interval", type=float, help="time between frames, s")
    parent.add_argument("--dx", type=float, help="continuum grid spacing, m")
    parent.add_argument("--config", help="solver config as JSON, e.g. '{\"cfl\": 0.4}'")
    return parent
