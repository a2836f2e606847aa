"""CUDA kernels (Numba) for the whole step: neighbour list, contact forces, floor,
gravity, velocity Verlet.

The contact law (``hooke_history_law``), the rule for a contact's m_eff and eta_n
(``pair_mass_and_damping``), the minimum image and the periodic wrap are the very functions of ``graindrag.kernels.contact``
that the CPU engine compiles with ``njit``, compiled here with
``cuda.jit(device=True)``.  Nothing of the physics is restated in this file.

Layout: one thread per particle.  The neighbour list is a *full* list in
compressed rows (each pair appears in the rows of both of its particles, each row
sorted by neighbour index), so thread i sums the forces on i alone: no atomics in
the force pass, and a fixed summation order.  Each direction of a pair keeps its
own copy of the tangential history; the law's update is antisymmetric under the
exchange of i and j, so the two copies stay opposite to round-off.  Grains are
binned in cells at least 2 r_max + skin wide; large bodies (the intruder) are not
binned: they scan every cell their reach overlaps, and every grain checks them
explicitly.  Lists are built in two passes (count, then fill after a scan of the
row lengths) and each new pair takes its history from the old row of its particle.
"""

from __future__ import annotations

import math

from numba import cuda

from graindrag.kernels.contact import (hooke_history_law, minimum_image,
                                       pair_mass_and_damping, wrap_coordinate)

law = cuda.jit(device=True, inline=True)(hooke_history_law)
mass_and_damping = cuda.jit(device=True, inline=True)(pair_mass_and_damping)
min_image = cuda.jit(device=True, inline=True)(minimum_image)
wrap_coord = cuda.jit(device=True, inline=True)(wrap_coordinate)

from numba.cuda import config as _config  # noqa: E402

# the CUDA simulator runs every thread as a Python thread: smaller blocks waste fewer
THREADS = 32 if _config.ENABLE_CUDASIM else 128


def blocks(n: int) -> int:
    return max(1, (n + THREADS - 1) // THREADS)


# --------------------------------------------------------------- neighbours

@cuda.jit
def k_wrap(x, image, lx, lz):
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    x[i, 0], dx = wrap_coord(x[i, 0], lx)
    image[i, 0] += dx
    x[i, 2], dz = wrap_coord(x[i, 2], lz)
    image[i, 2] += dz


@cuda.jit
def k_yrange(x, out):
    """out[0] = min y, out[1] = max y (atomics; out preset to +inf, -inf)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        cuda.atomic.min(out, 0, x[i, 1])
        cuda.atomic.max(out, 1, x[i, 1])


@cuda.jit(device=True, inline=True)
def _cell_of(x, i, y0, cx, cy, cz, ncx, ncy, ncz):
    a = min(max(int(x[i, 0] / cx), 0), ncx - 1)
    b = min(max(int((x[i, 1] - y0) / cy), 0), ncy - 1)
    c = min(max(int(x[i, 2] / cz), 0), ncz - 1)
    return a, b, c


@cuda.jit
def k_cell_count(x, large, y0, cx, cy, cz, ncx, ncy, ncz, cell, count):
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    if large[i]:
        cell[i] = -1
        return
    a, b, c = _cell_of(x, i, y0, cx, cy, cz, ncx, ncy, ncz)
    k = (a * ncy + b) * ncz + c
    cell[i] = k
    cuda.atomic.add(count, k, 1)


@cuda.jit
def k_cell_fill(cell, cell_start, cursor, cell_atoms):
    i = cuda.grid(1)
    if i >= cell.shape[0]:
        return
    k = cell[i]
    if k < 0:
        return
    s = cuda.atomic.add(cursor, k, 1)
    cell_atoms[cell_start[k] + s] = i


@cuda.jit(device=True, inline=True)
def _near(i, j, x, radius, lx, lz, skin):
    dx = min_image(x[i, 0] - x[j, 0], lx)
    dy = x[i, 1] - x[j, 1]
    dz = min_image(x[i, 2] - x[j, 2], lz)
    cut = radius[i] + radius[j] + skin
    return dx * dx + dy * dy + dz * dz < cut * cut


@cuda.jit(device=True, inline=True)
def _axis(lo, hi, n, periodic):
    """First cell and count of cells along an axis covering [lo, hi] (cell units)."""
    a = int(math.floor(lo))
    b = int(math.floor(hi))
    if periodic:
        if b - a + 1 >= n:
            return 0, n
        return a, b - a + 1
    a = max(a, 0)
    b = min(b, n - 1)
    if b < a:
        return 0, 0
    return a, b - a + 1


@cuda.jit(device=True, inline=True)
def _scan(i, x, radius, large, large_ids, cell_start, cell_atoms, y0, cx, cy, cz, ncx, ncy,
          ncz, lx, lz, skin, rmax_small, nbr, at, write):
    """Neighbours of i: count them, or (``write``) store them from nbr[at]."""
    count = 0
    reach = radius[i] + rmax_small + skin
    if large[i]:
        ax, nax = _axis((x[i, 0] - reach) / cx, (x[i, 0] + reach) / cx, ncx, True)
        ay, nay = _axis((x[i, 1] - reach - y0) / cy, (x[i, 1] + reach - y0) / cy, ncy, False)
        az, naz = _axis((x[i, 2] - reach) / cz, (x[i, 2] + reach) / cz, ncz, True)
    else:
        a, b, c = _cell_of(x, i, y0, cx, cy, cz, ncx, ncy, ncz)
        ax, nax = (a - 1, 3) if ncx >= 3 else (0, ncx)
        ay, nay = _axis(b - 1.0, b + 1.0, ncy, False)
        az, naz = (c - 1, 3) if ncz >= 3 else (0, ncz)
    for p in range(nax):
        ca = (ax + p) % ncx
        for q in range(nay):
            cb = ay + q
            for r in range(naz):
                cc = (az + r) % ncz
                k = (ca * ncy + cb) * ncz + cc
                for s in range(cell_start[k], cell_start[k + 1]):
                    j = cell_atoms[s]
                    if j != i and _near(i, j, x, radius, lx, lz, skin):
                        if write:
                            nbr[at + count] = j
                        count += 1
    for s in range(large_ids.shape[0]):
        j = large_ids[s]
        if j != i and _near(i, j, x, radius, lx, lz, skin):
            if write:
                nbr[at + count] = j
            count += 1
    return count


@cuda.jit
def k_count_rows(x, radius, large, large_ids, cell_start, cell_atoms, y0, cx, cy, cz, ncx,
                 ncy, ncz, lx, lz, skin, rmax_small, row_len, dummy):
    i = cuda.grid(1)
    if i < x.shape[0]:
        row_len[i] = _scan(i, x, radius, large, large_ids, cell_start, cell_atoms, y0, cx, cy,
                           cz, ncx, ncy, ncz, lx, lz, skin, rmax_small, dummy, 0, False)


@cuda.jit
def k_fill_rows(x, radius, large, large_ids, cell_start, cell_atoms, y0, cx, cy, cz, ncx, ncy,
                ncz, lx, lz, skin, rmax_small, row_ptr, nbr, hist, old_ptr, old_nbr, old_hist):
    """Fill row i, sort it by neighbour index, carry each pair's old history."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    at = row_ptr[i]
    n = _scan(i, x, radius, large, large_ids, cell_start, cell_atoms, y0, cx, cy, cz, ncx, ncy,
              ncz, lx, lz, skin, rmax_small, nbr, at, True)
    for a in range(at + 1, at + n):  # insertion sort: a fixed order of summation
        v = nbr[a]
        b = a - 1
        while b >= at and nbr[b] > v:
            nbr[b + 1] = nbr[b]
            b -= 1
        nbr[b + 1] = v
    o0 = old_ptr[i]
    o1 = old_ptr[i + 1]
    o = o0
    for a in range(at, at + n):  # both rows sorted: one merge-like pass
        j = nbr[a]
        while o < o1 and old_nbr[o] < j:
            o += 1
        if o < o1 and old_nbr[o] == j:
            hist[a, 0] = old_hist[o, 0]
            hist[a, 1] = old_hist[o, 1]
            hist[a, 2] = old_hist[o, 2]
        else:
            hist[a, 0] = 0.0
            hist[a, 1] = 0.0
            hist[a, 2] = 0.0


@cuda.jit
def k_max_displacement(x, x_ref, out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        d0 = x[i, 0] - x_ref[i, 0]
        d1 = x[i, 1] - x_ref[i, 1]
        d2 = x[i, 2] - x_ref[i, 2]
        cuda.atomic.max(out, 0, d0 * d0 + d1 * d1 + d2 * d2)


# ------------------------------------------------------------------- forces

@cuda.jit
def k_forces(x, v, omega, radius, mass, species, inv_mass, row_ptr, nbr, hist, lx, lz,
             kn_t, kt_t, zeta_t, xt_t, mu_t, meff_t, etan_t, floor_species, has_floor,
             no_attraction, dt, update, gx, gy, gz, f, tau, floor_hist, floor_force,
             ncontact, worst, partner):
    """Total force and torque on particle i: contacts (full row), floor, gravity."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    ri = radius[i]
    si = species[i]
    mi = mass[i]
    fx_ = 0.0
    fy_ = 0.0
    fz_ = 0.0
    tx_ = 0.0
    ty_ = 0.0
    tz_ = 0.0
    nc = 0
    wv = 0.0
    wj = -1
    for k in range(row_ptr[i], row_ptr[i + 1]):
        j = nbr[k]
        delx = min_image(xi - x[j, 0], lx)
        dely = yi - x[j, 1]
        delz = min_image(zi - x[j, 2], lz)
        rsq = delx * delx + dely * dely + delz * delz
        rj = radius[j]
        radsum = ri + rj
        if rsq >= radsum * radsum:
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
            continue
        nc += 1
        sj = species[j]
        kn = kn_t[si, sj]
        meff, eta_n = mass_and_damping(si, sj, mi, mass[j], kn, zeta_t, meff_t, etan_t)
        fx, fy, fz, tx, ty, tz, h0, h1, h2, r = law(
            delx, dely, delz, rsq, radsum,
            v[i, 0] - v[j, 0], v[i, 1] - v[j, 1], v[i, 2] - v[j, 2],
            ri * omega[i, 0] + rj * omega[j, 0],
            ri * omega[i, 1] + rj * omega[j, 1],
            ri * omega[i, 2] + rj * omega[j, 2],
            meff, kn, kt_t[si, sj], eta_n, xt_t[si, sj], mu_t[si, sj], no_attraction,
            hist[k, 0], hist[k, 1], hist[k, 2], dt, update)
        hist[k, 0] = h0
        hist[k, 1] = h1
        hist[k, 2] = h2
        fx_ += fx
        fy_ += fy
        fz_ += fz
        tx_ -= ri * tx
        ty_ -= ri * ty
        tz_ -= ri * tz
        ov = (radsum - r) / min(ri, rj)
        if ov > wv:
            wv = ov
            wj = j
    # floor (free particles only, as the CPU engine's floor list)
    ffx = 0.0
    ffy = 0.0
    ffz = 0.0
    if has_floor and inv_mass[i] != 0.0 and yi < ri:
        fs = floor_species
        kn = kn_t[si, fs]
        meff, eta_n = mass_and_damping(si, fs, mi, math.inf, kn, zeta_t, meff_t, etan_t)
        ffx, ffy, ffz, tx, ty, tz, h0, h1, h2, r = law(
            0.0, yi, 0.0, yi * yi, ri, v[i, 0], v[i, 1], v[i, 2],
            ri * omega[i, 0], ri * omega[i, 1], ri * omega[i, 2],
            meff, kn, kt_t[si, fs], eta_n, xt_t[si, fs], mu_t[si, fs], no_attraction,
            floor_hist[i, 0], floor_hist[i, 1], floor_hist[i, 2], dt, update)
        floor_hist[i, 0] = h0
        floor_hist[i, 1] = h1
        floor_hist[i, 2] = h2
        tx_ -= ri * tx
        ty_ -= ri * ty
        tz_ -= ri * tz
        ov = (ri - yi) / ri
        if ov > wv:
            wv = ov
            wj = -2
    else:
        floor_hist[i, 0] = 0.0
        floor_hist[i, 1] = 0.0
        floor_hist[i, 2] = 0.0
    floor_force[i, 0] = ffx
    floor_force[i, 1] = ffy
    floor_force[i, 2] = ffz
    # the CPU engine adds gravity to the summed contacts, then the floor: same order
    if inv_mass[i] != 0.0:
        fx_ += mi * gx
        fy_ += mi * gy
        fz_ += mi * gz
    f[i, 0] = fx_ + ffx
    f[i, 1] = fy_ + ffy
    f[i, 2] = fz_ + ffz
    tau[i, 0] = tx_
    tau[i, 1] = ty_
    tau[i, 2] = tz_
    ncontact[i] = nc
    worst[i] = wv
    partner[i] = wj


# -------------------------------------------------------------- integration

@cuda.jit
def k_kick_drift(x, v, omega, f, tau, inv_mass, inv_inertia, dt):
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    half = 0.5 * dt
    a = half * inv_mass[i]
    b = half * inv_inertia[i]
    for d in range(3):
        v[i, d] += a * f[i, d]
        omega[i, d] += b * tau[i, d]
        x[i, d] += dt * v[i, d]


@cuda.jit
def k_kick(v, omega, f, tau, inv_mass, inv_inertia, dt):
    i = cuda.grid(1)
    if i >= v.shape[0]:
        return
    half = 0.5 * dt
    a = half * inv_mass[i]
    b = half * inv_inertia[i]
    for d in range(3):
        v[i, d] += a * f[i, d]
        omega[i, d] += b * tau[i, d]


@cuda.jit
def k_set_rows(x, v, image, idx, pos, vel):
    """Prescribed bodies: position (unwrapped, image reset) and velocity."""
    q = cuda.grid(1)
    if q >= idx.shape[0]:
        return
    i = idx[q]
    for d in range(3):
        x[i, d] = pos[q, d]
        v[i, d] = vel[q, d]
        image[i, d] = 0


@cuda.jit
def k_nonfinite(x, v, out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        s = x[i, 0] + x[i, 1] + x[i, 2] + v[i, 0] + v[i, 1] + v[i, 2]
        if not math.isfinite(s):
            cuda.atomic.min(out, 0, i)
