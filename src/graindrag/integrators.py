"""Integrators (velocity Verlet, Adams-Bashforth 4) and the time-step check.

Each integrator has two hooks that the simulation calls in its one step order:
``before_forces`` moves the state to where forces are evaluated and returns that
time's offset from the step's start (Verlet: kick and drift, offset dt;
Adams-Bashforth: nothing, offset 0), and ``after_forces`` completes the step.

Stability is judged on the linear damped oscillator
    x'' = -omega0^2 x - 2 zeta omega0 x'
by the spectral radius of each scheme's one-step amplification matrix, built by
applying the scheme *as the kernels code it* to unit vectors.  The limit is the
largest omega0 * dt below which the spectral radius stays <= 1 (first loss of
stability).

The two springs of a contact are not integrated alike.  The normal spring reads
the positions; the tangential spring reads the displacement xi that the force call
accumulates itself, ``xi_n = xi_{n-1} + dt v_tr`` (``kernels.contact``), with the
relative contact-point velocity v_tr the force call sees:

* velocity Verlet evaluates forces with the half-step velocity, so xi advances
  exactly as the positions drift (x_{n+1} = x_n + dt v_{n+1/2}): one matrix serves
  both springs (state x or xi, v, a);
* Adams-Bashforth 4 evaluates forces at (x_n, v_n): the positions advance by the
  AB4 sum over the velocity history, x_{n+1} = x_n + dt sum_k beta_k v_{n-k}, but
  xi by one Euler step with the newest velocity, xi_n = xi_{n-1} + dt v_n.  Its
  tangential mode is therefore not an AB4 oscillator; its matrix has xi as a state
  variable of its own (``AdamsBashforth4.amplification`` with ``normal_share``
  0).  Measured with the real law (``tests/test_stability.py``,
  ``bench/stability-bed.md``): a sheared grain resting on the floor decays at
  omega_t dt = 0.57 and grows at 0.59, its amplitude factor per step within 1.5 %
  of this model's (0.3 % where it grows; limit 0.581 at the thesis's damping); an
  AB4-integrated xi (the model this replaced) would be unstable from 0.405 and grow
  1.15-fold per step at 0.5, where the run decays 0.89-fold.  The scheme is
  modelled as coded rather than changed: integrating xi by AB4 too would lower its
  limit to the normal spring's.  The Euler step makes AB4's tangential response
  first-order accurate in dt (``bench/convergence.md``).

A mode that loads both springs (a collective mode of a bed, see
``graindrag.stability``) is judged by the same matrix with the force
-omega0^2 (s x + (1 - s) xi), s its normal share of the elastic energy (the
projection of the scheme onto the mode: exact when the normal and tangential
stiffness operators share the mode, a Rayleigh-quotient estimate otherwise).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from graindrag.errors import ConfigError
from graindrag.kernels import integrate
from graindrag.kernels import sleep as KS

AB_COEFFS = {
    1: np.array([1.0]),
    2: np.array([1.5, -0.5]),
    3: np.array([23.0, -16.0, 5.0]) / 12.0,
    4: np.array([55.0, -59.0, 37.0, -9.0]) / 24.0,
}


class VelocityVerlet:
    name = "verlet"

    def attach(self, sim):
        self.sim = sim

    def permute(self, perm):
        pass

    def saved(self):
        return {}

    def restore(self, saved):
        pass

    def restart(self, idx):
        """Bodies (engine indices) that start moving under their own forces now: Verlet
        keeps no history."""

    def before_forces(self, dt):
        s = self.sim
        if getattr(s, "sleep", None) is not None:  # sleeping grains are not integrated
            KS.verlet_kick_drift_awake(
                s.x, s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt, s.asleep
            )
            return dt
        integrate.verlet_kick_drift(s.x, s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt)
        return dt

    def after_forces(self, dt):
        s = self.sim
        if getattr(s, "sleep", None) is not None:
            KS.verlet_kick_awake(s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt, s.asleep)
            return
        integrate.verlet_kick(s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt)

    @staticmethod
    def amplification(omega_dt, zeta, normal_share=1.0):
        """One step on (x, v, a) of x'' = -x - 2 zeta x' (time in 1/omega0), forces at
        the drifted position with the half-step velocity.  The tangential history is
        accumulated with that same half-step velocity (xi_{n+1} = xi_n + dt v_{n+1/2}),
        exactly as x drifts, so the matrix is the same for either spring:
        ``normal_share`` is accepted and has no effect."""
        h = omega_dt
        m = np.zeros((3, 3))
        for col in range(3):
            x, v, a = np.eye(3)[col]
            vh = v + 0.5 * h * a
            x1 = x + h * vh
            a1 = -x1 - 2.0 * zeta * vh
            m[:, col] = (x1, vh + 0.5 * h * a1, a1)
        return m


class AdamsBashforth4:
    """Fourth-order Adams-Bashforth (thesis Sec. 3.1), started with orders 1, 2, 3."""

    name = "ab4"

    def attach(self, sim):
        self.sim = sim
        n = sim.n
        self.hist_v = np.zeros((3, n, 3))
        self.hist_a = np.zeros((3, n, 3))
        self.hist_alpha = np.zeros((3, n, 3))
        self.head = 0
        self.steps_done = 0

    def permute(self, perm):
        for name in ("hist_v", "hist_a", "hist_alpha"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, perm]))

    def saved(self):
        return dict(
            hist_v=self.hist_v,
            hist_a=self.hist_a,
            hist_alpha=self.hist_alpha,
            counters=np.array([self.head, self.steps_done]),
        )

    def restore(self, saved):
        self.hist_v = np.array(saved["hist_v"])
        self.hist_a = np.array(saved["hist_a"])
        self.hist_alpha = np.array(saved["hist_alpha"])
        self.head, self.steps_done = (int(c) for c in saved["counters"])

    def restart(self, idx):
        """Bodies (engine indices) released now: their past derivatives (those of a
        driven body: its prescribed velocity, no acceleration) replaced by the present ones,
        as if they had moved so before (a start-up of the scheme with history: first
        order over their first three steps)."""
        s = self.sim
        idx = np.asarray(idx, np.int64)
        self.hist_v[:, idx] = s.v[idx]
        self.hist_a[:, idx] = s.f[idx] * s.inv_mass[idx, None]
        self.hist_alpha[:, idx] = s.tau[idx] * s.inv_inertia[idx, None]

    def before_forces(self, dt):
        return 0.0

    def after_forces(self, dt):
        s = self.sim
        order = min(self.steps_done + 1, 4)
        integrate.adams_bashforth(
            s.x,
            s.v,
            s.omega,
            s.f,
            s.tau,
            s.inv_mass,
            s.inv_inertia,
            dt,
            AB_COEFFS[order],
            order,
            self.head,
            self.hist_v,
            self.hist_a,
            self.hist_alpha,
        )
        self.head = (self.head + 2) % 3
        self.steps_done += 1

    @staticmethod
    def amplification(omega_dt, zeta, normal_share=1.0):
        """One AB4 step of x'' = -(s x + (1 - s) xi) - 2 zeta x' (time in 1/omega0),
        s = ``normal_share``, as the kernels run it.

        State: x_n, xi_{n-1}, v_n, v_{n-1..n-3}, a_{n-1..n-3}.  The force call first
        accumulates xi_n = xi_{n-1} + h v_n (``kernels.contact``, ``update``), then
        a_n = -(s x_n + (1 - s) xi_n) - 2 zeta v_n; the update is
        x_{n+1} = x_n + h sum_k beta_k v_{n-k}, v_{n+1} = v_n + h sum_k beta_k a_{n-k}.
        s = 1: the normal spring (xi decouples, eigenvalue 1); s = 0: the tangential
        spring (x decouples).
        """
        h = omega_dt
        s_n = float(normal_share)
        b = AB_COEFFS[4]
        m = np.zeros((9, 9))
        for col in range(9):
            e = np.eye(9)[col]
            x, xi_prev, v = e[0], e[1], e[2]
            vs = np.array([v, *e[3:6]])
            xi = xi_prev + h * v
            a = -(s_n * x + (1.0 - s_n) * xi) - 2.0 * zeta * v
            as_ = np.array([a, *e[6:9]])
            x1 = x + h * b @ vs
            v1 = v + h * b @ as_
            m[:, col] = (x1, xi, v1, vs[0], vs[1], vs[2], as_[0], as_[1], as_[2])
        return m


INTEGRATORS = {"verlet": VelocityVerlet, "ab4": AdamsBashforth4}


SPRINGS = {"normal": 1.0, "tangential": 0.0}


def _share(mode) -> float:
    if isinstance(mode, str):
        if mode not in SPRINGS:
            raise ValueError(f"mode must be one of {sorted(SPRINGS)} or a normal share in [0, 1]")
        return SPRINGS[mode]
    s = float(mode)
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"normal share {s} not in [0, 1]")
    return s


def spectral_radius(integrator: str, omega_dt: float, zeta: float, mode="normal") -> float:
    """Spectral radius of one step of the scheme on the mode (``stability_limit``)."""
    m = INTEGRATORS[integrator].amplification(omega_dt, zeta, _share(mode))
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def growth_per_step(integrator: str, omega_dt: float, zeta: float, mode="normal") -> float:
    """Amplitude factor per step of the mode's oscillation: the spectral radius without
    the eigenvalue 1 of the variable that a pure mode leaves uncoupled (AB4: xi for
    the normal spring, x for the tangential one), i.e. what a run measures."""
    share = _share(mode)
    m = INTEGRATORS[integrator].amplification(omega_dt, zeta, share)
    if integrator == "ab4" and share in (0.0, 1.0):
        drop = 1 if share == 1.0 else 0
        keep = [k for k in range(m.shape[0]) if k != drop]
        m = m[np.ix_(keep, keep)]
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def stability_limit(integrator: str, zeta: float, mode="normal") -> float:
    """Largest omega0 * dt below which the scheme stays stable on the damped oscillator.

    ``mode``: ``"normal"`` (the spring reads positions), ``"tangential"`` (the spring
    reads the history the force call accumulates), or the normal share s in [0, 1]
    of a mode loading both (see the module docstring).  At the thesis's damping
    (zeta = 0.113, e = 0.7): Verlet 1.787 for either; AB4 0.405 normal, 0.581
    tangential.
    """
    return _stability_limit(integrator, round(float(zeta), 12), round(_share(mode), 12))


def amplification_batch(integrator: str, omega_dt, zeta: float, normal_share=1.0):
    """The matrices of :meth:`VelocityVerlet.amplification` /
    :meth:`AdamsBashforth4.amplification` for an array of omega dt at once, written out
    in closed form (equal to the scheme-applied ones, ``tests/test_stability.py``)."""
    h = np.atleast_1d(np.asarray(omega_dt, np.float64))
    z, s = float(zeta), float(normal_share)
    if integrator == "verlet":  # state x, v, a
        m = np.zeros((h.size, 3, 3))
        m[:, 0] = np.stack([np.ones_like(h), h, 0.5 * h * h], -1)
        m[:, 1] = np.stack(
            [-0.5 * h, 1 - 0.5 * h * h - z * h, 0.5 * h - 0.25 * h**3 - 0.5 * z * h * h], -1
        )
        m[:, 2] = np.stack([-np.ones_like(h), -h - 2 * z, -0.5 * h * h - z * h], -1)
        return m
    b = AB_COEFFS[4]  # state x, xi_{n-1}, v, v_{n-1..n-3}, a_{n-1..n-3}
    m = np.zeros((h.size, 9, 9))
    c = (1.0 - s) * h + 2.0 * z  # a_n = -s x - (1 - s) xi_{n-1} - c v
    m[:, 0, 0] = 1.0
    for k in range(4):
        m[:, 0, 2 + k] = h * b[k]
    m[:, 1, 1] = 1.0
    m[:, 1, 2] = h
    m[:, 2, 0] = -h * b[0] * s
    m[:, 2, 1] = -h * b[0] * (1.0 - s)
    m[:, 2, 2] = 1.0 - h * b[0] * c
    for k in range(1, 4):
        m[:, 2, 5 + k] = h * b[k]
    m[:, 3, 2] = m[:, 4, 3] = m[:, 5, 4] = 1.0
    m[:, 6, 0] = -s
    m[:, 6, 1] = -(1.0 - s)
    m[:, 6, 2] = -c
    m[:, 7, 6] = m[:, 8, 7] = 1.0
    return m


@lru_cache(maxsize=8192)
def _stability_limit(integrator: str, zeta: float, share: float) -> float:
    """A scan in steps of 0.01 (closed-form matrices, batched eigenvalues) to the first
    omega dt with spectral radius > 1 + 1e-9, then bisection to 1e-12."""
    tol = 1e-9

    def radius(h):
        return np.max(
            np.abs(np.linalg.eigvals(amplification_batch(integrator, h, zeta, share))), axis=-1
        )

    grid = np.arange(1, 401) * 0.01
    bad = np.flatnonzero(radius(grid) > 1.0 + tol)
    if bad.size == 0:
        return float(grid[-1])
    if bad[0] == 0:
        return 0.0
    lo, hi = float(grid[bad[0] - 1]), float(grid[bad[0]])
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if radius(mid)[0] > 1.0 + tol:
            hi = mid
        else:
            lo = mid
    return lo


def check_time_step(
    dt_s: float, integrator: str, kinds, field: str = "dt_s", stacklevel: int = 4
) -> dict:
    """Refuse dt beyond the stability limit of any contact mode; warn when fewer than 10
    steps resolve the shortest normal contact.

    ``kinds``: (label, stiffness, zeta, mass[, spring]) for every mode that can occur
    (see :func:`contact_modes`); ``spring`` is ``"normal"`` or ``"tangential"`` (without
    it, a label containing "(tangential)" marks the tangential spring), and picks the
    scheme's matrix for that spring (:func:`stability_limit`).  These are the
    isolated-pair modes: a packed bed has faster collective ones
    (``graindrag.stability.check_bed``).
    Returns the report of the shortest contact, with ``dt_limit_s`` and
    ``dt_limit_mode`` the binding pair mode.
    """
    import warnings

    worst = None
    dt_limit, binding, binding_omega, binding_limit = math.inf, "", 0.0, 0.0
    for kind in kinds:
        label, kn, zeta, meff = kind[:4]
        spring = (
            kind[4] if len(kind) > 4 else ("tangential" if "(tangential)" in label else "normal")
        )
        zeta = float(zeta)
        omega0 = math.sqrt(kn / meff)
        limit = stability_limit(integrator, zeta, spring)
        tc = math.pi / (omega0 * math.sqrt(1.0 - zeta**2))
        if limit / omega0 < dt_limit:
            dt_limit, binding, binding_omega, binding_limit = limit / omega0, label, omega0, limit
        if spring == "tangential":  # t_c is the duration of the normal contact
            continue
        if worst is None or tc < worst["contact_time_s"]:
            worst = dict(
                pair=label,
                contact_time_s=tc,
                omega0_rad_per_s=omega0,
                zeta=zeta,
                dt_limit_s=limit / omega0,
                steps_per_contact=tc / dt_s,
            )
    if dt_s > dt_limit:  # named by the binding mode: the largest dt every mode allows
        raise ConfigError(
            field,
            dt_s,
            f"beyond the {integrator} stability limit {dt_limit:.3g} s "
            f"for the {binding} contact (omega dt = {binding_omega * dt_s:.3g} > "
            f"{binding_limit:.3g})",
        )
    if worst is not None and worst["steps_per_contact"] < 10:
        warnings.warn(
            f"{field} = {dt_s:g} resolves the {worst['pair']} contact "
            f"(t_c = {worst['contact_time_s']:.3g} s) with only "
            f"{worst['steps_per_contact']:.1f} steps (< 10)",
            stacklevel=stacklevel,
        )
    if worst is not None:
        worst.update(dt_limit_s=dt_limit, dt_limit_mode=binding)
    return worst or {}


def contact_modes(label, kn, kt, zeta, xt, inv_m_i, inv_m_j, mu=1.0):
    """The normal and the tangential oscillator of one kind of contact, as
    (label, stiffness, zeta, mass, spring) for :func:`check_time_step`.

    Normal: stiffness kn on m_eff = 1 / (1/m_i + 1/m_j), damping ratio zeta.
    Tangential (solid spheres, with rotation: r^2 / I = 2.5 / m): stiffness kt on
    m_t = 1 / (3.5/m_i + 3.5/m_j), damped by eta_t = xt eta_n.  For two equal grains
    omega_t / omega_n = sqrt(3.5 kt / kn): with the thesis's kt = 700, kn = 800 N/m
    the tangential mode is the faster one (1.75x; omega_t dt = 0.465 at dt = 1e-5 s,
    inside AB4's tangential limit 0.581, see :func:`stability_limit`).  With the
    thesis's xt = 0.5 the tangential damping ratio equals the normal one.
    ``inv_m_j = 0`` for the floor or a driven body.  Without friction (mu = 0) the
    tangential spring never acts.
    """
    meff = 1.0 / (inv_m_i + inv_m_j)
    eta_n = 2.0 * zeta * math.sqrt(kn * meff)
    m_t = 1.0 / (3.5 * inv_m_i + 3.5 * inv_m_j)
    zeta_t = min(xt * eta_n / (2.0 * math.sqrt(kt * m_t)), 0.999)
    modes = [(f"{label} (normal)", kn, zeta, meff, "normal")]
    if mu > 0:
        modes.append((f"{label} (tangential)", kt, zeta_t, m_t, "tangential"))
    return modes
