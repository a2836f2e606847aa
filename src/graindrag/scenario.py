"""Scenarios: everything a drag experiment needs, validated before any computation.

A scenario is a frozen pydantic model read from (and written to) TOML. SI units,
with the unit in every dimensional name. Unknown keys, non-positive physical
values, an intruder that does not fit under the free surface, a domain narrower
than 5 intruder diameters and a time step beyond the integrator's stability limit
for a contact pair (the bed's collective modes are checked on the poured bed) are
each refused with one error naming the field and the value.

Presets (``preset(name)``):

* ``thesis``: Tables 3-1 to 3-3 at full scale: 160 x 65 d_p footprint, 40 d_p bed,
  ~480,000 grains of 1.2 mm, intruder of 5 d_p, dt = 1e-5 s.
* ``small``: the same physics in a 48 x 26 x 24 d_p bed (~34,000 grains), still more
  than 5 intruder diameters wide.
* ``tiny``: a 26 x 26 x 10 d_p bed (~7,000 grains), for tests and the demo.

Integrator: all presets use velocity Verlet at dt = 1e-5 s. The thesis used
Adams-Bashforth 4 at dt = 1e-5 s. One pair of its grains is stable there: as coded,
the tangential mode has omega dt = 0.465, inside AB4's 0.581, and the normal mode
0.266, inside 0.405. A packed bed is not: its fastest mode, grains co-rotating on
their tangential springs (omega ~ 8.6e4 rad/s, ~3.2 x the pair's normal frequency),
has omega dt = 0.86 against AB4's limit 0.46, and a poured bed does not stay at rest
(bench/stability-bed.md). Verlet's limit for that mode is 1.63.
``numerics.integrator = "ab4"`` needs dt <= ~4.8e-6 s. The pair modes are checked
here; every bed is checked after pouring and when an experiment starts
(``graindrag.stability.check_bed``).

Friction: all presets use 0.2, the value of the thesis's Tables 3-2 and 3-3 (its
text says 0.1; set ``grains.friction = 0.1`` for that).

Insertion: ``intruder.insertion = "grow"`` by default (the intruder grows in place
from 0.3 of its radius while the grains relax); the thesis deleted the grains it
overlaps (``"delete"``), which leaves a void that the drag of a run from rest takes
about one intruder diameter of travel to fill (docs/studies/insertion-standard).
"""

from __future__ import annotations

import contextvars
import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from graindrag import __version__, kernels
from graindrag import contact_models as CM
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import NO_VALUE, ConfigError, ScenarioError
from graindrag.floor import FloorVibration
from graindrag.gas import GasFlow
from graindrag.materials import Material
from graindrag.sleep import SleepThresholds
from graindrag.state import minimum_image

RANDOM_PACKING = 0.6  # packing fraction assumed when sizing the pour


# how deep in (nested) validation we are: only the outermost turns pydantic's error
# into a ScenarioError (nested sections' errors reach it with their full location)
_depth = contextvars.ContextVar("graindrag_validation_depth", default=0)


def _validated(cls, validate):
    token = _depth.set(_depth.get() + 1)
    try:
        return validate()
    except ValidationError as exc:
        if _depth.get() > 1 or isinstance(exc, ScenarioError):
            raise
        raise ScenarioError.from_validation_error(exc, cls, cls._section) from None
    finally:
        _depth.reset(token)


class _Frozen(BaseModel):
    """A section of a scenario; bad values raise :class:`ScenarioError` (one line each:
    ``section.field: what is wrong (got VALUE)``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    _section: ClassVar[str] = ""  # where its fields sit in a scenario (for messages)

    def __init__(self, /, **data):
        _validated(type(self), lambda: super(_Frozen, self).__init__(**data))

    @classmethod
    def model_validate(cls, obj, **kwargs):
        return _validated(cls, lambda: super(_Frozen, cls).model_validate(obj, **kwargs))

    @classmethod
    def model_validate_json(cls, json_data, **kwargs):
        return _validated(cls, lambda: super(_Frozen, cls).model_validate_json(json_data, **kwargs))

    @classmethod
    def model_validate_strings(cls, obj, **kwargs):
        return _validated(cls, lambda: super(_Frozen, cls).model_validate_strings(obj, **kwargs))


class MaterialSpec(_Frozen):
    density_kg_per_m3: float = Field(2500.0, gt=0, allow_inf_nan=False)
    stiffness_normal_N_per_m: float = Field(800.0, gt=0, allow_inf_nan=False)
    stiffness_tangential_N_per_m: float = Field(700.0, gt=0, allow_inf_nan=False)
    restitution: float = Field(0.7, gt=0, le=1)
    friction: float = Field(0.2, ge=0, allow_inf_nan=False)
    tangential_damping_ratio: float = Field(0.5, ge=0, allow_inf_nan=False)
    youngs_modulus_Pa: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="grains.contact_model = "
        "'hertz_mindlin' reads this and poisson_ratio (the stiffnesses are then unused)",
    )
    poisson_ratio: float | None = Field(None, gt=-1, lt=0.5, allow_inf_nan=False)

    def material(self) -> Material:
        return Material(**self.model_dump(include=set(Material.model_fields)))


class GrainSpec(MaterialSpec):
    _section: ClassVar[str] = "grains"
    diameter_m: float = Field(1.2e-3, gt=0, allow_inf_nan=False)
    contact_model: Literal[CM.MODEL_NAMES] = Field(
        CM.DEFAULT_MODEL,
        description="the law of every contact (grains, intruder, floor; "
        "graindrag.contact_models): linear_history, the thesis's spring-dashpot (reads the "
        "stiffnesses), or hertz_mindlin, Hertz-Mindlin with history as LAMMPS pair granular "
        "(reads youngs_modulus_Pa and poisson_ratio of the grains and of the intruder; the "
        "floor is of the grains' material)",
    )
    hertz_damping: Literal[CM.HertzMindlin.SCENARIO_DAMPINGS] = Field(
        CM.OPTION_FIELDS["hertz_damping"][1],
        description="hertz_mindlin's normal damping: coeff_restitution "
        "rebounds with the restitution at every speed (LAMMPS damping coeff_restitution); "
        "tsuji is Tsuji's polynomial with its sqrt(2) (the particle mass, 2 m_eff), "
        "rebounding at e within 2e-4 (LAMMPS damping tsuji since PR #5113, July 2026); "
        "tsuji_lammps_2025 is the polynomial without it, as LAMMPS damping tsuji before "
        "that (the 22 Jul 2025 release): it rebounds faster (0.778 for 0.7), kept for "
        "side-by-side runs with those versions",
    )
    hertz_tangential: Literal[CM.HertzMindlin.TANGENTIALS] = Field(
        CM.OPTION_FIELDS["hertz_tangential"][1],
        description="hertz_mindlin's tangential history, LAMMPS's four Mindlin "
        "kinds: mindlin stores the displacement (the force follows k_t a both ways), "
        "mindlin/force the spring force (each increment at the stiffness of its moment), "
        "mindlin_rescale and mindlin_rescale/force either, scaled by a / a_old when the "
        "contact unloads (a 4th history float; the CUDA engine's double precision only)",
    )

    linear_history_style: Literal[CM.LinearHistory.STYLES] = Field(
        CM.OPTION_FIELDS["linear_history_style"][1],
        description="linear_history's conventions: gran_hooke_history "
        "(thesis Eqns 3.1-3.5, LAMMPS pair gran/hooke/history: the tangential force at the "
        "radius, the history advanced then projected) or pair_granular (LAMMPS pair "
        "granular hooke ... tangential linear_history: at the middle of the overlap, the "
        "history projected and rescaled then advanced; contact_models."
        "LinearHistoryPairGranular), which the LAMMPS backend needs for grains of unequal "
        "sizes",
    )

    size_distribution: Literal["mono", "uniform", "lognormal"] = Field(
        "mono",
        description="grain diameters: mono (all diameter_m), uniform in "
        "[diameter_min_m, diameter_max_m], or lognormal with median diameter_m and "
        "diameter_log_sigma (the standard deviation of ln d) truncated to those bounds; "
        "drawn from bed.seed, poured and cached as a mono bed is",
    )
    diameter_min_m: float | None = Field(None, gt=0, allow_inf_nan=False)
    diameter_max_m: float | None = Field(None, gt=0, allow_inf_nan=False)
    diameter_log_sigma: float | None = Field(None, gt=0, le=1, allow_inf_nan=False)

    @model_validator(mode="after")
    def _sizes(self):
        if self.size_distribution == "mono":
            for name in ("diameter_min_m", "diameter_max_m", "diameter_log_sigma"):
                if getattr(self, name) is not None:
                    raise ConfigError(
                        f"grains.{name}",
                        getattr(self, name),
                        "only with size_distribution 'uniform' or 'lognormal'",
                    )
            return self
        lo, hi = self.diameter_min_m, self.diameter_max_m
        for name, v in (("diameter_min_m", lo), ("diameter_max_m", hi)):
            if v is None:
                raise ConfigError(
                    f"grains.{name}",
                    None,
                    f"needed by size_distribution {self.size_distribution!r}",
                )
        if not lo <= self.diameter_m <= hi or lo == hi:
            raise ConfigError(
                "grains.diameter_m",
                self.diameter_m,
                f"must lie in [diameter_min_m, diameter_max_m] = [{lo:g}, {hi:g}] with min < max",
            )
        if hi > 2 * lo:
            raise ConfigError(
                "grains.diameter_max_m",
                hi,
                "more than twice diameter_min_m: "
                "the engine bins grains up to twice the smallest radius in "
                "its cells (larger ones are treated as intruders)",
            )
        if (self.size_distribution == "lognormal") != (self.diameter_log_sigma is not None):
            raise ConfigError(
                "grains.diameter_log_sigma",
                self.diameter_log_sigma,
                "needed by (and only by) size_distribution 'lognormal'",
            )
        return self

    def diameters(self, n: int, rng) -> np.ndarray:
        """n diameters of the distribution, m (all diameter_m when mono)."""
        if self.size_distribution == "mono":
            return np.full(n, self.diameter_m)
        lo, hi = self.diameter_min_m, self.diameter_max_m
        if self.size_distribution == "uniform":
            return rng.uniform(lo, hi, n)
        out = np.empty(0)
        while out.size < n:  # truncation by rejection
            d = self.diameter_m * np.exp(rng.normal(0.0, self.diameter_log_sigma, 2 * n + 16))
            out = np.concatenate([out, d[(d >= lo) & (d <= hi)]])
        return out[:n]

    @property
    def largest_diameter_m(self) -> float:
        return self.diameter_m if self.size_distribution == "mono" else self.diameter_max_m

    @property
    def smallest_diameter_m(self) -> float:
        return self.diameter_m if self.size_distribution == "mono" else self.diameter_min_m

    def mean_cube_m3(self) -> float:
        """<d^3> of the distribution, m^3 (uniform: exact; lognormal: 2e5 draws of a fixed
        seed)."""
        if self.size_distribution == "mono":
            return self.diameter_m**3
        if self.size_distribution == "uniform":
            lo, hi = self.diameter_min_m, self.diameter_max_m
            return (hi**4 - lo**4) / (4 * (hi - lo))
        return float(np.mean(self.diameters(200_000, np.random.default_rng(12345)) ** 3))

    @model_validator(mode="before")
    @classmethod
    def _contact_section(cls, data):
        """A ``[grains.contact]`` table becomes the flat fields it is stored as."""
        return CM.contact_section(data)

    @model_validator(mode="after")
    def _contact_fields(self):
        CM.check_options(self.contact_model, self._contact_options())
        return self

    def _contact_options(self) -> dict:
        return {f: getattr(self, f) for f in CM.OPTION_FIELDS}

    def contact(self, impact_speed_m_per_s: float = 1.0):
        """The contact model object (``graindrag.contact_models``); Hertz-Mindlin's time
        step is checked at this impact speed (``Scenario.impact_speed_m_per_s``)."""
        return CM.model_of(self.contact_model, self._contact_options(), impact_speed_m_per_s)


GrainSpec.__doc__ = (
    "The contact model's options may also be written as a table `[grains.contact]`, "
    "`model` (for `contact_model`) and the model's own keys, each stored as the "
    "`[grains]` field in brackets (a scenario's digest uses those; `to_toml` writes the "
    "table): " + CM.section_doc() + "."
)


class IntruderSpec(MaterialSpec):
    _section: ClassVar[str] = "intruder"
    diameter_m: float = Field(6.0e-3, gt=0, allow_inf_nan=False)
    depth_m: float = Field(
        12e-3,
        gt=0,
        allow_inf_nan=False,
        description="depth of the intruder's centre below the free surface",
    )
    insertion: Literal["delete", "grow", "pour_around"] = Field(
        "grow",
        description="how the intruder gets into the bed (default 'grow': the least "
        "artefact of the three in the insertion study, docs/studies/answer-standard): "
        "'delete' the grains it "
        "overlaps in the settled bed; 'grow' it in place from grow_from_fraction of its "
        "radius over grow_time_s while the grains relax (nothing deleted but the grains "
        "inside the starting radius); 'pour_around': pour the bed with the intruder held "
        "at bed.height_m - depth_m (the bed is then the intruder's own; the depth actually "
        "reached is reported)",
    )
    grow_time_s: float = Field(0.05, gt=0, allow_inf_nan=False)
    grow_from_fraction: float = Field(0.3, gt=0, lt=1)


class BedSpec(_Frozen):
    _section: ClassVar[str] = "bed"
    length_x_m: float = Field(gt=0, allow_inf_nan=False)
    length_z_m: float = Field(gt=0, allow_inf_nan=False)
    height_m: float = Field(gt=0, allow_inf_nan=False, description="settled bed height aimed at")
    seed: int = 0
    lattice_spacing_factor: float = Field(1.1, ge=1.0, le=3.0)
    initial_speed_m_per_s: float = Field(0.05, ge=0, allow_inf_nan=False)
    settle_kinetic_fraction: float = Field(
        1e-6, gt=0, description="settled when kinetic energy per grain < this x m_p g d_p"
    )
    settle_speed_m_per_s: float = Field(1e-3, gt=0, description="... and every grain slower")
    max_settle_time_s: float = Field(2.0, gt=0)
    pour_material: MaterialSpec | None = Field(
        None,
        description="material the bed is poured with (None: the grains' own); the "
        "grains then take their own material and resettle with the intruder held",
    )
    pour_dt_s: float | None = Field(
        None, gt=0, allow_inf_nan=False, description="time step of the pour (None: numerics.dt_s)"
    )
    import_file: str | None = Field(
        None,
        description="a settled bed made elsewhere, used instead of a pour: a LAMMPS "
        "data file (.data) or text dump (.dump) of the grains (type 1), in this box",
    )
    keep_contact_history: bool = Field(
        True,
        description="experiments start from the bed's tangential springs as it "
        "settled (false: zeroed springs, as a LAMMPS data file gives the LAMMPS backend; "
        "for side-by-side runs); not part of the bed's digest",
    )


# the motions the intruder's own dynamics decide (released after the settle)
FREE_KINDS = ("free", "force", "spring")
DEFAULT_MAX_TIME_S = 1.0  # free and force runs: the longest, unless max_time_s says
DEFAULT_REST_SPEED_M_PER_S = 1e-3
DEFAULT_REST_TIME_S = 5e-3
# each kind-specific field of the free kinds, and the kinds that take it
AXES = ("x", "y", "z")
FREE_FIELDS = {
    "drop_height_m": ("free",),
    "hold_rotation": FREE_KINDS,
    "held_axes": FREE_KINDS,
    "applied_force_N": ("force",),
    "intruder_gravity": ("force", "spring"),
    "spring_stiffness_N_per_m": ("spring",),
    "puller_velocity_m_per_s": ("spring",),
    "max_time_s": FREE_KINDS,
    "stop_at_rest": ("free", "force"),
    "rest_speed_m_per_s": ("free", "force"),
    "rest_time_s": ("free", "force"),
}


class MotionSpec(_Frozen):
    """How the intruder is driven once immersed and settled.

    Prescribed: ``steady``: constant velocity along x; ``accelerating``: v = v_i + a t
    along x (the thesis's Eqn 3.6 writes a t^2, a typo); ``vertical``: constant
    velocity downwards from its immersed position; ``table``: piecewise-linear v(t)
    along x.

    Decided by the intruder's dynamics (released after the settle, then integrated like
    a grain: its own mass from ``intruder.density_kg_per_m3``, its translation and
    rotation, gravity on it): ``free``: it starts resting on the free surface (as
    ``vertical``) and is released at the speed of a drop from ``drop_height_m``,
    sqrt(2 g h) downwards (an impact; 0: released at rest, sinking); ``force``: held
    at ``intruder.depth_m`` (as ``steady``), then pushed by the constant
    ``applied_force_N``, gravity optional (``intruder_gravity``); ``spring``: held at
    depth, then pulled by a linear spring (zero rest length, ``spring_stiffness_N_per_m``)
    from its centre to a point starting there and moving at ``puller_velocity_m_per_s``.
    A free or force run ends when the intruder has come to rest (slower than
    ``rest_speed_m_per_s`` for ``rest_time_s``), has travelled ``travel_m`` along the
    motion, or at ``max_time_s``; a spring run when the puller has travelled
    ``travel_m`` (or at ``max_time_s``).
    """

    _section: ClassVar[str] = "motion"

    kind: Literal["steady", "accelerating", "vertical", "table", "free", "force", "spring"] = Field(
        "steady",
        description="prescribed: 'steady', 'accelerating', 'vertical', "
        "'table'; decided by the intruder's dynamics (released after the settle, "
        "integrated like a grain with its own density and gravity on it): 'free' "
        "(an impact from drop_height_m onto the free surface, or sinking from it), "
        "'force' (a constant applied_force_N at intruder.depth_m), 'spring' "
        "(pulled at depth through a spring of spring_stiffness_N_per_m by a point "
        "moving at puller_velocity_m_per_s)",
    )
    drop_height_m: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description="free: the height h of the drop "
        "(from rest to the intruder's bottom at the free surface): it starts resting on "
        "the surface at v = sqrt(2 g h) downwards, no steps spent falling (default 0: "
        "released at rest)",
    )
    hold_rotation: bool | None = Field(
        None,
        description="free, force, spring: hold the intruder's rotation (its spin "
        "stays 0; translation only); default false",
    )
    held_axes: tuple[str, ...] | None = Field(
        None,
        description="free, force, spring: the axes ('x', 'y', 'z') along which the "
        "intruder's translation is held, as a rod holds a pulled sphere at its depth "
        "(LAMMPS fix setforce 0 on those components): those components of its force are "
        "set to 0 after all the others, so those of its velocity stay 0 (as at the "
        "release) and those of its position fixed; what the hold supplies is recorded "
        "as hold_force_N. Not along the motion's direction; default none",
    )
    applied_force_N: tuple[float, float, float] | None = Field(
        None,
        description="force (needed): the constant force on the intruder (x along "
        "the bed's length, y up, z across), N; the motion's direction is along it",
    )
    intruder_gravity: bool | None = Field(
        None,
        description="force, spring: gravity on the intruder (default true; false: "
        "its weight is cancelled, as if neutrally buoyant); a free intruder always falls",
    )
    spring_stiffness_N_per_m: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="spring (needed): the spring's "
        "stiffness k, N/m; the spring force is k (p - x), p the puller, x the centre",
    )
    puller_velocity_m_per_s: float | tuple[float, float, float] | None = Field(
        None,
        description="spring (needed): the puller's constant velocity: a speed "
        "along +x, or a vector (m/s); the puller starts at the intruder's centre",
    )
    max_time_s: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="free, force, spring: the longest "
        f"the motion runs (default {DEFAULT_MAX_TIME_S:g} s for free and force; a spring "
        "run lasts the puller's travel_m)",
    )
    stop_at_rest: bool | None = Field(
        None,
        description="free, force: end the run once the intruder has come to rest "
        "(default true; false: it runs max_time_s or travel_m, as the LAMMPS deck does)",
    )
    rest_speed_m_per_s: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="free, force: at rest below this "
        f"speed (default {DEFAULT_REST_SPEED_M_PER_S:g} m/s); the stopping time is when "
        "it falls below it for good",
    )
    rest_time_s: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="free, force: at rest once slower "
        f"than rest_speed_m_per_s this long, in samples (default {DEFAULT_REST_TIME_S:g} s)",
    )
    velocity_m_per_s: float = Field(0.1, ge=0, allow_inf_nan=False)
    initial_velocity_m_per_s: float = Field(0.0, ge=0, allow_inf_nan=False)
    acceleration_m_per_s2: float = Field(
        0.0,
        allow_inf_nan=False,
        description=(
            "accelerating: dv/dt after the lead-in (negative: decelerating, which needs "
            "final_velocity_m_per_s)"
        ),
    )
    final_velocity_m_per_s: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description=(
            "accelerating: the speed at which the acceleration stops (the intruder goes on at "
            "it); None: accelerate to the end of travel_m"
        ),
    )
    times_s: tuple[float, ...] = ()
    velocities_m_per_s: tuple[float, ...] = ()
    lead_in_m: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description=(
            "accelerating only: distance first travelled at initial_velocity_m_per_s, so that the "
            "acceleration starts from an established steady drag (part of travel_m)"
        ),
    )
    travel_m: float = Field(
        6e-3,
        gt=0,
        allow_inf_nan=False,
        description="distance to travel "
        "(free and force: the most the intruder travels along the "
        "motion before the run ends; spring: the puller's travel)",
    )
    settle_time_s: float = Field(
        0.02,
        ge=0,
        description="resettling with the intruder held "
        "(the least; it goes on until settle_speed_fraction is met)",
    )
    settle_speed_fraction: float = Field(
        0.1,
        ge=0,
        allow_inf_nan=False,
        description="settled for this run: every grain slower "
        "than this fraction of the intruder's starting speed (and bed.settle_kinetic_fraction),"
        " checked every 1000 steps after settle_time_s; 0: settle_time_s only",
    )
    settle_reference_speed_m_per_s: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="the speed settle_speed_fraction is a "
        "fraction of; 0: the intruder's starting speed.  Set, it opts in to the immersion "
        "cache: runs that differ only in their motion and share it settle to one state, "
        "which the experiment settles once and caches",
    )
    max_settle_time_s: float = Field(2.0, gt=0, description="no settled state by then: error")
    steady_error_fraction: float | None = Field(
        None,
        gt=0,
        lt=1,
        description="steady only: stop once the batch-means standard error "
        "of the steady F* (after the MSER-5 start) is below this fraction of it; travel_m "
        "is then the most it travels",
    )
    min_travel_m: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description=("with steady_error_fraction: travel at least this far"),
    )

    @field_validator("held_axes")
    @classmethod
    def _no_axes_held(cls, v):
        return v or None  # none held: as if not given (the scenario's digest unchanged)

    @model_validator(mode="after")
    def _table(self):
        self._free_fields()
        if self.kind == "table":
            if len(self.times_s) < 2 or len(self.times_s) != len(self.velocities_m_per_s):
                raise ConfigError(
                    "motion.times_s",
                    list(self.times_s),
                    "a table needs >= 2 times and as many velocities_m_per_s",
                )
            if any(b <= a for a, b in zip(self.times_s, self.times_s[1:])):
                raise ConfigError("motion.times_s", list(self.times_s), "must increase")
        if self.kind in ("steady", "vertical") and self.velocity_m_per_s <= 0:
            raise ConfigError(
                "motion.velocity_m_per_s",
                self.velocity_m_per_s,
                f"must be > 0 for {self.kind} motion",
            )
        a, vi, vf = (
            self.acceleration_m_per_s2,
            self.initial_velocity_m_per_s,
            self.final_velocity_m_per_s,
        )
        if self.kind == "accelerating" and a <= 0 and vi <= 0:
            raise ConfigError(
                "motion.acceleration_m_per_s2",
                a,
                "with initial_velocity_m_per_s = 0 the intruder would never move",
            )
        if self.kind == "accelerating" and a < 0 and vf is None:
            raise ConfigError(
                "motion.acceleration_m_per_s2",
                a,
                "decelerating needs final_velocity_m_per_s (the intruder would turn back)",
            )
        if vf is not None:
            if self.kind != "accelerating":
                raise ConfigError(
                    "motion.final_velocity_m_per_s", vf, "only for accelerating motion"
                )
            if a == 0 or (vf - vi) * a <= 0:
                raise ConfigError(
                    "motion.final_velocity_m_per_s",
                    vf,
                    f"not reached from initial_velocity_m_per_s = {vi} at acceleration {a}",
                )
        if self.steady_error_fraction is not None and self.kind != "steady":
            raise ConfigError(
                "motion.steady_error_fraction", self.steady_error_fraction, "only for steady motion"
            )
        if self.min_travel_m > self.travel_m:
            raise ConfigError(
                "motion.min_travel_m", self.min_travel_m, f"more than travel_m = {self.travel_m}"
            )
        if self.lead_in_m > 0:
            if self.kind != "accelerating":
                raise ConfigError(
                    "motion.lead_in_m", self.lead_in_m, "only for accelerating motion"
                )
            if self.initial_velocity_m_per_s <= 0:
                raise ConfigError(
                    "motion.lead_in_m", self.lead_in_m, "needs initial_velocity_m_per_s > 0"
                )
            if self.lead_in_m >= self.travel_m:
                raise ConfigError(
                    "motion.lead_in_m", self.lead_in_m, f"not less than travel_m = {self.travel_m}"
                )
        return self

    def _free_fields(self):
        """The fields of the free kinds: each only for its kinds, the needed ones there,
        finite and non-zero vectors."""
        for name, kinds in FREE_FIELDS.items():
            val = getattr(self, name)
            if val is not None and self.kind not in kinds:
                raise ConfigError(
                    f"motion.{name}",
                    val,
                    f"only for kind {' or '.join(repr(k) for k in kinds)} (kind is {self.kind!r})",
                )
        if self.kind == "force":
            f = self.applied_force_N
            if f is None:
                raise ConfigError(
                    "motion.applied_force_N",
                    NO_VALUE,
                    "kind 'force' needs the force, 3 numbers (N)",
                )
            if not all(math.isfinite(c) for c in f):
                raise ConfigError("motion.applied_force_N", list(f), "must be 3 finite numbers")
            if not any(f):
                raise ConfigError(
                    "motion.applied_force_N",
                    list(f),
                    "is zero (kind 'free' lets the intruder sink under gravity)",
                )
        if self.kind == "spring":
            if self.spring_stiffness_N_per_m is None:
                raise ConfigError(
                    "motion.spring_stiffness_N_per_m",
                    NO_VALUE,
                    "kind 'spring' needs the spring's stiffness (N/m, > 0)",
                )
            vp = self.puller_velocity_m_per_s
            if vp is None:
                raise ConfigError(
                    "motion.puller_velocity_m_per_s",
                    NO_VALUE,
                    "kind 'spring' needs the puller's velocity (a speed along +x, or 3 numbers)",
                )
            vec = [vp] if isinstance(vp, (int, float)) else list(vp)
            if not all(math.isfinite(c) for c in vec):
                raise ConfigError("motion.puller_velocity_m_per_s", vp, "must be finite")
            if not any(vec):
                raise ConfigError(
                    "motion.puller_velocity_m_per_s", vp, "is zero: the spring would never pull"
                )
        if self.kind == "free" and self.intruder_gravity is False:
            raise ConfigError("motion.intruder_gravity", False, "a free intruder falls")
        self._held_axes()

    def _held_axes(self):
        """held_axes: known axis names, each once, none the motion goes along."""
        held = self.held_axes
        if not held:
            return
        for a in held:
            if a not in AXES:
                raise ConfigError(
                    "motion.held_axes", list(held), f"unknown axis {a!r} (each 'x', 'y' or 'z')"
                )
            if held.count(a) > 1:
                raise ConfigError("motion.held_axes", list(held), f"holds {a!r} twice")
        e = self.direction()
        along = [a for a in held if e[AXES.index(a)] != 0]
        if along:
            what = {
                "free": "the intruder falls",
                "force": "applied_force_N drives it",
                "spring": "puller_velocity_m_per_s pulls it",
            }[self.kind]
            raise ConfigError(
                "motion.held_axes",
                list(held),
                f"holds {along[0]!r}, along which {what} (the motion would be held)",
            )

    @property
    def is_free(self) -> bool:
        """Whether the intruder's own dynamics decide its motion (free, force, spring)."""
        return self.kind in FREE_KINDS

    @property
    def holds_rotation(self) -> bool:
        return bool(self.hold_rotation)

    @property
    def held(self) -> tuple[bool, bool, bool]:
        """Whether the intruder's translation is held along x, y, z (``held_axes``)."""
        held = self.held_axes or ()
        return tuple(a in held for a in AXES)

    @property
    def gravity_on_intruder(self) -> bool:
        return self.intruder_gravity is not False

    @property
    def stops_at_rest(self) -> bool:
        return self.kind in ("free", "force") and self.stop_at_rest is not False

    @property
    def rest_speed(self) -> float:
        return self.rest_speed_m_per_s or DEFAULT_REST_SPEED_M_PER_S

    @property
    def rest_time(self) -> float:
        return self.rest_time_s or DEFAULT_REST_TIME_S

    def impact_velocity_m_per_s(self) -> float:
        """free: the speed of the drop at the surface, sqrt(2 g drop_height_m)."""
        return math.sqrt(2 * STANDARD_GRAVITY_M_PER_S2 * (self.drop_height_m or 0.0))

    def puller_velocity(self) -> np.ndarray:
        """spring: the puller's velocity vector (m/s)."""
        vp = self.puller_velocity_m_per_s
        if isinstance(vp, (int, float)):
            return np.array([float(vp), 0.0, 0.0])
        return np.array(vp, float)

    def direction(self) -> np.ndarray:
        """The unit vector e the run's drag, displacement and speed are measured along:
        -y for vertical and free, along the force or the puller for force and spring,
        +x otherwise."""
        if self.kind in ("vertical", "free"):
            return np.array([0.0, -1.0, 0.0])
        if self.kind == "force":
            f = np.array(self.applied_force_N, float)
            return f / np.linalg.norm(f)
        if self.kind == "spring":
            v = self.puller_velocity()
            return v / np.linalg.norm(v)
        return np.array([1.0, 0.0, 0.0])

    def lead_in_s(self) -> float:
        """Duration of the steady lead-in before the acceleration starts."""
        return self.lead_in_m / self.initial_velocity_m_per_s if self.lead_in_m > 0 else 0.0

    def ramp_s(self) -> float:
        """Duration of the acceleration (inf without a final velocity)."""
        vf = self.final_velocity_m_per_s
        if self.kind != "accelerating" or vf is None:
            return math.inf
        return (vf - self.initial_velocity_m_per_s) / self.acceleration_m_per_s2

    def starting_speed_m_per_s(self) -> float:
        """The intruder's speed as it starts moving (what 'settled' is measured against):
        free, the drop's speed at the surface; force, 0 (from rest); spring, the
        puller's."""
        if self.kind == "free":
            return self.impact_velocity_m_per_s()
        if self.kind == "force":
            return 0.0
        if self.kind == "spring":
            return float(np.linalg.norm(self.puller_velocity()))
        if self.kind == "table":
            return abs(float(self.velocities_m_per_s[0]))
        return self.velocity(0.0)

    def acceleration(self, t: float) -> float:
        """The prescribed acceleration at time t (zero during a lead-in and after the
        final velocity is reached)."""
        if (
            self.kind != "accelerating"
            or t < self.lead_in_s()
            or t - self.lead_in_s() >= self.ramp_s()
        ):
            return 0.0
        return self.acceleration_m_per_s2

    def _prescribed(self):
        if self.is_free:
            raise ValueError(
                f"motion.kind = {self.kind!r}: the intruder's dynamics decide "
                "its motion (no prescribed velocity or displacement)"
            )

    def velocity(self, t: float) -> float:
        self._prescribed()
        if self.kind in ("steady", "vertical"):
            return self.velocity_m_per_s
        if self.kind == "accelerating":
            ta = min(max(t - self.lead_in_s(), 0.0), self.ramp_s())
            return self.initial_velocity_m_per_s + self.acceleration_m_per_s2 * ta
        import numpy as np

        return float(np.interp(t, self.times_s, self.velocities_m_per_s))

    def displacement(self, t: float) -> float:
        self._prescribed()
        if self.kind in ("steady", "vertical"):
            return self.velocity_m_per_s * t
        if self.kind == "accelerating":
            ta = max(t - self.lead_in_s(), 0.0)
            tr = self.ramp_s()
            tc = min(ta, tr)
            s = self.initial_velocity_m_per_s * t + 0.5 * self.acceleration_m_per_s2 * tc * tc
            if ta > tr:  # at the final velocity since tr
                s += (self.final_velocity_m_per_s - self.initial_velocity_m_per_s) * (ta - tr)
            return s
        import numpy as np

        ts = np.asarray(self.times_s)
        vs = np.asarray(self.velocities_m_per_s)
        if t <= ts[0]:
            return vs[0] * t
        seg = np.minimum(ts[1:], t) - ts[:-1]
        seg = np.clip(seg, 0, None)
        tcl = np.minimum(ts[1:], t)
        vend = np.interp(tcl, ts, vs)
        area = float(np.sum(0.5 * (vs[:-1] + vend) * seg)) + vs[0] * ts[0]
        if t > ts[-1]:
            area += vs[-1] * (t - ts[-1])
        return area

    def duration_s(self) -> float:
        """Time to cover ``travel_m`` (bisection on the displacement); the free kinds:
        ``max_time_s`` (free, force), the puller's travel (spring)."""
        if self.kind == "spring":
            t = self.travel_m / float(np.linalg.norm(self.puller_velocity()))
            return min(t, self.max_time_s) if self.max_time_s else t
        if self.is_free:
            return self.max_time_s or DEFAULT_MAX_TIME_S
        lo, hi = 0.0, 1.0
        while self.displacement(hi) < self.travel_m:
            hi *= 2
            if hi > 1e6:
                raise ValueError(f"motion.travel_m = {self.travel_m}: never reached")
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if self.displacement(mid) < self.travel_m:
                lo = mid
            else:
                hi = mid
        return hi


# the numerics of the motion alone (sleep acts while the intruder moves): not part of the
# bed's digest nor of the settled immersion's
SLEEP_FIELDS = (
    "sleep",
    "sleep_speed_fraction",
    "sleep_spin_fraction",
    "sleep_force_fraction",
    "sleep_wake_force_fraction",
    "sleep_steps",
    "sleep_every_steps",
)


class NumericsSpec(_Frozen):
    _section: ClassVar[str] = "numerics"
    dt_s: float = Field(1e-5, gt=0, allow_inf_nan=False)
    integrator: Literal["verlet", "ab4"] = "verlet"
    skin_fraction: float = Field(0.1, gt=0, le=1, description="skin / grain diameter")
    device: Literal["cpu", "cuda"] = Field(
        "cpu",
        description="cpu: the Numba CPU engine; cuda: the same step on a CUDA GPU "
        "(graindrag.cuda, velocity Verlet)",
    )
    precision: Literal["double", "single"] = Field(
        "double",
        description="double (default, both engines); single: the CUDA engine "
        "stores velocities, forces and tangential histories in float32 and positions in "
        "float64 (about a third less memory; the error is measured in "
        "docs/verification.md: 2e-7 on a grain-grain collision's restitution at the far "
        "end of a thesis-size bed)",
    )
    damping: Literal["per_pair", "lammps_gran"] = Field(
        "per_pair",
        description="per_pair: eta_n from each pair's m_eff and restitution; "
        "lammps_gran: one gamma_n = eta_n / m_eff of the grain-grain pair for all pairs, as "
        "LAMMPS gran/hooke/history (differs only for pairs with the intruder)",
    )
    sleep: bool = Field(
        False,
        description="sleeping grains during the motion (graindrag.sleep): a grain "
        "below every sleep_* threshold for sleep_steps steps is no longer integrated and "
        "its pairs with other sleeping grains are frozen; it wakes when its net force "
        "exceeds the threshold or a grain or body touches it anew (CPU engine, verlet)",
    )
    sleep_speed_fraction: float = Field(
        0.01, ge=0, allow_inf_nan=False, description="sleep: |v| below this x sqrt(g d_p)"
    )
    sleep_spin_fraction: float = Field(
        0.01, ge=0, allow_inf_nan=False, description="sleep: |omega| below this x sqrt(g / d_p)"
    )
    sleep_force_fraction: float = Field(
        0.1,
        ge=0,
        allow_inf_nan=False,
        description="sleep: net force below this x the grain's weight m_p g",
    )
    sleep_wake_force_fraction: float = Field(
        3.0,
        ge=0,
        allow_inf_nan=False,
        description="sleep: a sleeping grain wakes when "
        "its net force exceeds this x m_p g (at least sleep_force_fraction)",
    )
    sleep_steps: int = Field(50, ge=1, description="sleep: calm steps before a grain sleeps")
    sleep_every_steps: int = Field(
        50,
        ge=1,
        description="sleep: calm grains fall asleep at multiples of this many "
        "steps (one update of the frozen sums for the batch)",
    )


class OutputSpec(_Frozen):
    _section: ClassVar[str] = "output"
    record_every_steps: int = Field(100, ge=1)
    ramp_record_every_steps: int | None = Field(
        None,
        ge=1,
        description="accelerating motion: the sampling interval while the "
        "acceleration acts (lead-in and steady tail at record_every_steps); None: the same",
    )
    snapshot_every_steps: int = Field(0, ge=0, description="0: no particle snapshots")
    checkpoint_every_s: float = Field(300.0, gt=0, description="wall-clock seconds")
    end_frame: Literal["full", "slice"] = Field(
        "full",
        description="what of the end state the results keep: 'full' the mid-plane "
        "slice and the contact network within 2 D (force chains, fabric; ~0.5 MB), 'slice' "
        "the slice only (the studies whose run files are committed)",
    )


class FloorSpec(_Frozen):
    """A vibrated floor (``graindrag.floor.FloorVibration``, LAMMPS ``wiggle``'s motion
    s(t) = A (1 - cos 2 pi f t)): 0 amplitude and frequency, the default, a fixed floor.
    The bed is poured on the fixed floor; the vibration starts with the experiment (when
    the intruder is inserted) and goes on through the motion."""

    _section: ClassVar[str] = "floor"
    vibration_amplitude_m: float = Field(0.0, ge=0, allow_inf_nan=False)
    vibration_frequency_hz: float = Field(0.0, ge=0, allow_inf_nan=False)
    vibration_axis: Literal["x", "y", "z"] = Field(
        "y", description="y: up and down; x or z: shaken in its own plane"
    )
    vibration_time_s: float = Field(
        0.1,
        gt=0,
        allow_inf_nan=False,
        description="the bed with the held intruder is "
        "vibrated at least this long before the intruder moves; a vibrated bed never "
        "settles, so the settle's speed criterion is not applied to it",
    )

    @property
    def vibrated(self) -> bool:
        return self.vibration_amplitude_m > 0

    def vibration(self):
        """The FloorVibration, or None for a fixed floor."""
        if not self.vibrated:
            return None
        return FloorVibration(
            self.vibration_amplitude_m, self.vibration_frequency_hz, self.vibration_axis, 0.0
        )


class GasSpec(_Frozen):
    """A prescribed upward gas flow through the bed, one-way coupled (``graindrag.gas``:
    the gas is not solved; every free grain feels the drag law at its cell's voidage,
    and the gas's buoyancy): 0 superficial velocity, the default, no gas.  Like a
    vibration it starts with the experiment (when the intruder is inserted)."""

    _section: ClassVar[str] = "gas"
    superficial_velocity_m_per_s: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="U, upward (the flow rate over the bed's cross-section)",
    )
    density_kg_per_m3: float = Field(
        1.204, gt=0, allow_inf_nan=False, description="air at 20 C by default"
    )
    viscosity_pa_s: float = Field(
        1.825e-5, gt=0, allow_inf_nan=False, description="air at 20 C by default"
    )
    drag_law: Literal["di_felice", "ergun_wen_yu"] = Field(
        "di_felice",
        description="Di Felice (1994), or Ergun below a voidage of 0.8 and "
        "Wen-Yu above (Gidaspow 1994); Di Felice's dense-bed drag is below Ergun's",
    )
    voidage_cell_d: float = Field(
        3.0, ge=1, allow_inf_nan=False, description="the voidage cells' size in grain diameters"
    )
    flow_time_s: float = Field(
        0.1,
        gt=0,
        allow_inf_nan=False,
        description="the gas blows through the bed with "
        "the held intruder at least this long before the intruder moves; the settle's "
        "speed criterion is not applied (a fluidised bed never settles)",
    )

    @property
    def on(self) -> bool:
        return self.superficial_velocity_m_per_s > 0

    def flow(self, grain_diameter_m: float):
        """The GasFlow, or None without a gas."""
        if not self.on:
            return None
        return GasFlow(
            self.superficial_velocity_m_per_s,
            self.voidage_cell_d * grain_diameter_m,
            self.density_kg_per_m3,
            self.viscosity_pa_s,
            self.drag_law,
        )


class CompanionSpec(_Frozen):
    """Another intruder beside the first (``[intruder]``), of the same material: its
    diameter (the first's if left out), its centre's offset from the first's (along the
    motion +x, across it +z, and deeper +y down), and its own motion (the first's if left
    out: the two move together).  Each is inserted as the first is (``delete`` or
    ``grow``), held through the settle and driven from the same instant; the run lasts the
    first's motion.  ``[[companions]]`` in TOML."""

    diameter_m: float | None = Field(None, gt=0, allow_inf_nan=False)
    along_m: float = Field(0.0, allow_inf_nan=False, description="offset along the motion")
    across_m: float = Field(0.0, allow_inf_nan=False, description="offset across it (z)")
    below_m: float = Field(
        0.0, allow_inf_nan=False, description="offset in depth (positive: deeper)"
    )
    motion: MotionSpec | None = None


class Scenario(_Frozen):
    name: str = "scenario"
    grains: GrainSpec = GrainSpec()
    intruder: IntruderSpec = IntruderSpec()
    bed: BedSpec
    motion: MotionSpec = MotionSpec()
    numerics: NumericsSpec = NumericsSpec()
    output: OutputSpec = OutputSpec()
    floor: FloorSpec = FloorSpec()
    gas: GasSpec = GasSpec()
    companions: list[CompanionSpec] = Field(
        [], description="further intruders beside the first, each with its drag recorded"
    )

    @model_validator(mode="after")
    def _consistent(self):
        problems = []  # every one is reported, one line each

        def check(fn, dt_field="numerics.dt_s", note=""):
            try:
                fn()
            except (ConfigError, ValidationError) as exc:
                if not isinstance(exc, ConfigError):  # the pour scenario's own validation
                    exc = ScenarioError.from_validation_error(exc, Scenario)
                problems.extend(
                    (dt_field, v, r + note) if f == "numerics.dt_s" else (f, v, r)
                    for f, v, r in exc.problems
                )

        def refuse(field, value, reason):
            problems.append((field, value, reason))

        d, big = self.grains.diameter_m, self.intruder.diameter_m
        b = self.bed
        fl = self.floor
        if (fl.vibration_amplitude_m > 0) != (fl.vibration_frequency_hz > 0):
            refuse(
                "floor.vibration_frequency_hz"
                if fl.vibration_amplitude_m > 0
                else "floor.vibration_amplitude_m",
                fl.vibration_frequency_hz
                if fl.vibration_amplitude_m > 0
                else fl.vibration_amplitude_m,
                "a vibration needs both an amplitude and a frequency > 0",
            )
        elif fl.vibrated and fl.vibration_frequency_hz * self.numerics.dt_s > 0.01:
            refuse(
                "floor.vibration_frequency_hz",
                fl.vibration_frequency_hz,
                f"fewer than 100 steps a period at dt = {self.numerics.dt_s:g} s",
            )
        for field, length in (("bed.length_x_m", b.length_x_m), ("bed.length_z_m", b.length_z_m)):
            if length < 5 * big:
                refuse(field, length, f"narrower than 5 intruder diameters ({5 * big:g} m)")
        if self.intruder.depth_m < 0.5 * big:
            refuse(
                "intruder.depth_m",
                self.intruder.depth_m,
                f"the intruder (diameter {big:g} m) would stick out of the surface",
            )
        if self.intruder.depth_m + 0.5 * big > b.height_m - d:
            refuse(
                "intruder.depth_m",
                self.intruder.depth_m,
                f"the intruder does not fit under the free surface of a "
                f"{b.height_m:g} m bed (needs depth + D/2 <= height - d_p)",
            )
        if b.height_m < 2 * d:
            refuse("bed.height_m", b.height_m, "less than two grain diameters")
        check(self.check_time_step)
        model = self.contact_model()
        if model.lammps_damping == CM.PER_PAIR and self.numerics.damping != CM.PER_PAIR:
            refuse(
                "numerics.damping",
                self.numerics.damping,
                f"one gamma_n is LAMMPS gran/*'s linear model: {model.describe()} damps per pair",
            )
        if self.insertion_method == "pour_around" and self.bed.import_file is not None:
            refuse("intruder.insertion", "pour_around", "an imported bed is not poured")
        if self.numerics.device == "cuda" and self.numerics.integrator != "verlet":
            refuse(
                "numerics.integrator",
                self.numerics.integrator,
                "the CUDA engine integrates with velocity Verlet only",
            )
        self._check_companions(refuse)
        if self.gas.on and self.motion.is_free:
            refuse(
                "gas.superficial_velocity_m_per_s",
                self.gas.superficial_velocity_m_per_s,
                f"a {self.motion.kind} intruder moves under its own forces, and the gas "
                "model has no force on a large body (its grains' drag law would be "
                "applied to it): a gas flow needs a prescribed horizontal motion",
            )
        if self.gas.on and self.motion.kind == "vertical":
            refuse(
                "gas.superficial_velocity_m_per_s",
                self.gas.superficial_velocity_m_per_s,
                "the intruder feels no gas force, so a vertical run would leave out the "
                "gas's pressure force on it (near U_mf about V_I (1 - eps)(rho_p - rho_f) "
                "g, the weight of the grains it displaces): a gas flow needs a "
                "horizontal motion",
            )
        if self.numerics.sleep:
            if self.numerics.device != "cpu":
                refuse(
                    "numerics.sleep",
                    True,
                    "sleeping grains are a feature of the CPU "
                    "engine (numerics.device = 'cpu'); the CUDA engine has none",
                )
            elif self.numerics.integrator != "verlet":
                refuse(
                    "numerics.sleep",
                    True,
                    "sleeping grains need numerics.integrator = "
                    "'verlet' (AB4's history of a woken grain would be stale)",
                )
            if self.numerics.sleep_wake_force_fraction < self.numerics.sleep_force_fraction:
                refuse(
                    "numerics.sleep_wake_force_fraction",
                    self.numerics.sleep_wake_force_fraction,
                    "must be at least numerics.sleep_force_fraction "
                    f"({self.numerics.sleep_force_fraction:g})",
                )
            if fl.vibrated or self.gas.on:
                refuse(
                    "numerics.sleep",
                    True,
                    "a vibrated floor or a gas flow drives every grain: none would sleep",
                )
        if self.numerics.precision != "double" and self.numerics.device != "cuda":
            refuse(
                "numerics.precision",
                self.numerics.precision,
                "the CPU engine computes in double precision only; single "
                "precision is an option of numerics.device = 'cuda'",
            )
        if self.bed.pour_material is not None or self.bed.pour_dt_s is not None:
            if self.bed.pour_dt_s is not None:  # the pour's own time step
                check(lambda: self.pour_scenario().check_time_step(), "bed.pour_dt_s")
            else:
                check(
                    lambda: self.pour_scenario().check_time_step(),
                    note=" while pouring with bed.pour_material",
                )
        if self.bed.import_file is not None and not Path(self.bed.import_file).is_file():
            refuse("bed.import_file", self.bed.import_file, "no such file")
        if problems:
            once = {repr(p): p for p in problems}  # the pour scenario repeats the bed's
            raise ConfigError.of(list(once.values()))
        return self

    def _check_companions(self, refuse):
        if not self.companions:
            return
        if self.motion.kind == "vertical" or self.motion.is_free:
            refuse("companions", len(self.companions), f"a {self.motion.kind} run has one intruder")
        if self.insertion_method == "pour_around":
            refuse(
                "intruder.insertion",
                "pour_around",
                "several intruders are inserted by 'delete' or 'grow'",
            )
        d, b = self.grains.diameter_m, self.bed
        centres = self.intruder_offsets_m()
        radii = [self.intruder_radius_m] + [
            0.5 * self.companion_diameter_m(c) for c in self.companions
        ]
        for i, c in enumerate(self.companions):
            depth = self.intruder.depth_m + c.below_m
            r = radii[i + 1]
            if depth < r:
                refuse(
                    f"companions[{i}].below_m",
                    c.below_m,
                    f"the intruder (diameter {2 * r:g} m) would stick out of the surface",
                )
            if depth + r > b.height_m - d:
                refuse(
                    f"companions[{i}].below_m",
                    c.below_m,
                    "the intruder does not fit under the free surface",
                )
            if c.motion is not None and c.motion.kind == "vertical":
                refuse(
                    f"companions[{i}].motion.kind",
                    "vertical",
                    "companions move horizontally (along +x)",
                )
            for j in range(i + 1):
                gap = minimum_image(
                    (centres[i + 1] - centres[j])[None], b.length_x_m, b.length_z_m
                )[0]
                if float(np.linalg.norm(gap)) < radii[i + 1] + radii[j]:
                    refuse(
                        f"companions[{i}]",
                        dict(along_m=c.along_m, across_m=c.across_m, below_m=c.below_m),
                        "overlaps " + ("the first intruder" if j == 0 else f"companions[{j - 1}]"),
                    )
        self._check_companion_paths(refuse, centres, radii)

    def _check_companion_paths(self, refuse, centres, radii):
        """Intruders on motions of their own must not run into one another while the
        first moves: their centres' distances (periodic in x and z) at instants no more than
        a quarter of the smallest radius of relative travel apart (at least 2,001; from the
        largest speed, which a piecewise-linear speed reaches at a breakpoint) and at every
        motion's breakpoints."""
        if all(c.motion is None for c in self.companions):
            return
        b = self.bed
        T = self.motion.duration_s()
        motions = [self.motion] + [c.motion or self.motion for c in self.companions]
        # every motion's breakpoints (a table's times, a ramp's start and end): its speed
        # is linear between them, so the largest speed is at one of them
        breaks = {0.0, T}
        for m in motions:
            breaks.update(m.times_s)
            if m.kind == "accelerating":
                breaks.add(m.lead_in_s())
                if m.final_velocity_m_per_s is not None:
                    breaks.add(m.lead_in_s() + m.ramp_s())
        breaks = sorted(t for t in breaks if 0 <= t <= T)
        vmax = max(abs(m.velocity(t)) for m in motions for t in breaks)
        # instants no more than a quarter of the smallest radius of relative travel apart
        n = int(max(2001, math.ceil(T * 2 * vmax / (0.25 * min(radii))) + 1))
        if n > 2_000_001:
            refuse(
                "companions",
                len(self.companions),
                "their motions are too long to "
                "check for collisions (over 2e6 instants): shorten the travel",
            )
            return
        ts = set(np.linspace(0.0, T, n).tolist())
        ts.update(breaks)
        ts = np.array(sorted(ts))
        s = np.array([[m.displacement(t) for t in ts] for m in motions])
        for i in range(1, len(motions)):
            for j in range(i):
                gap = np.tile(centres[i] - centres[j], (len(ts), 1))
                gap[:, 0] += s[i] - s[j]
                dist = np.linalg.norm(minimum_image(gap, b.length_x_m, b.length_z_m), axis=1)
                hit = np.nonzero(dist < radii[i] + radii[j])[0]
                if len(hit):
                    refuse(
                        f"companions[{i - 1}].motion",
                        motions[i].kind,
                        f"runs into {'the first intruder' if j == 0 else f'companions[{j - 1}]'}"
                        f" at t = {ts[hit[0]]:.4g} s of the motion",
                    )

    def companion_diameter_m(self, c: "CompanionSpec") -> float:
        return self.intruder.diameter_m if c.diameter_m is None else c.diameter_m

    def intruder_offsets_m(self) -> list:
        """Each intruder's centre relative to the first's (x along the motion, y up, z
        across), the first's (0, 0, 0) first."""
        return [np.zeros(3)] + [
            np.array([c.along_m, -c.below_m, c.across_m]) for c in self.companions
        ]

    def pour_scenario(self) -> "Scenario":
        """The scenario whose grains and time step make the bed (itself when not overridden)."""
        if self.bed.pour_material is None and self.bed.pour_dt_s is None:
            return self
        # the pour material replaces the grains' material fields only: sizes and the
        # contact model are the grains' own
        grains = (
            self.grains
            if self.bed.pour_material is None
            else self.grains.model_copy(update=self.bed.pour_material.model_dump())
        )
        dt = self.bed.pour_dt_s or self.numerics.dt_s
        return self.with_changes(
            grains=grains.model_dump(),
            bed={"pour_material": None, "pour_dt_s": None},
            numerics={"dt_s": dt},
        )

    # ------------------------------------------------------------ derived
    @property
    def insertion_method(self) -> str:
        """How the intruder gets into the bed: ``intruder.insertion``, or "surface" for a
        vertical or free run (it starts resting on the free surface, the grains it would
        overlap deleted: nothing is inserted, whatever the field says)."""
        return "surface" if self.motion.kind in ("vertical", "free") else self.intruder.insertion

    @property
    def grain_mass_kg(self) -> float:
        return self.grains.density_kg_per_m3 * math.pi / 6 * self.grains.diameter_m**3

    @property
    def intruder_radius_m(self) -> float:
        return 0.5 * self.intruder.diameter_m

    def n_grains_estimate(self) -> int:
        b = self.bed
        return int(
            RANDOM_PACKING
            * b.length_x_m
            * b.length_z_m
            * b.height_m
            / (math.pi / 6 * self.grains.mean_cube_m3())
        )

    def check_time_step(self) -> dict:
        g, i = self.grains.material(), self.intruder.material()
        model = self.contact_model()
        for sec, m in (("grains", g), ("intruder", i)):
            for name in model.required:
                if getattr(m, name) is None:
                    raise ConfigError(
                        f"{sec}.{name}", None, f"needed by grains.contact_model = {model.name!r}"
                    )
        params = model.pack([g, i], None, {})
        r, big = 0.5 * self.grains.smallest_diameter_m, self.intruder_radius_m
        im = 1.0 / (self.grains.density_kg_per_m3 * 4 / 3 * math.pi * r**3)  # the lightest
        # a released intruder's own mass enters its contacts (a driven one: none)
        inv_i = (
            1.0 / (self.intruder.density_kg_per_m3 * 4 / 3 * math.pi * big**3)
            if self.motion.is_free
            else 0.0
        )
        pairs = [
            ("grain-grain", 0, 0, im, im, r, r),
            ("grain-floor", 0, 2, im, 0.0, r, None),
            ("grain-intruder", 0, 1, im, inv_i, r, big),
        ]
        return model.time_step_report(
            self.numerics.dt_s, self.numerics.integrator, params, pairs, field="numerics.dt_s"
        )

    def impact_speed_m_per_s(self) -> float:
        """The fastest impact the scenario's contacts see, for a stiffness that grows with
        the overlap (Hertz): 1 m/s, or grains falling from the top of the pour lattice
        (about 1.6 bed heights: sqrt(2 g 1.6 h)), or the intruder's fastest speed, the most."""
        m = self.motion
        top = max(m.velocity_m_per_s, m.initial_velocity_m_per_s, m.final_velocity_m_per_s or 0.0)
        if m.kind == "accelerating" and m.final_velocity_m_per_s is None:
            top = max(
                top, m.initial_velocity_m_per_s + max(m.acceleration_m_per_s2, 0.0) * m.duration_s()
            )
        if m.kind == "table":
            top = max([top, *map(abs, m.velocities_m_per_s)])
        if m.is_free:  # the drop's speed at the surface, the puller's (0 for a force)
            top = m.starting_speed_m_per_s()
        return max(1.0, math.sqrt(2 * STANDARD_GRAVITY_M_PER_S2 * 1.6 * self.bed.height_m), top)

    def sleep_thresholds(self):
        """The ``numerics.sleep_*`` thresholds in SI (``graindrag.sleep.SleepThresholds``),
        or None where ``numerics.sleep`` is off."""
        if not self.numerics.sleep:
            return None
        n = self.numerics
        return SleepThresholds.scaled(
            self.grains.diameter_m,
            STANDARD_GRAVITY_M_PER_S2,
            n.sleep_speed_fraction,
            n.sleep_spin_fraction,
            n.sleep_force_fraction,
            n.sleep_steps,
            n.sleep_every_steps,
            n.sleep_wake_force_fraction,
        )

    def contact_model(self):
        """The contact model of ``grains.contact_model`` for this scenario."""
        return self.grains.contact(self.impact_speed_m_per_s())

    def froude(self, v):
        """Fr = 2 v / sqrt(g R) for the intruder radius R."""
        return 2 * v / math.sqrt(STANDARD_GRAVITY_M_PER_S2 * self.intruder_radius_m)

    def velocity_for_froude(self, fr: float) -> float:
        return fr * math.sqrt(STANDARD_GRAVITY_M_PER_S2 * self.intruder_radius_m) / 2

    # ---------------------------------------------------------- identity
    def bed_digest(self) -> str:
        """Digest of everything that determines the poured bed (not the intruder), the
        engine's physics version included."""
        ps = self.pour_scenario()  # a bed poured with another material shares its digest
        # defaults left out (here and in ``digest``): a field added later with a default
        # leaves the digests of existing scenarios, their cached beds and results, alone
        key = dict(
            grains=ps.grains.model_dump(exclude_defaults=True),
            bed=ps.bed.model_dump(exclude={"keep_contact_history"}, exclude_defaults=True),
            numerics=ps.numerics.model_dump(
                exclude={"damping", *SLEEP_FIELDS}, exclude_defaults=True
            ),
            version=__version__,
            physics=kernels.PHYSICS_VERSION,
        )
        if self.bed.import_file is not None:  # the file's content, not its name
            key["import_sha256"] = hashlib.sha256(
                Path(self.bed.import_file).read_bytes()
            ).hexdigest()
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]

    def digest(self) -> str:
        key = dict(
            scenario=self.model_dump(mode="json", exclude_defaults=True), version=__version__
        )
        # how the intruder was inserted, always (its default changed from 'delete' to
        # 'grow': a scenario that leaves it out must not take an older run's digest)
        key["insertion"] = self.insertion_method
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]

    # --------------------------------------------------------------- TOML
    def to_toml(self) -> str:
        """The scenario as TOML, the contact model's options as its ``[grains.contact]``
        table (``contact_models.contact_table``; read back by ``from_toml``)."""
        data = self.model_dump(mode="json", exclude_none=True)
        data["grains"] = CM.contact_table(data["grains"])
        return tomli_w.dumps(data)

    @classmethod
    def from_toml(cls, text: str) -> "Scenario":
        return cls.model_validate(tomllib.loads(text))

    @classmethod
    def load(cls, path) -> "Scenario":
        p = Path(path)
        if p.suffix != ".toml" and p.name in PRESETS:
            return preset(p.name)
        return cls.from_toml(p.read_text())

    def with_changes(self, **sections) -> "Scenario":
        """A copy with some sections' fields changed: ``with_changes(motion={"velocity_m_per_s":
        1})``."""
        data = self.model_dump()
        for sec, vals in sections.items():
            if isinstance(vals, dict):
                data[sec] = {**data[sec], **vals}
            else:
                data[sec] = vals
        return Scenario.model_validate(data)


def _preset(name, lx_d, lz_d, h_d, depth_d, integrator="verlet", d=1.2e-3, big_d=5.0):
    return Scenario(
        name=name,
        grains=GrainSpec(diameter_m=d),
        intruder=IntruderSpec(diameter_m=big_d * d, depth_m=depth_d * d),
        bed=BedSpec(length_x_m=lx_d * d, length_z_m=lz_d * d, height_m=h_d * d),
        motion=MotionSpec(kind="steady", velocity_m_per_s=0.1, travel_m=big_d * d),
        numerics=NumericsSpec(dt_s=1e-5, integrator=integrator),
    )


PRESETS = {
    "thesis": lambda: _preset("thesis", 160, 65, 40, 20),
    "small": lambda: _preset("small", 48, 26, 24, 12),
    "tiny": lambda: _preset("tiny", 26, 26, 10, 5),
    # the bed the finite-size study chose (docs/studies/finite-size-standard: from each
    # level of length, width, grains below and cover on, every 1.5x step changes the
    # steady F* at Fr 0.3 and 3 by less than its ensemble SE or 3 %): 45 d_p long, 37.5
    # wide, 5 below the intruder, 11.25 of cover above it (its centre 13.75 d_p deep)
    "standard": lambda: _preset("standard", 45, 37.5, 21.25, 13.75),
}


def preset(name: str) -> Scenario:
    if name not in PRESETS:
        raise ConfigError("preset", name, f"must be one of {sorted(PRESETS)}")
    return PRESETS[name]()
