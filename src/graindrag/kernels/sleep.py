"""Kernels of the sleeping grains (``graindrag.sleep`` states the rules they apply).

Per grain (engine index order): ``asleep`` (uint8), ``calm`` (int32: consecutive steps
below every threshold), ``wake`` (uint8: a wake the pair loop saw this step, see
``kernels.forces.pair_forces_sleeping``), ``f_frozen`` and ``tau_frozen`` ((n, 3): the
sum of the frozen forces and torques of the grain's pairs with other sleeping grains;
exactly 0 for an awake grain) and ``row_skip`` (uint8: a sleeping grain whose listed
partners all sleep, its row not visited by the pair loop).

Thresholds are squared here: ``v2`` (m^2/s^2) on |v|^2, ``w2`` (rad^2/s^2) on
|omega|^2, and ``f_frac2 * g2`` on |f|^2 / m^2 (the net force as a fraction of the
grain's weight m |g|).  Every comparison is strict, so zero thresholds never let a grain
sleep.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from graindrag.kernels.forces import FAST, _listed_pair
from graindrag.kernels.integrate import _drift, _kick


@njit(parallel=True, cache=True)
def count_calm(v, omega, f, mass, inv_mass, large, asleep, calm, v2, w2, fg2):
    """calm[i] += 1 for every awake free small grain whose speed, spin and net force are
    below the thresholds (``fg2`` = (force fraction x |g|)^2), else calm[i] = 0."""
    for i in prange(v.shape[0]):
        if asleep[i] or large[i] or inv_mass[i] == 0.0:
            calm[i] = 0
            continue
        vv = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        ww = omega[i, 0] * omega[i, 0] + omega[i, 1] * omega[i, 1] + omega[i, 2] * omega[i, 2]
        ff = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
        m = mass[i]
        if vv < v2 and ww < w2 and ff < fg2 * m * m:
            calm[i] += 1
        else:
            calm[i] = 0


@njit(cache=True)
def fall_asleep(v, omega, calm, steps, asleep, changed, changed_idx):
    """Put every grain calm for ``steps`` steps or more to sleep (v = omega = 0); mark it
    in ``changed`` and list it in ``changed_idx``.  Returns how many fell asleep."""
    n_new = 0
    for i in range(v.shape[0]):
        if asleep[i] == 0 and calm[i] >= steps:
            asleep[i] = 1
            changed[i] = 1
            changed_idx[n_new] = i
            for d in range(3):
                v[i, d] = 0.0
                omega[i, d] = 0.0
            n_new += 1
    return n_new


@njit(cache=True)
def wake_grains(f, mass, asleep, wake, calm, changed, changed_idx, fg2, wake_all):
    """Wake every sleeping grain flagged in ``wake`` or whose net force exceeds the
    threshold (all of them with ``wake_all``); clear ``wake``; mark the woken in
    ``changed`` and list them in ``changed_idx``.  Returns how many woke."""
    n_woken = 0
    for i in range(f.shape[0]):
        if asleep[i]:
            ff = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
            m = mass[i]
            if wake_all or wake[i] or not (ff <= fg2 * m * m):
                asleep[i] = 0
                calm[i] = 0
                changed[i] = 1
                changed_idx[n_woken] = i
                n_woken += 1
        wake[i] = 0
    return n_woken


@njit(cache=True)
def transpose(row_ptr, nbr, n):
    """The half list by column: ``col_ptr`` (n + 1), ``col_pair`` (the pair index k of
    each listed pair whose partner is j, for j in order) and ``col_row`` (its row): the
    rows a grain appears in."""
    count = np.zeros(n + 1, np.int64)
    for k in range(nbr.shape[0]):
        count[nbr[k] + 1] += 1
    for j in range(n):
        count[j + 1] += count[j]
    col_ptr = count.copy()
    fill = count[:n].copy()
    col_pair = np.empty(nbr.shape[0], np.int64)
    col_row = np.empty(nbr.shape[0], np.int64)
    for i in range(n):
        for k in range(row_ptr[i], row_ptr[i + 1]):
            j = nbr[k]
            col_pair[fill[j]] = k
            col_row[fill[j]] = i
            fill[j] += 1
    return col_ptr, col_pair, col_row


@njit(inline="always", error_model="numpy", fastmath=FAST)
def _refreeze_pair(
    i,
    j,
    k,
    now,
    hist,
    x,
    v,
    omega,
    radius,
    mass,
    species,
    lx,
    lz,
    model,
    params,
    no_attraction,
    dt,
    f_frozen,
    tau_frozen,
    scratch,
):
    """Add (``now``) or remove the frozen force of the pair (i, j) at hist[k]; returns
    +1 / -1 for a touching pair, else 0."""
    for q in range(hist.shape[1]):
        scratch[0, q] = hist[k, q]
    touch, fx, fy, fz, tx, ty, tz, rj, ov, cut = _listed_pair(
        i,
        j,
        0,
        x[i, 0],
        x[i, 1],
        x[i, 2],
        radius[i],
        species[i],
        mass[i],
        x,
        v,
        omega,
        radius,
        mass,
        species,
        scratch,
        lx,
        lz,
        model,
        params,
        no_attraction,
        dt,
        False,
    )
    if not touch:
        return 0
    s = 1.0 if now else -1.0
    ai = radius[i] - cut
    aj = rj - cut
    f_frozen[i, 0] += s * fx
    f_frozen[i, 1] += s * fy
    f_frozen[i, 2] += s * fz
    f_frozen[j, 0] -= s * fx
    f_frozen[j, 1] -= s * fy
    f_frozen[j, 2] -= s * fz
    tau_frozen[i, 0] -= s * ai * tx
    tau_frozen[i, 1] -= s * ai * ty
    tau_frozen[i, 2] -= s * ai * tz
    tau_frozen[j, 0] -= s * aj * tx
    tau_frozen[j, 1] -= s * aj * ty
    tau_frozen[j, 2] -= s * aj * tz
    return 1 if now else -1


@njit(cache=True, error_model="numpy", fastmath=FAST)
def refreeze(
    row_ptr,
    nbr,
    col_ptr,
    col_pair,
    col_row,
    hist,
    changed,
    changed_idx,
    n_changed,
    asleep,
    x,
    v,
    omega,
    radius,
    mass,
    species,
    lx,
    lz,
    model,
    params,
    no_attraction,
    dt,
    f_frozen,
    tau_frozen,
    scratch,
    row_skip,
):
    """Bring the frozen sums up to date after the grains ``changed_idx[:n_changed]``
    flipped their sleep (``asleep`` is the new state, the old one asleep xor
    ``changed``): each of their listed pairs that became frozen (both asleep now, not
    before) adds its force, evaluated now by the pair loop's law without advancing the
    spring (``scratch``: one history row, so that ``hist`` is not written), to its two
    grains' sums; each that thawed subtracts it.  A pair of two changed grains is done
    once (from its row).  A woken grain's sums are then set to exactly 0, and its row
    and every row it appears in are marked to be visited (``row_skip`` = 0; the rows
    that may be skipped after grains fell asleep are marked by ``mark_skipped_rows``).
    Sleeping grains have v = omega = 0, so a frozen force is the contact's elastic
    force, and the same numbers are added and later subtracted.  ``changed`` is cleared.
    Returns the change in the number of frozen touching pairs."""
    delta = 0
    for q in range(n_changed):
        c = changed_idx[q]
        nc = asleep[c] != 0
        oc = not nc
        for k in range(row_ptr[c], row_ptr[c + 1]):  # c's own row: (c, j)
            j = nbr[k]
            nj = asleep[j] != 0
            oj = nj != (changed[j] != 0)
            now = nc and nj
            if now != (oc and oj):
                delta += _refreeze_pair(
                    c,
                    j,
                    k,
                    now,
                    hist,
                    x,
                    v,
                    omega,
                    radius,
                    mass,
                    species,
                    lx,
                    lz,
                    model,
                    params,
                    no_attraction,
                    dt,
                    f_frozen,
                    tau_frozen,
                    scratch,
                )
        for p in range(col_ptr[c], col_ptr[c + 1]):  # the rows c is in: (i, c)
            k = col_pair[p]
            i = col_row[p]
            if not nc:
                row_skip[i] = 0  # a row with an awake partner is visited
            if changed[i]:
                continue  # done from i's row
            ni = asleep[i] != 0
            now = ni and nc
            if now != (ni and oc):
                delta += _refreeze_pair(
                    i,
                    c,
                    k,
                    now,
                    hist,
                    x,
                    v,
                    omega,
                    radius,
                    mass,
                    species,
                    lx,
                    lz,
                    model,
                    params,
                    no_attraction,
                    dt,
                    f_frozen,
                    tau_frozen,
                    scratch,
                )
    for q in range(n_changed):
        c = changed_idx[q]
        if asleep[c] == 0:
            row_skip[c] = 0
            for d in range(3):
                f_frozen[c, d] = 0.0
                tau_frozen[c, d] = 0.0
    for q in range(n_changed):
        changed[changed_idx[q]] = 0
    return delta


@njit(parallel=True, cache=True)
def mark_skipped_rows(row_ptr, nbr, asleep, row_skip):
    """row_skip[i] = 1 for a sleeping grain whose listed partners all sleep (nothing in
    its row to compute); returns the pairs listed in the rows left to visit."""
    n = row_skip.shape[0]
    visited = np.zeros(n, np.int64)
    for i in prange(n):
        skip = asleep[i] != 0
        if skip:
            for k in range(row_ptr[i], row_ptr[i + 1]):
                if asleep[nbr[k]] == 0:
                    skip = False
                    break
        row_skip[i] = 1 if skip else 0
        if not skip:
            visited[i] = row_ptr[i + 1] - row_ptr[i]
    return visited.sum()


@njit(parallel=True, cache=True)
def verlet_kick_drift_awake(x, v, omega, f, tau, inv_mass, inv_inertia, dt, asleep):
    """``kernels.integrate.verlet_kick_drift`` of the awake particles only."""
    for i in prange(x.shape[0]):
        if asleep[i] == 0:
            _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
            _drift(i, x, v, dt)


@njit(parallel=True, cache=True)
def verlet_kick_awake(v, omega, f, tau, inv_mass, inv_inertia, dt, asleep):
    """``kernels.integrate.verlet_kick`` of the awake particles only."""
    for i in prange(v.shape[0]):
        if asleep[i] == 0:
            _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
