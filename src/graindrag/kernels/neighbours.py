"""Cell list and Verlet (neighbour) list kernels.

The box is periodic in x and z (lengths ``lx``, ``lz``) and open in y.  Grains
("small" particles) are binned in cells at least ``cutoff = 2 r_max + skin`` wide;
"large" particles (the intruder) are not binned, so that one big body does not
blow up the cell size: each large particle scans every cell its own reach
``r_L + r_max + skin`` overlaps.

The list is a half list in compressed-row form: row ``i`` holds neighbours ``j``
at ``nbr[row_ptr[i]:row_ptr[i + 1]]`` (uint32: an unsigned index spares the pair
loop Numba's negative-index wraparound on every partner access, ~6 % measured).  A
small-small pair is listed once: in the row of the particle from whose cell the other's
lies in the forward half shell (the smaller index inside one cell; in particle cell order
mostly ``j > i``, but a pair across the periodic x or z boundary can have ``j < i``);
every pair with a large particle lives in the large particle's row.  A pair is listed when
``|x_i - x_j| < r_i + r_j + skin`` (minimum image).

Tangential history (3 floats per listed pair, the displacement of i relative
to j) is carried across rebuilds: each new pair looks itself up in the old list,
in the old rows of both of its particles (negating the history when the pair
was stored the other way round), so a pair keeps its history whichever row it
lands in after a re-sort.  Pairs not touching carry zero history.  A history array
of 4 columns (a law that keeps a 4th float, ``kernels.contact.make_contact_law``)
carries the 4th too, not negated (a scalar of the pair: LAMMPS's
``transfer_history_factor`` +1).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from graindrag.kernels.contact import min_image, wrap_coord


@njit(parallel=True, cache=True)
def wrap_periodic(x, image, lx, lz):
    """Wrap x and z into [0, L) and count the crossings in ``image``."""
    n = x.shape[0]
    for i in prange(n):
        x[i, 0], dx = wrap_coord(x[i, 0], lx)
        image[i, 0] += dx
        x[i, 2], dz = wrap_coord(x[i, 2], lz)
        image[i, 2] += dz


@njit(parallel=True, cache=True)
def max_displacement_sq(x, x_ref, nchunk):
    """Largest squared displacement since the last build.

    Positions are wrapped only at builds, so the plain difference is the
    displacement.
    """
    n = x.shape[0]
    best = np.zeros(nchunk)
    for c in prange(nchunk):
        m = 0.0
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            dx = x[i, 0] - x_ref[i, 0]
            dy = x[i, 1] - x_ref[i, 1]
            dz = x[i, 2] - x_ref[i, 2]
            m = max(m, dx * dx + dy * dy + dz * dz)
        best[c] = m
    return best.max()


@njit(inline="always")
def cell_coords(x, i, y0, cx, cy, cz, ncx, ncy, ncz):
    """(ix, iy, iz) of the cell holding particle i (clamped into the grid)."""
    return (
        min(max(int(x[i, 0] / cx), 0), ncx - 1),
        min(max(int((x[i, 1] - y0) / cy), 0), ncy - 1),
        min(max(int(x[i, 2] / cz), 0), ncz - 1),
    )


@njit(cache=True)
def counting_sort(key, nkey):
    """Stable counting sort of the indices with key >= 0 (keys below nkey).

    Returns ``(start, order)``: the indices with key k are
    ``order[start[k]:start[k + 1]]``, in increasing index order.
    """
    counts = np.zeros(nkey + 1, np.int64)
    for i in range(key.shape[0]):
        if key[i] >= 0:
            counts[key[i] + 1] += 1
    for k in range(nkey):
        counts[k + 1] += counts[k]
    start = counts.copy()
    order = np.empty(counts[nkey], np.int64)
    for i in range(key.shape[0]):
        k = key[i]
        if k >= 0:
            order[counts[k]] = i
            counts[k] += 1
    return start, order


@njit(parallel=True, cache=True)
def bin_particles(x, large, y0, cx, cy, cz, ncx, ncy, ncz):
    """Counting sort of the small particles into cells.

    Returns ``(cell_start, cell_atoms, cell_of)``: atoms of cell c are
    ``cell_atoms[cell_start[c]:cell_start[c + 1]]``; ``cell_of[i]`` is -1 for
    large particles.  Cell index = (iy * ncz + iz) * ncx + ix.
    """
    n = x.shape[0]
    cell_of = np.empty(n, np.int64)
    for i in prange(n):
        if large[i]:
            cell_of[i] = -1
        else:
            ix, iy, iz = cell_coords(x, i, y0, cx, cy, cz, ncx, ncy, ncz)
            cell_of[i] = (iy * ncz + iz) * ncx + ix
    cell_start, cell_atoms = counting_sort(cell_of, ncx * ncy * ncz)
    return cell_start, cell_atoms, cell_of


@njit(inline="always")
def _old_history(i, j, old_of_new, old_ptr, old_nbr, old_hist):
    """History of pair (i, j) (new indices) in the old list, seen from i (and its 4th
    float, 0 for a 3-column history); zeros if absent."""
    oi = old_of_new[i]
    oj = old_of_new[j]
    wide = old_hist.shape[1] > 3
    for q in range(old_ptr[oi], old_ptr[oi + 1]):
        if old_nbr[q] == oj:
            return (old_hist[q, 0], old_hist[q, 1], old_hist[q, 2], old_hist[q, 3] if wide else 0.0)
    for q in range(old_ptr[oj], old_ptr[oj + 1]):
        if old_nbr[q] == oi:
            return (
                -old_hist[q, 0],
                -old_hist[q, 1],
                -old_hist[q, 2],
                old_hist[q, 3] if wide else 0.0,
            )
    return 0.0, 0.0, 0.0, 0.0


@njit(inline="always")
def _axis_range(lo, hi, ncell, periodic):
    """Cells [lo, hi] along one axis: (first, count, wrap)."""
    if periodic:
        if hi - lo + 1 >= ncell:
            return 0, ncell, False
        return lo, hi - lo + 1, True
    lo = max(lo, 0)
    hi = min(hi, ncell - 1)
    return lo, max(hi - lo + 1, 0), False


@njit(inline="always")
def _wrap(c, n):
    """c into [0, n) for |c| within a period or so (integer modulo is slow)."""
    while c < 0:
        c += n
    while c >= n:
        c -= n
    return c


@njit(inline="always")
def _try_pair(i, j, xi, yi, zi, ri, x, radius, lx, lz, skin, fill, k, limit, nbr):
    """1 if j is within r_i + r_j + skin of i, else 0.

    ``fill``: 0 counts only; 1 writes j at k when it is a neighbour and k < limit;
    2 writes every candidate at min(k, limit) (no branch on the distance; the
    caller keeps slot ``limit`` as scratch), a neighbour then being kept by the
    caller's advancing k.
    """
    dx = min_image(xi - x[j, 0], lx)
    dy = yi - x[j, 1]
    dz = min_image(zi - x[j, 2], lz)
    rs = ri + radius[j]
    d2 = dx * dx + dy * dy + dz * dz
    inside = d2 < (rs + skin) * (rs + skin)
    if fill == 2:  # branch-free: write every candidate, keep it by advancing k (slot
        nbr[min(k, limit)] = j  # ``limit`` is scratch, left free by the caller)
    elif fill == 1 and inside and k < limit:
        nbr[k] = j
    return 1 if inside else 0


@njit(inline="always")
def _carry_row_history(
    i, start, end, x, radius, lx, lz, nbr, hist, old_of_new, old_ptr, old_nbr, old_hist
):
    """Histories of row i's new entries ``start .. end - 1``, touching pairs moved first.

    Touching pairs take their history from the old list, the others zero; returns how
    many touch.  A second, short pass over the row just written (in cache), which
    keeps the candidate scan free of it.  Putting a row's touching pairs before the
    ones apart turns the pair loop's touching test from a coin toss per pair (half
    the listed pairs touch in a pour) into about one mispredicted branch per row;
    contacts change little before the next rebuild.
    """
    touching = start  # entries start .. touching - 1 touch, touching .. k - 1 do not
    wide = hist.shape[1] > 3
    for k in range(start, end):
        j = nbr[k]
        dx = min_image(x[i, 0] - x[j, 0], lx)
        dy = x[i, 1] - x[j, 1]
        dz = min_image(x[i, 2] - x[j, 2], lz)
        rs = radius[i] + radius[j]
        hist[k, 0] = 0.0
        hist[k, 1] = 0.0
        hist[k, 2] = 0.0
        if wide:
            hist[k, 3] = 0.0
        if dx * dx + dy * dy + dz * dz < rs * rs:  # only touching pairs carry history
            nbr[k] = nbr[touching]
            nbr[touching] = j
            h0, h1, h2, h3 = _old_history(i, j, old_of_new, old_ptr, old_nbr, old_hist)
            hist[touching, 0] = h0
            hist[touching, 1] = h1
            hist[touching, 2] = h2
            if wide:
                hist[touching, 3] = h3
            touching += 1
    return touching - start


@njit(inline="always")
def _scan_row(
    i,
    fill,
    start,
    limit,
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
):
    """Count (fill=0) or write (fill=1 or 2, see ``_try_pair``) the neighbours of row i.

    A small particle scans its own cell (partners of higher index) and, when the
    grid has at least 3 cells along x and z, the 13 cells of the forward half
    shell (each neighbouring cell pair is then examined once); on a narrower grid
    it scans all 27 cells and keeps partners of higher index.  A large particle
    scans every cell its reach overlaps, then the other large particles.
    """
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    ri = radius[i]
    count = 0
    if not large[i]:
        ix, iy, iz = cell_coords(x, i, y0, cx, cy, cz, ncx, ncy, ncz)
        half = ncx >= 3 and ncz >= 3
        if half and 1 <= ix <= ncx - 2:
            # away from the x edges the half shell is 6 runs of consecutive cells
            # (cells are numbered x fastest): the own cell (partners of higher index),
            # the next cell along x, then 3-cell strips at (oy, oz) = (0, 1), (1, -1),
            # (1, 0), (1, 1): fewer, longer loops than 14 single cells
            cell = (iy * ncz + iz) * ncx + ix
            for p in range(cell_start[cell], cell_start[cell + 1]):
                j = cell_atoms[p]
                if j > i:
                    count += _try_pair(
                        i,
                        j,
                        xi,
                        yi,
                        zi,
                        ri,
                        x,
                        radius,
                        lx,
                        lz,
                        skin,
                        fill,
                        start + count,
                        limit,
                        nbr,
                    )
            for p in range(cell_start[cell + 1], cell_start[cell + 2]):
                count += _try_pair(
                    i,
                    cell_atoms[p],
                    xi,
                    yi,
                    zi,
                    ri,
                    x,
                    radius,
                    lx,
                    lz,
                    skin,
                    fill,
                    start + count,
                    limit,
                    nbr,
                )
            for q in range(4):
                cyi = iy + (0 if q == 0 else 1)
                if cyi >= ncy:
                    continue
                czi = _wrap(iz + (1 if q == 0 else q - 2), ncz)
                first = (cyi * ncz + czi) * ncx + ix - 1
                for p in range(cell_start[first], cell_start[first + 3]):
                    count += _try_pair(
                        i,
                        cell_atoms[p],
                        xi,
                        yi,
                        zi,
                        ri,
                        x,
                        radius,
                        lx,
                        lz,
                        skin,
                        fill,
                        start + count,
                        limit,
                        nbr,
                    )
            return count
        for oy in range(0 if half else -1, 2):
            cyi = iy + oy
            if cyi < 0 or cyi >= ncy:
                continue
            for oz in range(-1, 2):
                if (
                    (half and oy == 0 and oz < 0)
                    or (ncz < 3 and oz == -1)
                    or (ncz == 1 and oz == 1)
                ):
                    continue
                czi = _wrap(iz + oz, ncz)
                for ox in range(-1, 2):
                    if half and oy == 0 and oz == 0 and ox < 0:
                        continue
                    if (ncx < 3 and ox == -1) or (ncx == 1 and ox == 1):
                        continue  # fewer than 3 cells along x: each cell once
                    cell = (cyi * ncz + czi) * ncx + _wrap(ix + ox, ncx)
                    own = oy == 0 and oz == 0 and ox == 0
                    for p in range(cell_start[cell], cell_start[cell + 1]):
                        j = cell_atoms[p]
                        if (own or not half) and j <= i:
                            continue
                        count += _try_pair(
                            i,
                            j,
                            xi,
                            yi,
                            zi,
                            ri,
                            x,
                            radius,
                            lx,
                            lz,
                            skin,
                            fill,
                            start + count,
                            limit,
                            nbr,
                        )
        return count
    reach = ri + rmax_small + skin
    fx0, nxr, wx = _axis_range(
        int(math.floor((xi - reach) / cx)), int(math.floor((xi + reach) / cx)), ncx, True
    )
    fy0, nyr, wy = _axis_range(
        int(math.floor((yi - reach - y0) / cy)), int(math.floor((yi + reach - y0) / cy)), ncy, False
    )
    fz0, nzr, wz = _axis_range(
        int(math.floor((zi - reach) / cz)), int(math.floor((zi + reach) / cz)), ncz, True
    )
    for b in range(nyr):
        cyi = fy0 + b
        for c in range(nzr):
            czi = _wrap(fz0 + c, ncz) if wz else fz0 + c
            for a in range(nxr):
                cxi = _wrap(fx0 + a, ncx) if wx else fx0 + a
                cell = (cyi * ncz + czi) * ncx + cxi
                for p in range(cell_start[cell], cell_start[cell + 1]):
                    count += _try_pair(
                        i,
                        cell_atoms[p],
                        xi,
                        yi,
                        zi,
                        ri,
                        x,
                        radius,
                        lx,
                        lz,
                        skin,
                        fill,
                        start + count,
                        limit,
                        nbr,
                    )
    for q in range(large_ids.shape[0]):  # large-large, in the row of the smaller index
        j = large_ids[q]
        if j > i:
            count += _try_pair(
                i, j, xi, yi, zi, ri, x, radius, lx, lz, skin, fill, start + count, limit, nbr
            )
    return count


@njit(parallel=True, cache=True)
def count_neighbours(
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
):
    """Row lengths of the half list; returns row_ptr (n + 1,)."""
    n = x.shape[0]
    counts = np.zeros(n + 1, np.int64)
    dummy_i = np.empty(0, np.uint32)
    for i in prange(n):
        counts[i + 1] = _scan_row(
            i,
            0,
            0,
            0,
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
            dummy_i,
        )
    for i in range(n):
        counts[i + 1] += counts[i]
    return counts


@njit(parallel=True, cache=True)
def fill_neighbours(
    row_ptr,
    nbr,
    hist,
    row_touch,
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
    old_of_new,
    old_ptr,
    old_nbr,
    old_hist,
):
    """Write the half list into ``nbr``, carry the old histories into ``hist`` and count
    each row's touching pairs into ``row_touch``.

    ``old_of_new[i]`` is the index particle i had when the old list
    (``old_ptr``, ``old_nbr``, ``old_hist``) was built.
    """
    n = x.shape[0]
    for i in prange(n):
        _scan_row(
            i,
            1,
            row_ptr[i],
            row_ptr[i + 1],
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
        )
        row_touch[i] = _carry_row_history(
            i,
            row_ptr[i],
            row_ptr[i + 1],
            x,
            radius,
            lx,
            lz,
            nbr,
            hist,
            old_of_new,
            old_ptr,
            old_nbr,
            old_hist,
        )


@njit(parallel=True, cache=True)
def scan_neighbours_chunked(
    chunk_rows,
    base,
    row_len,
    scratch,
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
):
    """One-pass build, part 1: chunk c writes its rows' partners into ``scratch`` from
    ``base[c]`` on, never past ``base[c + 1] - 1`` (its scratch slot), and each row's
    length into ``row_len``.  Returns the number of entries each chunk needed; where
    that reaches its room, the chunk's rows are incomplete and the caller rebuilds
    with the exact two-pass count and fill.
    """
    nchunk = chunk_rows.shape[0] - 1
    used = np.zeros(nchunk, np.int64)
    for c in prange(nchunk):
        k = base[c]
        limit = base[c + 1] - 1  # the chunk's last slot is scratch
        for i in range(chunk_rows[c], chunk_rows[c + 1]):
            cnt = _scan_row(
                i,
                2,
                k,
                limit,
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
                scratch,
            )
            row_len[i] = cnt
            k += cnt
        used[c] = k - base[c]
    return used


@njit(parallel=True, cache=True)
def place_rows(
    chunk_rows,
    base,
    row_ptr,
    scratch,
    nbr,
    hist,
    row_touch,
    x,
    radius,
    lx,
    lz,
    old_of_new,
    old_ptr,
    old_nbr,
    old_hist,
):
    """One-pass build, part 2: each chunk moves its rows from ``scratch`` to their
    final place in ``nbr`` (rows given by ``row_ptr``) and carries their histories
    there (touching pairs first, see ``_carry_row_history``); no copy of the
    histories is moved afterwards."""
    nchunk = chunk_rows.shape[0] - 1
    for c in prange(nchunk):
        src = base[c]
        for i in range(chunk_rows[c], chunk_rows[c + 1]):
            for k in range(row_ptr[i], row_ptr[i + 1]):
                nbr[k] = scratch[src]
                src += 1
            row_touch[i] = _carry_row_history(
                i,
                row_ptr[i],
                row_ptr[i + 1],
                x,
                radius,
                lx,
                lz,
                nbr,
                hist,
                old_of_new,
                old_ptr,
                old_nbr,
                old_hist,
            )


@njit(cache=True)
def brute_force_pairs(x, radius, lx, lz, skin):
    """Every pair within r_i + r_j + skin by the O(N^2) double loop (reference)."""
    n = x.shape[0]
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[i, 0] - x[j, 0]
            dx -= lx * round(dx / lx)
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            dz -= lz * round(dz / lz)
            cut = radius[i] + radius[j] + skin
            if dx * dx + dy * dy + dz * dz < cut * cut:
                out.append((i, j))
    return out
