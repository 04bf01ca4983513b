"""The observation space of the granflow envs and the conversion of a solver snapshot into it.

An env observation is a ``Dict`` of float32 ``Box``es:

* ``h`` (m), ``u`` and ``v`` (m/s), shaped (ny, nx): the solver's fields on the scene's
  observation grid, or averaged over equal blocks of it onto a coarser ``shape`` whose
  sizes divide the grid's (thickness as the block mean, velocities as thickness-weighted
  means, so volume and momentum are kept);
* ``V_pa`` (m/s), shape (1,): the paper's average particle speed.

Bounds (``h`` in [0, h_max], ``u`` and ``v`` in [-speed_max, speed_max], ``V_pa`` in
[0, speed_max]) are the reachable thickness and speed of the scene estimated by
:mod:`solvers.bounds`, so dividing by them normalises the fields to about [0, 1]; a value
a solver reports beyond them is clipped to the bound and counted, never hidden: the env
puts the count in ``info["clipped_cells"]``.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from solvers import Observation, SolverDivergedError

__all__ = ["ObservationAdapter"]


def _divisors(n: int) -> list[int]:
    return [k for k in range(1, n + 1) if n % k == 0]


class ObservationAdapter:
    """Turns a solver :class:`~solvers.Observation` into the env's observation dict.

    ``grid_shape`` is the scene's observation grid (ny, nx); ``shape`` (default: the
    grid itself) is the (ny, nx) the env reports, each a divisor of the grid's.
    """

    def __init__(self, grid_shape: tuple[int, int], shape: tuple[int, int] | None,
                 h_max: float, speed_max: float):
        shape = tuple(grid_shape) if shape is None else tuple(int(n) for n in shape)
        if len(shape) != 2 or any(n < 1 or g % n for n, g in zip(shape, grid_shape, strict=True)):
            raise ValueError(
                f"obs_shape {shape} must be (ny, nx) dividing the scene's observation grid "
                f"{tuple(grid_shape)}: ny in {_divisors(grid_shape[0])} and nx in "
                f"{_divisors(grid_shape[1])}"
            )
        for name, value in (("h_max", h_max), ("speed_max", speed_max)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.grid_shape = tuple(grid_shape)
        self.shape = shape
        self.h_max = float(h_max)
        self.speed_max = float(speed_max)
        self._block = (grid_shape[0] // shape[0], grid_shape[1] // shape[1])
        self._coarse = shape != self.grid_shape
        self._bounds = {"h": (0.0, self.h_max), "u": (-self.speed_max, self.speed_max),
                        "v": (-self.speed_max, self.speed_max), "V_pa": (0.0, self.speed_max)}
        shapes = {"h": shape, "u": shape, "v": shape, "V_pa": (1,)}
        self.space = spaces.Dict({
            name: spaces.Box(*self._bounds[name], shape=shapes[name], dtype=np.float32)
            for name in shapes
        })

    def _block_mean(self, field: np.ndarray) -> np.ndarray:
        (ny, nx), (by, bx) = self.shape, self._block
        return field.reshape(ny, by, nx, bx).mean(axis=(1, 3))

    def _fields(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self._coarse:
            return obs.h, obs.u, obs.v
        h = self._block_mean(obs.h)
        wet = h > 0.0
        safe = np.where(wet, h, 1.0)
        u = np.where(wet, self._block_mean(obs.h * obs.u) / safe, 0.0)
        v = np.where(wet, self._block_mean(obs.h * obs.v) / safe, 0.0)
        return h, u, v

    def __call__(self, obs: Observation) -> tuple[dict[str, np.ndarray], int]:
        """(observation dict, number of values clipped to the declared bounds).

        Raises :class:`~solvers.SolverDivergedError` for a non-finite field, which a
        solver must never report.
        """
        h, u, v = self._fields(obs)
        raw = {"h": h, "u": u, "v": v, "V_pa": np.array([obs.V_pa])}
        out, clipped = {}, 0
        for name, value in raw.items():
            low, high = self._bounds[name]
            if not (value.min() >= low and value.max() <= high):  # also catches NaN
                bad = ~np.isfinite(np.atleast_2d(value))
                if bad.any():
                    j, i = np.argwhere(bad)[0]
                    raise SolverDivergedError(f"non-finite {name} in the observation", t=obs.t,
                                              where=f"observation cell (row {j}, column {i})")
                clipped += int(np.count_nonzero((value < low) | (value > high)))
                value = np.clip(value, low, high)
            out[name] = value.astype(np.float32)
        return out, clipped
