"""The readings of continuum scenes in compiled code: observation, mass, diagnostics; many
scenes in one numba call, threads over scenes.

:func:`observe_one` remaps a scene's state onto its observation grid
(:func:`~solvers.continuum.remap.remap_fields`, the state times the fluid fraction with cut
cells), :func:`thickness_sum` sums its interior thickness (times the fluid fraction with
cut cells) in the order numpy's ``h.sum()`` takes (:func:`numpy_order_sum`). A solver's own
``observe()``, ``mass()`` and ``diagnostics()`` call them (and
:func:`~solvers.continuum.batch_diagnostics.diagnose_one`) on its arrays;
:func:`read_scenes` calls all three for every scene of a
:class:`~solvers.continuum.batch.SolverBatch`, so the numbers are the same bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .batch_diagnostics import diagnose_one, pairwise_sum
from .remap import remap_fields

__all__ = ["NUMPY_BUFFER", "numpy_order_sum", "observe_one", "read_scenes", "thickness_sum"]

NUMPY_BUFFER = 8192
"""Values per block of numpy's buffered sum of a non-contiguous array (its iterator's buffer)."""


@njit(cache=True)
def numpy_order_sum(a, contiguous, buffer):
    """Sum of the 2D array ``a`` as numpy's ``a.sum()`` adds it (numpy 2.4): one pairwise sum
    over all values for a C-contiguous array (``contiguous``), else the pairwise sums of
    blocks of whole rows (as many as fit in ``buffer`` values, at least one) added in turn."""
    ny, nx = a.shape
    flat = np.empty(ny * nx)
    for j in range(ny):
        for i in range(nx):
            flat[j * nx + i] = a[j, i]
    rows = ny if contiguous else max(1, buffer // nx)
    total = pairwise_sum(flat, 0, min(rows, ny) * nx)
    for j in range(rows, ny, rows):
        total += pairwise_sum(flat, j * nx, (min(j + rows, ny) - j) * nx)
    return total


@njit(cache=True)
def _content(U, alpha):
    """The state ``U`` (3, NY, NX) times the fluid fraction ``alpha`` (NY, NX) cell by cell
    (content per cell area), or ``U`` itself for an empty ``alpha`` (no cut cells)."""
    if alpha.size == 0:
        return U
    out = np.empty_like(U)
    for c in range(U.shape[0]):
        for j in range(U.shape[1]):
            for i in range(U.shape[2]):
                out[c, j, i] = U[c, j, i] * alpha[j, i]
    return out


@njit(cache=True)
def thickness_sum(h, alpha, ghost, buffer):
    """Sum of the interior thickness ``h`` (m, ``ghost`` ghost layers) times the fluid
    fraction ``alpha`` (if not empty), in numpy's order (:func:`numpy_order_sum`: the product
    with alpha is a contiguous array, the bare thickness a strided view): a solver's own."""
    g = ghost
    ny, nx = h.shape[0] - 2 * g, h.shape[1] - 2 * g
    if alpha.size == 0:
        return numpy_order_sum(h[g:g + ny, g:g + nx], False, buffer)
    product = np.empty((ny, nx))
    for j in range(ny):
        for i in range(nx):
            product[j, i] = h[g + j, g + i] * alpha[g + j, g + i]
    return numpy_order_sum(product, True, buffer)


@njit(cache=True)
def observe_one(U, alpha, row_pointers, row_index, row_even, row_odd, col_pointers, col_index,
                col_weight, scale, h_dry, ghost, out):
    """Observation h (m), u and v (m/s) of one scene into ``out`` (3, ny_obs, nx_obs): its
    state ``U`` with ``ghost`` ghost layers, times the fluid fraction ``alpha`` (shaped as a
    field of ``U``; (0, 0) without cut cells), remapped with its
    :class:`~solvers.continuum.remap.ObservationRemap` arrays; ``h_dry``: dry threshold, m.
    A solver's own."""
    state = _content(U, alpha)
    remap_fields(state[0], state[1], state[2], row_pointers, row_index, row_even, row_odd,
                 col_pointers, col_index, col_weight, scale, h_dry, out,
                 np.empty((3, state.shape[2] - 2 * ghost)))


@njit(cache=True, parallel=True)
def read_scenes(U, alpha, row_pointers, row_index, row_even, row_odd, col_pointers, col_index,
                col_weight, scale, h_dry, x, y, solid, fluid, rim, fparams, iparams, ghost, buffer,
                fields, flow, sums):
    """Every scene's readings, one scene per thread: scene k's :func:`observe_one` into
    ``fields[k]``, :func:`~solvers.continuum.batch_diagnostics.diagnose_one` into ``flow[k]``
    and :func:`thickness_sum` into ``sums[k]``. Per scene (typed lists): the state ``U[k]``,
    ``alpha[k]``, the remap arrays and the diagnostics' inputs ``x[k]`` ... ``rim[k]``; per
    scene rows of ``h_dry``, ``fparams`` and ``iparams``."""
    for k in prange(len(U)):
        i = np.int64(k)  # typed lists take a signed index (prange's may be unsigned)
        observe_one(U[i], alpha[i], row_pointers[i], row_index[i], row_even[i], row_odd[i],
                    col_pointers[i], col_index[i], col_weight[i], scale[i], h_dry[i], ghost,
                    fields[i])
        diagnose_one(U[i], x[i], y[i], solid[i], fluid[i], rim[i], fparams[i], iparams[i],
                     flow[i])
        sums[i] = thickness_sum(U[i][0], alpha[i], ghost, buffer)
