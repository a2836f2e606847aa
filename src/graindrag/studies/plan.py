"""Which runs each study makes, at each scale.

A study is a list of :class:`Run`: a scenario plus what it stands for (its study,
its material variant, its Froude number, acceleration or speed).  The scales:

========  ==================================================================
tiny      the ``tiny`` bed (26 x 26 x 10 d_p, ~7,900 grains); short runs, few
          points: a smoke test of every study, run in CI (minutes).
small     the ``small`` bed (48 x 26 x 24 d_p, ~34,000 grains); enough points
          for every figure and fit; about an hour or two on 2 cores.
thesis    the thesis's 160 x 65 x 40 d_p bed (~480,000 grains) and its
          80 x 80 x 140 d_p vertical bed, every Froude number and acceleration
          (days on a workstation; meant for a cluster or a GPU).
========  ==================================================================

Choices made where the thesis is silent, and said again in the report:

* accelerating runs start from Fr = 0.01 (as the thesis) and run until Fr reaches
  ``unsteady_froude_max`` or the intruder has covered the periodic length less two
  intruder diameters, whichever is first, but at least ``travel_D`` diameters;
* F_steady(Fr) for F' comes from the steady runs of the same material (plateau
  below Fr = 1, straight line above: ``analysis.steady_fit``);
* parametric variants change one property of the *grains* (the intruder keeps its
  Table 3-3 values), and each pours its own bed at every scale (the packing of
  friction 0.5 is not that of friction 0.2).  The stiff variant (k_n = 8000 N/m) runs
  at dt = 3e-6 s (12 steps per contact; 1e-5 s would give 3.7).
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError
from graindrag.scenario import MaterialSpec, Scenario, preset

STUDIES = ("steady", "vertical", "unsteady", "parametric")
#: the studies behind the answer (issue 13): see ``finite_size_runs``, ``insertion_runs``
#: and ``answer_runs``
ANSWER_STUDIES = ("finite-size", "insertion", "answer", "depth", "fluidised", "intruders")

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


@dataclass(frozen=True)
class Scale:
    name: str
    bed_preset: str
    steady_froude: tuple[float, ...]
    travel_D: float                          # travel of steady runs, intruder diameters
    accelerations_m_per_s2: tuple[float, ...]
    parametric_accelerations_m_per_s2: tuple[float, ...]
    parametric_steady_froude: tuple[float, ...]
    vertical_bed_d: tuple[float, float, float]    # length x, length z, height in d_p
    vertical_speeds_m_per_s: tuple[float, ...]
    repour_variants: bool
    initial_froude: float = 0.01
    unsteady_froude_max: float = 1.5
    settle_time_s: float = 0.02
    settle_speed_fraction: float = 0.1  # motion.settle_speed_fraction (0: settle_time_s only)
    record_every_steps: int = 100
    vertical_record_every_steps: int = 50
    # the beds' settle criterion (None: the scenario's defaults, 1e-6 m_p g d_p and 1 mm/s)
    bed_settle_kinetic_fraction: float | None = None
    bed_settle_speed_m_per_s: float | None = None
    # the runs of one bed (and one intruder placement) start from one immersion, settled
    # once and cached (``motion.settle_reference_speed_m_per_s`` = the initial Froude
    # number's speed); only where the settle does not depend on the run's own speed
    # (``settle_speed_fraction`` 0): there the shared state is the one each run would settle
    shared_immersion: bool = False


SCALES = {
    "tiny": Scale("tiny", "tiny", steady_froude=(0.3, 1.0, 3.0), travel_D=0.3,
                  # (CI time: the baseline's a = 1 ramp, the scale's slowest, and the
                  # variants' Fr = 1 runs left out)
                  accelerations_m_per_s2=(5.0, 10.0),
                  # one acceleration per variant (its a = 1 run, ~17,500 steps, was the
                  # slowest of the scale's runs)
                  parametric_accelerations_m_per_s2=(10.0,),
                  parametric_steady_froude=(3.0,),
                  # (0.4 m/s: the push at 0.1 m/s was the scale's slowest run, 76 s, and
                  # 0.2 m/s the next, 20 % of the scale's particle-steps: CI time)
                  vertical_bed_d=(26, 26, 16), vertical_speeds_m_per_s=(0.4,),
                  repour_variants=True, unsteady_froude_max=1.0, settle_time_s=0.005,
                  record_every_steps=50, vertical_record_every_steps=25,
                  # a smoke test of the pipeline: the immersed bed settles for
                  # settle_time_s only (to 10 % of a Fr = 0.01 intruder, 0.086 mm/s, would
                  # take ~0.4 s of settling per accelerating run)
                  settle_speed_fraction=0.0,
                  # the smoke test's beds settle to 1e-5 m_p g d_p and 3 mm/s: 20,000
                  # steps instead of 28,000 for the same packing (0.5998 both); the
                  # intruder keeps the default 0.05 s growth (grown in 0.01 - 0.03 s it
                  # left a void or a pushed bed: F* = 0 or -220 over the first 0.02 Fr)
                  bed_settle_kinetic_fraction=1e-5, bed_settle_speed_m_per_s=3e-3,
                  # the growth (5,500 of a run's 5,750-10,300 steps, 18,300 of the stiff
                  # variant's) once per bed: the baseline's five runs and each variant's
                  # two start from one immersion (CI time)
                  shared_immersion=True),
    "small": Scale("small", "small", steady_froude=(0.03, 0.1, 0.3, 1.0, 3.0, 10.0),
                   travel_D=1.0, accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
                   parametric_accelerations_m_per_s2=(1.0, 10.0),
                   parametric_steady_froude=(0.3, 1.0, 3.0),
                   vertical_bed_d=(26, 26, 40), vertical_speeds_m_per_s=(0.05, 0.2),
                   repour_variants=True),
    "thesis": Scale("thesis", "thesis",
                    steady_froude=(0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0), travel_D=1.0,
                    accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
                    parametric_accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
                    parametric_steady_froude=(0.01, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0),
                    vertical_bed_d=(80, 80, 140), vertical_speeds_m_per_s=(0.05, 0.1, 0.2, 0.5),
                    repour_variants=True),
}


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
        return dict(key=self.key, study=self.study, variant=self.variant, label=self.label,
                    params=self.params, scenario_toml=self.scenario.to_toml())


def scale(name: str) -> Scale:
    if name not in SCALES:
        raise ConfigError("scale", name, f"must be one of {sorted(SCALES)}")
    return SCALES[name]


def base_scenario(sc: Scale) -> Scenario:
    base = preset(sc.bed_preset)
    changes = dict(motion={"settle_time_s": sc.settle_time_s,
                           "settle_speed_fraction": sc.settle_speed_fraction},
                   output={"record_every_steps": sc.record_every_steps,
                           "checkpoint_every_s": 120.0})
    bed = {k: v for k, v in (("settle_kinetic_fraction", sc.bed_settle_kinetic_fraction),
                             ("settle_speed_m_per_s", sc.bed_settle_speed_m_per_s))
           if v is not None}
    if bed:
        changes["bed"] = bed
    if sc.shared_immersion:
        if sc.settle_speed_fraction != 0:
            raise ConfigError("shared_immersion", True, "the settle would depend on each "
                              "run's speed (settle_speed_fraction > 0)")
        changes["motion"]["settle_reference_speed_m_per_s"] = \
            base.velocity_for_froude(sc.initial_froude)
    return base.with_changes(**changes)


def variant_scenario(sc: Scale, variant: str) -> Scenario:
    base = base_scenario(sc)
    change = VARIANTS[variant]
    if not change:
        return base
    sections = {"grains": change}
    if not sc.repour_variants:
        sections["bed"] = {"pour_material": base.grains.model_dump(
            include=set(MaterialSpec.model_fields))}
    if "stiffness_normal_N_per_m" in change:
        sections["numerics"] = {"dt_s": STIFF_DT_S}
        if not sc.repour_variants:
            sections["bed"]["pour_dt_s"] = base.numerics.dt_s
    return base.with_changes(name=f"{base.name}-{_slug(variant)}", **sections)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").replace("--", "-")


def steady_runs(sc: Scale, variant="baseline", froude=None, study="steady") -> list[Run]:
    base = variant_scenario(sc, variant)
    D = base.intruder.diameter_m
    runs = []
    for fr in froude or sc.steady_froude:
        v = base.velocity_for_froude(fr)
        s = base.with_changes(name=f"{base.name}-steady-Fr{fr:g}",
                              motion={"kind": "steady", "velocity_m_per_s": v,
                                      "travel_m": sc.travel_D * D})
        runs.append(Run(study, variant, f"Fr = {fr:g}", s, {"froude": fr, "acceleration": 0.0}))
    return runs


def accelerating_runs(sc: Scale, variant="baseline", accelerations=None,
                      study="unsteady", lead_in_D: float = 0.0) -> list[Run]:
    """Accelerating runs from Fr = initial_froude; with ``lead_in_D`` > 0 the intruder
    first moves that many diameters at the initial speed (a steady lead-in, so that the
    acceleration starts from an established drag rather than from rest)."""
    base = variant_scenario(sc, variant)
    D = base.intruder.diameter_m
    v0 = base.velocity_for_froude(sc.initial_froude)
    v1 = base.velocity_for_froude(sc.unsteady_froude_max)
    lead = lead_in_D * D
    cap = base.bed.length_x_m - 2 * D - lead
    if cap <= 0:
        raise ConfigError("lead_in_D", lead_in_D, "leaves no room to accelerate in the box")
    runs = []
    for a in accelerations or sc.accelerations_m_per_s2:
        travel = min(max((v1**2 - v0**2) / (2 * a), sc.travel_D * D), cap) + lead
        # sample often enough that Fr grows by at most 0.002 between samples
        dfr_per_step = base.froude(a * base.numerics.dt_s)
        every = int(min(sc.record_every_steps, max(1, 0.002 / dfr_per_step)))
        s = base.with_changes(name=f"{base.name}-accelerating-a{a:g}",
                              motion={"kind": "accelerating", "initial_velocity_m_per_s": v0,
                                      "acceleration_m_per_s2": a, "travel_m": travel,
                                      "lead_in_m": lead},
                              output={"record_every_steps": every})
        runs.append(Run(study, variant, f"a = {a:g} m/s2", s,
                        {"acceleration": a, "initial_froude": sc.initial_froude,
                         "lead_in_D": lead_in_D}))
    return runs


def vertical_runs(sc: Scale) -> list[Run]:
    base = base_scenario(sc)
    d, D = base.grains.diameter_m, base.intruder.diameter_m
    lx, lz, h = (f * d for f in sc.vertical_bed_d)
    runs = []
    for v in sc.vertical_speeds_m_per_s:
        # from resting on the surface down to one grain diameter above the floor
        travel = h - D - d
        s = base.with_changes(
            name=f"{base.name}-vertical-v{v:g}",
            bed={"length_x_m": lx, "length_z_m": lz, "height_m": h},
            intruder={"depth_m": 0.5 * D},
            motion={"kind": "vertical", "velocity_m_per_s": v, "travel_m": travel},
            output={"record_every_steps": sc.vertical_record_every_steps})
        runs.append(Run("vertical", "baseline", f"v = {v:g} m/s", s, {"velocity": v}))
    return runs


def for_backend(runs: list[Run], backend: str) -> list[Run]:
    """The runs as a backend runs them: LAMMPS has one gamma_n for all pairs, inserts by
    deleting and settles for a fixed time, so its runs are the scenarios as
    ``lammps_backend.as_lammps_runs_it`` makes them (with keys of their own); graindrag
    runs them as they are."""
    if backend == "graindrag":
        return runs
    if backend != "lammps":
        raise ConfigError("backend", backend, "must be 'graindrag' or 'lammps'")
    from graindrag.lammps_backend import as_lammps_runs_it

    return [Run(r.study, r.variant, r.label, as_lammps_runs_it(r.scenario), r.params)
            for r in runs]


def on_device(runs: list[Run], device: str) -> list[Run]:
    """The runs on another ``numerics.device`` ("cpu" or "cuda")."""
    if device not in ("cpu", "cuda"):
        raise ConfigError("device", device, "must be 'cpu' or 'cuda'")
    return _with_numerics(runs, device=device)


def _with_numerics(runs: list[Run], **numerics) -> list[Run]:
    return [Run(r.study, r.variant, r.label, r.scenario.with_changes(numerics=numerics),
                r.params) for r in runs]


def plan(study: str, scale_name: str, lead_in_D: float = 0.0,
         replicas: int | None = None) -> list[Run]:
    """Every run of a study (``steady``, ``vertical``, ``unsteady``, ``parametric``,
    ``thesis`` = all; or one behind the answer: ``finite-size``, ``insertion``,
    ``answer``) at a scale (duplicates share a key and run once); ``lead_in_D``
    gives the thesis studies' accelerating runs a steady lead-in of that many intruder
    diameters; ``replicas``: independent beds per run of the answer's studies."""
    from graindrag.studies.registry import STUDY_MODULES  # they import this module's builders

    if study in STUDY_MODULES:
        if lead_in_D:
            raise ConfigError("lead_in", lead_in_D, f"the {study} study sets its own lead-ins")
        if replicas is not None and replicas < 1:
            raise ConfigError("replicas", replicas, "must be >= 1")
        return STUDY_MODULES[study]().runs(scale_name, replicas)
    if study in ANSWER_STUDIES:
        if lead_in_D:
            raise ConfigError("lead_in", lead_in_D, f"the {study} study sets its own lead-ins")
        if replicas is not None and replicas < 1:
            raise ConfigError("replicas", replicas, "must be >= 1")
        return {"finite-size": finite_size_runs, "insertion": insertion_runs,
                "answer": answer_runs, "depth": depth_runs,
                "fluidised": fluidised_runs,
                "intruders": intruders_runs}[study](scale_name, replicas)
    if replicas not in (None, 1):
        raise ConfigError("replicas", replicas, f"the {study} study has one bed per run "
                          f"(replicas are for {list(ANSWER_STUDIES)})")
    sc = scale(scale_name)
    names = STUDIES if study == "thesis" else (study,)
    for n in names:
        if n not in STUDIES:
            raise ConfigError("study", study, f"must be one of "
                              f"{[*STUDIES, 'thesis', *ANSWER_STUDIES]}")
    runs: list[Run] = []
    for n in names:
        if n == "steady":
            runs += steady_runs(sc)
        elif n == "vertical":
            runs += vertical_runs(sc)
        elif n == "unsteady":
            runs += accelerating_runs(sc, lead_in_D=lead_in_D) + steady_runs(sc, study="unsteady")
        elif n == "parametric":
            for variant in VARIANTS:
                runs += accelerating_runs(sc, variant, sc.parametric_accelerations_m_per_s2,
                                          study="parametric", lead_in_D=lead_in_D)
                runs += steady_runs(sc, variant, sc.parametric_steady_froude,
                                    study="parametric")
    return runs


# ============================================================ the answer (issue 13)
#: the four dimensions of a bed grown one at a time in the finite-size study
DIMENSIONS = ("length", "width", "below", "cover")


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
        vals = dict(length_d=self.length_d, width_d=self.width_d, below_d=self.below_d,
                    cover_d=self.cover_d)
        vals[f"{dimension}_d"] *= factor
        return BedShape(**vals)

    def scenario(self, base: Scenario, name: str) -> Scenario:
        d, D = base.grains.diameter_m, base.intruder.diameter_m
        height = (self.below_d + self.cover_d) * d + D
        return base.with_changes(
            name=name, bed={"length_x_m": self.length_d * d, "length_z_m": self.width_d * d,
                            "height_m": height},
            intruder={"depth_m": self.cover_d * d + 0.5 * D})

    def describe(self) -> dict:
        return dict(length_d=self.length_d, width_d=self.width_d, below_d=self.below_d,
                    cover_d=self.cover_d)


@dataclass(frozen=True)
class AnswerScale:
    """How big the studies behind the answer are.

    ``fs_*``: the finite-size study (steady F* at ``fs_froude`` while one dimension at a
    time grows by ``fs_factors`` from ``fs_base``); ``bed``: the bed every other run
    uses (the ``standard`` bed the finite-size table chose, or at ``tiny`` scale a
    smoke-test bed); steady runs go on until their batch-means error is below
    ``steady_error_fraction`` of the mean or ``max_travel_D`` (at least ``min_travel_D``).
    """

    name: str
    fs_base: BedShape
    fs_factors: tuple[float, ...]
    fs_froude: tuple[float, ...]
    bed: BedShape
    replicas: int
    steady_froude: tuple[float, ...]
    accelerations_m_per_s2: tuple[float, ...]
    decelerations: tuple[tuple[float, float, float], ...]  # (Fr from, Fr to, |a| m/s2)
    lead_in_D: float
    insertion_froude: float
    variants: tuple[str, ...]
    variant_froude: tuple[float, ...]
    variant_accelerations_m_per_s2: tuple[float, ...]
    vertical_widths_d: tuple[float, ...]
    vertical_height_d: float
    vertical_speed_m_per_s: float
    steady_error_fraction: float = 0.02
    min_travel_D: float = 1.0
    max_travel_D: float = 4.0
    settle_time_s: float = 0.02
    record_every_steps: int = 100
    initial_froude: float = 0.01
    final_froude: float = 1.5
    travel_D_fixed: float | None = None  # tiny: every run this far, whatever its error
    with_parts: bool = True  # the answer study holds the finite-size and insertion runs
    grow_time_s: float | None = None  # the intruder's growth (None: the scenario default)
    settle_speed_fraction: float = 0.1  # 0 at tiny: a smoke test settles for settle_time_s
    # factors beyond ``fs_factors`` for some dimensions: where the table had not passed
    fs_extra: tuple[tuple[str, tuple[float, ...]], ...] = ()
    # fewer replicas for some runs of the answer study: (name, n) keeps the replicas
    # 0..n-1 of the runs whose "variant: label" is name, or of every run of a variant
    # when name is "variant:" (n = 0 drops them);
    # dropping runs leaves the others' digests, and so their finished results, as they are
    replica_limits: tuple[tuple[str, int], ...] = ()
    # the future-work studies' (depth, fluidised, intruders) independent beds (None: replicas)
    future_work_replicas: int | None = None
    # the depth study (the thesis's future work): one bed of ``depth_height_d`` (the
    # ``bed``'s length and width), the intruder's top ``depth_covers_d`` below the surface;
    # steady runs at ``depth_froude`` at every depth, and at ``depth_ramp_covers_d`` also
    # at ``depth_ramp_froude`` (F_steady over the ramp) and ramps at
    # ``depth_accelerations_m_per_s2`` over ``depth_ramp_froude_range``
    depth_height_d: float = 0.0
    depth_covers_d: tuple[float, ...] = ()
    depth_froude: tuple[float, ...] = (0.3, 3.0)
    depth_ramp_covers_d: tuple[float, ...] = ()
    depth_ramp_froude: tuple[float, ...] = ()
    depth_accelerations_m_per_s2: tuple[float, ...] = ()
    depth_ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    depth_travel_D: float | None = None  # the steady runs' fixed travel (None: as the scale's)
    # the fluidised study (the thesis's future work): in the scale's ``bed``, the bed as
    # poured ("none"), vertically vibrated at each ``fluid_gammas`` (at
    # ``fluid_frequency_hz``) and blown through by a gas at each ``fluid_u_over_umf`` (of
    # the ``fluid_drag_law``'s U_mf at a nominal bulk packing of 0.6; the runs report it at
    # the bed's measured one); steady runs at ``fluid_froude`` and ramps at
    # ``fluid_accelerations_m_per_s2`` over ``fluid_ramp_froude_range`` in each; the
    # vibration or gas on for ``fluid_time_s`` before the intruder moves
    fluid_gammas: tuple[float, ...] = ()
    fluid_u_over_umf: tuple[float, ...] = ()
    fluid_frequency_hz: float = 50.0
    fluid_drag_law: str = "di_felice"
    fluid_froude: tuple[float, ...] = (0.3, 3.0)
    fluid_accelerations_m_per_s2: tuple[float, ...] = ()
    fluid_ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    fluid_time_s: float = 0.1
    fluid_travel_D: float | None = None  # the steady runs' fixed travel (None: as the scale's)
    # the intruders study (the thesis's future work): a second intruder beside the first
    # (``intr_side_D``: centre spacings across the motion, in D), behind it
    # (``intr_tandem_D``: along), and staggered ((spacing in D, angle from the motion in
    # degrees) in ``intr_staggered``); each pair in the scale's bed lengthened or widened
    # by the spacing (so that each intruder's periodic image on its far side is as far as
    # the single intruder's); steady runs at ``intr_froude``, ramps at
    # ``intr_accelerations_m_per_s2`` of the single intruder and of the closest side-by-side
    # pair; the single intruder in the scale's bed is the reference
    intr_side_D: tuple[float, ...] = ()
    intr_tandem_D: tuple[float, ...] = ()
    intr_staggered: tuple[tuple[float, float], ...] = ()
    intr_froude: tuple[float, ...] = (0.3, 3.0)
    intr_accelerations_m_per_s2: tuple[float, ...] = ()
    intr_ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    intr_travel_D: float | None = None
    # the beds' settle criterion (None: 1e-6 m_p g d_p, and 1 mm/s or 10 % of the slowest
    # starting speed the bed serves)
    bed_settle_kinetic_fraction: float | None = None
    bed_settle_speed_m_per_s: float | None = None

    def fs_factors_of(self, dimension: str) -> tuple[float, ...]:
        """The factors the finite-size study grows ``dimension`` by."""
        return self.fs_factors + dict(self.fs_extra).get(dimension, ())


ANSWER_SCALES = {
    "tiny": AnswerScale(
        # the finite-size study's base is the smoke tests' bed, and the intruders study's
        # pairs widen and lengthen it as the finite-size study grows it (2.5 D across, 2.6 D
        # along: 1.5 x 25 and 1.5 x 26 d_p): the four beds of the fluidised, intruders and
        # finite-size studies are one set, poured once where the tests share a bed cache
        "tiny", fs_base=BedShape(26, 25, 2, 2), fs_factors=(1.0, 1.5), fs_froude=(0.3, 3.0),
        bed=BedShape(26, 25, 2, 2), replicas=1, steady_froude=(0.3, 1.0, 3.0),
        accelerations_m_per_s2=(10.0,), decelerations=((1.5, 0.3, 10.0),), lead_in_D=0.2,
        insertion_froude=1.0, variants=("baseline",), variant_froude=(),
        variant_accelerations_m_per_s2=(), vertical_widths_d=(25,), vertical_height_d=12,
        vertical_speed_m_per_s=0.2, settle_time_s=0.005, record_every_steps=50,
        initial_froude=0.3, final_froude=1.5, travel_D_fixed=0.3, grow_time_s=0.01,
        settle_speed_fraction=0.0, depth_height_d=13, depth_covers_d=(1, 5),
        depth_travel_D=0.6,  # 0.3 D from rest is not steady by MSER: nothing to fit
        # Fr 1 and 3, the ramp between them (Fr 0.3's runs were the scale's slowest)
        depth_froude=(1.0, 3.0), depth_ramp_covers_d=(1, 5), depth_ramp_froude=(),
        depth_ramp_froude_range=(1.0, 3.0), depth_accelerations_m_per_s2=(10.0,),
        # the smoke tests' beds settle to 1e-5 m_p g d_p and 3 mm/s (as the thesis tiny's)
        bed_settle_kinetic_fraction=1e-5, bed_settle_speed_m_per_s=3e-3,
        # the fluidised study's steady runs 0.6 D (0.3 D is not steady by MSER) at Fr 1 and
        # 3, the ramp between them: the cheapest speeds that give both
        fluid_gammas=(2.0,), fluid_u_over_umf=(0.8,), fluid_froude=(1.0, 3.0),
        fluid_accelerations_m_per_s2=(10.0,), fluid_ramp_froude_range=(1.0, 3.0),
        fluid_time_s=0.02, fluid_travel_D=0.6,
        # (Fr 3 only: the Fr 1 runs were three quarters of the smoke run's steps; CI time)
        intr_side_D=(2.5,), intr_tandem_D=(2.6,), intr_froude=(3.0,),
        intr_travel_D=0.6),
    "standard": AnswerScale(
        "standard", fs_base=BedShape(30, 25, 5, 5), fs_factors=(1.0, 1.5, 2.25),
        # the bed: the finite-size table's choice (the scenario preset "standard")
        fs_froude=(0.3, 3.0), bed=BedShape(45, 37.5, 5, 11.25), replicas=3,
        steady_froude=(0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0),
        accelerations_m_per_s2=(0.1, 1.0, 10.0),
        decelerations=((1.5, 0.01, 1.0), (1.5, 0.01, 10.0)), lead_in_D=0.5,
        # cut to the issue's ~20 CPU-hours (2026-12-17, after 79 runs had finished): the
        # ramps start at Fr 0.1 (a 0.5 D lead-in at Fr 0.01 is 1.4 CPU-h a run, the ramp
        # itself minutes); no steady run at Fr 0.01 (2.9-11.5 CPU-h each) and one at 0.03;
        # the friction variants on two beds, the 60 d_p vertical bed on one. The beds
        # still settle for Fr 0.01 (the decelerations end there), so no finished run's
        # digest changed
        initial_froude=0.1,
        replica_limits=(("baseline: steady Fr = 0.01", 0), ("baseline: steady Fr = 0.03", 1),
                        ("friction 0.1:", 2), ("friction 0.5:", 2),
                        ("baseline: vertical, width 60 d_p", 1)),
        insertion_froude=0.3, variants=("baseline", "friction 0.1", "friction 0.5"),
        variant_froude=(0.1, 1.0, 3.0), variant_accelerations_m_per_s2=(10.0,),
        vertical_widths_d=(25, 40, 60), vertical_height_d=40, vertical_speed_m_per_s=0.1,
        # the first table (2026-12-17): the width's steps at Fr 0.3 (-4.8 +- 4.0 %, +5.9 +-
        # 4.4 %) and the cover's second (F*/z +12.5 +- 3.6 % at Fr 0.3) did not pass; with
        # these levels every step from width 37.5 and cover 11.25 d_p on passes
        fs_extra=(("width", (3.375,)), ("cover", (3.375,))),
        # from just submerged (top 1 d_p under the surface) to 5 d_p above the floor of a
        # 40 d_p bed (the thesis's depth)
        # the future-work studies cut to ~5 h each on 2 cores (2026-12-17, before any had
        # run; the finite-size study's adaptive runs went 1.4 D on average at Fr 0.3 and
        # the whole 4 D at Fr 3): two beds each, fewer depths, conditions and spacings
        future_work_replicas=2,
        depth_height_d=40, depth_covers_d=(1, 2.5, 5, 10, 20, 30),
        depth_ramp_covers_d=(2.5, 20), depth_ramp_froude=(0.5, 1.0, 1.5),
        depth_accelerations_m_per_s2=(1.0, 10.0),
        fluid_gammas=(0.5, 2.0, 3.0), fluid_u_over_umf=(0.4, 0.8, 1.2),
        fluid_froude=(0.3, 0.5, 1.0, 1.5, 3.0), fluid_accelerations_m_per_s2=(10.0,),
        intr_side_D=(1.2, 1.5, 2.0, 3.0, 5.0), intr_tandem_D=(1.5, 2.0, 3.0),
        intr_staggered=((2.0, 45.0),), intr_froude=(0.3, 3.0),
        intr_accelerations_m_per_s2=(10.0,)),
    # a first measurement of the added mass in the finite-size study's base bed (not yet
    # proven free of finite-size effects), over Fr 0.3 - 1.5, where runs are cheap: the
    # sign both ways (accelerating 1 and 10 m/s^2 from Fr 0.3, decelerating back to it)
    "quick": AnswerScale(
        "quick", fs_base=BedShape(30, 25, 5, 5), fs_factors=(1.0, 1.5, 2.25),
        fs_froude=(0.3, 3.0), bed=BedShape(30, 25, 5, 5), replicas=3,
        steady_froude=(0.3, 0.5, 1.0, 1.5, 2.0, 3.0), accelerations_m_per_s2=(1.0, 10.0),
        decelerations=((1.5, 0.3, 1.0), (1.5, 0.3, 10.0)), lead_in_D=0.5,
        insertion_froude=0.3, variants=("baseline",), variant_froude=(),
        variant_accelerations_m_per_s2=(), vertical_widths_d=(), vertical_height_d=40,
        vertical_speed_m_per_s=0.1, initial_froude=0.3, final_froude=1.5, with_parts=False),
}


def answer_scale(name: str) -> AnswerScale:
    if name not in ANSWER_SCALES:
        raise ConfigError("scale", name, f"must be one of {sorted(ANSWER_SCALES)} for the "
                          f"studies {list(ANSWER_STUDIES)}")
    return ANSWER_SCALES[name]


def _answer_base(sc: AnswerScale, shape: BedShape, name: str, replica: int,
                 variant: str = "baseline", slowest_m_per_s: float | None = None) -> Scenario:
    """The scenario of one bed: the thesis's materials (friction 0.2, Table 3-2) with
    the variant's change, seed = replica; the bed settles until every grain is slower
    than 10 % of the slowest starting speed it serves (or 1 mm/s, if that is slower)."""
    base = preset("tiny").with_changes(
        motion={"settle_time_s": sc.settle_time_s,
                "settle_speed_fraction": sc.settle_speed_fraction},
        output={"record_every_steps": sc.record_every_steps, "checkpoint_every_s": 120.0,
                "end_frame": "slice"})
    change = VARIANTS[variant]
    if change:
        base = base.with_changes(grains=change)
        if "stiffness_normal_N_per_m" in change:
            base = base.with_changes(numerics={"dt_s": STIFF_DT_S})
    s = shape.scenario(base, name)
    if sc.grow_time_s is not None:
        s = s.with_changes(intruder={"grow_time_s": sc.grow_time_s})
    bed = {"seed": replica, "max_settle_time_s": 3.0}
    if slowest_m_per_s is not None:
        bed["settle_speed_m_per_s"] = min(1e-3, 0.1 * slowest_m_per_s)
    if sc.bed_settle_speed_m_per_s is not None:
        bed["settle_speed_m_per_s"] = sc.bed_settle_speed_m_per_s
    if sc.bed_settle_kinetic_fraction is not None:
        bed["settle_kinetic_fraction"] = sc.bed_settle_kinetic_fraction
    return s.with_changes(bed=bed)


def _shared_settle(base: Scenario, slowest_m_per_s: float) -> Scenario:
    """Every run of the bed settles around the intruder to the criterion of its slowest
    (``motion.settle_reference_speed_m_per_s``): the runs at every speed start from one
    settled state, which the experiment settles once and caches (the depth and fluidised
    studies; 2026-12-18, when the depth runs' resettling of a 77,520-grain bed was 85 %
    of a run at Fr 3: 0.49 and 0.67 s of the 0.58 and 0.75 s simulated)."""
    return base.with_changes(motion={"settle_reference_speed_m_per_s": slowest_m_per_s})


def _steady(sc: AnswerScale, base: Scenario, fr: float, name: str,
            travel_D: float | None = None) -> Scenario:
    """A steady run at ``fr`` (adaptive, or the scale's fixed travel; ``travel_D``
    intruder diameters if given)."""
    D = base.intruder.diameter_m
    room = base.bed.length_x_m - 2 * D  # beyond it the intruder meets its own wake
    v = base.velocity_for_froude(fr)
    motion = {"kind": "steady", "velocity_m_per_s": v}
    # a sample at least every twentieth of a grain diameter travelled (Fr = 10: every 7)
    every = int(min(sc.record_every_steps,
                    max(1, round(0.05 * base.grains.diameter_m / (v * base.numerics.dt_s)))))
    if every != base.output.record_every_steps:
        base = base.with_changes(output={"record_every_steps": every})
    if sc.travel_D_fixed is not None:
        motion.update(travel_m=sc.travel_D_fixed * D)
    else:
        top = min(sc.max_travel_D * D, room)
        motion.update(travel_m=top, steady_error_fraction=sc.steady_error_fraction,
                      min_travel_m=min(sc.min_travel_D * D, top))
    s = base.with_changes(name=name, motion=motion)
    if travel_D is not None:
        s = s.with_changes(motion={"travel_m": travel_D * D})
    return s


def finite_size_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Steady runs at the scale's quasi-static and inertial Froude numbers in the base bed
    and in beds with one dimension grown by each factor; ``replicas`` independent beds
    (seeds) of each."""
    sc = answer_scale(scale_name)
    runs = []
    for rep in range(replicas or sc.replicas):
        for dim in DIMENSIONS:
            for f in sc.fs_factors_of(dim):
                shape = sc.fs_base.grown(dim, f)
                slow = min(sc.fs_froude)
                for fr in sc.fs_froude:
                    tag = f"{dim}x{f:g}" if f != 1.0 else "base"  # one base bed for all
                    name = f"fs-{tag}-Fr{fr:g}-r{rep}"
                    base = _answer_base(sc, shape, name, rep,
                                        slowest_m_per_s=preset("tiny").velocity_for_froude(slow))
                    runs.append(Run("finite-size", "baseline",
                                    f"{dim} x{f:g}, Fr = {fr:g}" if f != 1.0 else
                                    f"base, Fr = {fr:g}",
                                    _steady(sc, base, fr, name),
                                    {"froude": fr, "acceleration": 0.0, "replica": rep,
                                     "dimension": dim if f != 1.0 else "base", "factor": f,
                                     "shape": shape.describe()}))
    return runs


def insertion_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Steady runs from rest at ``insertion_froude`` in the finite-size study's base bed,
    one per insertion method and replica (each its own bed seed), for the drag build-up
    fit."""
    sc = answer_scale(scale_name)
    runs = []
    for rep in range(replicas or sc.replicas):
        for how in ("delete", "grow", "pour_around"):
            name = f"insertion-{how}-r{rep}"
            base = _answer_base(sc, sc.fs_base, name, rep)
            s = _steady(sc, base, sc.insertion_froude, name)
            # the build-up needs the run from rest at full resolution, and no early stop
            D = base.intruder.diameter_m
            s = s.with_changes(intruder={"insertion": how},
                               motion={"steady_error_fraction": None, "min_travel_m": 0.0,
                                       "travel_m": s.motion.travel_m if sc.travel_D_fixed
                                       else min(2.0 * D, s.motion.travel_m)})
            runs.append(Run("insertion", "baseline", f"{how}, Fr = {sc.insertion_froude:g}", s,
                            {"froude": sc.insertion_froude, "acceleration": 0.0, "replica": rep,
                             "insertion": how}))
    return runs


def _sampling(base: Scenario, sc: AnswerScale, a: float) -> int:
    """Record often enough that Fr changes by at most 0.002 between samples."""
    dfr_per_step = base.froude(abs(a) * base.numerics.dt_s)
    return int(min(sc.record_every_steps, max(1, 0.002 / dfr_per_step)))


def ramp_runs(sc: AnswerScale, base: Scenario, rep: int, variant: str, accelerations,
              decelerations, study: str = "answer", froude_range=None,
              params=None, label_prefix: str = "") -> list[Run]:
    """Accelerating runs (Fr initial -> final, or over ``froude_range``, capped by the
    box) and decelerating runs (Fr from -> to), each after a steady lead-in of
    ``lead_in_D`` at its first speed and ending a tenth of a diameter after its ramp (or
    where the box ends); ``params`` added to each run's."""
    D = base.intruder.diameter_m
    lead = sc.lead_in_D * D
    room = base.bed.length_x_m - 2 * D
    runs = []
    fr_a, fr_b = froude_range or (sc.initial_froude, sc.final_froude)
    plans = [(fr_a, fr_b, a) for a in accelerations] + \
        [(f0, f1, -abs(a)) for f0, f1, a in decelerations]
    for fr0, fr1, a in plans:
        v0, v1 = base.velocity_for_froude(fr0), base.velocity_for_froude(fr1)
        ramp = (v1**2 - v0**2) / (2 * a)
        travel = min(lead + ramp + 0.1 * D, room)
        if travel <= lead:
            raise ConfigError("lead_in_D", sc.lead_in_D, "leaves no room for the ramp")
        kind = "accelerating" if a > 0 else "decelerating"
        name = f"{base.name}-{kind}-a{abs(a):g}-Fr{fr0:g}-{fr1:g}"
        s = base.with_changes(name=name, motion={
            "kind": "accelerating", "initial_velocity_m_per_s": v0, "acceleration_m_per_s2": a,
            "final_velocity_m_per_s": v1, "lead_in_m": lead, "travel_m": travel},
            output={"ramp_record_every_steps": _sampling(base, sc, a)})
        runs.append(Run(study, variant, f"{label_prefix}{kind} {abs(a):g} m/s2, Fr {fr0:g} -> "
                        f"{fr1:g}", s,
                        {"acceleration": a, "initial_froude": fr0, "final_froude": fr1,
                         "lead_in_D": sc.lead_in_D, "replica": rep, "kind": kind,
                         **(params or {})}))
    return runs


def depth_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """The depth study: in one bed per replica (``depth_height_d`` high, the scale's bed
    length and width), the intruder grown at each depth (its top ``depth_covers_d`` below
    the surface); steady runs at ``depth_froude``, and at ``depth_ramp_covers_d`` the
    ramps and the steady runs their F_steady needs."""
    sc = answer_scale(scale_name)
    if not sc.depth_covers_d:
        raise ConfigError("scale", scale_name, "has no depth study")
    d, D = preset("tiny").grains.diameter_m, preset("tiny").intruder.diameter_m
    slow = preset("tiny").velocity_for_froude(min(*sc.depth_froude, *sc.depth_ramp_froude,
                                                  sc.depth_ramp_froude_range[0]))
    runs = []
    for rep in range(replicas or sc.future_work_replicas or sc.replicas):
        for cover in sc.depth_covers_d:
            below = sc.depth_height_d - cover - D / d
            if below < 1:
                raise ConfigError("depth_covers_d", cover, f"leaves {below:g} d_p below the "
                                  f"intruder in a {sc.depth_height_d:g} d_p bed")
            shape = BedShape(sc.bed.length_d, sc.bed.width_d, below, cover)
            name = f"depth-c{cover:g}-r{rep}"
            base = _shared_settle(_answer_base(sc, shape, name, rep, slowest_m_per_s=slow),
                                  slow)
            ramp = cover in sc.depth_ramp_covers_d
            frs = sorted(set(sc.depth_froude) | (set(sc.depth_ramp_froude) | {
                sc.depth_ramp_froude_range[0]} if ramp else set()))
            info = {"cover_d": cover, "depth_d": cover + 0.5 * D / d, "replica": rep}
            for fr in frs:
                steady = _steady(sc, base, fr, f"{name}-steady-Fr{fr:g}", sc.depth_travel_D)
                runs.append(Run("depth", "baseline", f"cover {cover:g} d_p, Fr = {fr:g}",
                                steady,
                                {"froude": fr, "acceleration": 0.0, "kind": "steady", **info}))
            if ramp:
                runs += ramp_runs(sc, base, rep, "baseline", sc.depth_accelerations_m_per_s2, (),
                                  study="depth", froude_range=sc.depth_ramp_froude_range,
                                  params=info, label_prefix=f"cover {cover:g} d_p, ")
    return runs


FLUID_NOMINAL_PACKING = 0.6


def fluid_conditions(sc: AnswerScale, grains) -> list[dict]:
    """The fluidised study's conditions: none, each vibration, each gas flow (the
    scenario sections they change and the parameters that name them)."""
    from graindrag.gas import minimum_fluidisation

    out = [dict(condition="none", label="as poured", changes={}, gamma=0.0, u_over_umf=0.0)]
    w = 2 * math.pi * sc.fluid_frequency_hz
    for gam in sc.fluid_gammas:
        amp = gam * STANDARD_GRAVITY_M_PER_S2 / w**2
        out.append(dict(condition="vibrated", label=f"vibrated, Gamma = {gam:g}",
                        gamma=gam, u_over_umf=0.0, amplitude_m=amp,
                        changes={"floor": {"vibration_amplitude_m": amp,
                                           "vibration_frequency_hz": sc.fluid_frequency_hz,
                                           "vibration_time_s": sc.fluid_time_s}}))
    u_mf = minimum_fluidisation(sc.fluid_drag_law, 1 - FLUID_NOMINAL_PACKING,
                                grains.diameter_m, grains.density_kg_per_m3)
    for q in sc.fluid_u_over_umf:
        out.append(dict(condition="gas", label=f"gas, U = {q:g} U_mf", gamma=0.0,
                        u_over_umf=q, u_mf_nominal_m_per_s=u_mf,
                        changes={"gas": {"superficial_velocity_m_per_s": q * u_mf,
                                         "drag_law": sc.fluid_drag_law,
                                         "flow_time_s": sc.fluid_time_s}}))
    return out


def fluidised_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """The fluidised study: in the scale's bed (one per replica, shared by every
    condition: the vibration and the gas start with the experiment), steady runs at
    ``fluid_froude`` and ramps at ``fluid_accelerations_m_per_s2`` under each of
    :func:`fluid_conditions`."""
    sc = answer_scale(scale_name)
    if not (sc.fluid_gammas or sc.fluid_u_over_umf):
        raise ConfigError("scale", scale_name, "has no fluidised study")
    slow = preset("tiny").velocity_for_froude(min(*sc.fluid_froude,
                                                  sc.fluid_ramp_froude_range[0]))
    runs = []
    for rep in range(replicas or sc.future_work_replicas or sc.replicas):
        base0 = _shared_settle(_answer_base(sc, sc.bed, f"fluid-r{rep}", rep,
                                            slowest_m_per_s=slow), slow)
        for cond in fluid_conditions(sc, base0.grains):
            base = base0.with_changes(**cond["changes"]) if cond["changes"] else base0
            tag = cond["condition"] + (f"-G{cond['gamma']:g}" if cond["gamma"] else "") + \
                (f"-U{cond['u_over_umf']:g}" if cond["u_over_umf"] else "")
            info = {k: v for k, v in cond.items() if k not in ("changes", "label")}
            info["replica"] = rep
            frs = sorted(set(sc.fluid_froude) | ({sc.fluid_ramp_froude_range[0],
                                                  sc.fluid_ramp_froude_range[1]}
                                                 if sc.fluid_accelerations_m_per_s2 else set()))
            for fr in frs:
                s = _steady(sc, base, fr, f"fluid-{tag}-r{rep}-steady-Fr{fr:g}",
                            sc.fluid_travel_D)
                runs.append(Run("fluidised", "baseline", f"{cond['label']}, Fr = {fr:g}", s,
                                {"froude": fr, "acceleration": 0.0, "kind": "steady", **info}))
            runs += ramp_runs(sc, base, rep, "baseline", sc.fluid_accelerations_m_per_s2, (),
                              study="fluidised", froude_range=sc.fluid_ramp_froude_range,
                              params=info, label_prefix=f"{cond['label']}, ")
    return runs


def intruder_arrangements(sc: AnswerScale) -> list[dict]:
    """The intruders study's arrangements: the single intruder, then each pair (the
    companion's offset from the first intruder in D, and the bed's growth in d_p)."""
    out = [dict(arrangement="single", spacing_D=0.0, angle_deg=0.0, along_D=0.0,
                across_D=0.0)]
    for sp in sc.intr_side_D:
        out.append(dict(arrangement="side by side", spacing_D=sp, angle_deg=90.0,
                        along_D=0.0, across_D=sp))
    for sp in sc.intr_tandem_D:
        out.append(dict(arrangement="tandem", spacing_D=sp, angle_deg=0.0, along_D=-sp,
                        across_D=0.0))
    for sp, ang in sc.intr_staggered:
        a = math.radians(ang)
        out.append(dict(arrangement="staggered", spacing_D=sp, angle_deg=ang,
                        along_D=-sp * math.cos(a), across_D=sp * math.sin(a)))
    return out


def intruders_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """The intruders study: the single intruder in the scale's bed, and each arrangement
    of :func:`intruder_arrangements` in that bed lengthened by |along| and widened by
    |across| (one bed each, per replica); steady runs at ``intr_froude``; ramps of the
    single intruder and of the closest side-by-side pair."""
    sc = answer_scale(scale_name)
    if not (sc.intr_side_D or sc.intr_tandem_D or sc.intr_staggered):
        raise ConfigError("scale", scale_name, "has no intruders study")
    tiny = preset("tiny")
    D_d = tiny.intruder.diameter_m / tiny.grains.diameter_m
    slow = tiny.velocity_for_froude(min(*sc.intr_froude, sc.intr_ramp_froude_range[0]))
    closest = min(sc.intr_side_D) if sc.intr_side_D else None
    runs = []
    for rep in range(replicas or sc.future_work_replicas or sc.replicas):
        for arr in intruder_arrangements(sc):
            shape = BedShape(sc.bed.length_d + abs(arr["along_D"]) * D_d,
                             sc.bed.width_d + abs(arr["across_D"]) * D_d,
                             sc.bed.below_d, sc.bed.cover_d)
            tag = "single" if arr["arrangement"] == "single" else \
                f"{arr['arrangement'].replace(' ', '')}-s{arr['spacing_D']:g}-a{arr['angle_deg']:g}"
            base = _answer_base(sc, shape, f"intr-{tag}-r{rep}", rep, slowest_m_per_s=slow)
            if arr["arrangement"] != "single":
                D = base.intruder.diameter_m
                base = base.with_changes(companions=[{"along_m": arr["along_D"] * D,
                                                      "across_m": arr["across_D"] * D}])
            info = dict(arr, replica=rep, shape=shape.describe())
            label = "single intruder" if arr["arrangement"] == "single" else \
                f"{arr['arrangement']} at {arr['spacing_D']:g} D" + (
                    f", {arr['angle_deg']:g} deg" if arr["arrangement"] == "staggered" else "")
            ramp = sc.intr_accelerations_m_per_s2 and (
                arr["arrangement"] == "single" or (arr["arrangement"] == "side by side"
                                                   and arr["spacing_D"] == closest))
            frs = sorted(set(sc.intr_froude) | ({*sc.intr_ramp_froude_range} if ramp else set()))
            for fr in frs:
                s = _steady(sc, base, fr, f"{base.name}-steady-Fr{fr:g}", sc.intr_travel_D)
                runs.append(Run("intruders", "baseline", f"{label}, Fr = {fr:g}", s,
                                {"froude": fr, "acceleration": 0.0, "kind": "steady", **info}))
            if ramp:
                runs += ramp_runs(sc, base, rep, "baseline", sc.intr_accelerations_m_per_s2, (),
                                  study="intruders", froude_range=sc.intr_ramp_froude_range,
                                  params=info, label_prefix=f"{label}, ")
    return runs


def answer_runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """The study that answers the thesis's question, in the scale's ``bed`` (at standard
    scale the bed the finite-size table chose), each run on ``replicas`` independent beds:
    steady runs over the Froude range (adaptive length), accelerating and decelerating
    runs with steady lead-ins, the material variants (each pouring its own bed), and
    vertical runs in beds of growing width."""
    sc = answer_scale(scale_name)
    tiny = preset("tiny")
    slowest = tiny.velocity_for_froude(min(sc.initial_froude, min(sc.steady_froude),
                                           *(d[1] for d in sc.decelerations)))
    runs = finite_size_runs(scale_name, replicas) + insertion_runs(scale_name, replicas) \
        if sc.with_parts else []
    for rep in range(replicas or sc.replicas):
        for variant in sc.variants:
            base = _answer_base(sc, sc.bed, f"answer-{_slug(variant)}-r{rep}", rep, variant,
                                slowest_m_per_s=slowest)
            frs = sc.steady_froude if variant == "baseline" else sc.variant_froude
            for fr in frs:
                runs.append(Run("answer", variant, f"steady Fr = {fr:g}",
                                _steady(sc, base, fr, f"{base.name}-steady-Fr{fr:g}"),
                                {"froude": fr, "acceleration": 0.0, "replica": rep,
                                 "kind": "steady"}))
            accs = sc.accelerations_m_per_s2 if variant == "baseline" else \
                sc.variant_accelerations_m_per_s2
            decs = sc.decelerations if variant == "baseline" else ()
            runs += ramp_runs(sc, base, rep, variant, accs, decs)
        for w in sc.vertical_widths_d:
            shape = BedShape(max(w, 25.0), w, 0.0, 0.0)
            base = _answer_base(sc, sc.bed, f"answer-vertical-w{w:g}-r{rep}", rep)
            d, D = base.grains.diameter_m, base.intruder.diameter_m
            h = sc.vertical_height_d * d
            v = sc.vertical_speed_m_per_s
            s = base.with_changes(
                bed={"length_x_m": shape.length_d * d, "length_z_m": w * d, "height_m": h},
                intruder={"depth_m": 0.5 * D},
                motion={"kind": "vertical", "velocity_m_per_s": v, "travel_m": h - D - d,
                        "steady_error_fraction": None, "min_travel_m": 0.0},
                output={"record_every_steps": max(1, sc.record_every_steps // 2)})
            runs.append(Run("answer", "baseline", f"vertical, width {w:g} d_p", s,
                            {"velocity": v, "width_d": w, "replica": rep, "kind": "vertical"}))
    return [r for r in runs if r.study != "answer" or _within_replica_limits(sc, r)]


def _within_replica_limits(sc: AnswerScale, r: Run) -> bool:
    name = f"{r.variant}: {r.label}"
    for prefix, n in sc.replica_limits:  # a whole "variant: label", or "variant:" for all
        if name == prefix or (prefix.endswith(":") and name.startswith(prefix)):
            return r.params.get("replica", 0) < n
    return True
