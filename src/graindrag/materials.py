"""Materials, the mixing rule, and the contact-parameter tables the kernels read.

A :class:`Material` is frozen and validated when it is made (pydantic): a bad
value raises an error that names the field and the value.

Mixing rule (pairs of different materials, e.g. intruder against grains): every
coefficient is the geometric mean of the two materials' values,
``p_ij = sqrt(p_i p_j)``, the rule LAMMPS ``pair granular`` applies when
``pair_coeff i j`` is not given.  Two bodies of one material get that material's
values exactly.  The floor is a material too (by default the grains').

Each contact model reads the fields it needs (``graindrag.contact_models``): the
linear model the two stiffnesses, Hertz-Mindlin Young's modulus and the Poisson ratio;
a model refuses a material without them, naming the field.

Thesis values (Tables 3-2 and 3-3): density 2500 kg/m^3, k_n = 800 N/m,
k_t = 700 N/m, restitution 0.7, friction 0.2.  The thesis text (Sec. 3.2) gives
friction 0.1 for the same baseline; we follow the tables (0.2), and
``thesis_grain(friction=0.1)`` gives the text's value.  The thesis does not give
the tangential damping; we use eta_t = 0.5 eta_n (``tangential_damping_ratio``),
the ratio the LAMMPS documentation suggests for ``gamma_t``.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from graindrag.errors import ConfigError

THESIS_FRICTION_TABLES = 0.2
THESIS_FRICTION_TEXT = 0.1


class Material(BaseModel):
    """Contact and bulk properties of one kind of body (SI units)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    density_kg_per_m3: float = Field(gt=0, allow_inf_nan=False)
    # the linear_history model's springs
    stiffness_normal_N_per_m: float | None = Field(None, gt=0, allow_inf_nan=False)
    stiffness_tangential_N_per_m: float | None = Field(None, gt=0, allow_inf_nan=False)
    restitution: float = Field(gt=0, le=1, description="normal coefficient of restitution")
    friction: float = Field(ge=0, allow_inf_nan=False, description="Coulomb coefficient")
    tangential_damping_ratio: float = Field(
        default=0.5, ge=0, allow_inf_nan=False, description="eta_t / eta_n"
    )
    # the hertz_mindlin model's elasticity
    youngs_modulus_Pa: float | None = Field(None, gt=0, allow_inf_nan=False)
    poisson_ratio: float | None = Field(None, gt=-1, lt=0.5, allow_inf_nan=False)


def thesis_grain(**overrides) -> Material:
    """The thesis's grain material (Table 3-2); keyword overrides change one property."""
    values = dict(
        density_kg_per_m3=2500.0,
        stiffness_normal_N_per_m=800.0,
        stiffness_tangential_N_per_m=700.0,
        restitution=0.7,
        friction=THESIS_FRICTION_TABLES,
    )
    values.update(overrides)
    return Material(**values)


def damping_ratio(restitution: float, clamped: bool = False) -> float:
    """zeta of the linear spring-dashpot that rebounds with this restitution.

    ``clamped=False``: the contact lasts until the overlap closes,
    e = exp(-pi zeta / sqrt(1 - zeta^2)).  ``clamped=True``: the normal force is
    clamped at F_n >= 0 (``no_attraction``), so the bodies leave the contact when the
    spring-dashpot force first reaches zero; ``clamped_restitution`` is then inverted
    (by bisection: it falls monotonically with zeta).
    """
    if restitution >= 1.0:
        return 0.0
    if clamped:
        if restitution <= math.exp(-2.0):
            raise ConfigError(
                "restitution",
                restitution,
                "below exp(-2) = 0.135, the "
                "slowest rebound of an underdamped contact with its force "
                "clamped at zero: use clamp_damping='lammps'",
            )
        lo, hi = 0.0, 0.999999
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if clamped_restitution(mid) > restitution else (lo, mid)
        return 0.5 * (lo + hi)
    ln_e = math.log(restitution)
    return -ln_e / math.sqrt(math.pi**2 + ln_e**2)


def clamped_restitution(zeta: float) -> float:
    """Restitution of the linear spring-dashpot with its force clamped at F_n >= 0.

    With x(t) = v0/omega_d e^(-beta t) sin(omega_d t) the force k x + c x' first
    vanishes at omega_d t* = atan2(2 zeta sqrt(1 - zeta^2), 2 zeta^2 - 1), where the
    velocity is exactly -v0 e^(-beta t*); the bodies then separate at that speed, so
    e = exp(-zeta / sqrt(1 - zeta^2) * omega_d t*) (Schwager & Poeschel, Phys. Rev. E
    75, 051304, 2007).  For the thesis's e = 0.7 damping this is 0.718; for 0.2, 0.325.
    """
    if zeta <= 0.0:
        return 1.0
    w = math.sqrt(1.0 - zeta * zeta)
    return math.exp(-zeta / w * math.atan2(2.0 * zeta * w, 2.0 * zeta * zeta - 1.0))


def contact_time(stiffness_N_per_m: float, meff_kg: float, zeta: float) -> float:
    """Duration of an isolated linear spring-dashpot contact, pi / omega_d (s)."""
    omega0 = math.sqrt(stiffness_N_per_m / meff_kg)
    return math.pi / (omega0 * math.sqrt(1.0 - zeta**2))


class ContactTable:
    """Per-species-pair parameter tables, shape (S + 1, S + 1); index S is the floor."""

    def __init__(
        self, materials: list[Material], floor: Material | None = None, clamped: bool = False
    ):
        if not materials:
            raise ValueError("materials: at least one material is needed")
        mats = list(materials) + [floor if floor is not None else materials[0]]
        for k, m in enumerate(mats):
            for name in ("stiffness_normal_N_per_m", "stiffness_tangential_N_per_m"):
                if getattr(m, name) is None:
                    raise ConfigError(
                        name,
                        None,
                        f"material {k} has none (the linear model's tables need both stiffnesses)",
                    )
        self.materials = tuple(materials)
        self.floor_material = mats[-1]
        self.floor_species = len(materials)
        s = len(mats)

        def table(get):
            vals = np.array([get(m) for m in mats], dtype=np.float64)
            return np.sqrt(np.outer(vals, vals))

        self.kn = table(lambda m: m.stiffness_normal_N_per_m)
        self.kt = table(lambda m: m.stiffness_tangential_N_per_m)
        restitution = table(lambda m: m.restitution)
        self.zeta = np.vectorize(lambda e: damping_ratio(e, clamped))(restitution).reshape(s, s)
        self.xt = table(lambda m: m.tangential_damping_ratio)
        self.mu = table(lambda m: m.friction)

    def arrays(self):
        return self.kn, self.kt, self.zeta, self.xt, self.mu
