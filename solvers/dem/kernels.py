"""numba kernels of the DEM time step: forces, velocity-Verlet integration, bookkeeping.

One step (kick-drift-kick velocity Verlet for translation and rotation):

1. half kick of free particles with last step's forces and torques, drift of all
   particles (inlet-zone particles move kinematically at their inlet velocity), and the
   largest displacement since the last neighbour-list build;
2. inlet rows spawned (:mod:`solvers.dem.inlet`), inlet particles released at x_min (or
   once a free particle touched them), domain entries/exits counted and particles past the
   outflow marked ``REMOVED`` (dropped from the arrays at the next list build or when the
   kernel returns);
3. the half Verlet list (:mod:`solvers.dem.neighbours`) rebuilt if particles were added
   or one moved more than half the skin, the arrays re-sorted by cell at such a build once
   ``RESORT`` steps have passed, the mirror images chosen there and refilled from their
   sources every step (:mod:`solvers.dem.mirror`);
4. contact forces in two parallel passes without atomics: each listed pair is evaluated
   once by its first particle a, which adds it to its own force and stores b's share in
   the list (:func:`pair_forces`); then each particle adds its shares as b in a fixed
   order, its wall contacts, and takes the second half kick (:func:`particle_forces`).
   Every sum runs in an order fixed by the list, so results do not depend on the thread
   count.

Every parameter arrives as an argument (``params`` holds the scalars, indices below);
particle arrays come as one :class:`~solvers.dem.fields.Particles` tuple. The step loop
allocates only at list builds (the scan's slab, the list's arrays when it outgrows them)
and re-sorts. Status codes report a blow-up or a full particle array back to Python, which
raises the error or grows the arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literal_unroll, njit, prange

from .contact import contact_force
from .contact import rolling_torque as _rolling
from .fields import FN, PAIR_COLUMNS, SHARE_COLUMNS, XI
from .mirror import fill_images, select_images
from .neighbours import build_cells, build_list
from .prism_walls import prism_forces
from .walls import wall_response

SAFE_FASTMATH = {"contract", "arcp", "nsz"}
"""LLVM fast-math flags of the force passes: fused multiply-adds, reciprocals for divisions
and no signed zeros. Each changes the rounding of single operations the same way wherever
they run, never the order of a sum or the treatment of NaN and infinity (the blow-up
checks rely on it), so results stay independent of the thread count."""

# -- scalar parameters (indices into ``params``) --------------------------------
GX, GY, GZ = 0, 1, 2
E_STAR, G_STAR, C_DAMP, MU_PP, MUR_PP = 3, 4, 5, 6, 7
Y_PERIOD = 8          # periodic width in y (0: not periodic)
DRAG, AIR_RHO, AIR_MU = 9, 10, 11
MAX_OVERLAP = 12      # largest overlap / radius tolerated
X_RELEASE = 13        # inlet-zone particles become free here (x_min)
DOM_X0, DOM_X1, DOM_Y0, DOM_Y1 = 14, 15, 16, 17   # the counted domain
KEEP_X0, KEEP_X1, KEEP_Y0, KEEP_Y1, KEEP_Z0, KEEP_Z1 = 18, 19, 20, 21, 22, 23  # removal box
Y_ORIGIN = 24         # y of the periodic origin
SKIN = 25             # neighbour-list skin, m
CELL_SIZE = 26        # smallest cell of the list build, m (2 r_max + skin)
RESORT = 27           # steps between re-sorts of the arrays by cell (at list builds)
N_PARAMS = 28

# -- integer counters ------------------------------------------------------------
(N, NEXT_ID, N_INSERTED, N_REMOVED, N_ENTERED, N_LEFT, STATUS, WHO, STEPS, N_GONE, LISTED,
 BUILDS, SINCE_SORT, N_IMAGES) = range(14)
N_COUNTERS = 14
"""N counts the array slots in use (removed particles included until they are dropped),
N_GONE the removed ones still in the arrays, LISTED the particles the list covers (-1:
no valid list), BUILDS the list builds so far, SINCE_SORT steps since the last re-sort,
N_IMAGES the mirror images in the rows after the N particles (:mod:`solvers.dem.mirror`)."""
# -- float state --------------------------------------------------------------------
MASS_ENTERED, MASS_LEFT = 0, 1
FRAME_U = 2           # (3) velocity of the list's reference frame, m/s
FRAME_SHIFT = 5       # (3) how far that frame moved since the build, m
N_FLOATS = 8

# -- ``driven`` codes: 0 free; kinematic particles ------------------------------------
INLET, TOUCHED, FIXED, REMOVED = 1, 2, 3, 4
"""In the inlet zone; inlet particle a free one touched (released next step); glued;
past the outflow (no longer simulated, dropped at the next list build)."""

# -- status codes ------------------------------------------------------------------
OK, NEED_CAPACITY, OVERLAP, NOT_FINITE, TOO_FAST = 0, 1, 2, 3, 4

# -- inlet parameters (indices into ``inlet_params``) ---------------------------------
(IN_ON, IN_SPACING, IN_JITTER, IN_X_SPAWN, IN_V0, IN_D_LO, IN_D_HI, IN_DENSITY, IN_Y_LO, IN_Y_HI,
 IN_MEAN_MASS, IN_JAM_RELEASE) = range(12)


@njit(cache=True, inline="always")
def _uniform(rng):
    """Uniform float in [0, 1) from a splitmix64 state held in ``rng[0]``."""
    rng[0] += np.uint64(0x9E3779B97F4A7C15)
    z = rng[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _wrap(dy, period):
    """The minimum-image y separation (unchanged without a period)."""
    if period > 0.0:
        half = 0.5 * period
        if dy > half:
            dy -= period
        elif dy < -half:
            dy += period
    return dy


@njit(cache=True, parallel=True)
def kick_drift(n, dt, p, period, frame):
    """Half kick of free particles, a full drift of every particle; returns the largest
    squared displacement since the list build relative to the list's moving frame, m^2."""
    h = 0.5 * dt
    pos, vel, omg, frc, trq, ref = p.pos, p.vel, p.omg, p.frc, p.trq, p.ref
    driven, inv_mass, inv_inertia = p.driven, p.inv_mass, p.inv_inertia
    for k in range(3):
        frame[FRAME_SHIFT + k] += dt * frame[FRAME_U + k]
    sx, sy, sz = frame[FRAME_SHIFT], frame[FRAME_SHIFT + 1], frame[FRAME_SHIFT + 2]
    moved = 0.0
    for i in prange(n):
        d = driven[i]
        if d == 0:
            for k in range(3):
                vel[i, k] += h * frc[i, k] * inv_mass[i]
                omg[i, k] += h * trq[i, k] * inv_inertia[i]
        for k in range(3):
            pos[i, k] += dt * vel[i, k]
        if d != REMOVED:
            ex = pos[i, 0] - ref[i, 0] - sx
            ey = _wrap(pos[i, 1] - ref[i, 1] - sy, period)
            ez = pos[i, 2] - ref[i, 2] - sz
            moved = max(moved, ex * ex + ey * ey + ez * ez)
    return moved


@njit(cache=True, inline="always")
def _body_force(i, vel, mass, rad, params):
    """Gravity and (optionally) still-air drag on particle i, N."""
    m = mass[i]
    fx, fy, fz = m * params[GX], m * params[GY], m * params[GZ]
    if params[DRAG] > 0.0:
        vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed > 0.0:
            air_rho, air_mu = params[AIR_RHO], params[AIR_MU]
            d = 2.0 * rad[i]
            re = air_rho * speed * d / air_mu
            if re < 1000.0:
                f_d = 3.0 * math.pi * air_mu * d * speed * (1.0 + 0.15 * re**0.687)
            else:
                f_d = 0.5 * air_rho * 0.44 * 0.25 * math.pi * d * d * speed * speed
            fx -= f_d * vx / speed
            fy -= f_d * vy / speed
            fz -= f_d * vz / speed
    return fx, fy, fz


@njit(cache=True, inline="always")
def _separate(k, touching, state, share, slot):
    """Pair k no longer touches: clear its history and b's share (written only once, when
    the contact ends)."""
    if touching[k] != 0:
        touching[k] = 0
        for c in range(PAIR_COLUMNS):
            state[k, c] = 0.0
        m = np.uint64(slot[k])
        for c in range(SHARE_COLUMNS):
            share[m, c] = 0.0


@njit(cache=True, inline="always")
def _pair(a, b, k, dx, dy, dz, dist2, reach, pos, vel, omg, rad, mass, inv_inertia, driven,
          touching, state, share, slot, e_star, g_star, c_damp, mu, mu_r, dt):
    """Evaluate the touching pair k = (a, b) (separation (dx, dy, dz), its square dist2,
    reach = r_a + r_b): update its state, store b's share and return (overlap / smaller
    radius, force on a (3), torque on a (3))."""
    r_a, r_b = rad[a], rad[b]
    dist = math.sqrt(dist2)
    inv_dist = 1.0 / dist
    nx, ny, nz = dx * inv_dist, dy * inv_dist, dz * inv_dist
    delta = reach - dist
    arm_a = r_a - 0.5 * delta
    arm_b = r_b - 0.5 * delta
    wx = arm_a * omg[a, 0] + arm_b * omg[b, 0]
    wy = arm_a * omg[a, 1] + arm_b * omg[b, 1]
    wz = arm_a * omg[a, 2] + arm_b * omg[b, 2]
    vx = vel[a, 0] - vel[b, 0] + (wy * nz - wz * ny)
    vy = vel[a, 1] - vel[b, 1] + (wz * nx - wx * nz)
    vz = vel[a, 2] - vel[b, 2] + (wx * ny - wy * nx)
    m_a, m_b = mass[a], mass[b]
    f_n, ftx, fty, ftz = contact_force(
        nx, ny, nz, delta, vx, vy, vz, r_a * r_b / reach, m_a * m_b / (m_a + m_b),
        e_star, g_star, c_damp, mu, state, k, XI, dt)
    fx, fy, fz = ftx - f_n * nx, fty - f_n * ny, ftz - f_n * nz
    # n x f_t: the tangential force's torque per unit arm, the same on a and on b
    cx = ny * ftz - nz * fty
    cy = nz * ftx - nx * ftz
    cz = nx * fty - ny * ftx
    tax = tay = taz = tbx = tby = tbz = 0.0
    if driven[a] == 0:
        tax, tay, taz = _rolling(a, omg, nx, ny, nz, f_n, arm_a, mu_r, inv_inertia, dt)
    if driven[b] == 0:
        tbx, tby, tbz = _rolling(b, omg, nx, ny, nz, f_n, arm_b, mu_r, inv_inertia, dt)
    touching[k] = 1
    state[k, FN] = f_n
    m = np.uint64(slot[k])
    share[m, 0] = -fx
    share[m, 1] = -fy
    share[m, 2] = -fz
    share[m, 3] = arm_b * cx + tbx
    share[m, 4] = arm_b * cy + tby
    share[m, 5] = arm_b * cz + tbz
    return (delta / min(r_a, r_b), fx, fy, fz,
            arm_a * cx + tax, arm_a * cy + tay, arm_a * cz + taz)


@njit(cache=True, parallel=True, fastmath=SAFE_FASTMATH)
def pair_forces(n, dt, p, lst, params):
    """First force pass: body forces and every listed pair, evaluated once by its first
    particle a (a's force and torque in ``p.frc``/``p.trq``, b's share in the list). The
    distance test comes first and alone decides a pair out of contact; only pairs in
    contact (or just leaving it) are written."""
    # the fields are unpacked before the parallel loop: numba drops writes made through a
    # named tuple's attribute inside a prange body
    pos, vel, omg, rad, mass, inv_inertia = p.pos, p.vel, p.omg, p.rad, p.mass, p.inv_inertia
    driven, worst_of, frc, trq = p.driven, p.worst, p.frc, p.trq
    first, partner, touching, state = lst.first, lst.partner, lst.touching, lst.state
    slot, share = lst.slot, lst.share
    period = params[Y_PERIOD]
    e_star, g_star, c_damp = params[E_STAR], params[G_STAR], params[C_DAMP]
    mu, mu_r = params[MU_PP], params[MUR_PP]
    for i in prange(n):
        a = np.uint64(i)  # unsigned indices: no negative-index wraparound in the hot loop
        da = driven[a]
        fx = fy = fz = tx = ty = tz = 0.0
        if da == 0:
            fx, fy, fz = _body_force(a, vel, mass, rad, params)
        worst = 0.0
        xa, ya, za, r_a = pos[a, 0], pos[a, 1], pos[a, 2], rad[a]
        for kk in range(first[a], first[a + np.uint64(1)]):
            k = np.uint64(kk)
            b = np.uint64(partner[k])
            dx = pos[b, 0] - xa
            dy = _wrap(pos[b, 1] - ya, period)
            dz = pos[b, 2] - za
            reach = r_a + rad[b]
            dist2 = dx * dx + dy * dy + dz * dz
            if dist2 >= reach * reach or dist2 == 0.0:
                _separate(k, touching, state, share, slot)
                continue
            db = driven[b]
            if (da != 0 and db != 0) or da == REMOVED or db == REMOVED:
                _separate(k, touching, state, share, slot)
                continue
            ratio, pfx, pfy, pfz, ptx, pty, ptz = _pair(
                a, b, k, dx, dy, dz, dist2, reach, pos, vel, omg, rad, mass, inv_inertia,
                driven, touching, state, share, slot, e_star, g_star, c_damp, mu, mu_r, dt)
            worst = max(worst, ratio)
            if db == INLET:
                driven[b] = TOUCHED  # released next step; only INLET -> TOUCHED is written
            elif da == INLET:
                driven[a] = TOUCHED
            fx += pfx
            fy += pfy
            fz += pfz
            tx += ptx
            ty += pty
            tz += ptz
        worst_of[a] = worst
        frc[a, 0] = fx
        frc[a, 1] = fy
        frc[a, 2] = fz
        trq[a, 0] = tx
        trq[a, 1] = ty
        trq[a, 2] = tz


@njit(cache=True, inline="always")
def _wall(i, w, pos, vel, omg, rad, mass, inv_inertia, wxi, wfn, wft, planes, cylinders,
          mu, mu_r, params, dt):
    """Particle i against wall w (planes first, then cylinders): stores the wall contact's
    state and returns (overlap / radius, force (3), torque (3)), zeros when apart."""
    r_i = rad[i]
    n_planes = planes.shape[0]
    if w < n_planes:
        gap = (planes[w, 0] * pos[i, 0] + planes[w, 1] * pos[i, 1] + planes[w, 2] * pos[i, 2]
               - planes[w, 3])
        nx, ny, nz = -planes[w, 0], -planes[w, 1], -planes[w, 2]
        r_star = r_i
    else:
        q = w - n_planes
        ex = pos[i, 0] - cylinders[q, 0]
        ey = pos[i, 1] - cylinders[q, 1]
        rho = math.sqrt(ex * ex + ey * ey)
        gap = rho - cylinders[q, 2]
        nx, ny, nz = 1.0, 0.0, 0.0
        if rho > 0.0:
            nx, ny = -ex / rho, -ey / rho
        r_star = r_i * cylinders[q, 2] / (r_i + cylinders[q, 2])
    delta = r_i - gap
    if delta <= 0.0:
        if wfn[i, w] != 0.0 or wxi[i, w, 0] != 0.0 or wxi[i, w, 1] != 0.0 or wxi[i, w, 2] != 0.0:
            for c in range(3):
                wxi[i, w, c] = 0.0
                wft[i, w, c] = 0.0
            wfn[i, w] = 0.0
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return wall_response(i, w, nx, ny, nz, delta, r_star, mu[w], mu_r[w], vel, omg, rad,
                         mass, inv_inertia, wxi, wfn, wft, params[E_STAR], params[G_STAR],
                         params[C_DAMP], dt)


@njit(cache=True, parallel=True, fastmath=SAFE_FASTMATH)
def particle_forces(n, dt, kick_dt, p, lst, walls, params):
    """Second force pass: each free particle adds its shares as b of the listed pairs (in
    list order, one contiguous sweep), then its wall contacts, and is kicked by ``kick_dt``
    (a half step; 0 for a force evaluation only). Returns the largest overlap / radius of
    any particle."""
    pos, vel, omg, rad, mass, inv_inertia = p.pos, p.vel, p.omg, p.rad, p.mass, p.inv_inertia
    driven, worst_of, frc, trq, inv_mass = p.driven, p.worst, p.frc, p.trq, p.inv_mass
    wxi, wfn, wft, wkey = p.wxi, p.wfn, p.wft, p.wkey  # unpacked: see pair_forces
    rev_first, share = lst.rev_first, lst.share
    planes, cylinders, mu, mu_r = walls.planes, walls.cylinders, walls.mu, walls.mu_r
    pv, pnxt, pprv, pface, pconvex = (walls.prisms.vert, walls.prisms.nxt, walls.prisms.prv,
                                      walls.prisms.face, walls.prisms.convex)
    pprism, pmu, pmu_r, pgrid = (walls.prisms.prism, walls.prisms.mu, walls.prisms.mu_r,
                                 walls.prisms.grid)
    pstart, pitems, slots = walls.prisms.start, walls.prisms.items, walls.prisms.slots
    n_walls = mu.shape[0]
    e_star, g_star, c_damp = params[E_STAR], params[G_STAR], params[C_DAMP]
    worst_all = 0.0
    for j in prange(n):
        i = np.uint64(j)  # unsigned indices: no negative-index wraparound in the hot loop
        worst = worst_of[i]  # its own pairs'
        if driven[i] != 0:
            for c in range(3):
                frc[i, c] = 0.0
                trq[i, c] = 0.0
        else:
            fx, fy, fz = frc[i, 0], frc[i, 1], frc[i, 2]
            tx, ty, tz = trq[i, 0], trq[i, 1], trq[i, 2]
            for mm in range(rev_first[i], rev_first[i + np.uint64(1)]):  # zero unless touching
                m = np.uint64(mm)
                fx += share[m, 0]
                fy += share[m, 1]
                fz += share[m, 2]
                tx += share[m, 3]
                ty += share[m, 4]
                tz += share[m, 5]
            for w in range(n_walls):
                ratio, wfx, wfy, wfz, wtx, wty, wtz = _wall(
                    i, w, pos, vel, omg, rad, mass, inv_inertia, wxi, wfn, wft, planes,
                    cylinders, mu, mu_r, params, dt)
                worst = max(worst, ratio)
                fx += wfx
                fy += wfy
                fz += wfz
                tx += wtx
                ty += wty
                tz += wtz
            if slots > 0:
                ratio, wfx, wfy, wfz, wtx, wty, wtz = prism_forces(
                    i, n_walls, pos, vel, omg, rad, mass, inv_inertia, wxi, wfn, wft, wkey, pv,
                    pnxt, pprv, pface, pconvex, pprism, pmu, pmu_r, pgrid, pstart, pitems, slots,
                    e_star, g_star, c_damp, dt)
                worst = max(worst, ratio)
                fx += wfx
                fy += wfy
                fz += wfz
                tx += wtx
                ty += wty
                tz += wtz
            worst_of[i] = worst
            frc[i, 0] = fx
            frc[i, 1] = fy
            frc[i, 2] = fz
            trq[i, 0] = tx
            trq[i, 1] = ty
            trq[i, 2] = tz
            h_m, h_i = kick_dt * inv_mass[i], kick_dt * inv_inertia[i]
            vel[i, 0] += h_m * fx
            vel[i, 1] += h_m * fy
            vel[i, 2] += h_m * fz
            omg[i, 0] += h_i * tx
            omg[i, 1] += h_i * ty
            omg[i, 2] += h_i * tz
        worst_all = max(worst_all, worst)
    return worst_all


@njit(cache=True)
def spawn_rows(dt, inlet_params, layer_z, layer_u, layer_fill, layer_phase, layer_acc,
               layer_blocked, row_y, rng, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia, pid,
               driven, in_domain, wxi, counters):
    """Advance each inlet layer's conveyor by ``dt`` and append the rows that are due.

    Layer k carries rows spaced ``IN_SPACING`` downslope at speed ``layer_u[k]``; a row is
    appended each time the last one has moved one spacing. It takes parcels (diameters from
    ``rng``) while the next one's mass fits in what the layer owes, ``layer_acc[k]`` mean
    masses, raised by ``layer_fill[k]`` x the row's places per row; a parcel that does not
    fit is drawn again first next time. Its cross-slope positions are a random hard-rod
    configuration on the span (:mod:`solvers.dem.inlet`, scratch ``row_y``), downslope and
    normal positions jittered by at most ``IN_JITTER``. Rows of layers marked in
    ``layer_blocked`` are skipped (the inlet is choked there).
    """
    if inlet_params[IN_ON] == 0.0:
        return
    spacing = inlet_params[IN_SPACING]
    jitter = inlet_params[IN_JITTER]
    x_spawn = inlet_params[IN_X_SPAWN]
    v0 = inlet_params[IN_V0]
    d_lo, d_hi = inlet_params[IN_D_LO], inlet_params[IN_D_HI]
    density = inlet_params[IN_DENSITY]
    y_lo, y_hi = inlet_params[IN_Y_LO], inlet_params[IN_Y_HI]
    mean_mass = inlet_params[IN_MEAN_MASS]
    n_row = row_y.shape[0]
    for k in range(layer_z.shape[0]):
        layer_phase[k] += layer_u[k] * dt
        while layer_phase[k] >= spacing:
            layer_phase[k] -= spacing
            if layer_blocked[k] != 0:
                continue
            x_row = x_spawn + layer_phase[k]
            layer_acc[k] += layer_fill[k] * n_row
            first = counters[N]
            count = 0
            while count < n_row:
                state = rng[0]
                d = d_lo + (d_hi - d_lo) * _uniform(rng) if d_hi > d_lo else d_lo
                m_i = density * math.pi / 6.0 * d * d * d
                if m_i / mean_mass > layer_acc[k] + 1e-9:
                    rng[0] = state
                    break
                layer_acc[k] -= m_i / mean_mass
                rad[first + count] = 0.5 * d
                mass[first + count] = m_i
                count += 1
            for m in range(count):
                row_y[m] = _uniform(rng)
            row_y[:count].sort()
            free = (y_hi - y_lo) - count * spacing
            for m in range(count):
                i = first + m
                counters[N] += 1
                pos[i, 0] = x_row + jitter * (2.0 * _uniform(rng) - 1.0)
                pos[i, 1] = y_lo + free * row_y[m] + spacing * (m + 0.5)
                pos[i, 2] = layer_z[k] + jitter * (2.0 * _uniform(rng) - 1.0)
                vel[i, 0] = layer_u[k]
                vel[i, 1] = v0
                vel[i, 2] = 0.0
                for c in range(3):
                    omg[i, c] = 0.0
                    frc[i, c] = 0.0
                    trq[i, c] = 0.0
                r_i = rad[i]
                inv_mass[i] = 1.0 / mass[i]
                inv_inertia[i] = 1.0 / (0.4 * mass[i] * r_i * r_i)
                pid[i] = counters[NEXT_ID]
                counters[NEXT_ID] += 1
                driven[i] = INLET
                in_domain[i] = 0
                for w in range(wxi.shape[1]):
                    for c in range(3):
                        wxi[i, w, c] = 0.0
                counters[N_INSERTED] += 1


@njit(cache=True)
def _reorder(p, order, m):
    """Keep particles ``order[:m]``, in that order, in slots 0..m-1 of every array."""
    keep = order[:m].copy()
    for arr in literal_unroll(p):
        arr[:m] = arr[keep]


@njit(cache=True)
def _fill_holes(p, n, origin):
    """Drop the ``REMOVED`` particles among 0..n-1 by moving the last kept particles into
    their slots (the others stay where they are), set ``origin[i]`` to the slot particle i
    came from and return the number kept. Costs O(removed), where a re-sort moves every
    particle: at an outlet a few hundred leave between list builds of a million."""
    for i in range(n):
        origin[i] = i
    lo, hi = 0, n
    while True:
        while hi > 0 and p.driven[hi - 1] == REMOVED:
            hi -= 1
        while lo < hi and p.driven[lo] != REMOVED:
            lo += 1
        if lo >= hi:
            return hi
        hi -= 1
        _copy_particle(p, hi, lo)
        origin[lo] = hi
        lo += 1


@njit(cache=True)
def _copy_particle(p, src, dst):
    """Copy particle ``src``'s row of every array to slot ``dst``."""
    for arr in literal_unroll(p):
        arr[dst] = arr[src]


@njit(cache=True)
def rebuild(p, lst, spare, cell_of, cell_start, order, origin, grid_f, grid_i, params,
            counters, frame, mirrors, images):
    """Drop removed particles (re-sorting the arrays by cell when ``RESORT`` steps have
    passed, else filling their slots from the end), choose the mirror images (planes
    ``mirrors``, :mod:`solvers.dem.mirror`) and build the half Verlet list (contact history
    carried over); returns (new list, spare list)."""
    n = counters[N]
    period, y_origin, cell = params[Y_PERIOD], params[Y_ORIGIN], params[CELL_SIZE]
    resort = counters[SINCE_SORT] >= params[RESORT] or counters[LISTED] < 0
    if resort:
        build_cells(p.pos, n, cell, period, y_origin, grid_f, grid_i, cell_of, cell_start,
                    order)
        m = 0
        for s in range(n):
            i = order[s]
            if p.driven[i] != REMOVED:
                origin[m] = i
                m += 1
        _reorder(p, origin, m)
        counters[SINCE_SORT] = 0
    else:
        m = _fill_holes(p, n, origin)
    counters[N] = m
    counters[N_GONE] = 0
    old_listed = counters[LISTED]
    if old_listed < 0:
        for i in range(m):
            origin[i] = -1
    n_images = 0
    if mirrors.shape[0] > 0:
        n_images = select_images(p, m, mirrors, cell, images, counters[N_IMAGES], origin,
                                 old_listed)
    counters[N_IMAGES] = n_images
    build_cells(p.pos, m + n_images, cell, period, y_origin, grid_f, grid_i, cell_of,
                cell_start, order)
    new = build_list(m, p.pos, p.rad, params[SKIN], period, cell_of, cell_start, order, grid_i,
                     spare, lst, origin, max(old_listed, 0))
    counters[LISTED] = m
    counters[BUILDS] += 1
    mean = np.zeros(3)
    free = 0
    for i in range(m):
        for c in range(3):
            p.ref[i, c] = p.pos[i, c]
        if p.driven[i] == 0:
            free += 1
            for c in range(3):
                mean[c] += p.vel[i, c]
    for c in range(3):
        frame[FRAME_U + c] = mean[c] / free if free else 0.0
        frame[FRAME_SHIFT + c] = 0.0
    if mirrors.shape[0] > 0:
        frame[FRAME_U + 1] = 0.0  # the mirror-symmetric frame (see solvers.dem.mirror)
    return new, lst


@njit(cache=True)
def initial_forces(dt, p, lst, spare, walls, cell_of, cell_start, order, origin, grid_f,
                   grid_i, params, counters, frame, mirrors, images):
    """List build and forces at the initial state for the first half kick (no tangential
    displacement is kept from this zero-length step); returns (list, spare)."""
    lst, spare = rebuild(p, lst, spare, cell_of, cell_start, order, origin, grid_f, grid_i,
                         params, counters, frame, mirrors, images)
    n = counters[N]
    pair_forces(n, dt, p, lst, params)
    particle_forces(n, dt, 0.0, p, lst, walls, params)
    for k in range(lst.first[n]):
        for c in range(3):
            lst.state[k, XI + c] = 0.0
    p.wxi[:n] = 0.0
    return lst, spare


ENTERED, LEFT, GONE, BAD, RELEASED = 1, 2, 4, 8, 16
"""Bookkeeping events of a particle in one step (bits of ``events``)."""


@njit(cache=True, parallel=True)
def _mark(n, dt, p, params, inlet_params, layer_blocked, events):
    """The per-particle part of :func:`bookkeep`, in parallel: wraps y, writes each
    particle's events and returns whether any particle is non-finite or too fast. (Writes
    other than ``events`` and the wrapped y are left to the serial pass: numba miscompiled
    a release written here.)"""
    pos, vel, rad, driven, in_domain = p.pos, p.vel, p.rad, p.driven, p.in_domain
    period, y_origin, x_release = params[Y_PERIOD], params[Y_ORIGIN], params[X_RELEASE]
    n_layers = layer_blocked.shape[0]
    spacing = inlet_params[IN_SPACING]
    entry = inlet_params[IN_X_SPAWN] + 1.5 * spacing
    jam = inlet_params[IN_JAM_RELEASE] != 0.0
    bad = 0
    for i in prange(n):
        d = driven[i]
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        v2 = vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2
        ok = (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(v2)
              and v2 * dt * dt <= rad[i] ** 2)
        wrapped = y
        if period > 0.0 and not (y_origin <= y < y_origin + period):
            wrapped = y_origin + (y - y_origin) % period
        if ok and wrapped != y:
            pos[i, 1] = wrapped
        release = (d == TOUCHED and jam) or ((d == INLET or d == TOUCHED) and x >= x_release)
        free = d == 0 or release
        if jam and ok and free and n_layers > 0 and x < entry:
            k = int(z / spacing)
            for kk in range(max(k - 1, 0), min(k + 2, n_layers)):
                layer_blocked[kk] = 1  # only ever set to 1 here: order-free
        keep = (params[KEEP_X0] <= x <= params[KEEP_X1]
                and params[KEEP_Y0] <= wrapped <= params[KEEP_Y1]
                and params[KEEP_Z0] <= z <= params[KEEP_Z1])
        inside = (keep and free and params[DOM_X0] <= x <= params[DOM_X1]
                  and params[DOM_Y0] <= wrapped <= params[DOM_Y1])
        ev = RELEASED if release else 0
        if inside and in_domain[i] == 0:
            ev |= ENTERED
        elif not inside and in_domain[i] != 0:
            ev |= LEFT
        if not keep:
            ev |= GONE
        if not ok:
            ev = BAD
        if d == REMOVED:
            ev = 0
        events[i] = ev
        bad = max(bad, ev & BAD)
    return bad != 0


@njit(cache=True)
def bookkeep(dt, p, params, counters, masses, inlet_params, layer_blocked):
    """Release inlet particles at x_min or once a free particle touched them (so a jam
    backing up into the inlet zone is not rammed), mark inlet layers whose entry free
    particles occupy (``layer_blocked``: their rows are skipped), wrap periodic y, count
    domain entries and exits, and mark particles outside the kept region ``REMOVED``.
    Flags a non-finite state and any particle moving more than its radius per step
    (contacts would be missed). The counts and masses are summed in index order."""
    layer_blocked[:] = 0
    n = counters[N]
    events = p.events
    if _mark(n, dt, p, params, inlet_params, layer_blocked, events):
        for i in range(n):
            if events[i] & BAD:
                v = p.vel[i]
                finite = math.isfinite(p.pos[i, 0] + p.pos[i, 1] + p.pos[i, 2] + v[0] + v[1] + v[2])
                counters[STATUS] = TOO_FAST if finite else NOT_FINITE
                counters[WHO] = i
                return
    for i in range(n):
        ev = events[i]
        if ev == 0:
            continue
        if ev & RELEASED:
            p.driven[i] = 0
        if ev & ENTERED:
            counters[N_ENTERED] += 1
            masses[MASS_ENTERED] += p.mass[i]
            p.in_domain[i] = 1
        elif ev & LEFT:
            counters[N_LEFT] += 1
            masses[MASS_LEFT] += p.mass[i]
            p.in_domain[i] = 0
        if ev & GONE:
            p.driven[i] = REMOVED
            counters[N_REMOVED] += 1
            counters[N_GONE] += 1


@njit(cache=True)
def _first_overlap(n, worst, max_overlap, counters):
    """Flag the first particle whose overlap exceeds the limit."""
    for i in range(n):
        if worst[i] > max_overlap:
            counters[STATUS] = OVERLAP
            counters[WHO] = i
            return


@njit(cache=True)
def advance(n_steps, dt, max_spawn, p, lst, spare, walls, cell_of, cell_start, order, origin,
            grid_f, grid_i, params, counters, floats, inlet_params, layer_z, layer_u,
            layer_fill, layer_phase, layer_acc, layer_blocked, row_y, rng, mirrors, images):
    """Take up to ``n_steps`` steps of ``dt`` s; stops early with a status in ``counters``.
    Returns the (possibly rebuilt or grown) (list, spare list). Every particle may have an
    image in each mirror plane, so the arrays keep room for them."""
    capacity = p.pos.shape[0] // (1 + mirrors.shape[0])
    period = params[Y_PERIOD]
    half_skin2 = (0.5 * params[SKIN]) ** 2
    counters[STATUS] = OK
    for _ in range(n_steps):
        if inlet_params[IN_ON] != 0.0 and counters[N] + max_spawn > capacity:
            if counters[N_GONE] > 0:
                lst, spare = rebuild(p, lst, spare, cell_of, cell_start, order, origin, grid_f,
                                     grid_i, params, counters, floats, mirrors, images)
            if counters[N] + max_spawn > capacity:
                counters[STATUS] = NEED_CAPACITY
                return lst, spare
        moved = kick_drift(counters[N], dt, p, period, floats)
        spawn_rows(dt, inlet_params, layer_z, layer_u, layer_fill, layer_phase, layer_acc,
                   layer_blocked, row_y, rng, p.pos, p.vel, p.omg, p.frc, p.trq, p.rad,
                   p.mass, p.inv_mass, p.inv_inertia, p.pid, p.driven, p.in_domain, p.wxi,
                   counters)
        bookkeep(dt, p, params, counters, floats, inlet_params, layer_blocked)
        if counters[STATUS] != OK:
            return lst, spare
        counters[SINCE_SORT] += 1
        if moved > half_skin2 or counters[N] != counters[LISTED]:
            lst, spare = rebuild(p, lst, spare, cell_of, cell_start, order, origin, grid_f,
                                 grid_i, params, counters, floats, mirrors, images)
        n = counters[N]
        if counters[N_IMAGES] > 0:
            fill_images(p, n, counters[N_IMAGES], images, mirrors)
        pair_forces(n, dt, p, lst, params)
        worst = particle_forces(n, dt, 0.5 * dt, p, lst, walls, params)
        if worst > params[MAX_OVERLAP]:
            _first_overlap(n, p.worst, params[MAX_OVERLAP], counters)
            return lst, spare
        counters[STEPS] += 1
    if counters[N_GONE] > 0:
        lst, spare = rebuild(p, lst, spare, cell_of, cell_start, order, origin, grid_f, grid_i,
                             params, counters, floats, mirrors, images)
    return lst, spare
