"""The time step against the fastest collective mode of a packed bed.

The pair check (``integrators.check_time_step``) sees one isolated contact.  A
grain in a bed has z contacts and its modes are collective: normal modes of the
network reach about twice the pair frequency, and co-rotating ('gear') modes of
neighbouring grains, loaded by the tangential springs through the spin, reach
omega^2 ~ (10/3) z k_t / m.  This module linearises the contact network about the
current configuration and finds its largest angular frequency.

Linearised network
------------------
Six degrees of freedom per free grain: translation u (m) and rotation theta
(rad).  Every touching pair (i, j), with the unit normal n from j to i, has a
normal spring k_n on the relative normal displacement and a tangential spring k_t
on the relative tangential displacement of the contact point,

    d = (u_i - u_j) - (r_i theta_i + r_j theta_j) x n,
    d_n = (d . n) n,   d_t = d - d_n,

the displacement form of the law's v_tr = v_t - (r_i w_i + r_j w_j) x n
(``kernels.contact``); its torques are tau_i = -r_i n x F_t, tau_j = -r_j n x F_t.
A floor contact is the same with j fixed (n = +y, r_j theta_j = 0); a driven body
has infinite mass (its six degrees of freedom are held).  The elastic energy is
E = 1/2 sum (k_n |d_n|^2 + k_t |d_t|^2), K its Hessian, and the mode frequencies
are the square roots of the eigenvalues of the mass-weighted operator

    A = M^(-1/2) K M^(-1/2),

applied matrix-free from the contact arrays (vectorised numpy, scatter by
``np.bincount``).  The geometric stiffness of the preloaded contacts (force / r,
~1e-4 of k_n in a bed at rest) is left out.

Friction: the tangential spring acts only while a contact sticks; a sliding one
carries mu |F_n| whatever its displacement.  Every touching contact of a pair
with mu > 0 is taken as sticking: the worst case, and the state of a bed at rest.

Damping: the dashpots are eta_n = 2 zeta sqrt(k_n m_eff) and eta_t = xt eta_n
per contact, so the damping operator C = M^(-1/2) (sum of dashpots) M^(-1/2) is,
contact by contact, proportional to the stiffness: the modal damping ratio grows
with the frequency and the stiffest modes are the most damped (zeta = 0.21 for
the top mode of a bed of thesis grains against 0.113 for the pair).  Damping *narrows* both schemes'
stability intervals (AB4 normal: 0.430 undamped, 0.405 at 0.113, 0.389 at 0.2), so
the undamped limit is not the conservative one; the check uses the limit at the
mode's own damping ratio zeta = phi . C phi / (2 omega) (phi the unit eigenvector).

Largest frequency: Lanczos iteration with full re-orthogonalisation (a few dozen
matrix-vector products; the top Ritz value converges much faster than a power
iteration's Rayleigh quotient, whose rate is set by the gap between the two top
eigenvalues, small in a bed), or for beds whose basis would not fit in 250 MB the
plain recurrence run twice.  Ritz values are lower bounds of the true
eigenvalues; the iteration stops when the top one's residual bound is below
``tol`` of it.  On a poured bed of 1,210 thesis grains 40 iterations give omega_max
to 1e-8 of the dense eigenvalue, 20 to 3e-4 (``bench/stability-bed.md``).

Which mode binds: AB4 treats the two springs differently (``integrators``: the
normal spring is AB4-integrated, the tangential history is accumulated by an
Euler step), so each converged Ritz pair is judged at its own normal share s of
the elastic energy, damping ratio and frequency, by the scheme projected on it
(``integrators.stability_limit(integrator, zeta, s)``); the binding mode is the
one with the smallest dt limit.  Normal-dominated modes lie below the top of the
spectrum, where Lanczos converges last; the top mode of the normal springs alone
(k_t = 0) stands in for them, judged at s = 1 and its own damping (a mode of
normal share s has s omega^2 = phi . A_n phi <= lambda_max(A_n)).  For thesis
grains the top mode binds for both integrators: checked against every mode of the
dense matrix of a poured bed (``tests/physics/test_stability.py``).

Measured (``bench/stability-bed.md``): a poured bed of 1,210 thesis grains (k_n =
800, k_t = 700 N/m, d = 1.2 mm, e = 0.7) has omega_max = 8.57e4 rad/s, 3.2 x the
pair's normal frequency, in a mode of grains co-rotating on their tangential
springs (96 % of its motion in rotation, 99.7 % of its energy in the tangential
springs, zeta = 0.21).  Predicted largest stable dt: Verlet 1.90e-5 s (limit 1.63),
AB4 5.40e-6 s (limit 0.463).  Nudged and continued at rest, the bed stays at rest
up to 1.86e-5 s and grows from 1.94e-5 s (Verlet), up to 5.29e-6 s and grows from
5.51e-6 s (AB4).  At the thesis's dt = 1e-5 s omega_max dt = 0.86: stable with
Verlet, unstable with AB4.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import warnings
from dataclasses import dataclass

import numpy as np

from graindrag.errors import ConfigError
from graindrag.integrators import stability_limit
from graindrag.kernels.contact import P_MEFF, P_MU
from graindrag.state import minimum_image


@dataclass
class ContactNetwork:
    """The linearised contacts of a set of bodies (SI units).

    Bodies 0 .. N-1 with ``sqrt_inv_mass`` and ``sqrt_inv_inertia`` (0 for driven,
    i.e. held, bodies); contacts c with bodies ``i[c]`` and ``j[c]`` (``j = N``: the
    floor or another fixed wall), unit normal ``n[c]`` from j to i, radii ``ri``, ``rj``
    (``rj`` unused for a wall), springs ``kn``, ``kt`` (N/m) and dashpots ``cn``, ``ct``
    (N s/m); ``kc`` (N/m) and the unit tangent ``tdir`` (optional): the tangential
    force's dependence on the overlap, a separation d_n changing the force on i by
    kc d_n tdir (Hertz-Mindlin's k_t ~ a: kc = k_t |xi| / (2 delta), tdir = xi / |xi|;
    zero for constant stiffnesses), entered through its symmetric part (:meth:`apply`).
    """

    sqrt_inv_mass: np.ndarray
    sqrt_inv_inertia: np.ndarray
    i: np.ndarray
    j: np.ndarray
    n: np.ndarray
    ri: np.ndarray
    rj: np.ndarray
    kn: np.ndarray
    kt: np.ndarray
    cn: np.ndarray
    ct: np.ndarray
    kc: np.ndarray | None = None
    tdir: np.ndarray | None = None

    def __post_init__(self):
        if self.kc is None:
            self.kc = np.zeros(self.i.shape[0])
            self.tdir = np.zeros((self.i.shape[0], 3))

    @property
    def n_bodies(self) -> int:
        return self.sqrt_inv_mass.shape[0]

    @property
    def n_contacts(self) -> int:
        return self.i.shape[0]

    def _relative(self, x):
        """Per contact: (d_n scalar, d_t vector) of the mass-weighted vector x (N, 6)."""
        nb = self.n_bodies
        u = np.zeros((nb + 1, 3))
        th = np.zeros((nb + 1, 3))
        u[:nb] = x[:, :3] * self.sqrt_inv_mass[:, None]
        th[:nb] = x[:, 3:] * self.sqrt_inv_inertia[:, None]
        rot = self.ri[:, None] * th[self.i] + self.rj[:, None] * th[self.j]
        d = u[self.i] - u[self.j] - np.cross(rot, self.n)
        dn = np.einsum("ij,ij->i", d, self.n)
        return dn, d - dn[:, None] * self.n

    def apply(self, x, normal=None, tangential=None, coupling=None, symmetric=True):
        """y = M^(-1/2) K M^(-1/2) x for x of shape (N, 6) (or 6N), with the per-contact
        normal and tangential coefficients given (default the springs kn, kt; pass
        cn, ct for the damping operator, or a zero array to drop one spring).

        ``coupling`` (default ``kc`` with the default springs, else none): the
        tangential force's dependence on the overlap.  Its stiffness block per contact,
        [[k_n, 0], [-kc, k_t]] in (d_n, d_t . tdir), is not symmetric (the normal force
        does not depend on the tangential displacement); the operator takes its
        symmetric part, off-diagonal -kc / 2 both ways.  By Bendixson's theorem the
        largest eigenvalue of that symmetric part bounds the real part of every
        eigenvalue of the true (non-symmetric) operator from above; the skew part,
        kc / 2, only adds imaginary parts.  ``symmetric=False`` applies the true block
        (the law's linear response at a fixed history, for checks)."""
        shape = np.shape(x)
        x = np.asarray(x, np.float64).reshape(self.n_bodies, 6)
        if coupling is None:
            coupling = self.kc if normal is None and tangential is None else 0.0 * self.kc
        normal = self.kn if normal is None else normal
        tangential = self.kt if tangential is None else tangential
        dn, dt = self._relative(x)
        f = (normal * dn)[:, None] * self.n + tangential[:, None] * dt
        if np.any(coupling):
            dtt = np.einsum("ij,ij->i", dt, self.tdir)
            if symmetric:
                f -= (
                    0.5 * (coupling * dn)[:, None] * self.tdir
                    + (0.5 * coupling * dtt)[:, None] * self.n
                )
            else:
                f -= (coupling * dn)[:, None] * self.tdir
        tq = np.cross(self.n, f)  # n x f: only the tangential part
        nb1 = self.n_bodies + 1
        y = np.zeros((nb1, 6))
        for c in range(3):
            y[:, c] = np.bincount(self.i, f[:, c], nb1) - np.bincount(self.j, f[:, c], nb1)
            y[:, 3 + c] = -(
                np.bincount(self.i, self.ri * tq[:, c], nb1)
                + np.bincount(self.j, self.rj * tq[:, c], nb1)
            )
        y = y[:-1]
        y[:, :3] *= self.sqrt_inv_mass[:, None]
        y[:, 3:] *= self.sqrt_inv_inertia[:, None]
        return y.reshape(shape)

    def energies(self, x):
        """(normal, tangential, damping) quadratic forms x . A_n x, x . A_t x, x . C x;
        the overlap coupling's cross term -kc d_n (d_t . tdir) is counted as the
        tangential spring's."""
        x = np.asarray(x, np.float64).reshape(self.n_bodies, 6)
        dn, dt = self._relative(x)
        dt2 = np.einsum("ij,ij->i", dt, dt)
        cross = -self.kc * dn * np.einsum("ij,ij->i", dt, self.tdir)
        return (
            float(np.sum(self.kn * dn**2)),
            float(np.sum(self.kt * dt2 + cross)),
            float(np.sum(self.cn * dn**2 + self.ct * dt2)),
        )

    def dense(self, normal=None, tangential=None, coupling=None):
        """The operator as a dense (6N, 6N) matrix, built column by column with
        :meth:`apply` (for checks on small systems)."""
        m = 6 * self.n_bodies
        out = np.empty((m, m))
        e = np.zeros(m)
        for k in range(m):
            e[k] = 1.0
            out[:, k] = self.apply(e, normal, tangential, coupling)
            e[k] = 0.0
        return 0.5 * (out + out.T)


def lanczos_top(apply, size, iterations=60, tol=1e-5, seed=0, n_vectors=8, max_basis_bytes=2.5e8):
    """Largest eigenpairs of the symmetric positive semi-definite operator ``apply``
    (a function of a vector of length ``size``) by Lanczos iteration.

    Stops after ``iterations`` steps or when the top Ritz value's residual bound
    |beta_k s_k| is below ``tol`` times it.  While the basis fits in
    ``max_basis_bytes`` it is kept and fully re-orthogonalised; beyond (a bed of
    ~10^5 grains), the plain three-term recurrence runs twice, the second time to
    assemble the top ``n_vectors`` Ritz vectors (memory: a few vectors; copies of
    converged values that the lost orthogonality produces are dropped).  Returns
    (Ritz values in descending order, their Ritz vectors as rows, residual bounds,
    iterations done).
    """
    rng = np.random.default_rng(seed)
    q0 = rng.standard_normal(size)
    q0 /= np.linalg.norm(q0)
    k_max = max(2, min(int(iterations), size))
    full = (k_max + 1) * size * 8 <= max_basis_bytes
    Q = np.zeros((k_max + 1, size)) if full else None
    alpha = np.zeros(k_max)
    beta = np.zeros(k_max)

    def tridiagonal(k):
        t = np.diag(alpha[:k]) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
        theta, s = np.linalg.eigh(t)
        return theta, s, np.abs(beta[k - 1] * s[-1])

    q_prev, q = np.zeros(size), q0
    if full:
        Q[0] = q0
    k_done = k_max
    for k in range(k_max):
        w = apply(q)
        alpha[k] = q @ w
        w = w - alpha[k] * q - (beta[k - 1] * q_prev if k else 0.0)
        if full:  # full re-orthogonalisation, twice
            w -= Q[: k + 1].T @ (Q[: k + 1] @ w)
            w -= Q[: k + 1].T @ (Q[: k + 1] @ w)
        beta[k] = np.linalg.norm(w)
        small = beta[k] <= 1e-12 * max(abs(alpha[k]), 1e-300)
        if small or (k >= 4 and k % (1 if full else 5) == 0):
            theta, s, resid = tridiagonal(k + 1)
            if small or resid[-1] < tol * theta[-1]:
                k_done = k + 1
                break
        q_prev, q = q, w / beta[k]
        if full:
            Q[k + 1] = q
    theta, s, resid = tridiagonal(k_done)
    order = np.argsort(theta)[::-1]
    keep = []
    for k in order:  # drop Lanczos ghosts: repeated copies of one converged value
        if keep and abs(theta[k] - theta[keep[-1]]) <= 1e-9 * abs(theta[order[0]]):
            continue
        keep.append(k)
        if len(keep) >= n_vectors:
            break
    keep = np.array(keep)
    if full:
        vecs = (Q[:k_done].T @ s[:, keep]).T
    else:  # second pass: the same recurrence, accumulating the Ritz vectors
        vecs = np.zeros((keep.size, size))
        q_prev, q = np.zeros(size), q0
        for k in range(k_done):
            vecs += np.outer(s[k, keep], q)
            if k + 1 == k_done:
                break
            w = apply(q) - alpha[k] * q - (beta[k - 1] * q_prev if k else 0.0)
            q_prev, q = q, w / beta[k]
    return theta[keep], vecs, resid[keep], k_done


def _describe(net, vec, lam):
    """Frequency, shares, damping ratio and name of the (Ritz) vector ``vec`` of
    eigenvalue ``lam``."""
    vec = vec / np.linalg.norm(vec)
    en, et, ec = net.energies(vec)
    omega = math.sqrt(max(lam, 0.0))
    x = vec.reshape(net.n_bodies, 6)
    rot = float(np.sum(x[:, 3:] ** 2))
    share_n = en / (en + et) if en + et > 0 else 1.0
    zeta = ec / (2.0 * omega) if omega > 0 else 0.0
    kind = "normal" if share_n >= 0.5 else "tangential"
    body = "rotation" if rot >= 0.5 else "translation"
    name = f"{kind}-spring, {body}-dominated"
    if kind == "tangential" and body == "rotation":
        name += " ('gear')"
    return dict(
        omega_rad_per_s=omega,
        normal_share=share_n,
        rotation_share=rot,
        zeta=zeta,
        mode=name,
        vector=x,
    )


def largest_frequency(
    net: ContactNetwork, iterations=60, tol=1e-5, seed=0, modes=8, normal=None, tangential=None
):
    """The largest angular frequency (rad/s) of the linearised contact network.

    Lanczos on A = M^(-1/2) K M^(-1/2) (see the module docstring), K from the springs
    (or the per-contact ``normal`` and ``tangential`` coefficients given).  Returns a
    dict: ``omega_max_rad_per_s``; for the top mode ``normal_share`` (of its elastic
    energy in the normal springs), ``rotation_share`` (of its mass-weighted motion in
    rotations), ``zeta`` (its modal damping ratio, from the dashpots), ``mode`` (a
    name); ``modes``: the same (with ``vector``, the unit mass-weighted mode shape
    (N, 6), and ``residual``) for up to ``modes`` top Ritz pairs converged to 1 %;
    ``iterations`` and ``residual`` (the top Ritz value's residual bound, relative).
    Ritz values are lower bounds, so every frequency reported is the upper bound
    sqrt(theta + |r|) of its Ritz value theta and residual norm |r| = |beta_k s_k|: an
    eigenvalue lies within |r| of theta, and from a random start the top Ritz value
    approximates the top eigenvalue (Lanczos converges to the extreme ones first; only an
    eigenvector with no component in the start vector, of probability zero, is missed by
    any Krylov method); ``omega_ritz_rad_per_s`` is the Ritz value's own.  A network
    without contacts has omega_max = 0.
    """
    size = 6 * net.n_bodies
    if net.n_contacts == 0 or size == 0:
        return dict(
            omega_max_rad_per_s=0.0,
            omega_ritz_rad_per_s=0.0,
            normal_share=1.0,
            rotation_share=0.0,
            zeta=0.0,
            mode="none (no contacts)",
            modes=[],
            iterations=0,
            residual=0.0,
        )
    kn = net.kn if normal is None else normal
    kt = net.kt if tangential is None else tangential
    sub = (
        net
        if normal is None and tangential is None
        else ContactNetwork(
            **{
                **net.__dict__,
                "kn": kn,
                "kt": kt,
                "cn": np.where(kn > 0, net.cn, 0.0),
                "ct": np.where(kt > 0, net.ct, 0.0),
                "kc": np.where(kt > 0, net.kc, 0.0),
            }
        )
    )
    theta, vecs, resid, k = lanczos_top(
        lambda v: sub.apply(v), size, iterations, tol, seed, n_vectors=modes
    )
    out = []
    for lam, vec, res in zip(theta, vecs, resid):
        if out and res > 1e-2 * theta[0]:
            continue
        d = _describe(sub, vec, lam + res)
        d["residual"] = float(res / max(theta[0], 1e-300))
        d["omega_ritz_rad_per_s"] = math.sqrt(max(lam, 0.0))
        out.append(d)
    top = out[0]
    return dict(
        omega_max_rad_per_s=top["omega_rad_per_s"],
        omega_ritz_rad_per_s=top["omega_ritz_rad_per_s"],
        normal_share=top["normal_share"],
        rotation_share=top["rotation_share"],
        zeta=top["zeta"],
        mode=top["mode"],
        modes=out,
        iterations=k,
        residual=float(resid[0] / max(theta[0], 1e-300)),
    )


# ------------------------------------------------------------- from a Simulation


def network_of(sim) -> ContactNetwork:
    """The touching contacts of a :class:`graindrag.Simulation` (read only): the
    listed pairs that overlap (minimum image), the floor contacts (y - y_floor < r of a
    free particle, y_floor the floor's height now, ``sim.floor_state``), with the
    stiffnesses and damping its contact model gives each at its overlap
    (``model.linearised``: the linear model's constants, Hertz-Mindlin's tangent
    stiffnesses; k_t = eta_t = 0 for pairs without friction) and the tangential force's
    dependence on the overlap at the contact's stored spring xi
    (``model.tangential_overlap_coupling``)."""
    h = sim.engine.host()  # the engine's arrays, in its own index order
    rows, nbr, hist = sim.engine.pairs()  # each listed pair once, with its spring
    rows, nbr = np.asarray(rows, np.int64), np.asarray(nbr, np.int64)
    x, radius, mass, species = h.x, h.radius, h.mass, h.species
    lx, lz = sim.box.length_x_m, sim.box.length_z_m
    params, model = sim.params, sim.model
    n = sim.n

    d = minimum_image(x[rows] - x[nbr], lx, lz)
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    touch = dist < radius[rows] + radius[nbr]
    i, j, d, dist = rows[touch], nbr[touch], d[touch], dist[touch]
    xi = np.asarray(hist)[touch, :3]
    p = params[species[i], species[j]]
    meff = np.where(p[:, P_MEFF] > 0, p[:, P_MEFF], mass[i] * mass[j] / (mass[i] + mass[j]))
    delta = radius[i] + radius[j] - dist
    reff = radius[i] * radius[j] / (radius[i] + radius[j])
    kn, kt, cn, ct = model.linearised(p, delta, reff, meff)
    normal = d / dist[:, None]
    kc, tdir = model.tangential_overlap_coupling(p, delta, reff, xi, normal)
    fric = p[:, P_MU] > 0
    parts = [
        (
            i,
            j,
            normal,
            radius[i],
            radius[j],
            kn,
            np.where(fric, kt, 0.0),
            cn,
            np.where(fric, ct, 0.0),
            np.where(fric, kc, 0.0),
            tdir,
        )
    ]
    if sim.box.floor:
        y0 = float(sim.floor_state[0])
        f = np.flatnonzero((x[:, 1] - y0 < radius) & (h.inv_mass > 0))
        fh = sim.engine.contact_history()  # the floor springs, by particle id
        xi_of = np.zeros((n, 3))
        xi_of[np.asarray(sim.engine.index_of())[fh.floor_ids]] = fh.floor_xi_m[:, :3]
        xi = xi_of[f]
        p = params[species[f], sim.floor_species]
        meff = np.where(p[:, P_MEFF] > 0, p[:, P_MEFF], mass[f])
        delta = radius[f] - (x[f, 1] - y0)
        kn, kt, cn, ct = model.linearised(p, delta, radius[f], meff)
        normal = np.tile([0.0, 1.0, 0.0], (f.shape[0], 1))
        kc, tdir = model.tangential_overlap_coupling(p, delta, radius[f], xi, normal)
        fric = p[:, P_MU] > 0
        parts.append(
            (
                f,
                np.full(f.shape, n),
                normal,
                radius[f],
                np.zeros(f.shape),
                kn,
                np.where(fric, kt, 0.0),
                cn,
                np.where(fric, ct, 0.0),
                np.where(fric, kc, 0.0),
                tdir,
            )
        )
    cols = [np.concatenate([p[k] for p in parts]) for k in range(11)]
    return ContactNetwork(
        np.sqrt(h.inv_mass),
        np.sqrt(h.inv_inertia),
        cols[0].astype(np.int64),
        cols[1].astype(np.int64),
        np.ascontiguousarray(cols[2], np.float64),
        *cols[3:9],
        kc=cols[9],
        tdir=np.ascontiguousarray(cols[10], np.float64),
    )


def rms_frequency(sim) -> float:
    """The rms angular frequency (rad/s) of the modes the kinetic energy of ``sim`` is
    in: sqrt(x . A x / x . x) for its mass-weighted velocities x = (sqrt(m) v, sqrt(I) w)
    on its current contact network.  A measurement (no state change): a bed at rest
    after a nudge keeps only its slow modes (~0.02 omega_max for thesis grains), a
    bed going unstable fills with its top mode (0.25 to 1 omega_max)."""
    net = network_of(sim)
    m = np.where(
        net.sqrt_inv_mass > 0, 1.0 / np.where(net.sqrt_inv_mass > 0, net.sqrt_inv_mass, 1.0), 0.0
    )
    i = np.where(
        net.sqrt_inv_inertia > 0,
        1.0 / np.where(net.sqrt_inv_inertia > 0, net.sqrt_inv_inertia, 1.0),
        0.0,
    )
    h = sim.engine.host()  # the network's index order
    x = np.hstack([h.v * m[:, None], h.omega * i[:, None]])
    xx = float(np.sum(x * x))
    return math.sqrt(max(float(np.sum(x * net.apply(x))) / xx, 0.0)) if xx > 0 else 0.0


def network_digest(net: ContactNetwork) -> str:
    """A digest of every array of the network (bytes, dtype and shape): two networks
    with one digest are the same operator."""
    h = hashlib.sha256()
    for f in dataclasses.fields(net):
        a = np.ascontiguousarray(getattr(net, f.name))
        h.update(f"{f.name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# bed_limit's results by (network digest, integrator, iterations): the runs of one cached
# immersion start from one state, so one check serves them all (the Lanczos iteration is
# deterministic: its start vectors are seeded); a few entries, the newest kept
_LIMITS: dict = {}
_LIMITS_KEPT = 16


def bed_limit(net: ContactNetwork, integrator: str, iterations=60) -> dict:
    """:func:`_bed_limit`, remembered for the networks seen last in this process (a
    network equal to an earlier one, array by array, gets its result again)."""
    key = (network_digest(net), integrator, iterations)
    if key not in _LIMITS:
        _LIMITS[key] = _bed_limit(net, integrator, iterations)
        while len(_LIMITS) > _LIMITS_KEPT:
            _LIMITS.pop(next(iter(_LIMITS)))
    out = _LIMITS[key]
    return None if out is None else copy.deepcopy(out)


def _bed_limit(net: ContactNetwork, integrator: str, iterations=60) -> dict:
    """The binding mode of the network for this integrator and its dt limit.

    Each converged top Ritz pair of the network, and the top mode of its normal
    springs alone (at normal share 1), is judged by
    ``integrators.stability_limit(integrator, zeta, normal_share)`` at its own damping
    ratio; the binding mode is the one with the smallest limit / omega.  Returns that
    mode's dict (``omega_rad_per_s``, ``normal_share``, ``rotation_share``, ``zeta``,
    ``mode``, ``limit``, ``dt_limit_s``) with ``omega_max_rad_per_s`` and
    ``iterations`` of the network and ``residual`` (the larger relative residual bound
    of the two top Ritz values, the network's and its normal springs'); ``None`` without
    contacts.
    """
    top = largest_frequency(net, iterations=iterations)
    cands = list(top["modes"])
    residual = top["residual"]
    if net.n_contacts and np.any(net.kt > 0):
        alone = largest_frequency(
            net, iterations=iterations, tangential=np.zeros_like(net.kt), modes=1, tol=1e-3, seed=1
        )
        cands += [
            dict(
                m,
                normal_share=1.0,
                mode="normal-spring (normal springs alone), " + m["mode"].split(", ")[1],
            )
            for m in alone["modes"][:1]
        ]
        residual = max(residual, alone["residual"])
    best = None
    for c in cands:
        if c["omega_rad_per_s"] <= 0:
            continue
        c["limit"] = float(
            stability_limit(
                integrator, round(min(c["zeta"], 0.999), 3), round(c["normal_share"], 2)
            )
        )
        c["dt_limit_s"] = c["limit"] / c["omega_rad_per_s"]
        if best is None or c["dt_limit_s"] < best["dt_limit_s"]:
            best = c
    if best is None:
        return None
    best = {k: v for k, v in best.items() if k != "vector"}
    best.update(
        omega_max_rad_per_s=top["omega_max_rad_per_s"],
        iterations=top["iterations"],
        residual=residual,
    )
    return best


# a top Ritz value with a larger relative residual bound is reported as not converged
UNCONVERGED_RESIDUAL = 1e-3


def check_bed(
    sim,
    integrator: str | None = None,
    dt: float | None = None,
    field: str = "numerics.dt_s",
    warn_within: float = 0.1,
    iterations=60,
    raise_error: bool = True,
) -> dict:
    """Check dt against the fastest modes of the bed in ``sim`` (its current contacts).

    ``integrator`` and ``dt`` default to the simulation's.  The binding mode is found
    by :func:`bed_limit`.  Raises :class:`ConfigError` (``field``, dt) beyond its
    limit, naming the mode and the largest stable dt (unless ``raise_error`` is
    false); warns within ``warn_within`` (10 %) of it.  The simulation's state is
    not changed.

    Returns a dict: ``omega_max_rad_per_s`` (the network's largest frequency),
    ``omega_dt``, ``limit`` and ``dt_limit_s`` of the binding mode (its omega dt,
    the integrator's limit for it, the largest stable dt), ``mode`` (its name),
    ``normal_share``, ``rotation_share``, ``zeta`` and ``binding_omega_rad_per_s``
    (of the binding mode), ``contacts``, ``iterations``, ``integrator``, ``dt_s`` and
    ``residual`` (the top Ritz values' relative residual bound, :func:`bed_limit`; above
    ``UNCONVERGED_RESIDUAL`` a warning says omega_max may be too low).
    """
    integrator = integrator or getattr(sim.integrator, "name", "verlet")
    dt = float(sim.dt if dt is None else dt)
    net = network_of(sim)
    best = bed_limit(net, integrator, iterations)
    if best is None:
        return dict(
            omega_max_rad_per_s=0.0,
            omega_dt=0.0,
            limit=math.inf,
            dt_limit_s=math.inf,
            mode="none (no contacts)",
            normal_share=1.0,
            rotation_share=0.0,
            zeta=0.0,
            binding_omega_rad_per_s=0.0,
            contacts=0,
            iterations=0,
            integrator=integrator,
            dt_s=dt,
        )
    rep = dict(
        omega_max_rad_per_s=best["omega_max_rad_per_s"],
        omega_dt=best["omega_rad_per_s"] * dt,
        limit=best["limit"],
        dt_limit_s=best["dt_limit_s"],
        mode=best["mode"],
        normal_share=best["normal_share"],
        rotation_share=best["rotation_share"],
        zeta=best["zeta"],
        binding_omega_rad_per_s=best["omega_rad_per_s"],
        contacts=net.n_contacts,
        iterations=best["iterations"],
        integrator=integrator,
        dt_s=dt,
        residual=best["residual"],
    )
    if rep["residual"] > UNCONVERGED_RESIDUAL:  # Ritz values are lower bounds: omega_max
        # may be higher, the dt limit lower, than found
        warnings.warn(
            f"the bed's fastest modes did not converge in {rep['iterations']} "
            f"Lanczos iterations (relative residual {rep['residual']:.2g}): "
            f"omega_max {rep['omega_max_rad_per_s']:.4g} rad/s may be too low and "
            f"the dt limit {rep['dt_limit_s']:.3g} s too high; check with more "
            "iterations",
            stacklevel=2,
        )
    text = (
        f"the {rep['mode']} mode of the bed (omega = {rep['binding_omega_rad_per_s']:.4g} "
        f"rad/s, damping ratio {rep['zeta']:.3f}) has omega dt = {rep['omega_dt']:.3g}"
    )
    if rep["omega_dt"] > rep["limit"]:
        if raise_error:
            raise ConfigError(
                field,
                dt,
                f"beyond the {integrator} stability limit: {text} > "
                f"limit {rep['limit']:.3g}; largest stable dt "
                f"{rep['dt_limit_s']:.3g} s",
            )
    elif rep["omega_dt"] > (1.0 - warn_within) * rep["limit"]:
        warnings.warn(
            f"{field} = {dt:g} is within {100 * warn_within:.0f} % of the {integrator} "
            f"stability limit of the bed: {text}, limit {rep['limit']:.3g}; largest "
            f"stable dt {rep['dt_limit_s']:.3g} s",
            stacklevel=2,
        )
    return rep
