"""numba kernels of the DEM time step: forces, velocity-Verlet integration, bookkeeping.

One step (kick-drift-kick velocity Verlet for translation and rotation):

1. half kick of free particles with last step's forces and torques, drift of all
   particles (inlet-zone particles move kinematically at their inlet velocity);
2. inlet rows spawned (:mod:`solvers.dem.inlet`), inlet particles released at x_min (or
   once a free particle touched them), domain entries/exits counted and particles past the
   outflow removed;
3. linked cells rebuilt (:mod:`solvers.dem.neighbours`) and contact forces evaluated per
   particle in parallel: each particle visits all its contacts itself (each pair is computed
   twice, bit-exactly antisymmetric), so no atomics are needed and the result does not
   depend on the thread count;
4. second half kick.

Every parameter arrives as an argument (``params`` holds the scalars, indices below);
nothing is allocated inside the step loop. Status codes report a blow-up or a full
particle array back to Python, which raises the error or grows the arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .contact import contact_force
from .neighbours import build_cells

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
N_PARAMS = 25

# -- integer counters ------------------------------------------------------------
N, NEXT_ID, N_INSERTED, N_REMOVED, N_ENTERED, N_LEFT, STATUS, WHO, STEPS = range(9)
N_COUNTERS = 9
# -- float accumulators ------------------------------------------------------------
MASS_ENTERED, MASS_LEFT = 0, 1

# -- ``driven`` codes: 0 free; kinematic particles ------------------------------------
INLET, TOUCHED, FIXED = 1, 2, 3
"""In the inlet zone; inlet particle a free one touched (released next step); glued."""

# -- status codes ------------------------------------------------------------------
OK, NEED_CAPACITY, OVERLAP, TOO_MANY_CONTACTS, NOT_FINITE, TOO_FAST = 0, 1, 2, 3, 4, 5

# -- inlet parameters (indices into ``inlet_params``) ---------------------------------
(IN_ON, IN_SPACING, IN_JITTER, IN_X_SPAWN, IN_V0, IN_D_LO, IN_D_HI, IN_DENSITY, IN_Y_LO, IN_Y_HI,
 IN_MEAN_MASS) = range(11)


@njit(cache=True, inline="always")
def _uniform(rng):
    """Uniform float in [0, 1) from a splitmix64 state held in ``rng[0]``."""
    rng[0] += np.uint64(0x9E3779B97F4A7C15)
    z = rng[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, parallel=True)
def kick_drift(n, dt, pos, vel, omg, frc, trq, inv_mass, inv_inertia, driven):
    """Half kick of free particles, then a full drift of every particle."""
    h = 0.5 * dt
    for i in prange(n):
        if driven[i] == 0:
            for k in range(3):
                vel[i, k] += h * frc[i, k] * inv_mass[i]
                omg[i, k] += h * trq[i, k] * inv_inertia[i]
        for k in range(3):
            pos[i, k] += dt * vel[i, k]


@njit(cache=True, parallel=True)
def kick(n, dt, vel, omg, frc, trq, inv_mass, inv_inertia, driven):
    """Second half kick of free particles."""
    h = 0.5 * dt
    for i in prange(n):
        if driven[i] == 0:
            for k in range(3):
                vel[i, k] += h * frc[i, k] * inv_mass[i]
                omg[i, k] += h * trq[i, k] * inv_inertia[i]


@njit(cache=True, inline="always")
def _rolling(i, omg, nx, ny, nz, f_n, arm, mu_r, inv_inertia, dt):
    """Constant rolling-friction torque on particle i at one contact (Eq. B8, capped)."""
    wn = omg[i, 0] * nx + omg[i, 1] * ny + omg[i, 2] * nz
    px = omg[i, 0] - wn * nx
    py = omg[i, 1] - wn * ny
    pz = omg[i, 2] - wn * nz
    wp = math.sqrt(px * px + py * py + pz * pz)
    if wp <= 0.0 or mu_r <= 0.0:
        return 0.0, 0.0, 0.0
    torque = mu_r * f_n * arm
    cap = wp / (inv_inertia[i] * dt)
    if torque > cap:
        torque = cap
    s = -torque / wp
    return s * px, s * py, s * pz


@njit(cache=True, inline="always")
def _add_contact(fx, fy, fz, tx, ty, tz, nx, ny, nz, f_n, ftx, fty, ftz, arm, rx, ry, rz):
    """Accumulated force and torque on a particle plus one contact's: the normal force f_n
    along -n, the tangential force ft at lever ``arm`` along n, and the rolling torque r."""
    fx += ftx - f_n * nx
    fy += fty - f_n * ny
    fz += ftz - f_n * nz
    tx += arm * (ny * ftz - nz * fty)
    ty += arm * (nz * ftx - nx * ftz)
    tz += arm * (nx * fty - ny * ftx)
    return fx, fy, fz, tx + rx, ty + ry, tz + rz


@njit(cache=True, parallel=True)
def contact_forces(n, dt, pos, vel, omg, frc, trq, rad, mass, inv_inertia, pid, driven,
                   cell_of, cell_start, order, grid_f, grid_i,
                   hid_old, hxi_old, hn_old, hid_new, hxi_new, hn_new, hfn, hft,
                   planes, cylinders, wall_mu, wall_mur, wxi, wfn, wft, params, worst):
    """Gravity, drag and every contact force and torque on each free particle.

    Writes ``frc``, ``trq``, the new contact lists (``hid_new``, ``hxi_new``, ``hn_new``:
    partner ids, tangential displacements, counts; ``hfn``, ``hft``: normal force magnitude
    and tangential force per contact), the wall contact state and ``worst`` (largest
    overlap / radius of each particle).
    """
    for i in prange(n):
        gx, gy, gz = params[GX], params[GY], params[GZ]
        e_star, g_star, c_damp = params[E_STAR], params[G_STAR], params[C_DAMP]
        mu_pp, mur_pp = params[MU_PP], params[MUR_PP]
        period = params[Y_PERIOD]
        half_period = 0.5 * period
        drag = params[DRAG] > 0.0
        air_rho, air_mu = params[AIR_RHO], params[AIR_MU]
        n_planes = planes.shape[0]
        n_cyl = cylinders.shape[0]
        capacity_k = hid_new.shape[1]
        hn_new[i] = 0
        worst[i] = 0.0
        if driven[i] != 0:
            for k in range(3):
                frc[i, k] = 0.0
                trq[i, k] = 0.0
            continue
        m_i = mass[i]
        r_i = rad[i]
        fx = m_i * gx
        fy = m_i * gy
        fz = m_i * gz
        tx = 0.0
        ty = 0.0
        tz = 0.0
        if drag:
            speed = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
            if speed > 0.0:
                d = 2.0 * r_i
                re = air_rho * speed * d / air_mu
                if re < 1000.0:
                    f_d = 3.0 * math.pi * air_mu * d * speed * (1.0 + 0.15 * re**0.687)
                else:
                    f_d = 0.5 * air_rho * 0.44 * 0.25 * math.pi * d * d * speed * speed
                fx -= f_d * vel[i, 0] / speed
                fy -= f_d * vel[i, 1] / speed
                fz -= f_d * vel[i, 2] / speed
        nc = 0
        nxc, nyc, nzc = grid_i[0], grid_i[1], grid_i[2]
        c = cell_of[i]
        cx = c % nxc
        cy = (c // nxc) % nyc
        cz = c // (nxc * nyc)
        x_first = max(cx - 1, 0)
        x_last = min(cx + 1, nxc - 1)
        y_reach = 0 if nyc == 1 else 1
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
                    j = order[idx]
                    if j == i:
                        continue
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    dz = pos[j, 2] - pos[i, 2]
                    if period > 0.0:
                        if dy > half_period:
                            dy -= period
                        elif dy < -half_period:
                            dy += period
                    reach = r_i + rad[j]
                    dist2 = dx * dx + dy * dy + dz * dz
                    if dist2 >= reach * reach or dist2 == 0.0:
                        continue
                    dist = math.sqrt(dist2)
                    nx = dx / dist
                    ny = dy / dist
                    nz = dz / dist
                    delta = reach - dist
                    r_j = rad[j]
                    ratio = delta / min(r_i, r_j)
                    if ratio > worst[i]:
                        worst[i] = ratio
                    if nc >= capacity_k:
                        nc += 1
                        continue
                    arm_i = r_i - 0.5 * delta
                    arm_j = r_j - 0.5 * delta
                    wx = arm_i * omg[i, 0] + arm_j * omg[j, 0]
                    wy = arm_i * omg[i, 1] + arm_j * omg[j, 1]
                    wz = arm_i * omg[i, 2] + arm_j * omg[j, 2]
                    vx = vel[i, 0] - vel[j, 0] + (wy * nz - wz * ny)
                    vy = vel[i, 1] - vel[j, 1] + (wz * nx - wx * nz)
                    vz = vel[i, 2] - vel[j, 2] + (wx * ny - wy * nx)
                    if driven[j] == INLET:
                        driven[j] = TOUCHED  # released next step
                    partner = pid[j]
                    hxi_new[i, nc, 0] = 0.0
                    hxi_new[i, nc, 1] = 0.0
                    hxi_new[i, nc, 2] = 0.0
                    for s in range(hn_old[i]):
                        if hid_old[i, s] == partner:
                            hxi_new[i, nc, 0] = hxi_old[i, s, 0]
                            hxi_new[i, nc, 1] = hxi_old[i, s, 1]
                            hxi_new[i, nc, 2] = hxi_old[i, s, 2]
                            break
                    m_j = mass[j]
                    r_star = r_i * r_j / (r_i + r_j)
                    m_star = m_i * m_j / (m_i + m_j)
                    f_n, ftx, fty, ftz = contact_force(
                        nx, ny, nz, delta, vx, vy, vz, r_star, m_star, e_star, g_star,
                        c_damp, mu_pp, hxi_new, i, nc, dt)
                    hid_new[i, nc] = partner
                    hfn[i, nc] = f_n
                    hft[i, nc, 0] = ftx
                    hft[i, nc, 1] = fty
                    hft[i, nc, 2] = ftz
                    nc += 1
                    rx, ry, rz = _rolling(i, omg, nx, ny, nz, f_n, arm_i, mur_pp,
                                          inv_inertia, dt)
                    fx, fy, fz, tx, ty, tz = _add_contact(fx, fy, fz, tx, ty, tz, nx, ny, nz, f_n,
                                                          ftx, fty, ftz, arm_i, rx, ry, rz)
        hn_new[i] = nc
        # walls: planes (normal into the particle side) and vertical cylinders
        for w in range(n_planes + n_cyl):
            if w < n_planes:
                gap = (planes[w, 0] * pos[i, 0] + planes[w, 1] * pos[i, 1]
                       + planes[w, 2] * pos[i, 2] - planes[w, 3])
                nx = -planes[w, 0]
                ny = -planes[w, 1]
                nz = -planes[w, 2]
                r_star = r_i
            else:
                q = w - n_planes
                ex = pos[i, 0] - cylinders[q, 0]
                ey = pos[i, 1] - cylinders[q, 1]
                rho = math.sqrt(ex * ex + ey * ey)
                gap = rho - cylinders[q, 2]
                if rho > 0.0:
                    nx = -ex / rho
                    ny = -ey / rho
                else:
                    nx = 1.0
                    ny = 0.0
                nz = 0.0
                r_star = r_i * cylinders[q, 2] / (r_i + cylinders[q, 2])
            delta = r_i - gap
            if delta <= 0.0:
                wxi[i, w, 0] = 0.0
                wxi[i, w, 1] = 0.0
                wxi[i, w, 2] = 0.0
                wfn[i, w] = 0.0
                wft[i, w, 0] = 0.0
                wft[i, w, 1] = 0.0
                wft[i, w, 2] = 0.0
                continue
            ratio = delta / r_i
            if ratio > worst[i]:
                worst[i] = ratio
            arm = r_i - delta
            wx = arm * omg[i, 0]
            wy = arm * omg[i, 1]
            wz = arm * omg[i, 2]
            vx = vel[i, 0] + (wy * nz - wz * ny)
            vy = vel[i, 1] + (wz * nx - wx * nz)
            vz = vel[i, 2] + (wx * ny - wy * nx)
            f_n, ftx, fty, ftz = contact_force(
                nx, ny, nz, delta, vx, vy, vz, r_star, m_i, e_star, g_star, c_damp,
                wall_mu[w], wxi, i, w, dt)
            wfn[i, w] = f_n
            wft[i, w, 0] = ftx
            wft[i, w, 1] = fty
            wft[i, w, 2] = ftz
            rx, ry, rz = _rolling(i, omg, nx, ny, nz, f_n, arm, wall_mur[w], inv_inertia, dt)
            fx, fy, fz, tx, ty, tz = _add_contact(fx, fy, fz, tx, ty, tz, nx, ny, nz, f_n,
                                                  ftx, fty, ftz, arm, rx, ry, rz)
        frc[i, 0] = fx
        frc[i, 1] = fy
        frc[i, 2] = fz
        trq[i, 0] = tx
        trq[i, 1] = ty
        trq[i, 2] = tz


@njit(cache=True)
def spawn_rows(dt, inlet_params, layer_z, layer_u, layer_fill, layer_phase, layer_acc,
               layer_blocked, row_y, rng, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia, pid,
               driven, in_domain, hn_cur, wxi, counters):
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
                hn_cur[i] = 0
                for w in range(wxi.shape[1]):
                    for c in range(3):
                        wxi[i, w, c] = 0.0
                counters[N_INSERTED] += 1


@njit(cache=True)
def _move(src, dst, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia, pid, driven,
          in_domain, hid, hxi, hn, hfn, hft, wxi, wfn, wft):
    """Copy particle ``src`` (all fields and its contact state) over particle ``dst``."""
    for c in range(3):
        pos[dst, c] = pos[src, c]
        vel[dst, c] = vel[src, c]
        omg[dst, c] = omg[src, c]
        frc[dst, c] = frc[src, c]
        trq[dst, c] = trq[src, c]
    rad[dst] = rad[src]
    mass[dst] = mass[src]
    inv_mass[dst] = inv_mass[src]
    inv_inertia[dst] = inv_inertia[src]
    pid[dst] = pid[src]
    driven[dst] = driven[src]
    in_domain[dst] = in_domain[src]
    hn[dst] = hn[src]
    for s in range(min(hn[src], hid.shape[1])):
        hid[dst, s] = hid[src, s]
        hfn[dst, s] = hfn[src, s]
        for c in range(3):
            hxi[dst, s, c] = hxi[src, s, c]
            hft[dst, s, c] = hft[src, s, c]
    for w in range(wxi.shape[1]):
        wfn[dst, w] = wfn[src, w]
        for c in range(3):
            wxi[dst, w, c] = wxi[src, w, c]
            wft[dst, w, c] = wft[src, w, c]


@njit(cache=True)
def bookkeep(dt, params, counters, masses, pos, vel, omg, frc, trq, rad, mass, inv_mass,
             inv_inertia, pid, driven, in_domain, hid, hxi, hn, hfn, hft, wxi, wfn, wft,
             inlet_params, layer_blocked):
    """Release inlet particles at x_min or once a free particle touched them (so a jam
    backing up into the inlet zone is not rammed), mark inlet layers whose entry free
    particles occupy (``layer_blocked``: their rows are skipped), wrap periodic y, count
    domain entries and exits, and remove particles outside the kept region (compacting
    the arrays). Flags a non-finite state and any particle moving more than its radius per
    step (contacts would be missed)."""
    period = params[Y_PERIOD]
    y_origin = params[Y_ORIGIN]
    spacing = inlet_params[IN_SPACING]
    entry = inlet_params[IN_X_SPAWN] + 1.5 * spacing
    n_layers = layer_blocked.shape[0]
    for k in range(n_layers):
        layer_blocked[k] = 0
    i = 0
    while i < counters[N]:
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
                and math.isfinite(vel[i, 0] + vel[i, 1] + vel[i, 2])):
            counters[STATUS] = NOT_FINITE
            counters[WHO] = i
            return
        if (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2) * dt * dt > rad[i] * rad[i]:
            counters[STATUS] = TOO_FAST
            counters[WHO] = i
            return
        if period > 0.0:
            y = y_origin + (y - y_origin) % period
            pos[i, 1] = y
        if driven[i] == TOUCHED or (driven[i] == INLET and x >= params[X_RELEASE]):
            driven[i] = 0
        if driven[i] == 0 and n_layers > 0 and x < entry:
            k = int(z / spacing)
            for kk in range(max(k - 1, 0), min(k + 2, n_layers)):
                layer_blocked[kk] = 1
        keep = (params[KEEP_X0] <= x <= params[KEEP_X1] and params[KEEP_Y0] <= y <= params[KEEP_Y1]
                and params[KEEP_Z0] <= z <= params[KEEP_Z1])
        inside = (keep and driven[i] == 0 and params[DOM_X0] <= x <= params[DOM_X1]
                  and params[DOM_Y0] <= y <= params[DOM_Y1])
        if inside and in_domain[i] == 0:
            counters[N_ENTERED] += 1
            masses[MASS_ENTERED] += mass[i]
            in_domain[i] = 1
        elif not inside and in_domain[i] != 0:
            counters[N_LEFT] += 1
            masses[MASS_LEFT] += mass[i]
            in_domain[i] = 0
        if not keep:
            last = counters[N] - 1
            if i != last:
                _move(last, i, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia, pid,
                      driven, in_domain, hid, hxi, hn, hfn, hft, wxi, wfn, wft)
            counters[N] -= 1
            counters[N_REMOVED] += 1
            continue
        i += 1


@njit(cache=True)
def check_contacts(n, worst, hn_new, capacity_k, max_overlap, counters):
    """Flag the first particle whose overlap or contact count exceeds the limits."""
    for i in range(n):
        if worst[i] > max_overlap:
            counters[STATUS] = OVERLAP
            counters[WHO] = i
            return
        if hn_new[i] > capacity_k:
            counters[STATUS] = TOO_MANY_CONTACTS
            counters[WHO] = i
            return


@njit(cache=True)
def advance(n_steps, dt, max_spawn, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia,
            pid, driven, in_domain, worst, hid_a, hxi_a, hn_a, hid_b, hxi_b, hn_b, hfn, hft,
            current, planes, cylinders, wall_mu, wall_mur, wxi, wfn, wft, cell_size, cell_of,
            cell_start, order, grid_f, grid_i, params, counters, masses,
            inlet_params, layer_z, layer_u, layer_fill, layer_phase, layer_acc, layer_blocked,
            row_y, rng):
    """Take up to ``n_steps`` steps of ``dt`` s; stops early with a status in ``counters``.

    ``current[0]`` says which contact-list buffer (a: 0, b: 1) holds the present contacts;
    the other one receives the next step's lists.
    """
    capacity = pos.shape[0]
    capacity_k = hid_a.shape[1]
    counters[STATUS] = OK
    for _ in range(n_steps):
        if inlet_params[IN_ON] != 0.0 and counters[N] + max_spawn > capacity:
            counters[STATUS] = NEED_CAPACITY
            return
        kick_drift(counters[N], dt, pos, vel, omg, frc, trq, inv_mass, inv_inertia, driven)
        if current[0] == 0:
            hid_c, hxi_c, hn_c, hid_n, hxi_n, hn_n = hid_a, hxi_a, hn_a, hid_b, hxi_b, hn_b
        else:
            hid_c, hxi_c, hn_c, hid_n, hxi_n, hn_n = hid_b, hxi_b, hn_b, hid_a, hxi_a, hn_a
        spawn_rows(dt, inlet_params, layer_z, layer_u, layer_fill, layer_phase, layer_acc,
                   layer_blocked, row_y, rng, pos, vel, omg, frc, trq, rad, mass, inv_mass, inv_inertia, pid,
                   driven, in_domain, hn_c, wxi, counters)
        bookkeep(dt, params, counters, masses, pos, vel, omg, frc, trq, rad, mass, inv_mass,
                 inv_inertia, pid, driven, in_domain, hid_c, hxi_c, hn_c, hfn, hft, wxi, wfn, wft,
                 inlet_params, layer_blocked)
        if counters[STATUS] != OK:
            return
        n = counters[N]
        build_cells(pos, n, cell_size, params[Y_PERIOD], params[Y_ORIGIN], grid_f, grid_i,
                    cell_of, cell_start, order)
        contact_forces(n, dt, pos, vel, omg, frc, trq, rad, mass, inv_inertia, pid, driven,
                       cell_of, cell_start, order, grid_f, grid_i, hid_c, hxi_c, hn_c, hid_n,
                       hxi_n, hn_n, hfn, hft, planes, cylinders, wall_mu, wall_mur, wxi, wfn,
                       wft, params, worst)
        current[0] = 1 - current[0]
        check_contacts(n, worst, hn_n, capacity_k, params[MAX_OVERLAP], counters)
        if counters[STATUS] != OK:
            return
        kick(n, dt, vel, omg, frc, trq, inv_mass, inv_inertia, driven)
        counters[STEPS] += 1
