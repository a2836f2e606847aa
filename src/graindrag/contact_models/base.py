"""What a contact model provides (:class:`ContactModel`), and what every model shares
(:class:`ContactModelBase`).

The rest of graindrag asks the model object, never its name: how its parameters pack
(``pack``), the oscillator modes of a contact for the time-step check (``modes``, and
``time_step_report``, the one place the check is assembled), its own checks of the time
step (``check_time_scales``), the damping of the LAMMPS deck it maps to
(``lammps_damping``), its line in a report (``describe``), and the scenario fields it
owns (``scenario_fields``: its ``[grains.contact]`` table, and the flat ``[grains]``
fields each key is stored as).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from graindrag.errors import ConfigError

# the two ways the normal dashpot may be set (``Simulation(damping=...)``)
PER_PAIR = "per_pair"  # eta_n = 2 zeta sqrt(k_n m_eff) for every particle pair
ONE_GAMMA_N = "lammps_gran"  # LAMMPS gran/*'s one global gamma_n, eta_n = m_eff gamma_n


@runtime_checkable
class ContactModel(Protocol):
    """The interface of a contact model: what the Simulation, the engines, the scenario,
    the stability analysis and the LAMMPS backend use."""

    name: str  # the scenario's ``grains.contact_model``
    kernel_id: int  # the law the kernels apply (kernels.contact)
    n_params: int  # floats per pair of species in ``params``
    history_width: int  # floats of tangential history per contact
    required: tuple[str, ...]  # the Material fields the model reads
    lammps_damping: str  # the Simulation damping its LAMMPS deck implies

    def check_materials(self, materials) -> None: ...

    def pack(
        self,
        materials,
        floor,
        mass_of_species: dict,
        *,
        damping: str = PER_PAIR,
        clamped: bool = False,
    ) -> np.ndarray: ...

    def table(self, materials, floor, clamped: bool = False): ...

    def modes(self, label, p, inv_m_i, inv_m_j, r_i=None, r_j=None) -> list: ...

    def check_time_scales(self, materials, radius_m: float, dt_s: float) -> None: ...

    def time_step_report(
        self,
        dt_s,
        integrator,
        params,
        pairs,
        *,
        field="dt_s",
        materials=None,
        smallest_radius_m=None,
    ) -> dict: ...

    def linearised(self, p, delta, reff, meff): ...

    def tangential_overlap_coupling(self, p, delta, reff, xi, normal): ...

    def collision_time(self, p, meff, reff=None, speed_m_per_s=None) -> float: ...

    def lammps_contact(self, sim) -> tuple[list, str]: ...

    def describe(self) -> str: ...

    def scenario_options(self) -> dict: ...


class ContactModelBase(ABC):
    """``name`` and ``required`` (the Material fields the model reads) are set by each
    model; ``check_materials`` refuses a material without one, naming the field.

    A model declares its scenario fields in ``scenario_fields``: {the key of its
    ``[grains.contact]`` table: the flat ``[grains]`` field that stores it} (the stored
    form, from which digests are computed), and ``from_options`` builds it from them."""

    name: ClassVar[str] = ""
    kernel_id: int
    n_params: int
    required: ClassVar[tuple[str, ...]] = ()
    # floats of tangential history per contact the law keeps (the engines' history
    # arrays have this many columns; ``kernels.contact.make_contact_law``)
    history_width: int = 3
    # the damping of the LAMMPS deck the model maps to (``lammps_backend``): per pair
    # unless the law is gran/hooke/history's, with its one global gamma_n
    lammps_damping: ClassVar[str] = PER_PAIR
    # {key of [grains.contact]: flat [grains] field}; and the flat fields' defaults
    scenario_fields: ClassVar[dict[str, str]] = {}
    scenario_defaults: ClassVar[dict[str, object]] = {}

    # ------------------------------------------------------------ scenario
    @classmethod
    def from_options(cls, options: dict, impact_speed_m_per_s: float = 1.0):
        """The model of these ``[grains.contact]`` options (keys of ``scenario_fields``);
        a model whose stiffness grows with the overlap takes its time-step modes at
        ``impact_speed_m_per_s``."""
        return cls(**options)

    def scenario_options(self) -> dict:
        """This model's ``[grains.contact]`` options (keys of ``scenario_fields``)."""
        return {}

    def describe(self) -> str:
        """The model and its options, for a report line."""
        opts = self.scenario_options()
        return self.name + (
            " (" + ", ".join(f"{k} {v}" for k, v in opts.items()) + ")" if opts else ""
        )

    # ------------------------------------------------------------ materials
    def check_materials(self, materials):
        for k, m in enumerate(materials):
            for name in self.required:
                if getattr(m, name) is None:
                    raise ConfigError(
                        name, None, f"material {k} needs it for the {self.name} contact model"
                    )

    @abstractmethod
    def pack(
        self, materials, floor, mass_of_species: dict, *, damping=PER_PAIR, clamped=False
    ) -> np.ndarray:
        """params[S + 1, S + 1, n_params] for species of these materials (the floor
        last); ``mass_of_species``: {species: the one mass of its particles}."""

    def table(self, materials, floor, clamped=False):
        """The per-pair table the LAMMPS ``gran/*`` decks are written from
        (``materials.ContactTable``), or None for a model that has none (this default)."""
        return None

    # ------------------------------------------------------------ time step
    @abstractmethod
    def modes(self, label, p, inv_m_i, inv_m_j, r_i=None, r_j=None) -> list:
        """The oscillators of a contact with parameters ``p = params[a, b]`` between
        bodies of inverse masses ``inv_m_i``, ``inv_m_j`` (0: a wall or a driven body)
        and radii ``r_i``, ``r_j`` (None: a wall): (label, stiffness, zeta, mass,
        spring) each (``integrators.check_time_step``)."""

    def check_time_scales(self, materials, radius_m: float, dt_s: float) -> None:
        """The model's own checks of the time step beyond its pair modes, for grains of
        these materials whose smallest radius is ``radius_m`` (warnings); none here."""
        return None

    def time_step_report(
        self,
        dt_s: float,
        integrator: str,
        params,
        pairs,
        *,
        field: str = "dt_s",
        materials=None,
        smallest_radius_m: float | None = None,
    ) -> dict:
        """The time-step check, for the Scenario and the Simulation alike: the modes of
        every pair in ``pairs``, (label, a, b, inv_m_a, inv_m_b, r_a, r_b) with
        ``params[a, b]`` its parameters, checked against ``integrator``'s stability
        limits at ``dt_s`` (a ConfigError naming ``field`` beyond one); with
        ``materials``, the model's own checks (``check_time_scales``) first.  Returns
        the report of ``integrators.check_time_step``."""
        from graindrag.integrators import check_time_step

        kinds = []
        for label, a, b, inv_a, inv_b, r_a, r_b in pairs:
            kinds += self.modes(label, params[a, b], inv_a, inv_b, r_a, r_b)
        if materials:
            self.check_time_scales(materials, smallest_radius_m, dt_s)
        # its warning points where the Simulation or the Scenario was made, as before
        return check_time_step(dt_s, integrator, kinds, field=field, stacklevel=5)

    # ------------------------------------------------------------ analysis
    @abstractmethod
    def linearised(self, p, delta, reff, meff):
        """(k_n, k_t, eta_n, eta_t) per contact, arrays, for the stability analysis."""

    @abstractmethod
    def collision_time(self, p, meff, reff=None, speed_m_per_s=None) -> float:
        """Duration of an isolated contact, s."""

    def tangential_overlap_coupling(self, p, delta, reff, xi, normal):
        """(kc, tdir) per contact for the stability analysis: how the tangential force
        changes with the overlap at the stored spring ``xi`` (rows, m), a separation d_n
        changing the force on i by kc d_n tdir (N/m, unit vectors in the tangent plane of
        ``normal``).  None for a model whose tangential stiffness does not depend on the
        overlap (this default)."""
        return np.zeros(np.shape(delta)), np.zeros((np.shape(delta)[0], 3))

    # ------------------------------------------------------------ LAMMPS
    @abstractmethod
    def lammps_contact(self, sim) -> tuple[list, str]:
        """(pair commands, the ``fix wall/gran granular`` model arguments) for ``sim``."""
