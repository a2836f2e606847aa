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
  Table 3-3 values).  At ``tiny`` and ``small`` scale they reuse the baseline bed
  (``bed.pour_material`` = baseline: the grains take the variant's properties and
  resettle with the intruder held); at ``thesis`` scale each variant pours its own
  bed.  The stiff variant (k_n = 8000 N/m) runs at dt = 3e-6 s (12 steps per
  contact; 1e-5 s would give 3.7).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from graindrag.errors import ConfigError
from graindrag.scenario import Scenario, preset

STUDIES = ("steady", "vertical", "unsteady", "parametric")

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
    record_every_steps: int = 100
    vertical_record_every_steps: int = 50


SCALES = {
    "tiny": Scale("tiny", "tiny", steady_froude=(0.3, 1.0, 3.0), travel_D=0.3,
                  accelerations_m_per_s2=(1.0, 5.0, 10.0),
                  parametric_accelerations_m_per_s2=(1.0, 10.0),
                  parametric_steady_froude=(1.0, 3.0),
                  vertical_bed_d=(26, 26, 16), vertical_speeds_m_per_s=(0.1, 0.2),
                  repour_variants=False, unsteady_froude_max=1.0, settle_time_s=0.005,
                  record_every_steps=50, vertical_record_every_steps=25),
    "small": Scale("small", "small", steady_froude=(0.03, 0.1, 0.3, 1.0, 3.0, 10.0),
                   travel_D=1.0, accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
                   parametric_accelerations_m_per_s2=(1.0, 10.0),
                   parametric_steady_froude=(0.3, 1.0, 3.0),
                   vertical_bed_d=(26, 26, 40), vertical_speeds_m_per_s=(0.05, 0.2),
                   repour_variants=False),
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
    return base.with_changes(motion={"settle_time_s": sc.settle_time_s},
                             output={"record_every_steps": sc.record_every_steps,
                                     "checkpoint_every_s": 120.0})


def variant_scenario(sc: Scale, variant: str) -> Scenario:
    base = base_scenario(sc)
    change = VARIANTS[variant]
    if not change:
        return base
    sections = {"grains": change}
    if not sc.repour_variants:
        sections["bed"] = {"pour_material": base.grains.model_dump(
            exclude={"diameter_m"})}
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
    """The runs as a backend runs them: LAMMPS has one gamma_n for all pairs, so its
    runs are the scenarios with ``numerics.damping = "lammps_gran"`` (and keys of
    their own); graindrag runs them as they are."""
    if backend == "graindrag":
        return runs
    if backend != "lammps":
        raise ConfigError("backend", backend, "must be 'graindrag' or 'lammps'")
    return _with_numerics(runs, damping="lammps_gran")


def on_device(runs: list[Run], device: str) -> list[Run]:
    """The runs on another ``numerics.device`` ("cpu" or "cuda")."""
    if device not in ("cpu", "cuda"):
        raise ConfigError("device", device, "must be 'cpu' or 'cuda'")
    return _with_numerics(runs, device=device)


def _with_numerics(runs: list[Run], **numerics) -> list[Run]:
    return [Run(r.study, r.variant, r.label, r.scenario.with_changes(numerics=numerics),
                r.params) for r in runs]


def plan(study: str, scale_name: str, lead_in_D: float = 0.0) -> list[Run]:
    """Every run of a study (``steady``, ``vertical``, ``unsteady``, ``parametric``,
    ``thesis`` = all) at a scale (duplicates share a key and run once); ``lead_in_D``
    gives the accelerating runs a steady lead-in of that many intruder diameters."""
    sc = scale(scale_name)
    names = STUDIES if study == "thesis" else (study,)
    for n in names:
        if n not in STUDIES:
            raise ConfigError("study", study, f"must be one of {[*STUDIES, 'thesis']}")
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
