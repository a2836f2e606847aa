"""The linear spring-dashpot with tangential history (thesis Eqns 3.1-3.5), bound to
materials: the law is ``kernels.contact.hooke_history_law``; LAMMPS
``pair_style gran/hooke/history`` computes the same (tests/lammps/test_lammps_side_by_side.py).

Packed parameters (``kernels.contact``): ``P_MU``, ``P_XT``, ``P_MEFF``, ``P_ETAN`` (shared
by every model), ``P_KN``, ``P_KT`` (N/m) and ``P_ZETA`` (the damping ratio of the pair's
restitution).  Mixing: the geometric mean of the two materials' values
(``materials.ContactTable``).
"""

from __future__ import annotations

import math

import numpy as np

from graindrag.contact_models.base import ONE_GAMMA_N, PER_PAIR, ContactModelBase
from graindrag.errors import ConfigError
from graindrag.integrators import contact_modes
from graindrag.kernels import contact as KC
from graindrag.kernels import hertz_mindlin as KH
from graindrag.materials import ContactTable

GRAN_HOOKE_HISTORY = "gran_hooke_history"  # the style of LAMMPS pair gran/hooke/history
PAIR_GRANULAR = "pair_granular"  # ... of LAMMPS pair granular hooke


class LinearHistory(ContactModelBase):
    """k_n, k_t constant; eta_n = 2 zeta sqrt(k_n m_eff) from the restitution (or LAMMPS
    ``gran/*``'s one gamma_n with ``damping="lammps_gran"``).

    ``style``: which of LAMMPS's two linear laws, which differ in two conventions.
    ``"gran_hooke_history"`` (default, this class; thesis Eqns 3.1-3.5, ``pair
    gran/hooke/history``): the tangential force acts at the radius (lever arm r), and the
    history is advanced, then projected onto the tangent plane.  ``"pair_granular"``:
    :class:`LinearHistoryPairGranular`, the linear law written as LAMMPS ``pair granular
    hooke`` (``LinearHistory(style="pair_granular")`` makes one)."""

    name = "linear_history"
    kernel_id = KC.LINEAR_HISTORY
    n_params = KC.LINEAR_HISTORY_PARAMS
    required = ("stiffness_normal_N_per_m", "stiffness_tangential_N_per_m")
    STYLES = (GRAN_HOOKE_HISTORY, PAIR_GRANULAR)
    style = GRAN_HOOKE_HISTORY
    lammps_damping = ONE_GAMMA_N  # gran/hooke/history's one gamma_n
    scenario_fields = {"style": "linear_history_style"}
    scenario_defaults = {"linear_history_style": GRAN_HOOKE_HISTORY}

    def __new__(cls, style: str = GRAN_HOOKE_HISTORY):
        if cls is LinearHistory and style == PAIR_GRANULAR:
            cls = LinearHistoryPairGranular
        return super().__new__(cls)

    def __init__(self, style: str = GRAN_HOOKE_HISTORY):
        if style not in self.STYLES:
            raise ConfigError("style", style, f"must be one of {list(self.STYLES)}")

    def __eq__(self, other):
        return type(other) is type(self) and other.style == self.style

    def __hash__(self):
        return hash((self.name, self.style))

    def __reduce__(self):  # pickles as the class it is (``__new__`` picks it by style)
        return (type(self), (self.style,))

    def scenario_options(self) -> dict:
        return {"style": self.style}

    def describe(self) -> str:
        return f"{self.name} ({self.style})"

    def table(self, materials, floor, clamped=False):
        self.check_materials(list(materials) + ([floor] if floor is not None else []))
        return ContactTable(list(materials), floor, clamped=clamped)

    def pack(self, materials, floor, mass_of_species: dict, *, damping=PER_PAIR, clamped=False):
        """params[S + 1, S + 1, P] for species of these materials (the floor last).

        ``mass_of_species``: {species: the one mass of its particles} for the species that
        have one; their pairs get m_eff and eta_n tabled (computed with the kernels' own
        operations, so identical to what a kernel computes per contact)."""
        self._check_damping(damping)
        t = self.table(materials, floor, clamped)
        s = t.kn.shape[0]
        p = np.zeros((s, s, self.n_params))
        p[..., KC.P_KN], p[..., KC.P_KT], p[..., KC.P_ZETA] = t.kn, t.kt, t.zeta
        p[..., KC.P_XT], p[..., KC.P_MU] = t.xt, t.mu
        f = t.floor_species
        self._mark(p)
        if damping == ONE_GAMMA_N:
            if len(mass_of_species) != s - 1 or 0 not in mass_of_species:
                raise ConfigError(
                    "damping", damping, "needs one mass per species (LAMMPS has one global gamma_n)"
                )
            m0 = mass_of_species[0] * mass_of_species[0] / (2 * mass_of_species[0])
            gamma_n = KC.damping_coefficient(t.zeta[0, 0], t.kn[0, 0], m0) / m0
        for a, ma in mass_of_species.items():
            for b, mb in mass_of_species.items():
                meff = ma * mb / (ma + mb)
                p[a, b, KC.P_MEFF] = meff
                p[a, b, KC.P_ETAN] = (
                    meff * gamma_n
                    if damping == ONE_GAMMA_N
                    else KC.damping_coefficient(t.zeta[a, b], t.kn[a, b], meff)
                )
            p[a, f, KC.P_MEFF] = ma
            p[a, f, KC.P_ETAN] = KC.damping_coefficient(t.zeta[a, f], t.kn[a, f], ma)
        return p

    def _check_damping(self, damping):
        """Refuse a damping the law's LAMMPS style has not (none here)."""

    def _mark(self, p):
        """Set the slots that tell the kernel which linear law (none here)."""

    def modes(self, label, p, inv_m_i, inv_m_j, r_i=None, r_j=None):
        """The normal and tangential oscillators of a contact with parameters
        ``p = params[a, b]`` (``integrators.contact_modes``)."""
        return contact_modes(
            label, p[KC.P_KN], p[KC.P_KT], p[KC.P_ZETA], p[KC.P_XT], inv_m_i, inv_m_j, p[KC.P_MU]
        )

    def linearised(self, p, delta, reff, meff):
        """(k_n, k_t, eta_n, eta_t) per contact, arrays: the law's stiffnesses and
        damping (constant here) for the linear stability analysis; ``p`` rows of params."""
        kn = p[:, KC.P_KN]
        eta = np.where(
            p[:, KC.P_MEFF] > 0, p[:, KC.P_ETAN], 2.0 * p[:, KC.P_ZETA] * np.sqrt(kn * meff)
        )
        return kn, p[:, KC.P_KT], eta, p[:, KC.P_XT] * eta

    def collision_time(self, p, meff, reff=None, speed_m_per_s=None):
        """Duration of an isolated contact, s."""
        return math.pi / (math.sqrt(p[KC.P_KN] / meff) * math.sqrt(1.0 - p[KC.P_ZETA] ** 2))

    def lammps_contact(self, sim):
        """(pair commands, the ``fix wall/gran granular`` model arguments) for ``sim``:
        ``gran/hooke/history`` with gamma_n = eta_n / m_eff of the grain pair (one set of
        coefficients, grains of one size) and the floor's ``hooke ... tangential
        linear_history`` (classic ``wall/gran hooke/history`` keeps no tangential history
        for a flat wall in the 22 Jul 2025 build)."""
        t = sim.table
        free = ~sim.driven_by_id
        m = float(sim.mass_kg[free].min())
        if not np.allclose(sim.mass_kg[free], m, rtol=1e-12):
            return self._lammps_granular(sim)
        kn, kt, zeta, xt, mu = (float(a[0, 0]) for a in t.arrays())
        mats = t.materials
        contact = (
            "stiffness_normal_N_per_m",
            "stiffness_tangential_N_per_m",
            "restitution",
            "friction",
            "tangential_damping_ratio",
        )
        for m_ in mats[1:]:
            for name in contact:
                if getattr(m_, name) != getattr(mats[0], name):
                    raise ValueError(
                        f"gran/hooke/history has one set of contact coefficients: "
                        f"{name} = {getattr(m_, name)} differs from the grains' "
                        f"{getattr(mats[0], name)}"
                    )
        if sim.driven_by_id.any() and sim.damping != ONE_GAMMA_N:
            raise ValueError("with a driven body, build the Simulation with damping='lammps_gran'")
        meff = 0.5 * m
        gamma_n = 2 * zeta * math.sqrt(kn / meff)
        f = t.floor_species
        kn_w, kt_w, zeta_w, xt_w, mu_w = (float(a[0, f]) for a in t.arrays())
        gamma_w = 2 * zeta_w * math.sqrt(kn_w / m)
        lim = " limit_damping" if sim.no_attraction else ""
        pair = [
            f"pair_style gran/hooke/history {kn!r} {kt!r} {gamma_n!r} {xt * gamma_n!r} "
            f"{mu!r} 1{lim}",
            "pair_coeff * *",
        ]
        wall = (
            f"hooke {kn_w!r} {gamma_w!r} damping mass_velocity tangential linear_history "
            f"{kt_w!r} {xt_w!r} {mu_w!r}{lim}"
        )
        return pair, wall

    def _lammps_granular(self, sim):
        """Grains of unequal sizes (:class:`LinearHistoryPairGranular`): ``pair_style
        granular`` with a ``pair_coeff`` per type pair, ``hooke k_n e damping
        coeff_restitution tangential linear_history k_t x_t mu`` (LAMMPS then
        computes eta_n = 2 zeta sqrt(k_n m_eff) per particle pair, as the per-pair damping
        does, with zeta from the e given: the pair's own zeta written as the restitution of
        the unclamped law, ``materials.restitution_of_damping``), and the floor's ``hooke
        ... damping coeff_restitution``.  Its conventions differ from gran/hooke/history's
        (see the class): the Simulation must have ``style="pair_granular"``.  (This
        build's ``linear_history_classic``, meant to be gran/hooke/history's tangential
        law within pair granular, does not give gran/hooke/history's forces: a sticking
        oblique contact spins 23 % faster; measured, so not used.)"""
        if self.style != PAIR_GRANULAR:
            raise ValueError(
                "grains of unequal sizes map to LAMMPS pair granular, whose "
                "linear law has other conventions than gran/hooke/history: "
                "build the Simulation with "
                "LinearHistory(style='pair_granular') "
                '([grains] linear_history_style = "pair_granular")'
            )
        if sim.damping != PER_PAIR:
            raise ValueError(
                "pair granular's damping is per particle pair: build the "
                "Simulation with damping='per_pair'"
            )
        if np.any(sim.species_by_id[~sim.driven_by_id] != 0):
            raise ValueError("the floor of the LAMMPS deck is written for species 0's grains")
        lim = " limit_damping" if sim.no_attraction else ""
        n = len(sim.materials)
        p = sim.params

        def args(a, b):
            kn, kt, xt, mu = (float(p[a, b, k]) for k in (KC.P_KN, KC.P_KT, KC.P_XT, KC.P_MU))
            e = restitution_of_damping(float(p[a, b, KC.P_ZETA]))
            return (
                f"hooke {kn!r} {e!r} damping coeff_restitution tangential "
                f"linear_history {kt!r} {xt!r} {mu!r}{lim}"
            )

        pair = ["pair_style granular"]
        pair += [f"pair_coeff {a + 1} {b + 1} " + args(a, b) for a in range(n) for b in range(a, n)]
        return pair, args(0, n)


class LinearHistoryPairGranular(LinearHistory):
    """The linear law written as LAMMPS ``pair granular hooke ... damping
    coeff_restitution tangential linear_history`` (``[grains] linear_history_style =
    "pair_granular"``; ``LinearHistory(style="pair_granular")``), the LAMMPS mapping of
    grains of unequal sizes: the tangential force acts at the middle of the overlap
    (r - delta/2; the floor's at r, as LAMMPS walls), and the history is projected and
    rescaled to its length, then advanced.  Evaluated by the Hertz-Mindlin kernel
    (``kernels.hertz_mindlin``) with ``P_NORMAL`` = 1: k_n, k_t and zeta in the slots
    ``P_E``, ``P_G``, ``P_DAMP`` (the linear model's own); damped per particle pair."""

    style = PAIR_GRANULAR
    kernel_id = KC.HERTZ_MINDLIN
    n_params = KH.HERTZ_MINDLIN_PARAMS
    lammps_damping = PER_PAIR  # pair granular damps per particle pair

    def __init__(self, style: str = PAIR_GRANULAR):
        if style != PAIR_GRANULAR:
            raise ConfigError("style", style, f"must be {PAIR_GRANULAR!r} (or use LinearHistory)")

    def _check_damping(self, damping):
        if damping == ONE_GAMMA_N:
            raise ConfigError(
                "damping",
                damping,
                "LinearHistory(style='pair_granular') "
                "damps per particle pair (LAMMPS pair granular); use 'per_pair'",
            )

    def _mark(self, p):
        p[..., KH.P_NORMAL] = 1.0  # the same k_n, k_t, zeta slots (P_E, P_G, P_DAMP)

    def lammps_contact(self, sim):
        """(pair commands, the ``fix wall/gran granular`` model arguments): ``pair_style
        granular`` whatever the sizes (``_lammps_granular``)."""
        return self._lammps_granular(sim)


def restitution_of_damping(zeta: float) -> float:
    """The restitution e of the unclamped linear spring-dashpot of damping ratio zeta,
    exp(-pi zeta / sqrt(1 - zeta^2)): the inverse of zeta = -ln e / sqrt(pi^2 + ln^2 e),
    the damping LAMMPS ``coeff_restitution`` derives from e for ``hooke``."""
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))
