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
        return field.reshape(len(field), ny, by, nx, bx).mean(axis=(2, 4))

    def _fields(self, h: np.ndarray, u: np.ndarray, v: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self._coarse:
            return h, u, v
        h_block = self._block_mean(h)
        wet = h_block > 0.0
        safe = np.where(wet, h_block, 1.0)
        u_block = np.where(wet, self._block_mean(h * u) / safe, 0.0)
        v_block = np.where(wet, self._block_mean(h * v) / safe, 0.0)
        return h_block, u_block, v_block

    def __call__(self, obs: Observation) -> tuple[dict[str, np.ndarray], int]:
        """(observation dict, number of values clipped to the declared bounds): :meth:`batch`
        on a batch of one.

        Raises :class:`~solvers.SolverDivergedError` for a non-finite field, which a
        solver must never report.
        """
        out, clipped, bad = self.batch(obs.h[None], obs.u[None], obs.v[None], np.array([obs.V_pa]))
        if bad[0]:
            raise self.divergence(obs.h, obs.u, obs.v, obs.V_pa, obs.t)
        return {name: value[0] for name, value in out.items()}, int(clipped[0])

    def _raw(self, h: np.ndarray, u: np.ndarray, v: np.ndarray, V_pa: np.ndarray,
             ) -> dict[str, np.ndarray]:
        """The observation fields of N snapshots before clipping and rounding to float32."""
        h, u, v = self._fields(h, u, v)
        return {"h": h, "u": u, "v": v, "V_pa": V_pa[:, None]}

    def batch(self, h: np.ndarray, u: np.ndarray, v: np.ndarray, V_pa: np.ndarray,
              ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """The observations of N snapshots at once: fields h (m), u, v (m/s) stacked (N, grid
        ny, grid nx) and V_pa (N,) (m/s) -> (observation dict of arrays (N, ...), values
        clipped per snapshot (N,), which snapshots hold a non-finite value (N,): their
        observation is not valid, :meth:`divergence` tells where)."""
        raw = self._raw(h, u, v, V_pa)
        n = len(V_pa)
        out, clipped, bad = {}, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)
        for name, value in raw.items():
            low, high = self._bounds[name]
            if not (value.min() >= low and value.max() <= high):  # also catches NaN
                axes = tuple(range(1, value.ndim))
                outside = np.count_nonzero((value < low) | (value > high), axis=axes)
                bad |= ~np.isfinite(value).all(axis=axes)
                clipped += outside
                rows = np.flatnonzero(outside > 0)  # a non-finite one is not valid anyway
                value = value.copy()
                value[rows] = np.clip(value[rows], low, high)
            out[name] = value.astype(np.float32)
        return out, clipped, bad

    def divergence(self, h: np.ndarray, u: np.ndarray, v: np.ndarray, V_pa: float,
                   t: float) -> SolverDivergedError:
        """The error of a snapshot (fields (grid ny, grid nx), m and m/s; V_pa, m/s) holding a
        non-finite value: its first such field and observation cell, at time ``t`` (s)."""
        for name, value in self._raw(h[None], u[None], v[None], np.array([V_pa])).items():
            bad = ~np.isfinite(np.atleast_2d(value[0]))
            if bad.any():
                j, i = np.argwhere(bad)[0]
                return SolverDivergedError(f"non-finite {name} in the observation", t=t,
                                           where=f"observation cell (row {j}, column {i})")
        raise ValueError("the observation holds no non-finite value")
