"""Neighbour search: linked cells and the half Verlet list built from them.

**Cells.** At each list build the particles are counting-sorted into cubic cells no
smaller than the largest list distance (2 r_max + skin), so each list partner of a
particle lies in its own or one of the 26 adjacent cells. Cells are numbered x fastest, so
the three cells adjacent along x are one contiguous run of the sorted order: a particle
scans 9 runs. The grid spans the bounding box of the particles; should it need more than
``max_cells`` cells (a particle flung far away) the cells are enlarged until it fits, which
stays exact and only costs speed. A periodic cross-slope direction wraps the y index; with
fewer than three cells across it uses a single cell column (every particle within the
period is a candidate). Layout of the small state arrays: ``grid_f = (x0, y0, z0, 1/size_x,
1/size_y, 1/size_z)`` and ``grid_i = (nx, ny, nz)``.

**Half Verlet list.** Every pair (a, b), a < b, whose gap is below ``skin`` at the build
is listed once (layout in :mod:`solvers.dem.fields`); the kernels evaluate each listed
pair once per step and rebuild the list only when some particle has moved more than half
the skin, relative to a frame moving at the free particles' mean velocity at the build
(two particles that each moved less than skin / 2 relative to any common frame cannot
have closed a gap of more than ``skin``). A build carries every contact's tangential
history over from the previous list through ``origin`` (the particle's index at the
previous build), so a re-sort of the arrays loses nothing. One scan counts each
particle's pairs and keeps the first ``SLAB`` of them in a scratch slab, copied into the
list once the offsets are summed (a particle with more makes the build scan again).
Scanning, filling and carrying are parallel over particles, each particle writing only its
own pairs, in scan order: the list does not depend on the thread count.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from .fields import FN, PAIR_COLUMNS, SHARE_COLUMNS, V2_FN, V2_FORCE, V2_PAIR_COLUMNS, V2_TORQUE_B, XI

__all__ = ["CellGrid", "Verlet", "build_cells", "build_list", "new_list", "pairs_from_v2",
           "pairs_v2"]

Verlet = namedtuple("Verlet", ["first", "partner", "touching", "state", "rev_first", "slot",
                               "share"])
"""The half Verlet list (fields in :mod:`solvers.dem.fields`)."""

LIST_GROWTH = 1.25
"""Spare room given to the list arrays when a build outgrows them."""

GROWTH = 1.26
"""Factor on the cell size when the grid would exceed ``max_cells`` (about 2^(1/3))."""

SLAB = 16
"""Partners per particle the one-pass build holds before the list's offsets are known; a
build where some particle has more (only in polydisperse packings: monosized spheres have
at most 12 touching and few more within the skin) scans a second time into the list."""


@njit(cache=True)
def build_cells(pos, n, base_size, period, y_origin, grid_f, grid_i, cell_of, cell_start,
                order):
    """Choose the grid for particles 0..n-1 and sort them into it.

    ``base_size`` is the smallest allowed cell size (m), ``period`` the periodic width in y
    (0 for none) starting at ``y_origin``. Fills ``grid_f``, ``grid_i``, ``cell_of`` (cell
    of each particle), ``cell_start`` (start of each cell in ``order``, one past the end
    last) and ``order`` (particles by cell, in index order within a cell).
    """
    max_cells = cell_start.shape[0] - 1
    x_lo = x_hi = y_lo = y_hi = z_lo = z_hi = 0.0
    if n > 0:
        x_lo = x_hi = pos[0, 0]
        y_lo = y_hi = pos[0, 1]
        z_lo = z_hi = pos[0, 2]
        for i in range(1, n):
            x_lo = min(x_lo, pos[i, 0])
            x_hi = max(x_hi, pos[i, 0])
            y_lo = min(y_lo, pos[i, 1])
            y_hi = max(y_hi, pos[i, 1])
            z_lo = min(z_lo, pos[i, 2])
            z_hi = max(z_hi, pos[i, 2])
    size = base_size
    while True:
        nx = int((x_hi - x_lo) / size) + 1
        nz = int((z_hi - z_lo) / size) + 1
        if period > 0.0:
            ny = int(period / size)
            if ny < 3:
                ny = 1
            size_y = period / ny
        else:
            ny = int((y_hi - y_lo) / size) + 1
            size_y = size
        if nx * ny * nz <= max_cells:
            break
        size *= GROWTH
    grid_f[0] = x_lo
    grid_f[1] = y_origin if period > 0.0 else y_lo
    grid_f[2] = z_lo
    grid_f[3] = 1.0 / size
    grid_f[4] = 1.0 / size_y
    grid_f[5] = 1.0 / size
    grid_i[0] = nx
    grid_i[1] = ny
    grid_i[2] = nz
    n_cells = nx * ny * nz
    for c in range(n_cells + 1):
        cell_start[c] = 0
    for i in range(n):
        cx = min(nx - 1, max(0, int((pos[i, 0] - grid_f[0]) * grid_f[3])))
        cy = min(ny - 1, max(0, int((pos[i, 1] - grid_f[1]) * grid_f[4])))
        cz = min(nz - 1, max(0, int((pos[i, 2] - grid_f[2]) * grid_f[5])))
        c = cx + nx * (cy + ny * cz)
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(n_cells):
        cell_start[c + 1] += cell_start[c]
    # fill from the back so each cell lists its particles in index order, then shift
    for i in range(n - 1, -1, -1):
        c = cell_of[i]
        cell_start[c + 1] -= 1
        order[cell_start[c + 1]] = i
    for c in range(n_cells):
        cell_start[c] = cell_start[c + 1]
    cell_start[n_cells] = n


@njit(cache=True)
def new_list(n_particles, n_pairs):
    """An empty half Verlet list with room for ``n_particles`` particles, ``n_pairs`` pairs."""
    return Verlet(np.zeros(n_particles + 1, dtype=np.int64), np.zeros(n_pairs, dtype=np.int64),
                  np.zeros(n_pairs, dtype=np.int8), np.zeros((n_pairs, PAIR_COLUMNS)),
                  np.zeros(n_particles + 1, dtype=np.int64), np.zeros(n_pairs, dtype=np.int64),
                  np.zeros((n_pairs, SHARE_COLUMNS)))


@njit(cache=True, inline="always")
def _scan(a, pos, rad, skin, period, cell_of, cell_start, order, grid_i, partner, k0, limit):
    """Pairs (a, b > a) closer than r_a + r_b + skin, in cell-scan order: their count, and
    the first ``limit`` of their b written to ``partner[k0:]``."""
    half_period = 0.5 * period
    nxc, nyc, nzc = grid_i[0], grid_i[1], grid_i[2]
    c = cell_of[a]
    cx = c % nxc
    cy = (c // nxc) % nyc
    cz = c // (nxc * nyc)
    x_first = max(cx - 1, 0)
    x_last = min(cx + 1, nxc - 1)
    y_reach = 0 if nyc == 1 else 1
    count = 0
    for oz in range(-1, 2):
        kz = cz + oz
        if kz < 0 or kz >= nzc:
            continue
        for oy in range(-y_reach, y_reach + 1):
            ky = cy + oy
            if period > 0.0:
                ky = ky % nyc
            elif ky < 0 or ky >= nyc:
                continue
            row = nxc * (ky + nyc * kz)
            for idx in range(cell_start[row + x_first], cell_start[row + x_last + 1]):
                b = order[idx]
                if b <= a:
                    continue
                dx = pos[b, 0] - pos[a, 0]
                dy = pos[b, 1] - pos[a, 1]
                dz = pos[b, 2] - pos[a, 2]
                if period > 0.0:
                    if dy > half_period:
                        dy -= period
                    elif dy < -half_period:
                        dy += period
                reach = rad[a] + rad[b] + skin
                if dx * dx + dy * dy + dz * dz < reach * reach:
                    if count < limit:
                        partner[k0 + count] = b
                    count += 1
    return count


@njit(cache=True, inline="always")
def _carry(k, a, b, touching, state, slot, share, old_first, old_partner, old_touching,
           old_state, old_slot, old_share, origin, old_listed):
    """Copy pair k = (a, b)'s contact state and force from the previous list (zeros if not
    there). b's torque share is not carried: the next pair pass writes it before use."""
    oa, ob = origin[a], origin[b]
    lo, hi = min(oa, ob), max(oa, ob)
    sign = 1.0 if oa < ob else -1.0
    m = slot[k]
    touching[k] = 0
    for col in range(PAIR_COLUMNS):
        state[k, col] = 0.0
    for col in range(SHARE_COLUMNS):
        share[m, col] = 0.0
    if lo < 0 or lo >= old_listed:
        return
    for s in range(old_first[lo], old_first[lo + 1]):
        if old_partner[s] == hi:
            touching[k] = old_touching[s]
            for c in range(3):
                state[k, XI + c] = sign * old_state[s, XI + c]
                share[m, c] = sign * old_share[old_slot[s], c]
            state[k, FN] = old_state[s, FN]
            return


@njit(cache=True, parallel=True)
def _fill(n, pos, rad, skin, period, cell_of, cell_start, order, grid_i, first, partner):
    for a in prange(n):
        _scan(a, pos, rad, skin, period, cell_of, cell_start, order, grid_i, partner, first[a],
              first[a + 1] - first[a])


@njit(cache=True, parallel=True)
def _count_into_slab(n, pos, rad, skin, period, cell_of, cell_start, order, grid_i, first,
                     slab):
    """Count each particle's pairs into ``first[a + 1]`` and write the first ``SLAB`` of
    their b to ``slab[a * SLAB:]``."""
    first[0] = 0
    for a in prange(n):
        first[a + 1] = _scan(a, pos, rad, skin, period, cell_of, cell_start, order, grid_i,
                             slab, a * SLAB, SLAB)


@njit(cache=True, parallel=True)
def _from_slab(n, slab, first, partner):
    for a in prange(n):
        for k in range(first[a], first[a + 1]):
            partner[k] = slab[a * SLAB + k - first[a]]


@njit(cache=True, parallel=True)
def _carry_all(n, new, old, origin, old_listed):
    # unpacked before the loop: numba drops writes through a named tuple's attribute there
    first, partner, touching, state, slot, share = (new.first, new.partner, new.touching,
                                                    new.state, new.slot, new.share)
    old_first, old_partner, old_touching, old_state, old_slot, old_share = (
        old.first, old.partner, old.touching, old.state, old.slot, old.share)
    for a in prange(n):
        for k in range(first[a], first[a + 1]):
            _carry(k, a, partner[k], touching, state, slot, share, old_first, old_partner,
                   old_touching, old_state, old_slot, old_share, origin, old_listed)


@njit(cache=True)
def build_list(n, pos, rad, skin, period, cell_of, cell_start, order, grid_i, spare, old,
               origin, old_listed):
    """The half Verlet list of particles 0..n-1 (cells already built), written into
    ``spare`` or, if it is too small, into new arrays; returned. Rows after n sorted into
    the cells (mirror images) are listed as second particles only.

    ``old`` is the previous list (covering ``old_listed`` particles) and ``origin[i]`` each
    particle's index in it (-1 for a particle it did not hold): contact states carry over.
    """
    new = spare
    if new.first.shape[0] < n + 1:
        new = new_list(int(LIST_GROWTH * n) + 16, new.partner.shape[0])
    slab = np.empty(n * SLAB, dtype=np.int32)
    _count_into_slab(n, pos, rad, skin, period, cell_of, cell_start, order, grid_i, new.first,
                     slab)
    most = 0
    for a in range(n):
        most = max(most, new.first[a + 1])
        new.first[a + 1] += new.first[a]
    n_pairs = new.first[n]
    if n_pairs > new.partner.shape[0]:
        grown = new_list(0, int(LIST_GROWTH * n_pairs) + 64)
        new = Verlet(new.first, grown.partner, grown.touching, grown.state, new.rev_first,
                     grown.slot, grown.share)
    if most <= SLAB:
        _from_slab(n, slab, new.first, new.partner)
    else:  # a particle with more pairs than the slab holds: scan again into the list
        _fill(n, pos, rad, skin, period, cell_of, cell_start, order, grid_i, new.first,
              new.partner)
    # b's view of the pairs: counting sort by b, a ascending within each b; partners in
    # rows >= n (mirror images) receive no forces: their places follow every real one's
    rev_first = new.rev_first
    for a in range(n + 1):
        rev_first[a] = 0
    for k in range(n_pairs):
        if new.partner[k] < n:
            rev_first[new.partner[k] + 1] += 1
    for a in range(n):
        rev_first[a + 1] += rev_first[a]
    image_place = rev_first[n]
    for a in range(n):
        for k in range(new.first[a], new.first[a + 1]):
            b = new.partner[k]
            if b < n:
                new.slot[k] = rev_first[b]
                rev_first[b] += 1
            else:
                new.slot[k] = image_place
                image_place += 1
    for a in range(n, 0, -1):
        rev_first[a] = rev_first[a - 1]
    rev_first[0] = 0
    _carry_all(n, new, old, origin, old_listed)
    return new


def pairs_v2(lst: Verlet, n_pairs: int) -> dict[str, np.ndarray]:
    """The list in checkpoint format 2's layout (see :mod:`solvers.dem.fields`): copies of
    ``first``, ``partner``, ``touching``, ``rev_first``, and ``state`` (P, 10) and
    ``reverse`` rebuilt from ``state``, ``share`` and ``slot`` for the first ``n_pairs``
    pairs."""
    size = len(lst.partner)
    state = np.zeros((size, V2_PAIR_COLUMNS))
    reverse = np.zeros(size, dtype=np.int64)
    places = lst.slot[:n_pairs]
    state[:n_pairs, XI:XI + 3] = lst.state[:n_pairs, XI:XI + 3]
    state[:n_pairs, V2_FORCE:V2_FORCE + 3] = -lst.share[places, 0:3]
    state[:n_pairs, V2_TORQUE_B:V2_TORQUE_B + 3] = lst.share[places, 3:6]
    state[:n_pairs, V2_FN] = lst.state[:n_pairs, FN]
    reverse[places] = np.arange(n_pairs)
    return {"first": lst.first.copy(), "partner": lst.partner.copy(),
            "touching": lst.touching.copy(), "state": state, "rev_first": lst.rev_first.copy(),
            "reverse": reverse}


def pairs_from_v2(saved: dict[str, np.ndarray], n_pairs: int) -> Verlet:
    """The list from checkpoint format 2's layout (the inverse of :func:`pairs_v2`);
    ``n_pairs`` pairs are in use."""
    first = np.array(saved["first"], dtype=np.int64)
    partner = np.array(saved["partner"], dtype=np.int64)
    old = np.asarray(saved["state"], dtype=np.float64)
    reverse = np.asarray(saved["reverse"], dtype=np.int64)
    if old.ndim != 2 or old.shape[1] != V2_PAIR_COLUMNS or len(old) != len(partner):
        raise ValueError(f"pairs state has shape {old.shape}, expected ({len(partner)}, "
                         f"{V2_PAIR_COLUMNS}) (checkpoint format 2)")
    lst = new_list(len(first) - 1, len(partner))
    lst.first[:] = first
    lst.partner[:] = partner
    lst.touching[:] = np.asarray(saved["touching"], dtype=np.int8)
    lst.rev_first[:] = np.asarray(saved["rev_first"], dtype=np.int64)
    on = (lst.touching[:n_pairs] != 0)[:, None]  # a pair that does not touch keeps zeros
    lst.state[:n_pairs, XI:XI + 3] = np.where(on, old[:n_pairs, XI:XI + 3], 0.0)
    lst.state[:n_pairs, FN] = np.where(on[:, 0], old[:n_pairs, V2_FN], 0.0)
    lst.slot[reverse[:n_pairs]] = np.arange(n_pairs)
    places = lst.slot[:n_pairs]
    lst.share[places, 0:3] = np.where(on, -old[:n_pairs, V2_FORCE:V2_FORCE + 3], 0.0)
    lst.share[places, 3:6] = np.where(on, old[:n_pairs, V2_TORQUE_B:V2_TORQUE_B + 3], 0.0)
    return lst


class CellGrid:
    """Scratch arrays of the cell grid for up to ``capacity`` particles.

    ``cell_size`` (m) is the largest list distance (2 r_max + skin); ``y_period`` the
    periodic width; ``origin`` receives each particle's index before a re-sort.
    """

    def __init__(self, capacity: int, cell_size: float, y_period: float | None,
                 y_origin: float = 0.0):
        self.cell_size = float(cell_size)
        self.period = float(y_period or 0.0)
        self.y_origin = float(y_origin)
        self.grid_f = np.zeros(6)
        self.grid_i = np.ones(3, dtype=np.int64)
        self.resize(capacity)

    def resize(self, capacity: int) -> None:
        self.cell_of = np.zeros(capacity, dtype=np.int64)
        self.order = np.zeros(capacity, dtype=np.int64)
        self.origin = np.zeros(capacity, dtype=np.int64)
        self.cell_start = np.zeros(8 * capacity + 4097, dtype=np.int64)

    def build(self, pos: np.ndarray, n: int) -> None:
        build_cells(pos, n, self.cell_size, self.period, self.y_origin, self.grid_f,
                    self.grid_i, self.cell_of, self.cell_start, self.order)

