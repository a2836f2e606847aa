"""A prescribed upward gas flow through the bed, one-way coupled (the thesis's future
work: a bed fluidised by gas).

The gas is not solved: its superficial velocity U is uniform and upward, its
interstitial velocity in a cell of voidage eps is U / eps, and every free grain feels
the fluid-particle force of a drag law at its cell's voidage and its own velocity
(``graindrag.kernels.gas`` gives the laws), plus the gas's hydrostatic buoyancy.  The
voidage is the particle-centroid average over cells of about ``cell_size_m`` (3 grain
diameters by default, the usual lower bound of CFD-DEM cells), recomputed every step;
the intruder is left out of it (the gas is taken not to see it) and feels no gas force,
so the recorded drag stays the grains' contact force.  That leaves out the gas's
pressure force on the intruder, vertical, about V_I (1 - eps)(rho_p - rho_f) g near
U_mf: a horizontal run's drag (along x) has no share of it, and a scenario with a gas
and a vertical motion is refused (``gas.superficial_velocity_m_per_s``).

The interaction forces on a layer's grains sum to its frictional pressure drop times
the floor area (what the gas's momentum balance gives with its inertia left out,
U / eps being taken as the flow); tests/physics/test_gas_flow.py
checks it on a fixed bed against each law summed over the cells and Ergun's equation,
and measures each law's U_mf from the floor's load as the gas is raised.

What one-way coupling leaves out: the gas's own momentum balance (the flow does not
divert around denser regions, the intruder or bubbles; U / eps is local mass balance
only), the pressure field's response to the bed's motion, gas-phase turbulence and the
grains' added mass and lift.  For those, a CFD-DEM code solves the gas on a mesh
(CFDEMcoupling with LIGGGHTS, MFiX-DEM, OpenFOAM's DPMFoam); here the bed's
minimum-fluidisation velocity and the weight the gas carries are what the law
predicts, and ``minimum_fluidisation`` and ``ergun_minimum_fluidisation`` say which.

Di Felice's law (the default), as the total force (its drag over eps), is close to
Ergun's equation in a packed bed: in the viscous limit 0.96 eps^-4.7 Stokes drags
against Ergun's 150 (1 - eps) / (18 eps^3), 10 % less at eps = 0.4.  The
``ergun_wen_yu`` law (Gidaspow) is Ergun's in dense cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError
from graindrag.kernels import gas as KG

# air at 20 C and 1 atm
AIR_DENSITY_KG_PER_M3 = 1.204
AIR_VISCOSITY_PA_S = 1.825e-5
LAWS = {"di_felice": KG.DI_FELICE, "ergun_wen_yu": KG.ERGUN_WEN_YU}
EPS_MIN = 0.2  # the voidage a cell is clamped at (a random packing has about 0.36)


@dataclass(frozen=True)
class GasFlow:
    """Superficial velocity U (m/s, upward), the gas (air by default), the drag law and
    the voidage cells' size (m); on from ``start_time_s`` of the simulation clock."""

    superficial_velocity_m_per_s: float
    cell_size_m: float
    density_kg_per_m3: float = AIR_DENSITY_KG_PER_M3
    viscosity_pa_s: float = AIR_VISCOSITY_PA_S
    drag_law: str = "di_felice"
    start_time_s: float = 0.0

    def __post_init__(self):
        for name in ("superficial_velocity_m_per_s", "density_kg_per_m3"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"gas.{name}", v, "must be a finite number >= 0")
        for name in ("cell_size_m", "viscosity_pa_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"gas.{name}", v, "must be a finite number > 0")
        if self.drag_law not in LAWS:
            raise ConfigError("gas.drag_law", self.drag_law, f"must be one of {sorted(LAWS)}")

    def velocity_at(self, t_s: float) -> float:
        return self.superficial_velocity_m_per_s if t_s >= self.start_time_s else 0.0


class VoidageGrid:
    """The cells of the voidage: the periodic lengths split into whole cells of about
    ``cell_size_m`` (never more than one per period), rows from the floor up to just
    above the highest grain (regrown when the bed rises)."""

    def __init__(self, box, cell_size_m: float):
        self.ncx = max(1, int(box.length_x_m // cell_size_m))
        self.ncz = max(1, int(box.length_z_m // cell_size_m))
        self.cx = box.length_x_m / self.ncx
        self.cz = box.length_z_m / self.ncz
        self.cy = cell_size_m
        self.y0 = 0.0
        self.ncy = 0
        self.eps = np.ones(0)

    def fit_rows(self, top_m: float) -> int:
        """Rows from the floor up to the one holding ``top_m`` (the highest particle);
        returns the number of cells (both engines size their voidage by it)."""
        self.ncy = max(1, int(math.floor((top_m - self.y0) / self.cy)) + 1)
        return self.ncx * self.ncy * self.ncz

    def update(self, x, radius, skip):
        ncell = self.fit_rows(float(x[:, 1].max()) if x.shape[0] else 0.0)
        if self.eps.shape[0] != ncell:
            self.eps = np.ones(ncell)
        KG.cell_voidage(
            x,
            radius,
            skip,
            self.y0,
            self.cx,
            self.cy,
            self.cz,
            self.ncx,
            self.ncy,
            self.ncz,
            EPS_MIN,
            self.eps,
        )
        return self.eps

    def args(self):
        return (self.eps, self.y0, self.cx, self.cy, self.cz, self.ncx, self.ncy, self.ncz)


def force_on_grain(
    law: str,
    eps: float,
    slip_superficial_m_per_s: float,
    d_m: float,
    rho_f: float = AIR_DENSITY_KG_PER_M3,
    mu: float = AIR_VISCOSITY_PA_S,
) -> float:
    """Magnitude of the interaction force of ``law`` on one grain of diameter d_m with
    superficial slip |w| in voidage eps (the kernel's own function)."""
    w = abs(slip_superficial_m_per_s)
    return KG.force_factor(LAWS[law], eps, w, d_m, rho_f, mu) * w


def minimum_fluidisation(
    law: str,
    eps: float,
    d_m: float,
    rho_p: float,
    rho_f: float = AIR_DENSITY_KG_PER_M3,
    mu: float = AIR_VISCOSITY_PA_S,
    g: float = STANDARD_GRAVITY_M_PER_S2,
) -> float:
    """U at which ``law`` carries the buoyant weight of every grain of a uniform bed of
    voidage eps: F(U) = (rho_p - rho_f) g V_p (bisection)."""
    target = (rho_p - rho_f) * g * math.pi / 6 * d_m**3
    lo, hi = 0.0, 1.0
    while force_on_grain(law, eps, hi, d_m, rho_f, mu) < target:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if force_on_grain(law, eps, mid, d_m, rho_f, mu) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def ergun_minimum_fluidisation(
    eps: float,
    d_m: float,
    rho_p: float,
    rho_f: float = AIR_DENSITY_KG_PER_M3,
    mu: float = AIR_VISCOSITY_PA_S,
    g: float = STANDARD_GRAVITY_M_PER_S2,
) -> float:
    """U_mf of Ergun's equation: the pressure drop per length equals the bed's buoyant
    weight per volume, (1 - eps)(rho_p - rho_f) g (the positive root of a quadratic)."""
    a = 1.75 * rho_f * (1 - eps) / (eps**3 * d_m)
    b = 150 * (1 - eps) ** 2 * mu / (eps**3 * d_m**2)
    c = -(1 - eps) * (rho_p - rho_f) * g
    return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
