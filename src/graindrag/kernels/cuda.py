"""CUDA kernels (Numba) for the whole step: neighbour list, contact forces, floor,
gravity, velocity Verlet, and the device-side scans and reductions they need.

The physics is not restated here: the contact models' laws and the dispatch between
them (``kernels.contact.make_contact_law``), the minimum image, the
periodic wrap, the per-pair and floor set-up around the law (``make_pair_contact``,
``make_floor_contact``) and the Verlet kick and drift of a particle
(``kernels.integrate.kick_one``, ``drift_one``) are the very functions the CPU
engine compiles with ``njit``, compiled here with ``cuda.jit(device=True)``.

Layout: one thread per particle.  The neighbour list is a *full* list in
compressed rows (each pair appears in the rows of both of its particles, each row
sorted by neighbour index), so thread i sums the forces on i alone: no atomics in
the force pass, and a fixed summation order.  Each direction of a pair keeps its
own copy of the tangential history; the law's update is antisymmetric under the
exchange of i and j, so the two copies stay opposite to round-off.  Grains are
binned in cells at least 2 r_max + skin wide; large bodies (the intruder) are not
binned: they scan every cell their reach overlaps, and every grain checks them
explicitly.  Lists are built in two passes (count, then fill after a scan of the
row lengths, on the device) and each new pair takes its history from the old row of
its particle.

Nothing in a step waits on the host but one 4-byte read (has any particle moved
half the skin?); a rebuild reads the y range (one value per block) and the list's
length.  Array arguments are typed by their dtype: the same kernels serve double
precision and the ``single`` option (positions in float64, the rest of the state,
forces and histories in float32; each pair's arithmetic is still carried in double,
by Numba's promotion of float32 with float64 operands).
"""

from __future__ import annotations

import math

import numpy as np
from numba import cuda

from graindrag.kernels import gas as KG
from graindrag.kernels.contact import (
    hooke_history_law,
    make_contact_law,
    make_floor_contact,
    make_linear_history_contact,
    make_pair_contact,
    minimum_image,
    wrap_coordinate,
)
from graindrag.kernels.hertz_mindlin import hertz_mindlin_contact
from graindrag.kernels.integrate import drift_one, kick_one

# plain device functions: every numba-cuda version takes them (the meaning of ``inline``
# changed between versions), and LLVM inlines them into the kernels
device = cuda.jit(device=True)
law = device(
    make_contact_law(
        device(make_linear_history_contact(device(hooke_history_law))),
        device(hertz_mindlin_contact),
    )
)
min_image = device(minimum_image)
wrap_coord = device(wrap_coordinate)
pair_contact = device(make_pair_contact(law, min_image))
floor_contact = device(make_floor_contact(law))
kick_i = device(kick_one)
drift_i = device(drift_one)

from numba.cuda import config as _config  # noqa: E402

# the CUDA simulator runs every thread as a Python thread: smaller blocks waste fewer
THREADS = 32 if _config.ENABLE_CUDASIM else 128
# elements per thread in the scans and reductions (a serial run each; small under the
# simulator, so that its tests reach three levels of the recursion at small sizes)
SCAN_CHUNK = 4 if _config.ENABLE_CUDASIM else 64


def blocks(n: int) -> int:
    return max(1, (n + THREADS - 1) // THREADS)


# ------------------------------------------------------------------ device scans


@cuda.jit
def k_scan_chunks(vals, n, chunk, out, sums):
    """Thread t: out[i + 1] = vals[t chunk] + ... + vals[i] over its chunk of ``chunk``
    elements, sums[t] = the chunk's total; out[0] = 0.  No shared memory and no barrier
    (a serial run of consecutive elements per thread)."""
    t = cuda.grid(1)
    if t >= sums.shape[0]:
        return
    if t == 0:
        out[0] = 0
    s = 0
    for i in range(t * chunk, min(n, (t + 1) * chunk)):
        s += vals[i]
        out[i + 1] = s
    sums[t] = s


@cuda.jit
def k_scan_add(out, n, chunk, offsets):
    """Add to each chunk's partial sums the total of the chunks before it."""
    i = cuda.grid(1)
    if i < n:
        out[i + 1] += offsets[i // chunk]


def exclusive_scan(vals, n, out):
    """out[0] = 0, out[k] = vals[0] + ... + vals[k - 1] for k = 1 .. n, on the device
    (int64; the chunks' totals scanned recursively).  No copy to the host."""
    m = chunks(n)
    sums = cuda.device_array(m, np.int64)
    k_scan_chunks[blocks(m), THREADS](vals, n, SCAN_CHUNK, out, sums)
    if m > 1:
        offsets = cuda.device_array(m + 1, np.int64)
        exclusive_scan(sums, m, offsets)
        k_scan_add[blocks(n), THREADS](out, n, SCAN_CHUNK, offsets)


@cuda.jit
def k_fill(a, value):
    i = cuda.grid(1)
    if i < a.shape[0]:
        a[i] = value


@cuda.jit
def k_yrange_chunks(x, chunk, lo, hi):
    """Per thread, over its chunk of particles: the lowest and highest y (the host
    takes the extremes of these few values)."""
    t = cuda.grid(1)
    if t >= lo.shape[0]:
        return
    a = math.inf
    b = -math.inf
    for i in range(t * chunk, min(x.shape[0], (t + 1) * chunk)):
        a = min(a, x[i, 1])
        b = max(b, x[i, 1])
    lo[t] = a
    hi[t] = b


def chunks(n: int) -> int:
    """Threads of the chunked scans and reductions over n elements."""
    return max(1, (n + SCAN_CHUNK - 1) // SCAN_CHUNK)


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


@cuda.jit(device=True)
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


@cuda.jit(device=True)
def _near(i, j, x, radius, lx, lz, skin):
    dx = min_image(x[i, 0] - x[j, 0], lx)
    dy = x[i, 1] - x[j, 1]
    dz = min_image(x[i, 2] - x[j, 2], lz)
    cut = radius[i] + radius[j] + skin
    return dx * dx + dy * dy + dz * dz < cut * cut


@cuda.jit(device=True)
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


@cuda.jit(device=True)
def _scan(
    i,
    x,
    radius,
    large,
    large_ids,
    cell_start,
    cell_atoms,
    y0,
    cx,
    cy,
    cz,
    ncx,
    ncy,
    ncz,
    lx,
    lz,
    skin,
    rmax_small,
    nbr,
    at,
    write,
):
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
def k_count_rows(
    x,
    radius,
    large,
    large_ids,
    cell_start,
    cell_atoms,
    y0,
    cx,
    cy,
    cz,
    ncx,
    ncy,
    ncz,
    lx,
    lz,
    skin,
    rmax_small,
    row_len,
    dummy,
):
    i = cuda.grid(1)
    if i < x.shape[0]:
        row_len[i] = _scan(
            i,
            x,
            radius,
            large,
            large_ids,
            cell_start,
            cell_atoms,
            y0,
            cx,
            cy,
            cz,
            ncx,
            ncy,
            ncz,
            lx,
            lz,
            skin,
            rmax_small,
            dummy,
            0,
            False,
        )


@cuda.jit
def k_fill_rows(
    x,
    radius,
    large,
    large_ids,
    cell_start,
    cell_atoms,
    y0,
    cx,
    cy,
    cz,
    ncx,
    ncy,
    ncz,
    lx,
    lz,
    skin,
    rmax_small,
    row_ptr,
    nbr,
    hist,
    old_ptr,
    old_nbr,
    old_hist,
):
    """Fill row i, sort it by neighbour index, carry each pair's old history."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    at = row_ptr[i]
    n = _scan(
        i,
        x,
        radius,
        large,
        large_ids,
        cell_start,
        cell_atoms,
        y0,
        cx,
        cy,
        cz,
        ncx,
        ncy,
        ncz,
        lx,
        lz,
        skin,
        rmax_small,
        nbr,
        at,
        True,
    )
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
            for c in range(hist.shape[1]):  # 3 floats, or 4 (make_contact_law's h3)
                hist[a, c] = old_hist[o, c]
        else:
            for c in range(hist.shape[1]):
                hist[a, c] = 0.0


@cuda.jit
def k_moved_too_far(x, x_ref, limit_sq, flag):
    """flag[0] = 1 if any particle moved more than sqrt(limit_sq) since the last build
    (only those threads write: no atomics, no contention)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        d0 = x[i, 0] - x_ref[i, 0]
        d1 = x[i, 1] - x_ref[i, 1]
        d2 = x[i, 2] - x_ref[i, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > limit_sq:
            flag[0] = 1


# ------------------------------------------------------------------- forces


@cuda.jit
def k_forces(
    x,
    v,
    omega,
    radius,
    mass,
    species,
    inv_mass,
    row_ptr,
    nbr,
    hist,
    model,
    params,
    lx,
    lz,
    floor_species,
    has_floor,
    no_attraction,
    dt,
    update,
    gx,
    gy,
    gz,
    f,
    tau,
    floor_hist,
    floor_force,
    ncontact,
    worst,
    partner,
    yf,
    vfx,
    vfy,
    vfz,
):
    """Total force and torque on particle i: contacts (full row), floor (the plane y = yf
    moving at vf), gravity; per
    particle the number of touching pairs and its largest overlap (fraction of the
    smaller radius) with the partner (-2: the floor)."""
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
        touch, fx, fy, fz, tx, ty, tz, rj, ov, cut = pair_contact(
            i,
            j,
            k,
            xi,
            yi,
            zi,
            ri,
            si,
            mi,
            x,
            v,
            omega,
            radius,
            mass,
            species,
            hist,
            lx,
            lz,
            model,
            params,
            no_attraction,
            dt,
            update,
        )
        if not touch:
            continue
        nc += 1
        fx_ += fx
        fy_ += fy
        fz_ += fz
        ai = ri - cut  # the lever arm (kernels.contact.make_contact_law)
        tx_ -= ai * tx
        ty_ -= ai * ty
        tz_ -= ai * tz
        ov = ov / min(ri, rj)
        if ov > wv:
            wv = ov
            wj = j
    # floor (free particles only, as the CPU engine's floor list)
    ffx = 0.0
    ffy = 0.0
    ffz = 0.0
    if has_floor and inv_mass[i] != 0.0:
        touch, ffx, ffy, ffz, tx, ty, tz, ov, cut = floor_contact(
            i,
            x,
            v,
            omega,
            radius,
            mass,
            species,
            floor_species,
            model,
            params,
            no_attraction,
            floor_hist,
            i,
            dt,
            update,
            yf,
            vfx,
            vfy,
            vfz,
        )
        if touch:
            ai = ri - cut
            tx_ -= ai * tx
            ty_ -= ai * ty
            tz_ -= ai * tz
            if ov > wv:
                wv = ov
                wj = -2
    else:
        for c in range(floor_hist.shape[1]):
            floor_hist[i, c] = 0.0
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
    # the largest overlap since the last blow-up check (which resets it), not only the
    # last step's: a collision can exceed the limit between two checks
    if wv > worst[i] or not update:
        worst[i] = wv
        partner[i] = wj


# -------------------------------------------------------------- integration


@cuda.jit
def k_kick_drift(x, v, omega, f, tau, inv_mass, inv_inertia, dt):
    i = cuda.grid(1)
    if i < x.shape[0]:
        kick_i(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
        drift_i(i, x, v, dt)


@cuda.jit
def k_kick(v, omega, f, tau, inv_mass, inv_inertia, dt):
    i = cuda.grid(1)
    if i < v.shape[0]:
        kick_i(i, v, omega, f, tau, inv_mass, inv_inertia, dt)


@cuda.jit(device=True)
def _set_prescribed(x, v, image, i, px, py, pz, vx, vy, vz, lx, lz):
    """Body i at the prescribed (unwrapped) position in the frame of the last list build:
    x = p - image L with the image count that build gave (as the CPU engine's
    ``CudaEngine.set_bodies``), so the body moves continuously, like a free particle, from the
    build's wrapped reference position, and only a rebuild wraps it (written unwrapped
    with image 0, every step after a crossing of x = L was a rebuild).  Its velocity."""
    x[i, 0] = px - image[i, 0] * lx
    x[i, 1] = py
    x[i, 2] = pz - image[i, 2] * lz
    v[i, 0] = vx
    v[i, 1] = vy
    v[i, 2] = vz


@cuda.jit
def k_set_body(x, v, image, i, px, py, pz, vx, vy, vz, lx, lz):
    """One prescribed body: position (in the last build's frame) and velocity, as scalar
    arguments (no host-to-device copy, no synchronisation)."""
    if cuda.grid(1) == 0:
        _set_prescribed(x, v, image, i, px, py, pz, vx, vy, vz, lx, lz)


@cuda.jit
def k_add_body_force(f, i, fx, fy, fz):
    """An applied force added to body i's force, as scalar arguments (no copy, no
    synchronisation)."""
    if cuda.grid(1) == 0:
        f[i, 0] += fx
        f[i, 1] += fy
        f[i, 2] += fz


@cuda.jit
def k_hold_body_axes(f, i, q, hx, hy, hz, fresh, hold):
    """Body i's translation held along the axes flagged (hx, hy, hz = 1), as LAMMPS
    ``fix setforce`` 0 on those components: each held component of its force is set to
    0, and what that took is the hold's force, kept in ``hold[q]``: -f (``fresh``, the
    forces of a new evaluation) or less -f (a force added since).  No copy, no
    synchronisation."""
    d = cuda.grid(1)
    if d < 3:
        held = hx if d == 0 else (hy if d == 1 else hz)
        if held != 0:
            if fresh != 0:
                hold[q, d] = -f[i, d]
            else:
                hold[q, d] -= f[i, d]
            f[i, d] = 0.0


@cuda.jit
def k_set_rows(x, v, image, idx, posvel, lx, lz):
    """Many prescribed bodies: posvel[q] = (position, velocity) of body idx[q]."""
    q = cuda.grid(1)
    if q >= idx.shape[0]:
        return
    _set_prescribed(
        x,
        v,
        image,
        idx[q],
        posvel[q, 0],
        posvel[q, 1],
        posvel[q, 2],
        posvel[q, 3],
        posvel[q, 4],
        posvel[q, 5],
        lx,
        lz,
    )


@cuda.jit
def k_nonfinite(x, v, out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        s = x[i, 0] + x[i, 1] + x[i, 2] + v[i, 0] + v[i, 1] + v[i, 2]
        if not math.isfinite(s):
            cuda.atomic.min(out, 0, i)


@cuda.jit
def k_count_faster(v, ex, ey, ez, speeds, skip, counts):
    """counts[q] += 1 for every particle but ``skip`` with v . e > speeds[q] (atomics
    only from the particles that count)."""
    i = cuda.grid(1)
    if i >= v.shape[0] or i == skip:
        return
    a = v[i, 0] * ex + v[i, 1] * ey + v[i, 2] * ez
    for q in range(speeds.shape[0]):
        if a > speeds[q]:
            cuda.atomic.add(counts, q, 1)


@cuda.jit
def k_body_rows(x, v, f, tau, image, i, out):
    """out = (x_i, v_i, f_i, tau_i, image_i) as 15 doubles: one copy per sample."""
    d = cuda.grid(1)
    if d < 3:
        out[d] = x[i, d]
        out[3 + d] = v[i, d]
        out[6 + d] = f[i, d]
        out[9 + d] = tau[i, d]
        out[12 + d] = image[i, d]


# ------------------------------------------------ the prescribed gas flow (graindrag.gas)
# the CPU kernels' own functions (kernels.gas), compiled for the device
gas_cell = device(KG.cell_of)
gas_grain_force = device(KG.make_grain_force(device(KG.factor_of)))


@cuda.jit
def k_voidage_add(x, radius, inv_mass, y0, cx, cy, cz, ncx, ncy, ncz, solid):
    """solid[cell] += the volume of every free grain whose centre is in the cell (the
    intruder and grains above the grid left out; atomics: the sum order is not fixed)."""
    i = cuda.grid(1)
    if i >= x.shape[0] or inv_mass[i] == 0.0:
        return
    c = gas_cell(x[i, 0], x[i, 1], x[i, 2], y0, cx, cy, cz, ncx, ncy, ncz)
    if c >= 0:
        r = radius[i]
        cuda.atomic.add(solid, c, 4.0 / 3.0 * math.pi * r * r * r)


@cuda.jit
def k_voidage_finish(solid, cell_volume, eps_min):
    """solid (volume) -> voidage 1 - solid / V_cell, at least eps_min, in place."""
    c = cuda.grid(1)
    if c < solid.shape[0]:
        e = 1.0 - solid[c] / cell_volume
        solid[c] = e if e > eps_min else eps_min


@cuda.jit
def k_gas_forces(
    x,
    v,
    radius,
    inv_mass,
    f,
    eps_cell,
    y0,
    cx,
    cy,
    cz,
    ncx,
    ncy,
    ncz,
    law,
    u_sup,
    rho_f,
    mu,
    gx,
    gy,
    gz,
    out,
):
    """f += the gas's force on every free grain (kernels.gas.gas_forces); ``out`` the same
    per grain (0 for driven bodies)."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    if inv_mass[i] == 0.0:
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
        return
    c = gas_cell(x[i, 0], x[i, 1], x[i, 2], y0, cx, cy, cz, ncx, ncy, ncz)
    eps = 1.0 if c < 0 else eps_cell[c]
    fx, fy, fz = gas_grain_force(
        law, eps, v[i, 0], v[i, 1], v[i, 2], 2.0 * radius[i], u_sup, rho_f, mu, gx, gy, gz
    )
    f[i, 0] += fx
    f[i, 1] += fy
    f[i, 2] += fz
    out[i, 0] = fx
    out[i, 1] = fy
    out[i, 2] = fz
