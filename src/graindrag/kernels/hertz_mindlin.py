"""The Hertz-Mindlin contact law with tangential history, as LAMMPS ``pair granular``
``hertz/material E e nu damping coeff_restitution tangential mindlin NULL xt mu``
evaluates it; and, with ``P_NORMAL`` = 1, pair granular's linear law ``hooke k_n e
damping coeff_restitution tangential linear_history k_t xt mu`` (the same steps with
constant stiffnesses: the linear model's LAMMPS mapping for grains of unequal sizes).

A plain function of scalars and arrays, compiled for the CPU and for CUDA like the
linear law (``kernels.contact``), with the same arguments and results
(``make_contact_law``).

Legend (SI units; ``i`` and ``j`` the two bodies, ``j`` may be the floor)

=========== ===============================================================
delta       overlap r_i + r_j - r, m
reff        R_eff = r_i r_j / (r_i + r_j), m (r_i against the floor)
a           contact radius sqrt(delta R_eff), m
E_eff       1 / ((1 - nu_i^2) / E_i + (1 - nu_j^2) / E_j), Pa (``P_E``)
G_eff       1 / (2 (2 - nu_i)(1 + nu_i) / E_i + 2 (2 - nu_j)(1 + nu_j) / E_j), Pa (``P_G``)
k_n a       the normal stiffness of the moment, k_n = 4/3 E_eff (F_ne = k_n a delta)
k_t a       tangential stiffness, k_t = 8 G_eff (Mindlin, no slip annulus)
alpha       damping factor from the restitution e (``P_DAMP``): by default
            sqrt(5) (-ln e) / sqrt(pi^2 + ln^2 e), which gives the rebound e
            exactly (LAMMPS ``damping coeff_restitution``); or sqrt(2) times Tsuji's
            polynomial 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4
            - 18.022 e^5 + 4.8218 e^6 (``tsuji``: Tsuji's alpha is defined with the
            particle mass, 2 m_eff; LAMMPS ``damping tsuji`` since PR #5113), or the
            polynomial alone (``tsuji_lammps_2025``, LAMMPS ``damping tsuji`` before)
eta_n       alpha sqrt(m_eff k_n a); or eta_0 m_eff a
            (``viscoelastic``, ``P_DAMPKIND`` = 1, eta_0 in 1/(m s))
xt          eta_t = xt eta_n
mu          Coulomb coefficient; |F_t| <= mu |F_n| with F_n the total normal force
=========== ===============================================================

Order of operations (LAMMPS ``GranularModel::calculate_forces`` with the sub-models
``hertz/material``, ``coeff_restitution`` (or ``tsuji``), ``mindlin``):

1. F_n = k_n a delta - eta_n v_n, clamped at 0 with ``no_attraction`` (``limit_damping``).
2. history (when ``update``): if the stored displacement xi has a normal part
   (|xi . n| k_t a > 1e-10 mu |F_n|), it is projected onto the tangent plane and
   rescaled to its old length (the frame rotates with the contact); then
   xi += v_tr dt.
3. F_t = -(k_t a xi + eta_t v_tr); above mu |F_n| it is scaled down to mu |F_n| and xi
   set to the spring that gives it, xi = -(F_t + eta_t v_tr) / (k_t a).
4. The force acts at the middle of the overlap: the torque on a body is
   -(r - delta / 2) n x F_t (``cut`` = delta / 2).

The tangential history's kind (``P_TANGENTIAL``; LAMMPS ``tangential <kind>``,
``GranSubModTangentialMindlin::calculate_forces`` and its subclasses, the same in the
22 Jul 2025 wheel):

* ``mindlin`` (0): as above (its statements kept apart, bit for bit as before the kinds).
* ``mindlin/force`` (1): the history is the spring force F_s = -k_t a xi itself; step 2
  rotates it when |F_s . n| > 1e-10 mu |F_n| (no k_t a) and adds -k_t a v_tr dt; step 3
  is F_t = F_s - eta_t v_tr, the capped spring F_s = F_t + eta_t v_tr.  A load change
  leaves the spring's force as it was (each increment has the stiffness of its moment).
* ``mindlin_rescale`` (2), ``mindlin_rescale/force`` (3): as 0 and 1, and first (before
  step 2, also when not ``update``, as LAMMPS): if a < a_old, the history is scaled by
  a / a_old, a_old being the contact radius of the last update, which step 2 stores in a
  4th float (h3; 0 for a new contact: nothing scaled).  Unloading sheds the spring.

Reference: LAMMPS documentation of ``pair_style granular`` (normal ``hertz/material``,
damping ``coeff_restitution``: Brilliantov et al., Phys. Rev. E 53, 5382 (1996), as in
LIGGGHTS's ``model hertz``; ``tsuji``: Tsuji et al., Powder Technol. 71, 239 (1992);
tangential ``mindlin``:
Mindlin, J. Appl. Mech. 16, 259 (1949)).
"""

from __future__ import annotations

import math

from graindrag.kernels.contact import P_MEFF, P_MU, P_XT

# Hertz-Mindlin's own slots of the packed parameters
P_E = 4  # E_eff, Pa
P_G = 5  # G_eff, Pa
P_DAMP = 6  # alpha (dimensionless), or eta_0 (1/(m s)) for viscoelastic
P_DAMPKIND = 7  # 0: alpha sqrt(m_eff k_n a) (coeff_restitution, tsuji), 1: viscoelastic
P_NORMAL = 8  # 0: hertz/material (above); 1: hooke, LAMMPS pair granular's linear law:
#                 k_n = P_E and k_t = P_G constant (N/m), eta_n = 2 zeta sqrt(m_eff k_n)
#                 with zeta = P_DAMP (coeff_restitution), the linear model's slots
#                 (``contact_models.LinearHistoryPairGranular``)
P_TANGENTIAL = 9  # the tangential history (LAMMPS ``tangential <name>``): 0 ``mindlin``
#                 (the displacement xi), 1 ``mindlin/force`` (the spring force), 2
#                 ``mindlin_rescale`` (xi, scaled by a / a_old when the contact unloads),
#                 3 ``mindlin_rescale/force`` (the force, so scaled); 2 and 3 keep a_old
#                 in a 4th history slot (``TANGENTIAL_HISTORY_WIDTH``)
HERTZ_MINDLIN_PARAMS = 10

# LAMMPS's names of the tangential histories, by ``P_TANGENTIAL``
TANGENTIAL_MODELS = ("mindlin", "mindlin/force", "mindlin_rescale", "mindlin_rescale/force")
TANGENTIAL_HISTORY_WIDTH = (3, 3, 4, 4)  # floats per contact each needs

EPSILON = 1e-10  # LAMMPS granular's threshold for rotating the history frame


def restitution_alpha(restitution):
    """The damping factor that gives a Hertz contact the restitution e exactly:
    alpha = sqrt(5) (-ln e) / sqrt(pi^2 + ln^2 e), written as LAMMPS ``damping
    coeff_restitution`` computes it (sqrt(3/2) 2 sqrt(5/6) = sqrt(5)); the same as
    LIGGGHTS's 2 sqrt(5/6) beta sqrt(S_n m_eff) with S_n = 2 E_eff a."""
    logcor = math.log(restitution)
    damp = -1.22474487139158894067 * 1.82574185835055380345 * logcor
    return damp / math.sqrt(math.pi * math.pi + logcor * logcor)


def tsuji_polynomial(restitution):
    """Tsuji's alpha(e) as fitted (Tsuji et al. 1992): 1.2728 - 4.2783 e + 11.087 e^2
    - 22.348 e^3 + 27.467 e^4 - 18.022 e^5 + 4.8218 e^6, defined with the particle's
    mass m, eta_n = alpha sqrt(m k_n a), which is 2 m_eff for two equal spheres."""
    e = restitution
    return (
        1.2728
        - 4.2783 * e
        + 11.087 * e**2
        - 22.348 * e**3
        + 27.467 * e**4
        - 18.022 * e**5
        + 4.8218 * e**6
    )


def tsuji_alpha(restitution):
    """Tsuji's damping factor on the law's m_eff: sqrt(2) alpha(e), since Tsuji's alpha
    multiplies sqrt(m k_n a) with m = 2 m_eff (``tsuji_polynomial``).  The Hertz dashpot
    with it rebounds at 0.4999, 0.6999 and 0.9002 for e = 0.5, 0.7 and 0.9
    (tests/contact/test_hertz_mindlin.py); it equals ``restitution_alpha`` to 2e-3.  LAMMPS
    ``damping tsuji`` gained the same factor in lammps/lammps PR #5113 (July 2026)."""
    return math.sqrt(2.0) * tsuji_polynomial(restitution)


def tsuji_alpha_lammps_2025(restitution):
    """The polynomial alone on m_eff, as LAMMPS ``damping tsuji`` evaluates it before
    PR #5113 (the 22 Jul 2025 wheel installed here): rebounds faster than e (0.778 for
    e = 0.7, 0.616 for 0.5).  Kept only as the compatibility option
    ``damping="tsuji_lammps_2025"`` for side-by-side runs with those LAMMPS versions."""
    return tsuji_polynomial(restitution)


def restitution_of_alpha(alpha):
    """The restitution e whose ``restitution_alpha(e)`` is alpha (the inverse:
    -ln e = pi alpha / sqrt(5 - alpha^2), alpha < sqrt(5)); how the LAMMPS deck writes
    a damping factor that has no LAMMPS keyword as ``damping coeff_restitution``."""
    if not 0.0 <= alpha < math.sqrt(5.0):
        raise ValueError(f"alpha = {alpha!r} has no restitution (0 <= alpha < sqrt(5))")
    return math.exp(-math.pi * alpha / math.sqrt(5.0 - alpha * alpha))


def hertz_mindlin_contact(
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
    """Force on body i, ``n x F_t``, the new history, r and ``cut`` = delta / 2 (see the
    module docstring); the arguments as for every model's law
    (``kernels.contact.make_contact_law``)."""
    r = math.sqrt(rsq)
    rinv = 1.0 / r
    nx = delx * rinv
    ny = dely * rinv
    nz = delz * rinv
    delta = radsum - r
    a = math.sqrt(delta * reff)
    meff = p[si, sj, P_MEFF]
    if meff <= 0.0:
        meff = mi if mj == math.inf else mi * mj / (mi + mj)

    # normal: Hertz spring + damping (or pair granular's hooke: constant stiffnesses)
    if p[si, sj, P_NORMAL] == 0.0:
        knfac = 4.0 / 3.0 * p[si, sj, P_E] * a
        kt = 8.0 * p[si, sj, P_G] * a
        if p[si, sj, P_DAMPKIND] == 0.0:
            eta_n = p[si, sj, P_DAMP] * math.sqrt(max(0.0, meff * knfac))
        else:
            eta_n = p[si, sj, P_DAMP] * meff * a
    else:
        knfac = p[si, sj, P_E]
        kt = p[si, sj, P_G]
        eta_n = 2.0 * p[si, sj, P_DAMP] * math.sqrt(max(0.0, meff * knfac))
    fne = knfac * delta
    vnnr = vrx * nx + vry * ny + vrz * nz
    fn = fne - eta_n * vnnr
    if no_attraction and fn < 0.0:
        fn = 0.0

    # relative tangential velocity of the contact point: v_t - (r_i w_i + r_j w_j) x n
    vtx = vrx - vnnr * nx
    vty = vry - vnnr * ny
    vtz = vrz - vnnr * nz
    vtrx = vtx - (wry * nz - wrz * ny)
    vtry = vty - (wrz * nx - wrx * nz)
    vtrz = vtz - (wrx * ny - wry * nx)

    eta_t = p[si, sj, P_XT] * eta_n
    fscrit = p[si, sj, P_MU] * abs(fn)
    kind = p[si, sj, P_TANGENTIAL]
    if kind == 0.0:  # mindlin: the stored displacement xi
        if update:
            rsht = h0 * nx + h1 * ny + h2 * nz
            if abs(rsht) * kt > EPSILON * fscrit:
                shrmag = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                h0 -= rsht * nx
                h1 -= rsht * ny
                h2 -= rsht * nz
                prjmag = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                scale = shrmag / prjmag if prjmag > 0.0 else 0.0
                h0 *= scale
                h1 *= scale
                h2 *= scale
            h0 += vtrx * dt
            h1 += vtry * dt
            h2 += vtrz * dt

        fs1 = -kt * h0 - eta_t * vtrx
        fs2 = -kt * h1 - eta_t * vtry
        fs3 = -kt * h2 - eta_t * vtrz
        magfs = math.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
        if magfs > fscrit:
            if h0 * h0 + h1 * h1 + h2 * h2 != 0.0:
                s = fscrit / magfs
                fs1 *= s
                fs2 *= s
                fs3 *= s
                h0 = -(fs1 + eta_t * vtrx) / kt
                h1 = -(fs2 + eta_t * vtry) / kt
                h2 = -(fs3 + eta_t * vtrz) / kt
            else:
                fs1 = 0.0
                fs2 = 0.0
                fs3 = 0.0
    else:
        # the other kinds (module docstring): /force (1, 3) stores the spring force
        # -k_t a xi, advanced by -k_t a v_tr dt; rescale (2, 3) first shrinks it by
        # a / a_old when the contact radius fell below a_old = h3, that of the last
        # update (also when not updating, as LAMMPS)
        force_kind = kind == 1.0 or kind == 3.0
        if kind >= 2.0 and a < h3:
            s = a / h3
            h0 *= s
            h1 *= s
            h2 *= s
        if update:
            rsht = h0 * nx + h1 * ny + h2 * nz
            if abs(rsht) * (1.0 if force_kind else kt) > EPSILON * fscrit:
                shrmag = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                h0 -= rsht * nx
                h1 -= rsht * ny
                h2 -= rsht * nz
                prjmag = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                scale = shrmag / prjmag if prjmag > 0.0 else 0.0
                h0 *= scale
                h1 *= scale
                h2 *= scale
            if force_kind:
                c = -kt * dt
                h0 += c * vtrx
                h1 += c * vtry
                h2 += c * vtrz
            else:
                h0 += vtrx * dt
                h1 += vtry * dt
                h2 += vtrz * dt
            if kind >= 2.0:
                h3 = a
        if force_kind:
            fs1 = h0 - eta_t * vtrx
            fs2 = h1 - eta_t * vtry
            fs3 = h2 - eta_t * vtrz
        else:
            fs1 = -kt * h0 - eta_t * vtrx
            fs2 = -kt * h1 - eta_t * vtry
            fs3 = -kt * h2 - eta_t * vtrz
        magfs = math.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
        if magfs > fscrit:
            if h0 * h0 + h1 * h1 + h2 * h2 != 0.0:
                s = fscrit / magfs
                fs1 *= s
                fs2 *= s
                fs3 *= s
                h0 = fs1 + eta_t * vtrx  # the spring's share of the capped force
                h1 = fs2 + eta_t * vtry
                h2 = fs3 + eta_t * vtrz
                if not force_kind:
                    h0 = -h0 / kt
                    h1 = -h1 / kt
                    h2 = -h2 / kt
            else:
                fs1 = 0.0
                fs2 = 0.0
                fs3 = 0.0

    fx = fn * nx + fs1
    fy = fn * ny + fs2
    fz = fn * nz + fs3
    torx = ny * fs3 - nz * fs2
    tory = nz * fs1 - nx * fs3
    torz = nx * fs2 - ny * fs1
    return fx, fy, fz, torx, tory, torz, h0, h1, h2, h3, r, 0.5 * delta
