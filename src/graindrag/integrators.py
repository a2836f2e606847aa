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


def steps_per_contact(dt_s: float, omega0: float, zeta: float) -> float:
    return math.pi / (omega0 * math.sqrt(1.0 - zeta**2)) / dt_s
