"""Integrators (velocity Verlet, Adams-Bashforth 4) and the time-step check.

Each integrator has two hooks that the simulation calls in its one step order:
``before_forces`` moves the state to where forces are evaluated and returns that
time's offset from the step's start (Verlet: kick and drift, offset dt;
Adams-Bashforth: nothing, offset 0), and ``after_forces`` completes the step.

Stability is judged on the linear damped oscillator
    x'' = -omega0^2 x - 2 zeta omega0 x'
by the spectral radius of each scheme's one-step amplification matrix, built by
applying the scheme itself (as the kernels do it, damping seen through the
velocity the scheme uses) to unit vectors.  The limit is the largest
omega0 * dt with spectral radius <= 1.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from graindrag.kernels import integrate as K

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

    def before_forces(self, dt):
        s = self.sim
        K.verlet_kick_drift(s.x, s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt)
        return dt

    def after_forces(self, dt):
        s = self.sim
        K.verlet_kick(s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt)

    @staticmethod
    def amplification(omega_dt, zeta):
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
        return dict(hist_v=self.hist_v, hist_a=self.hist_a, hist_alpha=self.hist_alpha,
                    counters=np.array([self.head, self.steps_done]))

    def restore(self, saved):
        self.hist_v = np.array(saved["hist_v"])
        self.hist_a = np.array(saved["hist_a"])
        self.hist_alpha = np.array(saved["hist_alpha"])
        self.head, self.steps_done = (int(c) for c in saved["counters"])

    def before_forces(self, dt):
        return 0.0

    def after_forces(self, dt):
        s = self.sim
        order = min(self.steps_done + 1, 4)
        K.adams_bashforth(s.x, s.v, s.omega, s.f, s.tau, s.inv_mass, s.inv_inertia, dt,
                          AB_COEFFS[order], order, self.head,
                          self.hist_v, self.hist_a, self.hist_alpha)
        self.head = (self.head + 2) % 3
        self.steps_done += 1

    @staticmethod
    def amplification(omega_dt, zeta):
        # state: x, v, v_{n-1..n-3}, a_{n-1..n-3}
        h = omega_dt
        b = AB_COEFFS[4]
        m = np.zeros((8, 8))
        for col in range(8):
            s = np.eye(8)[col]
            x, v = s[0], s[1]
            vs = np.array([v, *s[2:5]])
            a = -x - 2.0 * zeta * v
            as_ = np.array([a, *s[5:8]])
            x1 = x + h * b @ vs
            v1 = v + h * b @ as_
            m[:, col] = (x1, v1, vs[0], vs[1], vs[2], as_[0], as_[1], as_[2])
        return m


INTEGRATORS = {"verlet": VelocityVerlet, "ab4": AdamsBashforth4}


def spectral_radius(integrator: str, omega_dt: float, zeta: float) -> float:
    m = INTEGRATORS[integrator].amplification(omega_dt, zeta)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


@lru_cache(maxsize=256)
def stability_limit(integrator: str, zeta: float) -> float:
    """Largest omega0 * dt for which the scheme is stable on the damped oscillator."""
    tol = 1e-9
    grid = np.linspace(1e-3, 4.0, 4000)
    last_ok = 0.0
    for h in grid:
        if spectral_radius(integrator, h, zeta) > 1.0 + tol:
            break
        last_ok = h
    else:
        return float(grid[-1])
    lo, hi = last_ok, h
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if spectral_radius(integrator, mid, zeta) > 1.0 + tol:
            hi = mid
        else:
            lo = mid
    return lo


def check_time_step(dt_s: float, integrator: str, kinds, field: str = "dt_s") -> dict:
    """Refuse dt beyond the stability limit of any contact mode; warn when fewer than 10
    steps resolve the shortest normal contact.

    ``kinds``: (label, stiffness, zeta, mass) for every mode that can occur (see
    :func:`contact_modes`).
    Returns the report of the shortest contact.
    """
    import warnings

    from graindrag.errors import ConfigError

    worst = None
    dt_limit, binding = math.inf, ""
    for label, kn, zeta, meff in kinds:
        zeta = float(zeta)
        omega0 = math.sqrt(kn / meff)
        limit = stability_limit(integrator, round(zeta, 12))
        tc = math.pi / (omega0 * math.sqrt(1.0 - zeta**2))
        if limit / omega0 < dt_limit:
            dt_limit, binding = limit / omega0, label
        if omega0 * dt_s > limit:
            raise ConfigError(field, dt_s,
                              f"beyond the {integrator} stability limit {limit / omega0:.3g} s "
                              f"for the {label} contact (contact time {tc:.3g} s)")
        if "(tangential)" in label:  # t_c is the duration of the normal contact
            continue
        if worst is None or tc < worst["contact_time_s"]:
            worst = dict(pair=label, contact_time_s=tc, omega0_rad_per_s=omega0, zeta=zeta,
                         dt_limit_s=limit / omega0, steps_per_contact=tc / dt_s)
    if worst is not None and worst["steps_per_contact"] < 10:
        warnings.warn(f"{field} = {dt_s:g} resolves the {worst['pair']} contact "
                      f"(t_c = {worst['contact_time_s']:.3g} s) with only "
                      f"{worst['steps_per_contact']:.1f} steps (< 10)", stacklevel=4)
    if worst is not None:
        worst.update(dt_limit_s=dt_limit, dt_limit_mode=binding)
    return worst or {}


def contact_modes(label, kn, kt, zeta, xt, inv_m_i, inv_m_j, mu=1.0):
    """The normal and the tangential oscillator of one kind of contact.

    Normal: stiffness kn on m_eff = 1 / (1/m_i + 1/m_j), damping ratio zeta.
    Tangential (solid spheres, with rotation: r^2 / I = 2.5 / m): stiffness kt on
    m_t = 1 / (3.5/m_i + 3.5/m_j), damped by eta_t = xt eta_n.  For two equal grains
    omega_t / omega_n = sqrt(3.5 kt / kn): with the thesis's kt = 700, kn = 800 N/m
    the tangential mode is the faster one (1.75x).  ``inv_m_j = 0`` for the floor or
    a driven body.  Without friction (mu = 0) the tangential spring never acts.
    """
    meff = 1.0 / (inv_m_i + inv_m_j)
    eta_n = 2.0 * zeta * math.sqrt(kn * meff)
    m_t = 1.0 / (3.5 * inv_m_i + 3.5 * inv_m_j)
    zeta_t = min(xt * eta_n / (2.0 * math.sqrt(kt * m_t)), 0.999)
    modes = [(f"{label} (normal)", kn, zeta, meff)]
    if mu > 0:
        modes.append((f"{label} (tangential)", kt, zeta_t, m_t))
    return modes
