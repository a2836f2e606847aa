"""Kernels of the prescribed upward gas flow (``graindrag.gas``): the voidage of the
cells by the particle-centroid method and the fluid-particle force on every free grain.

Laws (``law``): 0 Di Felice (1994), 1 Ergun / Wen-Yu (Gidaspow 1994).  Both are applied
as the *total* fluid-particle force on a grain: the drag with the share of the pressure
gradient it sets up (with no gas solved, that share has nowhere else to come from), so
that the forces on the grains of a layer sum to the layer's pressure drop.  The drag
laws give the drag alone, which in a uniform bed is eps times the total (the pressure
gradient carries the rest): the total is the drag over eps, as CFDEMcoupling's
``DiFeliceDrag`` model B and Gidaspow's coefficient in the fluid's momentum balance
have it.  The hydrostatic buoyancy of the gas, -rho_f V_p g, is added apart.  With the gas's
interstitial velocity u = (0, U / eps, 0) in a cell of voidage eps, a grain moving at v
has the superficial slip w = eps (u - v) and the particle Reynolds number
Re = rho_f d |w| / mu:

    Di Felice:   F = 1/2 C_d rho_f (pi d^2 / 4) |w| w eps^-chi / eps,
                 C_d = (0.63 + 4.8 / sqrt Re)^2,
                 chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2)
    Ergun (eps < 0.8):
                 F = V_p [150 (1 - eps) mu / (eps^3 d^2) + 1.75 rho_f |w| / (eps^3 d)] w
    Wen-Yu (eps >= 0.8):
                 F = (pi d^2 / 8) C_d rho_f |w| w eps^-4.65,
                 C_d = 24 / Re (1 + 0.15 Re^0.687) (Re < 1000), 0.44 above

(Di Felice's paper's force is the first line without the last 1 / eps: chi comes from
Richardson and Zaki's expansion with the drag balancing eps times the buoyant weight;
the Ergun branch is Ergun's pressure drop shared among the (1 - eps) / V_p grains of a
unit volume; at eps = 1 both laws are the drag of an isolated sphere).
"""

import math

from numba import njit, prange

DI_FELICE = 0
ERGUN_WEN_YU = 1


@njit(cache=True)
def cell_voidage(x, radius, skip, y0, cx, cy, cz, ncx, ncy, ncz, eps_min, eps):
    """eps[cell] = 1 - (volume of the grains whose centre is in the cell) / (cell volume)
    on the grid of ncx x ncy x ncz cells of cx x cy x cz from (0, y0, 0), periodic in x
    and z; grains with ``skip`` (the intruder) and those above the grid are left out;
    clamped at ``eps_min`` (a cell smaller than a few grains can be over-full)."""
    ncell = ncx * ncy * ncz
    for c in range(ncell):
        eps[c] = 0.0
    for i in range(x.shape[0]):
        if skip[i]:
            continue
        c = _cell(x[i, 0], x[i, 1], x[i, 2], y0, cx, cy, cz, ncx, ncy, ncz)
        if c >= 0:
            eps[c] += 4.0 / 3.0 * math.pi * radius[i] ** 3
    vol = cx * cy * cz
    for c in range(ncell):
        e = 1.0 - eps[c] / vol
        eps[c] = e if e > eps_min else eps_min


def cell_of(x, y, z, y0, cx, cy, cz, ncx, ncy, ncz):
    """The voidage cell of a point (-1 above the grid; the bottom row below it): one
    function for both targets (the CUDA kernels compile it too)."""
    ix = int(math.floor(x / cx)) % ncx
    iz = int(math.floor(z / cz)) % ncz
    iy = int(math.floor((y - y0) / cy))
    if iy < 0:
        iy = 0
    if iy >= ncy:
        return -1
    return (ix * ncy + iy) * ncz + iz


_cell = njit(inline="always")(cell_of)


def factor_of(law, eps, wmag, d, rho_f, mu):
    """The factor k of F = k w (N per m/s of superficial slip) of one grain."""
    re = rho_f * d * wmag / mu
    if law == DI_FELICE:
        if re > 1e-300:
            lg = 1.5 - math.log10(re)
            chi = 3.7 - 0.65 * math.exp(-0.5 * lg * lg)
        else:
            chi = 3.7
        # 1/2 C_d rho (pi d^2/4) |w| = (pi d / 8) mu (0.63 sqrt(Re) + 4.8)^2, finite at Re = 0
        a = 0.63 * math.sqrt(re) + 4.8
        return math.pi * d / 8.0 * mu * a * a * eps ** (-chi - 1.0)
    vp = math.pi / 6.0 * d * d * d
    if eps < 0.8:
        return vp * (
            150.0 * (1.0 - eps) * mu / (eps**3 * d * d) + 1.75 * rho_f * wmag / (eps**3 * d)
        )
    # C_d rho |w| (pi d^2 / 8) with C_d Re = 24 (1 + 0.15 Re^0.687), or 0.44 Re above 1000
    cdre = 24.0 * (1.0 + 0.15 * re**0.687) if re < 1000.0 else 0.44 * re
    return math.pi * d * d / 8.0 * cdre * mu / d * eps ** (-4.65)


force_factor = njit(inline="always")(factor_of)


def make_grain_force(factor):
    """``grain_force(law, eps, vx, vy, vz, d, u_sup, rho_f, mu, gx, gy, gz) -> (fx, fy,
    fz)``: the gas's force on one free grain of diameter d moving at v in a cell of
    voidage eps (the interaction force of ``law`` and the buoyancy), given the target's
    compiled ``factor`` (:func:`factor_of`): one function for the CPU and CUDA kernels."""

    def grain_force(law, eps, vx, vy, vz, d, u_sup, rho_f, mu, gx, gy, gz):
        wx = -eps * vx
        wy = eps * (u_sup / eps - vy)
        wz = -eps * vz
        wmag = math.sqrt(wx * wx + wy * wy + wz * wz)
        k = factor(law, eps, wmag, d, rho_f, mu)
        b = -rho_f * math.pi / 6.0 * d * d * d
        return k * wx + b * gx, k * wy + b * gy, k * wz + b * gz

    return grain_force


_grain_force = njit(inline="always")(make_grain_force(force_factor))


@njit(parallel=True, cache=True)
def gas_forces(
    x,
    v,
    radius,
    mass,
    inv_mass,
    f,
    eps_cell,
    y0,
    cx,
    cy,
    cz,
    ncx,
    ncy,
    ncz,
    law,
    u_sup,
    rho_f,
    mu,
    gx,
    gy,
    gz,
    force_out,
):
    """Adds to f the gas's force on every free grain (inv_mass > 0): the interaction
    force of ``law`` in the voidage of its cell (1 above the grid) and the buoyancy
    -rho_f V_p g; ``force_out`` gets the same per grain (0 for driven bodies)."""
    for i in prange(x.shape[0]):
        if inv_mass[i] == 0.0:
            force_out[i, 0] = 0.0
            force_out[i, 1] = 0.0
            force_out[i, 2] = 0.0
            continue
        c = _cell(x[i, 0], x[i, 1], x[i, 2], y0, cx, cy, cz, ncx, ncy, ncz)
        eps = 1.0 if c < 0 else eps_cell[c]
        fx, fy, fz = _grain_force(
            law, eps, v[i, 0], v[i, 1], v[i, 2], 2.0 * radius[i], u_sup, rho_f, mu, gx, gy, gz
        )
        f[i, 0] += fx
        f[i, 1] += fy
        f[i, 2] += fz
        force_out[i, 0] = fx
        force_out[i, 1] = fy
        force_out[i, 2] = fz
