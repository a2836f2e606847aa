"""Force kernels: the pair loop over the half list, the floor, gravity.

The rows of the small particles (``0 .. n_small - 1``; the large ones, the
intruders, come after them in the internal order) are split into ``nchunk``
contiguous ranges ``[lo_c, hi_c)`` of about equal pair count, one per thread.
A chunk writes its rows' forces and the reactions on partners inside its own
range straight into ``f`` and ``tau``; a reaction on a partner outside it goes
into the chunk's spill windows, which cover the ``below = spill_len[c, 0]``
indices under ``lo_c`` (slots ``j - lo_c + below``) and the ``spill_len[c, 1]``
indices from ``hi_c`` on (slots ``below + j - hi_c``).  Their lengths are set at
each list build from the partners the chunk's rows have; with particles in cell
order partners lie within about one layer of cells (most have higher indices;
pairs across the periodic x or z boundary can have lower ones).  No two threads write the same
memory, so the reaction pass is race-free; after the threads join, the spills
are added in chunk order and the rows of the large particles are done serially
(a large particle's row holds every pair it has).  The sum order is fixed: results
do not depend on thread timing.  No per-thread copy of the whole force array is
kept, summed or zeroed.

Gravity (none on driven bodies) is where each particle's force starts; the
floor contacts of the few particles near the floor are added by ``floor_forces``.

Contact parameters come from the contact model's packed array ``params[S + 1, S + 1,
P]`` (the last species the floor; ``graindrag.contact_models``), and ``model`` says
which law reads them (``kernels.contact.make_contact_law``).  m_eff = m_i m_j / (m_i +
m_j) with every body's own mass, driven ones included (as LAMMPS computes it for atoms
moved by ``fix move``); against the floor m_eff = m_i.  Where every particle pair of a
species pair has one m_eff, ``params[a, b, P_MEFF]`` holds it (and the linear model's
eta_n) so it is read, not computed per contact (a square root and a division saved;
the values are bit-identical).  Where every small particle is of one species of equal
masses under the linear law (a drag bed of one grain size), their rows run with that
species pair's constants (``kernels.contact.make_uniform_linear_law``: no per-pair species,
mass or m_eff lookups, no model dispatch; the engine passes ``uniform``), the same
arithmetic to an ulp (fastmath may fuse it differently; tested against the general
loop).  Torques use the lever arm the law returns (r, or
r - delta/2 for a law that puts the force at the middle of the overlap).

``stats[c]`` receives per chunk (the last row: the large particles' rows): number
of touching pairs, the largest overlap as a fraction of the smaller radius, and
the two particles of that overlap.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from graindrag.kernels.contact import (
    LINEAR_HISTORY,
    P_ETAN,
    P_KN,
    P_KT,
    P_MEFF,
    P_MU,
    P_XT,
    U_ETAN,
    U_KN,
    U_KT,
    U_MEFF,
    U_MU,
    U_XT,
    hooke_history_law,
    make_contact_law,
    make_floor_contact,
    make_linear_history_contact,
    make_pair_contact,
    make_uniform_linear_law,
    min_image,
)
from graindrag.kernels.hertz_mindlin import hertz_mindlin_contact

# no nnan/ninf: the blow-up checks must still see NaN and inf
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


def _cpu(fn):
    return njit(inline="always", error_model="numpy", fastmath=FAST)(fn)


# every model's law, the dispatch between them, one listed pair, the floor contact: the
# shared statements of kernels.contact and the model modules compiled for the CPU (the
# CUDA force kernel compiles the same functions)
# (under fastmath the linear law's round-off differs from before the tier by about an
# ulp in frictional contacts: the same physics, not the same bits; see docs/verification.md)
_law = _cpu(
    make_contact_law(
        _cpu(make_linear_history_contact(_cpu(hooke_history_law))), _cpu(hertz_mindlin_contact)
    )
)
_listed_pair = _cpu(make_pair_contact(_law, min_image))
_floor_contact = _cpu(make_floor_contact(_law))


@njit(inline="always")
def _start_forces(lo, hi, f, tau, mass, inv_mass, gx, gy, gz):
    """f = gravity (none on driven bodies), tau = 0 for particles lo .. hi - 1."""
    for i in range(lo, hi):
        g = 0.0 if inv_mass[i] == 0.0 else mass[i]
        f[i, 0] = g * gx
        f[i, 1] = g * gy
        f[i, 2] = g * gz
        tau[i, 0] = 0.0
        tau[i, 1] = 0.0
        tau[i, 2] = 0.0


def _make_rows_forces(pair):
    """The rows loop of :func:`pair_forces` over one listed pair's function ``pair``
    (:func:`kernels.contact.make_pair_contact` with the law it is given)."""

    def rows_forces(
        lo,
        hi,
        own_lo,
        own_hi,
        below,
        sf,
        st,
        x,
        v,
        omega,
        radius,
        mass,
        species,
        row_ptr,
        nbr,
        hist,
        lx,
        lz,
        model,
        params,
        no_attraction,
        dt,
        update,
        f,
        tau,
    ):
        """The contacts of rows lo .. hi - 1: each row's force into f[i], the reaction on a
        partner in own_lo .. own_hi - 1 into f[j], on any other into the spill windows
        (slot j - own_lo + below below them, below + j - own_hi above).  Returns (touching
        pairs, largest overlap / smaller radius, its two particles)."""
        ncontact = 0
        worst = 0.0
        wi = -1
        wj = -1
        for i in range(lo, hi):
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            ri = radius[i]
            si = species[i]
            mi = mass[i]
            fix = 0.0
            fiy = 0.0
            fiz = 0.0
            tix = 0.0
            tiy = 0.0
            tiz = 0.0
            for k in range(row_ptr[i], row_ptr[i + 1]):
                j = nbr[k]
                touch, fx, fy, fz, tx, ty, tz, rj, ov, cut = pair(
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
                ncontact += 1
                fix += fx
                fiy += fy
                fiz += fz
                ai = ri - cut  # lever arms: the radius, or less (kernels.contact)
                aj = rj - cut
                tix -= ai * tx
                tiy -= ai * ty
                tiz -= ai * tz
                if own_lo <= j < own_hi:
                    f[j, 0] -= fx
                    f[j, 1] -= fy
                    f[j, 2] -= fz
                    tau[j, 0] -= aj * tx
                    tau[j, 1] -= aj * ty
                    tau[j, 2] -= aj * tz
                else:
                    q = j - own_lo + below if j < own_lo else below + j - own_hi
                    sf[q, 0] -= fx
                    sf[q, 1] -= fy
                    sf[q, 2] -= fz
                    st[q, 0] -= aj * tx
                    st[q, 1] -= aj * ty
                    st[q, 2] -= aj * tz
                if ov > worst * min(ri, rj):  # no division unless a new worst
                    worst = ov / min(ri, rj)
                    wi = i
                    wj = j
            f[i, 0] += fix
            f[i, 1] += fiy
            f[i, 2] += fiz
            tau[i, 0] += tix
            tau[i, 1] += tiy
            tau[i, 2] += tiz
        return ncontact, worst, wi, wj

    return njit(inline="always", error_model="numpy", fastmath=FAST)(rows_forces)


# every row's pairs through the model's law; the small particles' rows, where all their
# pairs share one species of equal masses under the linear law, through one set of
# constants (the per-pair species, mass and m_eff lookups and the dispatch left out):
# the same arithmetic, 13-20 % less time a step at rest (1-2 threads, bench/README.md)
_rows_forces = _make_rows_forces(_listed_pair)
_uniform_rows_forces = _make_rows_forces(
    _cpu(
        make_pair_contact(_cpu(make_uniform_linear_law(_cpu(hooke_history_law))), min_image, False)
    )
)


@njit(parallel=True, cache=True, error_model="numpy", fastmath=FAST)
def pair_forces(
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
    chunk_rows,
    lx,
    lz,
    model,
    params,
    no_attraction,
    dt,
    update,
    gx,
    gy,
    gz,
    f,
    tau,
    spill_f,
    spill_t,
    spill_len,
    stats,
    uniform=-1,
):
    """f, tau = gravity + every listed contact (see the module docstring).  ``uniform``:
    the one species of every small particle where the linear law's constants of its pairs
    are tabled (the small rows then run :func:`_uniform_rows_forces`), else -1."""
    nchunk = chunk_rows.shape[0] - 1
    n = x.shape[0]
    n_small = chunk_rows[nchunk]
    u = uniform
    if u >= 0 and (model != LINEAR_HISTORY or params[u, u, P_MEFF] <= 0.0):
        u = -1
    consts = np.zeros(6)  # make_uniform_linear_law's (U_MEFF, U_KN, ...)
    if u >= 0:
        consts[U_MEFF] = params[u, u, P_MEFF]
        consts[U_KN] = params[u, u, P_KN]
        consts[U_KT] = params[u, u, P_KT]
        consts[U_ETAN] = params[u, u, P_ETAN]
        consts[U_XT] = params[u, u, P_XT]
        consts[U_MU] = params[u, u, P_MU]
    for c in prange(nchunk):
        lo = chunk_rows[c]
        hi = chunk_rows[c + 1]
        sf = spill_f[c]
        st = spill_t[c]
        below = spill_len[c, 0]
        for q in range(below + spill_len[c, 1]):
            for d in range(3):
                sf[q, d] = 0.0
                st[q, d] = 0.0
        _start_forces(lo, hi, f, tau, mass, inv_mass, gx, gy, gz)
        if u >= 0:
            stats[c, 0], stats[c, 1], stats[c, 2], stats[c, 3] = _uniform_rows_forces(
                lo,
                hi,
                lo,
                hi,
                below,
                sf,
                st,
                x,
                v,
                omega,
                radius,
                mass,
                species,
                row_ptr,
                nbr,
                hist,
                lx,
                lz,
                model,
                consts,
                no_attraction,
                dt,
                update,
                f,
                tau,
            )
        else:
            stats[c, 0], stats[c, 1], stats[c, 2], stats[c, 3] = _rows_forces(
                lo,
                hi,
                lo,
                hi,
                below,
                sf,
                st,
                x,
                v,
                omega,
                radius,
                mass,
                species,
                row_ptr,
                nbr,
                hist,
                lx,
                lz,
                model,
                params,
                no_attraction,
                dt,
                update,
                f,
                tau,
            )
    # serial: the spills in chunk order, then the large particles' rows (every partner
    # written in place)
    for c in range(nchunk):
        below = spill_len[c, 0]
        first = chunk_rows[c] - below
        for q in range(below):
            for d in range(3):
                f[first + q, d] += spill_f[c, q, d]
                tau[first + q, d] += spill_t[c, q, d]
        hi = chunk_rows[c + 1]
        for q in range(spill_len[c, 1]):
            for d in range(3):
                f[hi + q, d] += spill_f[c, below + q, d]
                tau[hi + q, d] += spill_t[c, below + q, d]
    _start_forces(n_small, n, f, tau, mass, inv_mass, gx, gy, gz)
    stats[nchunk, 0], stats[nchunk, 1], stats[nchunk, 2], stats[nchunk, 3] = _rows_forces(
        n_small,
        n,
        0,
        n,
        0,
        spill_f[0],
        spill_t[0],
        x,
        v,
        omega,
        radius,
        mass,
        species,
        row_ptr,
        nbr,
        hist,
        lx,
        lz,
        model,
        params,
        no_attraction,
        dt,
        update,
        f,
        tau,
    )


# ------------------------------------------------------------------ sleeping grains
def _make_sleeping_rows_forces(pair):
    """The rows loop of :func:`pair_forces_sleeping`: :func:`_make_rows_forces`'s loop,
    the same sums in the same order, with the pairs of two sleeping grains left out
    (their forces are frozen in ``f_frozen``), the rows ``row_skip`` marks (a sleeping
    grain whose partners all sleep) not visited, and the wakes it sees flagged in
    ``wake``: the sleeping grain of a new contact with an awake one (a pair that touches
    with no tangential history yet) and, with ``wake_on_touch`` (the large bodies'
    rows), every sleeping grain a body touches (``graindrag.sleep``)."""

    def rows_forces(
        lo,
        hi,
        own_lo,
        own_hi,
        below,
        sf,
        st,
        x,
        v,
        omega,
        radius,
        mass,
        species,
        row_ptr,
        nbr,
        hist,
        lx,
        lz,
        model,
        params,
        no_attraction,
        dt,
        update,
        f,
        tau,
        asleep,
        row_skip,
        wake,
        wake_on_touch,
    ):
        ncontact = 0
        worst = 0.0
        wi = -1
        wj = -1
        for i in range(lo, hi):
            if row_skip[i]:
                continue
            si_asleep = asleep[i] != 0
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            ri = radius[i]
            si = species[i]
            mi = mass[i]
            fix = 0.0
            fiy = 0.0
            fiz = 0.0
            tix = 0.0
            tiy = 0.0
            tiz = 0.0
            for k in range(row_ptr[i], row_ptr[i + 1]):
                j = nbr[k]
                sj_asleep = asleep[j] != 0
                if si_asleep and sj_asleep:
                    continue  # frozen
                fresh = False
                if si_asleep or sj_asleep:
                    fresh = hist[k, 0] == 0.0 and hist[k, 1] == 0.0 and hist[k, 2] == 0.0
                touch, fx, fy, fz, tx, ty, tz, rj, ov, cut = pair(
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
                if update and (fresh or (wake_on_touch and sj_asleep)):
                    if si_asleep:
                        wake[i] = 1
                    else:
                        wake[j] = 1
                ncontact += 1
                fix += fx
                fiy += fy
                fiz += fz
                ai = ri - cut
                aj = rj - cut
                tix -= ai * tx
                tiy -= ai * ty
                tiz -= ai * tz
                if own_lo <= j < own_hi:
                    f[j, 0] -= fx
                    f[j, 1] -= fy
                    f[j, 2] -= fz
                    tau[j, 0] -= aj * tx
                    tau[j, 1] -= aj * ty
                    tau[j, 2] -= aj * tz
                else:
                    q = j - own_lo + below if j < own_lo else below + j - own_hi
                    sf[q, 0] -= fx
                    sf[q, 1] -= fy
                    sf[q, 2] -= fz
                    st[q, 0] -= aj * tx
                    st[q, 1] -= aj * ty
                    st[q, 2] -= aj * tz
                if ov > worst * min(ri, rj):
                    worst = ov / min(ri, rj)
                    wi = i
                    wj = j
            f[i, 0] += fix
            f[i, 1] += fiy
            f[i, 2] += fiz
            tau[i, 0] += tix
            tau[i, 1] += tiy
            tau[i, 2] += tiz
        return ncontact, worst, wi, wj

    return njit(inline="always", error_model="numpy", fastmath=FAST)(rows_forces)


_sleeping_rows_forces = _make_sleeping_rows_forces(_listed_pair)
_sleeping_uniform_rows_forces = _make_sleeping_rows_forces(
    _cpu(
        make_pair_contact(_cpu(make_uniform_linear_law(_cpu(hooke_history_law))), min_image, False)
    )
)


@njit(inline="always")
def _start_sleeping_forces(lo, hi, f, tau, mass, inv_mass, gx, gy, gz, f_frozen, tau_frozen):
    """f = gravity (none on driven bodies) + the frozen pairs' sum, tau = their torques
    (both exactly 0 for an awake grain)."""
    for i in range(lo, hi):
        g = 0.0 if inv_mass[i] == 0.0 else mass[i]
        f[i, 0] = g * gx + f_frozen[i, 0]
        f[i, 1] = g * gy + f_frozen[i, 1]
        f[i, 2] = g * gz + f_frozen[i, 2]
        tau[i, 0] = tau_frozen[i, 0]
        tau[i, 1] = tau_frozen[i, 1]
        tau[i, 2] = tau_frozen[i, 2]


@njit(parallel=True, cache=True, error_model="numpy", fastmath=FAST)
def pair_forces_sleeping(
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
    chunk_rows,
    lx,
    lz,
    model,
    params,
    no_attraction,
    dt,
    update,
    gx,
    gy,
    gz,
    f,
    tau,
    spill_f,
    spill_t,
    spill_len,
    stats,
    uniform,
    asleep,
    row_skip,
    wake,
    f_frozen,
    tau_frozen,
):
    """:func:`pair_forces` with sleeping grains (``graindrag.sleep``): f, tau = gravity +
    the frozen forces of the pairs of two sleeping grains (``f_frozen``, ``tau_frozen``
    per grain) + every other listed contact, computed as :func:`pair_forces` computes
    it; the pairs of two sleeping grains are not visited.  ``wake[i]`` is set for a
    sleeping grain that an awake one touches anew or a body touches (read and cleared
    by ``kernels.sleep.wake_grains``)."""
    nchunk = chunk_rows.shape[0] - 1
    n = x.shape[0]
    n_small = chunk_rows[nchunk]
    u = uniform
    if u >= 0 and (model != LINEAR_HISTORY or params[u, u, P_MEFF] <= 0.0):
        u = -1
    consts = np.zeros(6)
    if u >= 0:
        consts[U_MEFF] = params[u, u, P_MEFF]
        consts[U_KN] = params[u, u, P_KN]
        consts[U_KT] = params[u, u, P_KT]
        consts[U_ETAN] = params[u, u, P_ETAN]
        consts[U_XT] = params[u, u, P_XT]
        consts[U_MU] = params[u, u, P_MU]
    for c in prange(nchunk):
        lo = chunk_rows[c]
        hi = chunk_rows[c + 1]
        sf = spill_f[c]
        st = spill_t[c]
        below = spill_len[c, 0]
        for q in range(below + spill_len[c, 1]):
            for d in range(3):
                sf[q, d] = 0.0
                st[q, d] = 0.0
        _start_sleeping_forces(lo, hi, f, tau, mass, inv_mass, gx, gy, gz, f_frozen, tau_frozen)
        if u >= 0:
            stats[c, 0], stats[c, 1], stats[c, 2], stats[c, 3] = _sleeping_uniform_rows_forces(
                lo,
                hi,
                lo,
                hi,
                below,
                sf,
                st,
                x,
                v,
                omega,
                radius,
                mass,
                species,
                row_ptr,
                nbr,
                hist,
                lx,
                lz,
                model,
                consts,
                no_attraction,
                dt,
                update,
                f,
                tau,
                asleep,
                row_skip,
                wake,
                False,
            )
        else:
            stats[c, 0], stats[c, 1], stats[c, 2], stats[c, 3] = _sleeping_rows_forces(
                lo,
                hi,
                lo,
                hi,
                below,
                sf,
                st,
                x,
                v,
                omega,
                radius,
                mass,
                species,
                row_ptr,
                nbr,
                hist,
                lx,
                lz,
                model,
                params,
                no_attraction,
                dt,
                update,
                f,
                tau,
                asleep,
                row_skip,
                wake,
                False,
            )
    for c in range(nchunk):
        below = spill_len[c, 0]
        first = chunk_rows[c] - below
        for q in range(below):
            for d in range(3):
                f[first + q, d] += spill_f[c, q, d]
                tau[first + q, d] += spill_t[c, q, d]
        hi = chunk_rows[c + 1]
        for q in range(spill_len[c, 1]):
            for d in range(3):
                f[hi + q, d] += spill_f[c, below + q, d]
                tau[hi + q, d] += spill_t[c, below + q, d]
    _start_sleeping_forces(n_small, n, f, tau, mass, inv_mass, gx, gy, gz, f_frozen, tau_frozen)
    stats[nchunk, 0], stats[nchunk, 1], stats[nchunk, 2], stats[nchunk, 3] = _sleeping_rows_forces(
        n_small,
        n,
        0,
        n,
        0,
        spill_f[0],
        spill_t[0],
        x,
        v,
        omega,
        radius,
        mass,
        species,
        row_ptr,
        nbr,
        hist,
        lx,
        lz,
        model,
        params,
        no_attraction,
        dt,
        update,
        f,
        tau,
        asleep,
        row_skip,
        wake,
        True,
    )


@njit(parallel=True, cache=True)
def spill_lengths(chunk_rows, row_ptr, nbr):
    """Per chunk c: (lo_c - the lowest partner index, 1 + the highest - hi_c), each at
    least 0: the lengths of its spill windows below and above its own rows."""
    nchunk = chunk_rows.shape[0] - 1
    out = np.zeros((nchunk, 2), np.int64)
    for c in prange(nchunk):
        lo = chunk_rows[c]
        hi = chunk_rows[c + 1]
        below = 0
        above = 0
        for k in range(row_ptr[lo], row_ptr[hi]):
            below = max(below, lo - nbr[k])
            above = max(above, nbr[k] - hi + 1)
        out[c, 0] = below
        out[c, 1] = above
    return out


@njit(parallel=True, cache=True, error_model="numpy", fastmath=FAST)
def floor_forces(
    floor_idx,
    f,
    tau,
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
    dt,
    update,
    floor_force,
    floor_overlap,
    yf,
    vfx,
    vfy,
    vfz,
):
    """Contacts with the floor y = yf (velocity vf; 0 for a fixed floor) of the particles
    listed near it (meff = m_i).

    ``floor_idx`` lists the free particles within r + skin of the floor's highest position
    at the last neighbour build (only they can touch it before the next); slot s holds the
    tangential history, the floor's force on the particle (N) and the overlap as
    a fraction of the radius (0 without contact).
    """
    for s in prange(floor_idx.shape[0]):
        i = floor_idx[s]
        touch, fx, fy, fz, tx, ty, tz, ov, cut = _floor_contact(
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
            s,
            dt,
            update,
            yf,
            vfx,
            vfy,
            vfz,
        )
        floor_force[s, 0] = fx
        floor_force[s, 1] = fy
        floor_force[s, 2] = fz
        floor_overlap[s] = ov
        if touch:
            ai = radius[i] - cut
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            tau[i, 0] -= ai * tx
            tau[i, 1] -= ai * ty
            tau[i, 2] -= ai * tz


@njit(parallel=True, cache=True)
def first_nonfinite(x, v):
    """Index of the first particle with a non-finite position or velocity, or -1."""
    n = x.shape[0]
    bad = np.full(n, False)
    for i in prange(n):
        s = x[i, 0] + x[i, 1] + x[i, 2] + v[i, 0] + v[i, 1] + v[i, 2]
        bad[i] = not np.isfinite(s)
    for i in range(n):
        if bad[i]:
            return i
    return -1


@njit(parallel=True, cache=True)
def kinetic_energy(v, omega, inv_mass, inv_inertia):
    """(translational, rotational) kinetic energy of the free particles, J."""
    n = v.shape[0]
    et = np.zeros(n)
    er = np.zeros(n)
    for i in prange(n):
        if inv_mass[i] != 0.0:
            et[i] = 0.5 / inv_mass[i] * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
        if inv_inertia[i] != 0.0:
            er[i] = 0.5 / inv_inertia[i] * (omega[i, 0] ** 2 + omega[i, 1] ** 2 + omega[i, 2] ** 2)
    return et.sum(), er.sum()


@njit(cache=True)
def momentum_sums(free, mass, v, f, floor, gas):
    """The momentum balance's sums in one pass (``Simulation.momentum_balance``): rows 0-3
    the free particles' sum m v, total force, floor force and gas force; rows 4-6 the
    others' total, floor and gas forces.  Each a sequential sum in index order, as
    NumPy sums the rows of an (n, 3) array: the same bits as ``a[mask].sum(axis=0)``."""
    out = np.zeros((7, 3))
    for i in range(free.shape[0]):
        if free[i]:
            for k in range(3):
                out[0, k] += mass[i] * v[i, k]
                out[1, k] += f[i, k]
                out[2, k] += floor[i, k]
                out[3, k] += gas[i, k]
        else:
            for k in range(3):
                out[4, k] += f[i, k]
                out[5, k] += floor[i, k]
                out[6, k] += gas[i, k]
    return out


@njit(parallel=True, cache=True)
def count_faster_along(v, ex, ey, ez, speeds, skip):
    """How many particles (all but index ``skip``) have v . e above each of ``speeds``."""
    n = v.shape[0]
    m = speeds.shape[0]
    nchunk = min(n, 64)
    counts = np.zeros((max(nchunk, 1), m), np.int64)
    for c in prange(nchunk):
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            if i == skip:
                continue
            a = v[i, 0] * ex + v[i, 1] * ey + v[i, 2] * ez
            for q in range(m):
                if a > speeds[q]:
                    counts[c, q] += 1
    return counts.sum(axis=0)


@njit(cache=True, error_model="numpy")
def listed_contact_forces(
    rows,
    cols,
    x,
    v,
    omega,
    radius,
    mass,
    species,
    hist_of_pair,
    lx,
    lz,
    model,
    params,
    no_attraction,
    dt,
):
    """Force on i of each touching listed pair (i, j): the contact law re-evaluated.

    A measurement: the tangential history is read, never advanced (``update`` false),
    so the state is unchanged; the pair is evaluated by the pair loop's own
    ``_listed_pair``.  The pairs passed are touching ones.  Returns (force on i (P, 3),
    unit normal from j to i (P, 3)).
    """
    p = rows.shape[0]
    force = np.zeros((p, 3))
    normal = np.zeros((p, 3))
    for q in range(p):
        i = rows[q]
        j = cols[q]
        touch, fx, fy, fz, tx, ty, tz, rj, ov, cut = _listed_pair(
            i,
            j,
            q,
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
            hist_of_pair,
            lx,
            lz,
            model,
            params,
            no_attraction,
            dt,
            False,
        )
        force[q, 0] = fx
        force[q, 1] = fy
        force[q, 2] = fz
        delx = min_image(x[i, 0] - x[j, 0], lx)
        dely = x[i, 1] - x[j, 1]
        delz = min_image(x[i, 2] - x[j, 2], lz)
        r = math.sqrt(delx * delx + dely * dely + delz * delz)
        normal[q, 0] = delx / r
        normal[q, 1] = dely / r
        normal[q, 2] = delz / r
    return force, normal
