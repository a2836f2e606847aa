"""The contact law: linear spring-dashpot with tangential history (thesis Eqns 3.1-3.3).

One statement of the physics, written as plain functions of scalars and arrays so
that the same source compiles for the CPU (``numba.njit``) and for a GPU
(``numba.cuda.jit(device=True)``): the law itself, the m_eff / eta_n rule, the
minimum image and periodic wrap, and the per-pair and floor set-up around the law
(``make_pair_contact``, ``make_floor_contact``: factories that take the target's
compiled helpers).

Legend (SI units; ``i`` and ``j`` are the two bodies, ``j`` may be the floor)

=========== ===============================================================
del         x_i - x_j (minimum image), m; for the floor (0, y_i, 0)
rsq         |del|^2, m^2
radsum      r_i + r_j, m (r_i alone for the floor)
vr          v_i - v_j, m/s
wr          r_i omega_i + r_j omega_j, m rad/s (r_i omega_i for the floor)
meff        m_i m_j / (m_i + m_j), kg, with each body's own mass (driven
            bodies too, as LAMMPS ``fix move``); m_i against the floor
kn, kt      normal and tangential spring stiffness, N/m
eta_n       normal damping coefficient, N s/m: eta_n = 2 zeta sqrt(kn meff) with
            the damping ratio zeta = -ln e / sqrt(pi^2 + ln^2 e) from the
            restitution e (the caller computes it, or takes it from a table
            when every pair of two species has the same meff)
xt          tangential / normal damping ratio: eta_t = xt * eta_n
mu          Coulomb friction coefficient
=========== ===============================================================

Conventions, chosen to equal LAMMPS ``pair gran/hooke/history`` (``dampflag 1``)
term by term, with ``gamma_n = eta_n / meff`` and ``gamma_t = xt * gamma_n``:

* normal (Eqn 3.2): F_n = (kn delta_n - eta_n v_n) n with delta_n = radsum - r,
  n = del / r, v_n = vr . n and eta_n = 2 zeta sqrt(kn meff), so that an isolated
  pair rebounds with restitution e and stays in contact for
  t_c = pi / (omega_0 sqrt(1 - zeta^2)), omega_0 = sqrt(kn / meff).
  With ``no_attraction`` the total normal force is clamped at zero
  (LAMMPS ``limit_damping``).
* tangential (Eqn 3.3): the relative velocity of the contact point is
  v_tr = v_t - wr x n.  The stored displacement xi is first advanced,
  xi += v_tr dt, then projected onto the current tangent plane (not rescaled),
  and F_t = -(kt xi + eta_t v_tr).  If |F_t| > mu |F_n| the force is scaled
  down to mu |F_n| and xi is set to the spring elongation that gives the
  scaled force: xi = -(F_t + eta_t v_tr) / kt.  (If xi was zero, F_t = 0.)
* torques (Eqn 3.5): tau_i = -r_i n x F_t and tau_j = -r_j n x F_t; the
  function returns tor = n x F_t.
* history is advanced only when ``update`` is true; the set-up force
  evaluation before a run does not advance it, as in LAMMPS.

Reference: LAMMPS documentation of ``pair_style gran/hooke/history``;
L. E. Silbert et al., Phys. Rev. E 64, 051302 (2001).
"""

from __future__ import annotations

import math

from numba import njit


def hooke_history_law(
    delx,
    dely,
    delz,
    rsq,
    radsum,
    vrx,
    vry,
    vrz,
    wrx,
    wry,
    wrz,
    meff,
    kn,
    kt,
    eta_n,
    xt,
    mu,
    no_attraction,
    h0,
    h1,
    h2,
    dt,
    update,
):
    """Force on body i and the new tangential history for one touching contact.

    Returns ``(fx, fy, fz, torx, tory, torz, h0, h1, h2, r)``: the force on i (N),
    ``tor = n x F_t`` (N; the torque on i is ``-r_i * tor``), the updated history
    (m) and the centre distance r (m).  The caller guarantees
    ``rsq < radsum**2``.
    """
    r = math.sqrt(rsq)
    rinv = 1.0 / r
    rsqinv = rinv * rinv

    # normal and tangential parts of the relative velocity
    vnnr = vrx * delx + vry * dely + vrz * delz
    vnx = delx * vnnr * rsqinv
    vny = dely * vnnr * rsqinv
    vnz = delz * vnnr * rsqinv
    vtx = vrx - vnx
    vty = vry - vny
    vtz = vrz - vnz

    # (r_i w_i + r_j w_j) / r
    wx = wrx * rinv
    wy = wry * rinv
    wz = wrz * rinv

    # normal force: spring + dashpot
    damp = eta_n * vnnr * rsqinv
    ccel = kn * (radsum - r) * rinv - damp
    if no_attraction and ccel < 0.0:
        ccel = 0.0

    # relative velocity of the contact point, tangential
    vtrx = vtx - (delz * wy - dely * wz)
    vtry = vty - (delx * wz - delz * wx)
    vtrz = vtz - (dely * wx - delx * wy)

    # advance, measure and project the tangential displacement
    if update:
        h0 += vtrx * dt
        h1 += vtry * dt
        h2 += vtrz * dt
    shrmag_sq = h0 * h0 + h1 * h1 + h2 * h2
    if update:
        rsht = (h0 * delx + h1 * dely + h2 * delz) * rsqinv
        h0 -= rsht * delx
        h1 -= rsht * dely
        h2 -= rsht * delz

    # tangential spring + dashpot
    eta_t = xt * eta_n
    fs1 = -(kt * h0 + eta_t * vtrx)
    fs2 = -(kt * h1 + eta_t * vtry)
    fs3 = -(kt * h2 + eta_t * vtrz)

    # Coulomb cap with the spring rescaled on slip (squares compared: no sqrt
    # unless the contact slides)
    fs_sq = fs1 * fs1 + fs2 * fs2 + fs3 * fs3
    fn = mu * abs(ccel * r)
    if fs_sq > fn * fn:
        if shrmag_sq != 0.0:
            scale = fn / math.sqrt(fs_sq)
            # xi = scale (xi + eta_t v_tr / kt) - eta_t v_tr / kt
            c = (scale - 1.0) * eta_t / kt
            h0 = scale * h0 + c * vtrx
            h1 = scale * h1 + c * vtry
            h2 = scale * h2 + c * vtrz
            fs1 *= scale
            fs2 *= scale
            fs3 *= scale
        else:
            fs1 = 0.0
            fs2 = 0.0
            fs3 = 0.0

    fx = delx * ccel + fs1
    fy = dely * ccel + fs2
    fz = delz * ccel + fs3
    torx = rinv * (dely * fs3 - delz * fs2)
    tory = rinv * (delz * fs1 - delx * fs3)
    torz = rinv * (delx * fs2 - dely * fs1)
    return fx, fy, fz, torx, tory, torz, h0, h1, h2, r


def minimum_image(d, length):
    """A separation component d (m) along a periodic axis of this length, as its
    nearest image; for positions wrapped into the box (|d| < length).  The CPU pair
    loop and list build and the CUDA kernels all take their separations from it."""
    if d > 0.5 * length:
        return d - length
    if d < -0.5 * length:
        return d + length
    return d


def wrap_coordinate(c, length):
    """A coordinate c (m) wrapped into [0, length) and the number of periods it was moved
    by (the image count to add); the CPU and CUDA wrap kernels both use it."""
    s = math.floor(c / length)
    if s == 0.0:
        return c, 0
    c -= s * length
    n = int(s)
    if c >= length:  # round-off at the upper edge
        c -= length
        n += 1
    return c, n


# The packed parameter array of a contact model: ``params[si, sj, :]`` for species si, sj
# (the last species the floor).  Slots every model shares (the kernels and the
# measurements read them without knowing the model); a model's own slots follow.
P_MU = 0  # Coulomb friction coefficient
P_XT = 1  # tangential / normal damping ratio, eta_t = xt eta_n
P_MEFF = 2  # m_eff of the species pair where all its particle pairs share one, else 0
P_ETAN = 3  # eta_n (N s/m) where P_MEFF is set and the model's eta_n is constant, else 0
# linear_history's own slots
P_KN = 4  # normal stiffness, N/m
P_KT = 5  # tangential stiffness, N/m
P_ZETA = 6  # normal damping ratio from the restitution
LINEAR_HISTORY_PARAMS = 7

# the models the kernels dispatch on (``graindrag.contact_models`` binds them)
LINEAR_HISTORY = 0
HERTZ_MINDLIN = 1


def make_linear_history_contact(hooke):
    """The linear model's law in the form every model's law has (``make_contact_law``),
    given :func:`hooke_history_law` compiled for the target: m_eff and
    eta_n = 2 zeta sqrt(kn m_eff) (or the species pair's tabled values, the same numbers)
    from the packed parameters, then the law.  ``reff`` is not used (a constant stiffness
    needs no contact radius); the torque's lever arm is the radius (``cut`` = 0)."""

    def linear_history_contact(
        delx,
        dely,
        delz,
        rsq,
        radsum,
        reff,
        vrx,
        vry,
        vrz,
        wrx,
        wry,
        wrz,
        mi,
        mj,
        p,
        si,
        sj,
        no_attraction,
        h0,
        h1,
        h2,
        h3,
        dt,
        update,
    ):
        kn = p[si, sj, P_KN]
        meff = p[si, sj, P_MEFF]
        if meff > 0.0:
            eta_n = p[si, sj, P_ETAN]
        else:
            meff = mi if mj == math.inf else mi * mj / (mi + mj)
            eta_n = 2.0 * p[si, sj, P_ZETA] * math.sqrt(kn * meff)
        fx, fy, fz, tx, ty, tz, h0, h1, h2, r = hooke(
            delx,
            dely,
            delz,
            rsq,
            radsum,
            vrx,
            vry,
            vrz,
            wrx,
            wry,
            wrz,
            meff,
            kn,
            p[si, sj, P_KT],
            eta_n,
            p[si, sj, P_XT],
            p[si, sj, P_MU],
            no_attraction,
            h0,
            h1,
            h2,
            dt,
            update,
        )
        return fx, fy, fz, tx, ty, tz, h0, h1, h2, h3, r, 0.0

    return linear_history_contact


# the constants of :func:`make_uniform_linear_law`'s packed array
U_MEFF, U_KN, U_KT, U_ETAN, U_XT, U_MU = range(6)


def make_uniform_linear_law(hooke):
    """The linear model's law for contacts that all share one set of constants, in the
    form of :func:`make_contact_law`'s ``law`` (so :func:`make_pair_contact` takes it):
    ``p`` is the 1-D array (m_eff, kn, kt, eta_n, xt, mu) (``U_*``), the species pair's
    tabled values; ``model``, the masses, the species and ``reff`` are not read (so the
    pair loop's lookups of them fall away when compiled).  The same arithmetic as
    :func:`make_linear_history_contact` on a tabled species pair."""

    def uniform_linear_law(
        model,
        delx,
        dely,
        delz,
        rsq,
        radsum,
        reff,
        vrx,
        vry,
        vrz,
        wrx,
        wry,
        wrz,
        mi,
        mj,
        p,
        si,
        sj,
        no_attraction,
        h0,
        h1,
        h2,
        h3,
        dt,
        update,
    ):
        fx, fy, fz, tx, ty, tz, h0, h1, h2, r = hooke(
            delx,
            dely,
            delz,
            rsq,
            radsum,
            vrx,
            vry,
            vrz,
            wrx,
            wry,
            wrz,
            p[U_MEFF],
            p[U_KN],
            p[U_KT],
            p[U_ETAN],
            p[U_XT],
            p[U_MU],
            no_attraction,
            h0,
            h1,
            h2,
            dt,
            update,
        )
        return fx, fy, fz, tx, ty, tz, h0, h1, h2, h3, r, 0.0

    return uniform_linear_law


def make_contact_law(linear, hertz):
    """The law of the model numbered ``model`` (``LINEAR_HISTORY``, ``HERTZ_MINDLIN``), as
    one function for both targets, given each model's law compiled for the target:

    ``law(model, delx, dely, delz, rsq, radsum, reff, vrx, vry, vrz, wrx, wry, wrz, mi, mj,
    p, si, sj, no_attraction, h0, h1, h2, h3, dt, update) -> (fx, fy, fz, torx, tory, torz,
    h0, h1, h2, h3, r, cut)``

    with the separation ``del`` = x_i - x_j (m), r_i + r_j and R_eff = r_i r_j / (r_i + r_j)
    (r_i for the floor), the relative velocity v_i - v_j, r_i w_i + r_j w_j, the masses
    (``mj`` = inf for the floor), the packed parameters and the history (h0, h1, h2) with
    a fourth float h3 that only some laws keep (``hertz_mindlin``'s ``mindlin_rescale``
    kinds: the contact radius of the last update; the others pass it through, and the
    callers store it only where the history array has a 4th column); returned as
    :func:`hooke_history_law` returns them, with h3, and ``cut``: the torque on a body is
    -(r_body - cut) n x F_t (0 for the classic law, delta / 2 for a law that puts the force
    at the middle of the overlap, as LAMMPS ``pair granular``).  One branch a contact, taken
    the same way by every contact of a run."""

    def law(
        model,
        delx,
        dely,
        delz,
        rsq,
        radsum,
        reff,
        vrx,
        vry,
        vrz,
        wrx,
        wry,
        wrz,
        mi,
        mj,
        p,
        si,
        sj,
        no_attraction,
        h0,
        h1,
        h2,
        h3,
        dt,
        update,
    ):
        if model == HERTZ_MINDLIN:
            return hertz(
                delx,
                dely,
                delz,
                rsq,
                radsum,
                reff,
                vrx,
                vry,
                vrz,
                wrx,
                wry,
                wrz,
                mi,
                mj,
                p,
                si,
                sj,
                no_attraction,
                h0,
                h1,
                h2,
                h3,
                dt,
                update,
            )
        return linear(
            delx,
            dely,
            delz,
            rsq,
            radsum,
            reff,
            vrx,
            vry,
            vrz,
            wrx,
            wry,
            wrz,
            mi,
            mj,
            p,
            si,
            sj,
            no_attraction,
            h0,
            h1,
            h2,
            h3,
            dt,
            update,
        )

    return law


def make_pair_contact(law, image, wide_history=True):
    """The whole of one listed pair, as one function for both targets: given the
    target's compiled ``law`` (from :func:`make_contact_law`) and ``image``
    (``minimum_image``), returns

    ``pair_contact(i, j, k, xi, yi, zi, ri, si, mi, x, v, omega, radius, mass, species,
    hist, lx, lz, model, params, no_attraction, dt, update) -> (touching, fx, fy, fz, torx,
    tory, torz, rj, overlap, cut)``

    for the pair (i, j) whose tangential history is ``hist[k]`` (3 floats, or 4 for a law
    that keeps a 4th, see :func:`make_contact_law`; ``wide_history`` False compiles the
    3-float case alone, for a law that never keeps one): the force on i and
    ``n x F_t`` as the law returns them, r_j and the overlap r_i + r_j - r (m).  A
    pair apart has its history cleared (written only when not already zero).  The CPU
    pair loop (``kernels.forces``) compiles it with ``njit``, the CUDA force kernel
    (``kernels.cuda``) with ``cuda.jit(device=True)``."""

    def pair_contact(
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
    ):
        delx = image(xi - x[j, 0], lx)
        dely = yi - x[j, 1]
        delz = image(zi - x[j, 2], lz)
        rsq = delx * delx + dely * dely + delz * delz
        rj = radius[j]
        radsum = ri + rj
        wide = wide_history and hist.shape[1] > 3
        if rsq >= radsum * radsum:
            if hist[k, 0] != 0.0 or hist[k, 1] != 0.0 or hist[k, 2] != 0.0:
                hist[k, 0] = 0.0
                hist[k, 1] = 0.0
                hist[k, 2] = 0.0
            if wide:
                hist[k, 3] = 0.0
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, rj, 0.0, 0.0
        fx, fy, fz, tx, ty, tz, h0, h1, h2, h3, r, cut = law(
            model,
            delx,
            dely,
            delz,
            rsq,
            radsum,
            ri * rj / radsum,
            v[i, 0] - v[j, 0],
            v[i, 1] - v[j, 1],
            v[i, 2] - v[j, 2],
            ri * omega[i, 0] + rj * omega[j, 0],
            ri * omega[i, 1] + rj * omega[j, 1],
            ri * omega[i, 2] + rj * omega[j, 2],
            mi,
            mass[j],
            params,
            si,
            species[j],
            no_attraction,
            hist[k, 0],
            hist[k, 1],
            hist[k, 2],
            hist[k, 3] if wide else 0.0,
            dt,
            update,
        )
        hist[k, 0] = h0
        hist[k, 1] = h1
        hist[k, 2] = h2
        if wide:
            hist[k, 3] = h3
        return True, fx, fy, fz, tx, ty, tz, rj, radsum - r, cut

    return pair_contact


def make_floor_contact(law):
    """The contact of particle i with the floor y = 0, as one function for both targets
    (see :func:`make_pair_contact`):

    ``floor_contact(i, x, v, omega, radius, mass, species, fs, model, params,
    no_attraction, hist, s, dt, update, yf, vfx, vfy, vfz) -> (touching, fx, fy, fz, torx,
    tory, torz, overlap, cut)``

    with the history in ``hist[s]`` (cleared when apart), the floor's species ``fs``,
    m_eff = m_i and R_eff = r_i; the overlap as a fraction of r_i.  The floor is the plane
    y = ``yf`` moving with velocity (vfx, vfy, vfz) (0 and 0 for a fixed floor; a vibrated
    floor, ``graindrag.floor``): the law sees the gap y_i - yf and the relative velocity
    v_i - v_floor, as LAMMPS ``fix wall/gran ... wiggle``.  The lever arm of the floor's
    torque is r_i whatever the law (``cut`` = 0, as LAMMPS ``fix wall/gran``)."""

    def floor_contact(
        i,
        x,
        v,
        omega,
        radius,
        mass,
        species,
        fs,
        model,
        params,
        no_attraction,
        hist,
        s,
        dt,
        update,
        yf,
        vfx,
        vfy,
        vfz,
    ):
        ri = radius[i]
        y = x[i, 1] - yf
        wide = hist.shape[1] > 3
        if y >= ri:
            if hist[s, 0] != 0.0 or hist[s, 1] != 0.0 or hist[s, 2] != 0.0:
                hist[s, 0] = 0.0
                hist[s, 1] = 0.0
                hist[s, 2] = 0.0
            if wide:
                hist[s, 3] = 0.0
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        fx, fy, fz, tx, ty, tz, h0, h1, h2, h3, r, _ = law(
            model,
            0.0,
            y,
            0.0,
            y * y,
            ri,
            ri,
            v[i, 0] - vfx,
            v[i, 1] - vfy,
            v[i, 2] - vfz,
            ri * omega[i, 0],
            ri * omega[i, 1],
            ri * omega[i, 2],
            mass[i],
            math.inf,
            params,
            species[i],
            fs,
            no_attraction,
            hist[s, 0],
            hist[s, 1],
            hist[s, 2],
            hist[s, 3] if wide else 0.0,
            dt,
            update,
        )
        hist[s, 0] = h0
        hist[s, 1] = h1
        hist[s, 2] = h2
        if wide:
            hist[s, 3] = h3
        return True, fx, fy, fz, tx, ty, tz, (ri - y) / ri, 0.0

    return floor_contact


contact_law = njit(inline="always", cache=True, error_model="numpy")(hooke_history_law)
min_image = njit(inline="always", cache=True, error_model="numpy")(minimum_image)
wrap_coord = njit(inline="always", cache=True, error_model="numpy")(wrap_coordinate)


def damping_coefficient(zeta, kn, meff):
    """eta_n = 2 zeta sqrt(kn meff), N s/m."""
    return 2.0 * zeta * math.sqrt(kn * meff)


eta_normal = njit(inline="always", cache=True, error_model="numpy")(damping_coefficient)
