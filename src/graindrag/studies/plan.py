"""What every study's runs are made of: :class:`Run` (a scenario and what it stands for),
:class:`BedShape` (a bed by its four dimensions in grain diameters), the material
variants, and the run builders the studies share.

The studies behind the answer (finite-size, insertion, answer, depth, fluidised,
intruders, response) build their beds and runs by one set of rules per scale,
:class:`BedRules` (``BED_RULES``): the thesis's materials in the ``tiny`` preset's
grains, a bed per replica (seed = replica) settled to 10 % of the slowest speed it
serves, steady runs that go on until precise enough, ramps after a steady lead-in.
Each study's own sizes (its Froude numbers, depths, conditions, ...) live in its module.

Choices made where the thesis is silent, and said again in the reports: parametric
variants change one property of the *grains* (the intruder keeps its Table 3-3 values)
and each pours its own bed; the stiff variant (k_n = 8000 N/m) runs at dt = 3e-6 s
(12 steps per contact; 1e-5 s would give 3.7).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from graindrag.errors import ConfigError
from graindrag.lammps.backend import as_lammps_runs_it
from graindrag.scenario import Scenario, preset

#: one property of the grains changed at a time from the baseline (thesis 4.1)
VARIANTS = {
    "baseline": {},
    "density 5000 kg/m3": {"density_kg_per_m3": 5000.0},
    "stiffness 8000 N/m": {"stiffness_normal_N_per_m": 8000.0},
    "restitution 0.2": {"restitution": 0.2},
    "friction 0.1": {"friction": 0.1},
    "friction 0.5": {"friction": 0.5},
}
STIFF_DT_S = 3e-6
#: the four dimensions of a bed grown one at a time in the finite-size study
DIMENSIONS = ("length", "width", "below", "cover")


@dataclass(frozen=True)
class Run:
    """One run of a study: its scenario and what it stands for."""

    study: str
    variant: str
    label: str
    scenario: Scenario
    params: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def key(self) -> str:
        return self.scenario.digest()

    def describe(self) -> dict:
        return dict(
            key=self.key,
            study=self.study,
            variant=self.variant,
            label=self.label,
            params=self.params,
            scenario_toml=self.scenario.to_toml(),
        )


def scale_of(scales: dict, name: str, study: str):
    """``scales[name]``, or a ConfigError naming the study's scales."""
    if name not in scales:
        raise ConfigError("scale", name, f"must be one of {sorted(scales)} for the {study} study")
    return scales[name]


def slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").replace("--", "-")


def for_backend(runs: list[Run], backend: str) -> list[Run]:
    """The runs as a backend runs them: LAMMPS has one gamma_n for all pairs, inserts by
    deleting and settles for a fixed time, so its runs are the scenarios as
    ``lammps.backend.as_lammps_runs_it`` makes them (with keys of their own); graindrag
    runs them as they are."""
    if backend == "graindrag":
        return runs
    if backend != "lammps":
        raise ConfigError("backend", backend, "must be 'graindrag' or 'lammps'")
    return [Run(r.study, r.variant, r.label, as_lammps_runs_it(r.scenario), r.params) for r in runs]


def on_device(runs: list[Run], device: str) -> list[Run]:
    """The runs on another ``numerics.device`` ("cpu" or "cuda")."""
    if device not in ("cpu", "cuda"):
        raise ConfigError("device", device, "must be 'cpu' or 'cuda'")
    return [
        Run(
            r.study,
            r.variant,
            r.label,
            r.scenario.with_changes(numerics={"device": device}),
            r.params,
        )
        for r in runs
    ]


# ============================================================ beds by dimensions


@dataclass(frozen=True)
class BedShape:
    """A bed by the four dimensions that can hold finite-size effects, in grain
    diameters: periodic length along the motion (x), periodic width (z), grains below the
    intruder's lowest point, and cover above its top.  The intruder is 5 d_p."""

    length_d: float
    width_d: float
    below_d: float
    cover_d: float

    def grown(self, dimension: str, factor: float) -> "BedShape":
        vals = dict(
            length_d=self.length_d, width_d=self.width_d, below_d=self.below_d, cover_d=self.cover_d
        )
        vals[f"{dimension}_d"] *= factor
        return BedShape(**vals)

    def scenario(self, base: Scenario, name: str) -> Scenario:
        d, D = base.grains.diameter_m, base.intruder.diameter_m
        height = (self.below_d + self.cover_d) * d + D
        return base.with_changes(
            name=name,
            bed={
                "length_x_m": self.length_d * d,
                "length_z_m": self.width_d * d,
                "height_m": height,
            },
            intruder={"depth_m": self.cover_d * d + 0.5 * D},
        )

    def describe(self) -> dict:
        return dict(
            length_d=self.length_d, width_d=self.width_d, below_d=self.below_d, cover_d=self.cover_d
        )


@dataclass(frozen=True)
class BedRules:
    """How the studies behind the answer build their beds and runs at one scale.

    ``bed``: the bed every run uses unless its study grows it (at standard scale the bed
    the finite-size table chose, the ``standard`` preset; at ``tiny`` a smoke-test bed);
    ``replicas``: independent beds (seeds) of each run; steady runs go on until their
    batch-means error is below ``steady_error_fraction`` of the mean or ``max_travel_D``
    (at least ``min_travel_D``), or at ``tiny`` scale ``travel_D_fixed`` whatever their
    error; ramps start after a steady lead-in of ``lead_in_D``.
    """

    name: str
    bed: BedShape
    replicas: int
    lead_in_D: float
    steady_error_fraction: float = 0.02
    min_travel_D: float = 1.0
    max_travel_D: float = 4.0
    settle_time_s: float = 0.02
    record_every_steps: int = 100
    travel_D_fixed: float | None = None  # tiny: every run this far, whatever its error
    grow_time_s: float | None = None  # the intruder's growth (None: the scenario default)
    settle_speed_fraction: float = 0.1  # 0 at tiny: a smoke test settles for settle_time_s
    # the beds' settle criterion (None: 1e-6 m_p g d_p, and 1 mm/s or 10 % of the slowest
    # starting speed the bed serves)
    bed_settle_kinetic_fraction: float | None = None
    bed_settle_speed_m_per_s: float | None = None


BED_RULES = {
    # the smoke tests' beds settle to 1e-5 m_p g d_p and 3 mm/s (as the thesis tiny's)
    "tiny": BedRules(
        "tiny",
        bed=BedShape(26, 25, 2, 2),
        replicas=1,
        lead_in_D=0.2,
        settle_time_s=0.005,
        record_every_steps=50,
        travel_D_fixed=0.3,
        grow_time_s=0.01,
        settle_speed_fraction=0.0,
        bed_settle_kinetic_fraction=1e-5,
        bed_settle_speed_m_per_s=3e-3,
    ),
    # the bed: the finite-size table's choice (the scenario preset "standard")
    "standard": BedRules("standard", bed=BedShape(45, 37.5, 5, 11.25), replicas=3, lead_in_D=0.5),
    # a first measurement of the added mass in the finite-size study's base bed (not yet
    # proven free of finite-size effects)
    "quick": BedRules("quick", bed=BedShape(30, 25, 5, 5), replicas=3, lead_in_D=0.5),
}


def bed_rules(name: str, study: str = "answer") -> BedRules:
    return scale_of(BED_RULES, name, study)


def bed_base(
    rules: BedRules,
    shape: BedShape,
    name: str,
    replica: int,
    variant: str = "baseline",
    slowest_m_per_s: float | None = None,
) -> Scenario:
    """The scenario of one bed: the thesis's materials (friction 0.2, Table 3-2) with
    the variant's change, seed = replica; the bed settles until every grain is slower
    than 10 % of the slowest starting speed it serves (or 1 mm/s, if that is slower)."""
    base = preset("tiny").with_changes(
        motion={
            "settle_time_s": rules.settle_time_s,
            "settle_speed_fraction": rules.settle_speed_fraction,
        },
        output={
            "record_every_steps": rules.record_every_steps,
            "checkpoint_every_s": 120.0,
            "end_frame": "slice",
        },
    )
    change = VARIANTS[variant]
    if change:
        base = base.with_changes(grains=change)
        if "stiffness_normal_N_per_m" in change:
            base = base.with_changes(numerics={"dt_s": STIFF_DT_S})
    s = shape.scenario(base, name)
    if rules.grow_time_s is not None:
        s = s.with_changes(intruder={"grow_time_s": rules.grow_time_s})
    bed = {"seed": replica, "max_settle_time_s": 3.0}
    if slowest_m_per_s is not None:
        bed["settle_speed_m_per_s"] = min(1e-3, 0.1 * slowest_m_per_s)
    if rules.bed_settle_speed_m_per_s is not None:
        bed["settle_speed_m_per_s"] = rules.bed_settle_speed_m_per_s
    if rules.bed_settle_kinetic_fraction is not None:
        bed["settle_kinetic_fraction"] = rules.bed_settle_kinetic_fraction
    return s.with_changes(bed=bed)


def shared_settle(base: Scenario, slowest_m_per_s: float) -> Scenario:
    """Every run of the bed settles around the intruder to the criterion of its slowest
    (``motion.settle_reference_speed_m_per_s``): the runs at every speed start from one
    settled state, which the experiment settles once and caches (the depth and fluidised
    studies; 2026-12-18, when the depth runs' resettling of a 77,520-grain bed was 85 %
    of a run at Fr 3: 0.49 and 0.67 s of the 0.58 and 0.75 s simulated)."""
    return base.with_changes(motion={"settle_reference_speed_m_per_s": slowest_m_per_s})


def steady_scenario(
    rules: BedRules, base: Scenario, fr: float, name: str, travel_D: float | None = None
) -> Scenario:
    """A steady run at ``fr`` (adaptive, or the scale's fixed travel; ``travel_D``
    intruder diameters if given)."""
    D = base.intruder.diameter_m
    room = base.bed.length_x_m - 2 * D  # beyond it the intruder meets its own wake
    v = base.velocity_for_froude(fr)
    motion = {"kind": "steady", "velocity_m_per_s": v}
    # a sample at least every twentieth of a grain diameter travelled (Fr = 10: every 7)
    every = int(
        min(
            rules.record_every_steps,
            max(1, round(0.05 * base.grains.diameter_m / (v * base.numerics.dt_s))),
        )
    )
    if every != base.output.record_every_steps:
        base = base.with_changes(output={"record_every_steps": every})
    if rules.travel_D_fixed is not None:
        motion.update(travel_m=rules.travel_D_fixed * D)
    else:
        top = min(rules.max_travel_D * D, room)
        motion.update(
            travel_m=top,
            steady_error_fraction=rules.steady_error_fraction,
            min_travel_m=min(rules.min_travel_D * D, top),
        )
    s = base.with_changes(name=name, motion=motion)
    if travel_D is not None:
        s = s.with_changes(motion={"travel_m": travel_D * D})
    return s


def steady_run(
    rules: BedRules,
    base: Scenario,
    study: str,
    fr: float,
    name: str,
    label: str,
    params: dict,
    travel_D: float | None = None,
    variant: str = "baseline",
) -> Run:
    """A steady run at ``fr`` (:func:`steady_scenario`) labelled ``label``, its params
    ``froude``, ``acceleration`` 0, ``kind`` "steady" and ``params``."""
    return Run(
        study,
        variant,
        label,
        steady_scenario(rules, base, fr, name, travel_D),
        {"froude": fr, "acceleration": 0.0, "kind": "steady", **params},
    )


def sampling_every(base: Scenario, rules: BedRules, a: float) -> int:
    """Record often enough that Fr changes by at most 0.002 between samples."""
    dfr_per_step = base.froude(abs(a) * base.numerics.dt_s)
    return int(min(rules.record_every_steps, max(1, 0.002 / dfr_per_step)))


def ramp_runs(
    rules: BedRules,
    base: Scenario,
    rep: int,
    variant: str,
    accelerations,
    decelerations,
    froude_range: tuple[float, float],
    study: str,
    params=None,
    label_prefix: str = "",
) -> list[Run]:
    """Accelerating runs (over ``froude_range``, capped by the box) and decelerating runs
    (Fr from -> to), each after a steady lead-in of ``lead_in_D`` at its first speed and
    ending a tenth of a diameter after its ramp (or where the box ends); ``params`` added
    to each run's."""
    D = base.intruder.diameter_m
    lead = rules.lead_in_D * D
    room = base.bed.length_x_m - 2 * D
    runs = []
    fr_a, fr_b = froude_range
    plans = [(fr_a, fr_b, a) for a in accelerations] + [
        (f0, f1, -abs(a)) for f0, f1, a in decelerations
    ]
    for fr0, fr1, a in plans:
        v0, v1 = base.velocity_for_froude(fr0), base.velocity_for_froude(fr1)
        ramp = (v1**2 - v0**2) / (2 * a)
        travel = min(lead + ramp + 0.1 * D, room)
        if travel <= lead:
            raise ConfigError("lead_in_D", rules.lead_in_D, "leaves no room for the ramp")
        kind = "accelerating" if a > 0 else "decelerating"
        name = f"{base.name}-{kind}-a{abs(a):g}-Fr{fr0:g}-{fr1:g}"
        s = base.with_changes(
            name=name,
            motion={
                "kind": "accelerating",
                "initial_velocity_m_per_s": v0,
                "acceleration_m_per_s2": a,
                "final_velocity_m_per_s": v1,
                "lead_in_m": lead,
                "travel_m": travel,
            },
            output={"ramp_record_every_steps": sampling_every(base, rules, a)},
        )
        runs.append(
            Run(
                study,
                variant,
                f"{label_prefix}{kind} {abs(a):g} m/s2, Fr {fr0:g} -> {fr1:g}",
                s,
                {
                    "acceleration": a,
                    "initial_froude": fr0,
                    "final_froude": fr1,
                    "lead_in_D": rules.lead_in_D,
                    "replica": rep,
                    "kind": kind,
                    **(params or {}),
                },
            )
        )
    return runs


def steady_and_ramps(
    rules: BedRules,
    base: Scenario,
    study: str,
    rep: int,
    froudes,
    accelerations,
    froude_range: tuple[float, float],
    info: dict,
    label: str,
    travel_D: float | None = None,
    steady_name: str | None = None,
) -> list[Run]:
    """The runs of one bed (``base``) of a study that compares conditions: steady runs at
    each of ``froudes`` (named ``steady_name``, the bed's by default, plus
    ``-steady-Fr<fr>``; ``travel_D`` diameters if given) labelled "``label``, Fr = ...",
    then ramps at ``accelerations`` over ``froude_range`` (:func:`ramp_runs`); ``info``
    in every run's params."""
    out = [
        steady_run(
            rules,
            base,
            study,
            fr,
            f"{steady_name or base.name}-steady-Fr{fr:g}",
            f"{label}, Fr = {fr:g}",
            info,
            travel_D,
        )
        for fr in froudes
    ]
    return out + ramp_runs(
        rules,
        base,
        rep,
        "baseline",
        accelerations,
        (),
        froude_range,
        study,
        params=info,
        label_prefix=f"{label}, ",
    )
