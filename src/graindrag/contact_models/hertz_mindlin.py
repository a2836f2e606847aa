"""Hertz-Mindlin with tangential history, bound to materials (Young's modulus, Poisson
ratio, restitution, friction): the law is ``kernels.hertz_mindlin.hertz_mindlin_contact``,
the one LAMMPS ``pair granular hertz/material E e nu damping coeff_restitution
tangential mindlin NULL xt mu`` evaluates (tests/contact/test_hertz_mindlin.py), or with
``tangential mindlin/force``, ``mindlin_rescale`` or ``mindlin_rescale/force``
(``HertzMindlin(tangential=...)``, tests/contact/test_mindlin_variants.py).

Mixing between two materials (LAMMPS ``pair granular``'s rules when ``pair_coeff i j``
is not given): E_eff = 1 / ((1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j),
G_eff = 1 / (2 (2 - nu_i)(1 + nu_i)/E_i + 2 (2 - nu_j)(1 + nu_j)/E_j), the restitution,
friction and tangential damping ratio as geometric means; the damping factor from the
mixed restitution.  The floor is a material like the others (by default the grains').

Time step: the stiffness of a Hertz contact grows with its overlap, so its oscillator
modes are taken at the overlap of a head-on collision at ``reference_speed_m_per_s``
(1 m/s by default, above every intruder speed of the thesis's studies):
delta_max = (15 m_eff v^2 / (16 E_eff sqrt(R_eff)))^(2/5), where the tangent
stiffness is 2 E_eff a and the tangential one 8 G_eff a.  The Rayleigh time
t_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766) of the smallest grain is reported and a
time step above 0.2 t_R warned of (the usual rule for Hertz-Mindlin beds).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from graindrag.contact_models.base import PER_PAIR, ContactModelBase
from graindrag.errors import ConfigError
from graindrag.kernels import contact as KC
from graindrag.kernels import hertz_mindlin as KH


def mix_modulus(e1, nu1, e2, nu2):
    """E_eff, Pa (LAMMPS ``mix_stiffnessE``)."""
    return 1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)


def mix_shear(e1, nu1, e2, nu2):
    """G_eff, Pa (LAMMPS ``mix_stiffnessG``)."""
    return 1.0 / (2.0 * (2.0 - nu1) * (1.0 + nu1) / e1 + 2.0 * (2.0 - nu2) * (1.0 + nu2) / e2)


DAMPINGS = ("coeff_restitution", "tsuji", "tsuji_lammps_2025", "viscoelastic")
SCENARIO_DAMPINGS = DAMPINGS[:3]


class HertzMindlin(ContactModelBase):
    """Hertz normal force, Mindlin tangential stiffness with history, Coulomb limit, and
    the normal damping ``damping``:

    * ``"coeff_restitution"`` (default): eta_n = alpha sqrt(m_eff k_n a) with the alpha
      that makes every impact rebound with the materials' restitution, at any speed
      (LAMMPS ``damping coeff_restitution``, LIGGGHTS ``model hertz``);
    * ``"tsuji"``: eta_n = sqrt(2) alpha(e) sqrt(m_eff k_n a) with Tsuji's polynomial
      alpha(e) (defined with the particle mass, 2 m_eff): speed independent, rebounding at
      e within 2e-4 (0.4999, 0.6999, 0.9002 for 0.5, 0.7, 0.9); LAMMPS ``damping tsuji``
      since lammps/lammps PR #5113 (July 2026).  The LAMMPS deck writes it as ``damping
      coeff_restitution`` with the restitution whose factor is this alpha (the same
      eta_n), so every LAMMPS version runs it;
    * ``"tsuji_lammps_2025"``: the polynomial alone on m_eff, as LAMMPS ``damping tsuji``
      before PR #5113 (the 22 Jul 2025 wheel and every earlier release with
      ``pair granular``): rebounds faster than e (0.778 for 0.7, 0.616 for 0.5); kept only
      for side-by-side runs with those versions;
    * ``"viscoelastic"``: eta_n = eta_0 m_eff a, eta_0 = ``viscoelastic_eta0_per_m_s``
      (LAMMPS ``damping viscoelastic``; the restitution then depends on the speed).

    and the tangential history ``tangential``, LAMMPS's four Mindlin kinds (each side by
    side with the 22 Jul 2025 wheel in tests/contact/test_mindlin_variants.py):

    * ``"mindlin"`` (default): the stored displacement xi, F_t = -k_t a xi: the spring
      follows the contact radius both ways, so a contact unloaded at fixed xi loses
      tangential force in proportion to a (and a loaded one gains it);
    * ``"mindlin/force"``: the stored spring force, advanced by -k_t a v_tr dt: the
      stiffness of the moment applies to each increment only, so unloading keeps the force
      built up (until the Coulomb cap trims it);
    * ``"mindlin_rescale"``: xi, scaled by a / a_old whenever the contact radius shrinks
      below that of the last update (a 4th history float; not on loading), so the force
      on unloading falls as (a / a_old)^2;
    * ``"mindlin_rescale/force"``: the force, scaled by a / a_old on unloading.

    The studies run the thesis's linear law (a constant k_t: its spring keeps its force
    through a load change, as ``mindlin/force``'s, and the question does not arise).  For
    Hertz-Mindlin runs the default stays plain ``mindlin``: LAMMPS's basic kind, the one
    every earlier Hertz-Mindlin check and result was made with (its arithmetic unchanged
    bit for bit), and it needs no 4th history float; ``mindlin_rescale/force``, the
    incremental force (LAMMPS's source cites Thornton et al., Powder Technol. 2013,
    pp. 30-46, eq. 18) shed on unloading, is the one to choose for runs whose contacts
    unload while they stick.  The kinds give different trajectories (the
    settling bed of the tests departs from plain ``mindlin``'s by 3-7e-4 d in 1000 steps).
    """

    name = "hertz_mindlin"
    kernel_id = KC.HERTZ_MINDLIN
    n_params = KH.HERTZ_MINDLIN_PARAMS
    required = ("youngs_modulus_Pa", "poisson_ratio")
    DAMPINGS = DAMPINGS
    # the dampings a scenario may name (viscoelastic needs eta_0, which it has no field for)
    SCENARIO_DAMPINGS = SCENARIO_DAMPINGS
    TANGENTIALS = KH.TANGENTIAL_MODELS
    scenario_fields = {"damping": "hertz_damping", "tangential": "hertz_tangential"}
    scenario_defaults = {"hertz_damping": DAMPINGS[0], "hertz_tangential": KH.TANGENTIAL_MODELS[0]}

    def __init__(
        self,
        damping: str = "coeff_restitution",
        reference_speed_m_per_s: float = 1.0,
        viscoelastic_eta0_per_m_s: float | None = None,
        tangential: str = "mindlin",
    ):
        if damping not in DAMPINGS:
            raise ConfigError("grains.hertz_damping", damping, f"must be one of {list(DAMPINGS)}")
        if tangential not in KH.TANGENTIAL_MODELS:
            raise ConfigError(
                "grains.hertz_tangential",
                tangential,
                f"must be one of {list(KH.TANGENTIAL_MODELS)}",
            )
        if damping == "viscoelastic" and not (viscoelastic_eta0_per_m_s or 0) > 0:
            raise ConfigError(
                "viscoelastic_eta0_per_m_s",
                viscoelastic_eta0_per_m_s,
                "must be > 0 with damping='viscoelastic'",
            )
        if not (math.isfinite(reference_speed_m_per_s) and reference_speed_m_per_s > 0):
            raise ConfigError("reference_speed_m_per_s", reference_speed_m_per_s, "must be > 0")
        self.damping = damping
        self.reference_speed_m_per_s = float(reference_speed_m_per_s)
        self.eta0 = float(viscoelastic_eta0_per_m_s or 0.0)
        self.tangential = tangential
        kind = KH.TANGENTIAL_MODELS.index(tangential)
        self.history_width = KH.TANGENTIAL_HISTORY_WIDTH[kind]

    def __eq__(self, other):
        return type(other) is type(self) and vars(self) == vars(other)

    def __hash__(self):
        return hash(
            (self.name, self.damping, self.reference_speed_m_per_s, self.eta0, self.tangential)
        )

    @classmethod
    def from_options(cls, options: dict, impact_speed_m_per_s: float = 1.0):
        """The model of these ``[grains.contact]`` options, its time-step modes taken at
        a head-on collision at ``impact_speed_m_per_s``."""
        return cls(**options, reference_speed_m_per_s=impact_speed_m_per_s)

    def scenario_options(self) -> dict:
        return {"damping": self.damping, "tangential": self.tangential}

    def describe(self) -> str:
        return f"{self.name} (damping {self.damping})"

    def pack(self, materials, floor, mass_of_species: dict, *, damping=PER_PAIR, clamped=False):
        """params[S + 1, S + 1, P] (the floor last); ``damping`` must be ``per_pair``
        (LAMMPS's one-gamma_n ``gran/*`` styles are linear)."""
        if damping != PER_PAIR:
            raise ConfigError("damping", damping, "the hertz_mindlin model damps per pair")
        if clamped:
            raise ConfigError(
                "clamp_damping", "restitution", "not defined for the hertz_mindlin model"
            )
        mats = list(materials) + [floor if floor is not None else materials[0]]
        self.check_materials(mats)
        s = len(mats)
        p = np.zeros((s, s, self.n_params))
        for a, ma in enumerate(mats):
            for b, mb in enumerate(mats):
                e_ab = math.sqrt(ma.restitution * mb.restitution)
                p[a, b, KH.P_E] = mix_modulus(
                    ma.youngs_modulus_Pa, ma.poisson_ratio, mb.youngs_modulus_Pa, mb.poisson_ratio
                )
                p[a, b, KH.P_G] = mix_shear(
                    ma.youngs_modulus_Pa, ma.poisson_ratio, mb.youngs_modulus_Pa, mb.poisson_ratio
                )
                p[a, b, KC.P_MU] = math.sqrt(ma.friction * mb.friction)
                p[a, b, KC.P_XT] = math.sqrt(
                    ma.tangential_damping_ratio * mb.tangential_damping_ratio
                )
                p[a, b, KH.P_TANGENTIAL] = KH.TANGENTIAL_MODELS.index(self.tangential)
                if self.damping == "coeff_restitution":
                    p[a, b, KH.P_DAMP] = KH.restitution_alpha(e_ab)
                elif self.damping == "tsuji":
                    p[a, b, KH.P_DAMP] = KH.tsuji_alpha(e_ab)
                elif self.damping == "tsuji_lammps_2025":
                    p[a, b, KH.P_DAMP] = KH.tsuji_alpha_lammps_2025(e_ab)
                else:
                    p[a, b, KH.P_DAMP] = self.eta0
                    p[a, b, KH.P_DAMPKIND] = 1.0
        f = s - 1
        for a, ma in mass_of_species.items():
            for b, mb in mass_of_species.items():
                p[a, b, KC.P_MEFF] = ma * mb / (ma + mb)
            p[a, f, KC.P_MEFF] = ma
        return p

    # ------------------------------------------------------------ time step
    def peak_overlap(self, p, meff, reff, speed):
        """Largest overlap of an undamped head-on collision at ``speed``, m."""
        return (15.0 * meff * speed**2 / (16.0 * p[KH.P_E] * math.sqrt(reff))) ** 0.4

    def _zeta(self, p, meff, a):
        knfac = 4.0 / 3.0 * p[KH.P_E] * a
        eta = (
            p[KH.P_DAMP] * meff * a
            if self.damping == "viscoelastic"
            else p[KH.P_DAMP] * math.sqrt(meff * knfac)
        )
        return eta, min(eta / (2.0 * math.sqrt(2.0 * p[KH.P_E] * a * meff)), 0.999)

    def modes(self, label, p, inv_m_i, inv_m_j, r_i=None, r_j=None):
        """Normal and tangential oscillators at the peak overlap of a collision at the
        reference speed: (label, stiffness, zeta, mass, spring)."""
        meff = 1.0 / (inv_m_i + inv_m_j)
        reff = r_i if not r_j else r_i * r_j / (r_i + r_j)
        a = math.sqrt(self.peak_overlap(p, meff, reff, self.reference_speed_m_per_s) * reff)
        eta, zeta = self._zeta(p, meff, a)
        modes = [(f"{label} (normal)", 2.0 * p[KH.P_E] * a, zeta, meff, "normal")]
        if p[KC.P_MU] > 0:
            m_t = 1.0 / (3.5 * inv_m_i + 3.5 * inv_m_j)
            kt = 8.0 * p[KH.P_G] * a
            zeta_t = min(p[KC.P_XT] * eta / (2.0 * math.sqrt(kt * m_t)), 0.999)
            modes.append((f"{label} (tangential)", kt, zeta_t, m_t, "tangential"))
        return modes

    def check_time_scales(self, materials, radius_m, dt_s):
        """Warns when dt_s > 0.2 of the Rayleigh time (``check_rayleigh``)."""
        self.check_rayleigh(materials, radius_m, dt_s, stacklevel=6)

    def check_rayleigh(self, materials, radius_m, dt_s, stacklevel=4):
        """The Rayleigh time of the smallest grain of each material (s); warns when
        dt_s > 0.2 of the shortest."""
        t_r = min(
            math.pi
            * radius_m
            * math.sqrt(m.density_kg_per_m3 * 2 * (1 + m.poisson_ratio) / m.youngs_modulus_Pa)
            / (0.1631 * m.poisson_ratio + 0.8766)
            for m in materials
        )
        if dt_s > 0.2 * t_r:
            warnings.warn(
                f"dt_s = {dt_s:g} is {dt_s / t_r:.2f} of the Rayleigh time "
                f"{t_r:.3g} s (Hertz-Mindlin beds are usually run below 0.2)",
                stacklevel=stacklevel,
            )
        return t_r

    def linearised(self, p, delta, reff, meff):
        """(k_n, k_t, eta_n, eta_t) per contact at its overlap: the tangent stiffnesses
        dF_n/d delta = 2 E_eff a and 8 G_eff a, and the law's damping."""
        a = np.sqrt(np.maximum(delta, 0.0) * reff)
        knfac = 4.0 / 3.0 * p[:, KH.P_E] * a
        eta = np.where(
            p[:, KH.P_DAMPKIND] == 0.0,
            p[:, KH.P_DAMP] * np.sqrt(meff * knfac),
            p[:, KH.P_DAMP] * meff * a,
        )
        return 2.0 * p[:, KH.P_E] * a, 8.0 * p[:, KH.P_G] * a, eta, p[:, KC.P_XT] * eta

    def tangential_overlap_coupling(self, p, delta, reff, xi, normal):
        """(kc, tdir): how the tangential force changes with the overlap at the stored
        history ``xi`` (its first three columns), a separation d_n (delta falling by d_n)
        changing the force on i by kc d_n tdir.  ``mindlin``: F_t = -k_t(a) xi with
        k_t = 8 G_eff a and a = sqrt(delta R_eff), so kc = k_t |xi_t| / (2 delta), tdir =
        xi_t / |xi_t| (xi_t: in the tangent plane; at the Coulomb limit, k_t |xi| = mu F_n,
        kc = mu k_n,tangent / 3).  ``mindlin_rescale``: on unloading xi also shrinks by
        a / a_old, doubling that (the bound taken, loading or not).  ``mindlin/force``:
        the stored force does not depend on the overlap, kc = 0.
        ``mindlin_rescale/force``: on unloading the stored force F shrinks by a / a_old,
        kc = |F_t| / (2 delta) along -F_t.  Zero for pair granular's hooke (constant
        stiffnesses)."""
        xi = np.asarray(xi, np.float64)[:, :3]
        xt = xi - np.einsum("ij,ij->i", xi, normal)[:, None] * normal
        mag = np.sqrt(np.einsum("ij,ij->i", xt, xt))
        d = np.maximum(np.asarray(delta, np.float64), 1e-300)
        a = np.sqrt(np.maximum(delta, 0.0) * reff)
        kind = getattr(self, "tangential", "mindlin")
        if kind == "mindlin/force":
            factor = np.zeros_like(mag)
        elif kind == "mindlin_rescale/force":
            factor = mag / (2.0 * d)
        else:
            factor = (
                (2.0 if kind == "mindlin_rescale" else 1.0)
                * 8.0
                * p[:, KH.P_G]
                * a
                * mag
                / (2.0 * d)
            )
        kc = np.where(p[:, KH.P_NORMAL] == 0.0, factor, 0.0)
        unit = np.where(mag[:, None] > 0, xt / np.where(mag > 0, mag, 1.0)[:, None], 0.0)
        tdir = -unit if kind.endswith("/force") else unit  # the force kinds store -k_t a xi
        return kc, tdir

    def collision_time(self, p, meff, reff, speed_m_per_s):
        """Duration of an undamped head-on Hertz collision at this speed, s:
        t_c = 2 (delta_max / v) int_0^1 (1 - x^(5/2))^(-1/2) dx
        = (4/5) B(2/5, 1/2) (15/16)^(2/5) (m_eff^2 / (R_eff E_eff^2 v))^(1/5)
        = 2.868 (m_eff^2 / (R_eff E_eff^2 v))^(1/5) (Johnson, Contact Mechanics, 11.4)."""
        beta = math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
        return (
            0.8
            * beta
            * (15.0 / 16.0) ** 0.4
            * (meff**2 / (reff * p[KH.P_E] ** 2 * speed_m_per_s)) ** 0.2
        )

    # ----------------------------------------------------------------- LAMMPS
    def _lammps_args(self, p, e_ab, limit):
        """``hertz/material ... tangential mindlin ...`` with this pair's mixed values
        (``mindlin``, or the kind ``tangential`` names: LAMMPS's own keyword).

        LAMMPS mixes E and nu itself (and, for a type pair not given explicitly, mixes E
        twice in Mindlin's k_t); here each pair is written out with E = 2 E_eff and
        nu = 0 (so that LAMMPS's E / (2 (1 - nu^2)) is E_eff) and the tangential stiffness
        8 G_eff given, not NULL: the same numbers as the kernels, for any mixing."""
        damp = f"damping {self.damping}"
        e_arg = p[KH.P_DAMP] if self.damping == "viscoelastic" else e_ab
        if self.damping == "tsuji":  # the corrected factor, as coeff_restitution's own
            damp, e_arg = "damping coeff_restitution", KH.restitution_of_alpha(p[KH.P_DAMP])
        elif self.damping == "tsuji_lammps_2025":
            damp = "damping tsuji"
        return (
            f"hertz/material {float(2.0 * p[KH.P_E])!r} {float(e_arg)!r} 0.0 {damp} "
            f"tangential {self.tangential} {float(8.0 * p[KH.P_G])!r} "
            f"{float(p[KC.P_XT])!r} "
            f"{float(p[KC.P_MU])!r}{limit}"
        )

    def lammps_contact(self, sim):
        """(pair commands, the ``fix wall/gran granular`` model arguments): ``pair_style
        granular`` with an explicit ``pair_coeff`` per type pair, and the floor's."""
        mats = list(sim.materials) + [sim.floor_material]
        limit = " limit_damping" if sim.no_attraction else ""
        n = len(sim.materials)
        pair = ["pair_style granular"]
        for a in range(n):
            for b in range(a, n):
                e_ab = math.sqrt(mats[a].restitution * mats[b].restitution)
                pair.append(
                    f"pair_coeff {a + 1} {b + 1} "
                    + self._lammps_args(sim.params[a, b], e_ab, limit)
                )
        e_w = math.sqrt(mats[0].restitution * mats[-1].restitution)
        if np.any(sim.species_by_id[~sim.driven_by_id] != 0):
            raise ValueError("the floor of the LAMMPS deck is written for species 0's grains")
        return pair, self._lammps_args(sim.params[0, n], e_w, limit)
