"""Time-integration kernels.

Velocity Verlet, as LAMMPS ``fix nve/sphere``:
    v += dt/2 f/m,  omega += dt/2 tau/I,  x += dt v      (``verlet_kick_drift``)
    ... forces at the new positions, with the half-step velocities ...
    v += dt/2 f/m,  omega += dt/2 tau/I                  (``verlet_kick``)

Adams-Bashforth (thesis Sec. 3.1), for translation and rotation, on the
first-order system (x, v)' = (v, a), omega' = alpha:
    y_{n+1} = y_n + dt sum_k beta_k y'_{n-k}
with beta = (1), (3/2, -1/2), (23/12, -16/12, 5/12), (55/24, -59/24, 37/24, -9/24)
for orders 1 to 4.  The start-up uses order 1 on the first step, order 2 on the
second, order 3 on the third and order 4 from then on.  Past derivatives are kept
in ring buffers ``hist_*[slot]`` (slot ``(head + k) % 3`` holds step n-1-k).

``inv_mass`` and ``inv_inertia`` are zero for driven bodies: their velocity is
left alone here and set by the prescribed motion.
"""

from __future__ import annotations

from numba import njit, prange


def kick_one(i, v, omega, f, tau, inv_mass, inv_inertia, dt):
    """Particle i's half kick: the one statement of it, compiled here for the CPU and in
    ``kernels.cuda`` for CUDA."""
    half = 0.5 * dt
    a = half * inv_mass[i]
    b = half * inv_inertia[i]
    for d in range(3):
        v[i, d] += a * f[i, d]
        omega[i, d] += b * tau[i, d]


def drift_one(i, x, v, dt):
    """Particle i's drift with its half-step velocity (both targets, as ``kick_one``)."""
    for d in range(3):
        x[i, d] += dt * v[i, d]


_kick = njit(inline="always")(kick_one)
_drift = njit(inline="always")(drift_one)


@njit(parallel=True, cache=True)
def verlet_kick_drift(x, v, omega, f, tau, inv_mass, inv_inertia, dt):
    for i in prange(x.shape[0]):
        _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
        _drift(i, x, v, dt)


@njit(parallel=True, cache=True)
def verlet_kick(v, omega, f, tau, inv_mass, inv_inertia, dt):
    for i in prange(v.shape[0]):
        _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)


@njit(parallel=True, cache=True)
def adams_bashforth(
    x, v, omega, f, tau, inv_mass, inv_inertia, dt, beta, order, head, hist_v, hist_a, hist_alpha
):
    """One Adams-Bashforth step of the given order; stores the new derivatives.

    ``beta`` holds the order's coefficients; after the update the current
    derivatives are written into slot ``(head + 2) % 3``, which the caller then
    makes the new head (it held step n-3, no longer needed).
    """
    new_slot = (head + 2) % 3
    for i in prange(x.shape[0]):
        im = inv_mass[i]
        ii = inv_inertia[i]
        for d in range(3):
            a_n = im * f[i, d]
            al_n = ii * tau[i, d]
            v_n = v[i, d]
            dv = beta[0] * a_n
            dx = beta[0] * v_n
            dw = beta[0] * al_n
            for k in range(1, order):
                s = (head + k - 1) % 3
                dv += beta[k] * hist_a[s, i, d]
                dx += beta[k] * hist_v[s, i, d]
                dw += beta[k] * hist_alpha[s, i, d]
            x[i, d] += dt * dx
            v[i, d] += dt * dv
            omega[i, d] += dt * dw
            hist_v[new_slot, i, d] = v_n
            hist_a[new_slot, i, d] = a_n
            hist_alpha[new_slot, i, d] = al_n
