"""The response study (issue 34): how granular drag responds to acceleration, with ramps
that can test a model.

Four parts, each in the answer study's bed (``plan.BED_RULES``' ``bed``: at standard scale
the 45 x 37.5 d_p bed the finite-size table chose, 5 d_p below the intruder and 11.25 d_p
of cover), its runs on independent beds (seed = replica):

``ramps``
    On ``replicas`` beds: accelerations of every magnitude of ``accelerations_m_per_s2``,
    both signs, between ``froude_range`` (Fr 0.2 and 1.0 at standard scale), each after
    a steady lead-in of ``lead_in_D`` at its first speed and followed by a hold of
    ``hold_D`` at its last (the relaxation after the ramp), and steady references at both
    end speeds travelling at least ``reference_min_D`` (so that every position a ramp
    passes is covered by both references: position-matched references).  Every run of a
    bed starts from one settled state (the immersion cache).
``depth``
    The +-``depth_accelerations_m_per_s2`` ramps and both references at each cover of
    ``covers_d`` (``depth_replicas`` beds each; the scale's own cover is the ``ramps``
    part's runs, shared by digest).
``convergence``
    The same ramps and references in the bed ``convergence_bed`` (at standard scale 1.5 x
    longer and wider, 10 d_p below the intruder), ``convergence_replicas`` beds.
``thesis``
    The thesis's protocol: the intruder inserted by deleting the grains it overlaps,
    settled, and accelerated from rest at ``thesis_initial_froude`` (Fr 0.01) at each of
    ``thesis_accelerations_m_per_s2`` with no lead-in, to ``froude_range``'s top, then
    held there for ``thesis_hold_D`` (or as far as the bed allows), on
    ``thesis_replicas`` beds.

Every run records the free grains' momentum balance with its drag samples
(``experiment.add_momentum_balance``).
"""

from __future__ import annotations

from dataclasses import dataclass

from graindrag.errors import ConfigError
from graindrag.scenario import Scenario, preset
from graindrag.studies import response_report
from graindrag.studies.base import Study
from graindrag.studies.collect import StudyFolder
from graindrag.studies.plan import (
    BedShape,
    Run,
    bed_base,
    bed_rules,
    sampling_every,
    scale_of,
    shared_settle,
    steady_scenario,
)

NAME = "response"
PARTS = ("ramps", "depth", "convergence", "thesis")


@dataclass(frozen=True)
class ResponseScale:
    """The response study's sizes (see the module docstring); ``answer``: the scale of
    ``plan.BED_RULES`` whose bed, sampling and steady-run rules it takes."""

    name: str
    answer: str
    replicas: int
    accelerations_m_per_s2: tuple[float, ...]
    froude_range: tuple[float, float]
    lead_in_D: float
    hold_D: float
    reference_min_D: float
    reference_max_D: float
    covers_d: tuple[float, ...]
    depth_replicas: int
    depth_accelerations_m_per_s2: tuple[float, ...]
    convergence_bed: BedShape | None
    convergence_replicas: int
    thesis_initial_froude: float
    thesis_accelerations_m_per_s2: tuple[float, ...]
    thesis_replicas: int
    thesis_hold_D: float = 0.5
    record_every_steps: int = 50
    reference_travel_D: float | None = None  # tiny: the references' fixed travel


SCALES = {
    # a smoke test of every part (CI): two beds, two magnitudes (one left out is then
    # predicted), fast speeds; references of a fixed travel
    "tiny": ResponseScale(
        "tiny",
        answer="tiny",
        replicas=2,
        accelerations_m_per_s2=(10.0, 20.0),
        froude_range=(1.0, 3.0),
        lead_in_D=0.1,
        hold_D=0.1,
        reference_min_D=0.0,
        reference_max_D=0.0,
        covers_d=(),
        depth_replicas=0,
        depth_accelerations_m_per_s2=(),
        convergence_bed=None,
        convergence_replicas=0,
        thesis_initial_froude=1.0,
        thesis_accelerations_m_per_s2=(20.0,),
        thesis_replicas=1,
        thesis_hold_D=0.1,
        record_every_steps=25,
        reference_travel_D=0.4,
    ),
    "standard": ResponseScale(
        "standard",
        answer="standard",
        replicas=6,
        accelerations_m_per_s2=(2.5, 5.0, 10.0, 20.0),
        froude_range=(0.2, 1.0),
        lead_in_D=0.4,
        hold_D=0.35,
        reference_min_D=1.2,
        reference_max_D=2.0,
        covers_d=(5.0, 11.25, 17.0),
        depth_replicas=3,
        depth_accelerations_m_per_s2=(10.0,),
        convergence_bed=BedShape(67.5, 56.25, 10.0, 11.25),
        convergence_replicas=3,
        thesis_initial_froude=0.01,
        thesis_accelerations_m_per_s2=(0.1, 1.0, 10.0),
        thesis_replicas=3,
    ),
}


def scale(name: str) -> ResponseScale:
    return scale_of(SCALES, name, NAME)


def _bed(
    rs: ResponseScale,
    shape: BedShape,
    name: str,
    rep: int,
    slowest_m_per_s: float,
    settle_m_per_s: float | None = None,
) -> Scenario:
    """One bed's base scenario: the answer study's materials and rules, sampled every
    ``record_every_steps``, every run settling to one shared state (to 10 % of
    ``settle_m_per_s``, the slowest speed by default)."""
    base = bed_base(bed_rules(rs.answer, NAME), shape, name, rep, slowest_m_per_s=slowest_m_per_s)
    base = base.with_changes(output={"record_every_steps": rs.record_every_steps})
    return shared_settle(base, settle_m_per_s or slowest_m_per_s)


def _reference(rs: ResponseScale, base: Scenario, fr: float, name: str) -> Scenario:
    """A steady reference at ``fr``: adaptive between ``reference_min_D`` and
    ``reference_max_D`` (the answer study's 2 % error target), or ``reference_travel_D``."""
    s = steady_scenario(bed_rules(rs.answer, NAME), base, fr, name, rs.reference_travel_D)
    if rs.reference_travel_D is None:
        D = base.intruder.diameter_m
        room = base.bed.length_x_m - 2 * D
        top = min(rs.reference_max_D * D, room)
        s = s.with_changes(
            motion={"travel_m": top, "min_travel_m": min(rs.reference_min_D * D, top)}
        )
    return s


def ramp(
    rs: ResponseScale,
    base: Scenario,
    fr0: float,
    fr1: float,
    a: float,
    name: str,
    lead_in_D: float,
    hold_D: float,
) -> tuple[Scenario, dict]:
    """Fr ``fr0`` -> ``fr1`` at ``a`` (its sign from the direction) after a lead-in and
    followed by a hold (intruder diameters; the hold cut where the bed ends, said in the
    params)."""
    rules = bed_rules(rs.answer, NAME)
    D = base.intruder.diameter_m
    v0, v1 = base.velocity_for_froude(fr0), base.velocity_for_froude(fr1)
    a = abs(a) if v1 > v0 else -abs(a)
    ramp_m = (v1**2 - v0**2) / (2 * a)
    room = base.bed.length_x_m - 2 * D
    lead = lead_in_D * D
    travel = lead + ramp_m + hold_D * D
    if lead + ramp_m >= room:
        raise ConfigError(
            "froude_range",
            (fr0, fr1),
            f"a ramp at {a:g} m/s2 does not fit in "
            f"the bed ({(lead + ramp_m) / D:.2f} D of {room / D:.2f} D)",
        )
    motion = {
        "kind": "accelerating",
        "initial_velocity_m_per_s": v0,
        "acceleration_m_per_s2": a,
        "final_velocity_m_per_s": v1,
        "lead_in_m": lead,
        "travel_m": min(travel, room),
    }
    s = base.with_changes(
        name=name, motion=motion, output={"ramp_record_every_steps": sampling_every(base, rules, a)}
    )
    info = {
        "acceleration": a,
        "initial_froude": fr0,
        "final_froude": fr1,
        "lead_in_D": lead_in_D,
        "hold_D": (min(travel, room) - lead - ramp_m) / D,
        "ramp_D": ramp_m / D,
        "kind": "accelerating" if a > 0 else "decelerating",
    }
    return s, info


def _ramps_and_references(
    rs: ResponseScale, base: Scenario, rep: int, part: str, accelerations, info: dict, tag: str
) -> list[Run]:
    fr_lo, fr_hi = rs.froude_range
    runs = []
    for fr in (fr_lo, fr_hi):
        s = _reference(rs, base, fr, f"{base.name}-steady-Fr{fr:g}")
        runs.append(
            Run(
                NAME,
                part,
                f"{tag}steady Fr = {fr:g}",
                s,
                {
                    "froude": fr,
                    "acceleration": 0.0,
                    "kind": "steady",
                    "replica": rep,
                    "part": part,
                    **info,
                },
            )
        )
    for a in accelerations:
        for fr0, fr1 in ((fr_lo, fr_hi), (fr_hi, fr_lo)):
            kind = "accelerating" if fr1 > fr0 else "decelerating"
            s, p = ramp(
                rs, base, fr0, fr1, a, f"{base.name}-{kind}-a{a:g}", rs.lead_in_D, rs.hold_D
            )
            runs.append(
                Run(
                    NAME,
                    part,
                    f"{tag}{kind} {a:g} m/s2, Fr {fr0:g} -> {fr1:g}",
                    s,
                    {**p, "replica": rep, "part": part, **info},
                )
            )
    return runs


def runs(scale_name: str, replicas: int | None = None, parts=PARTS) -> list[Run]:
    """Every run of the study at this scale (``replicas`` overrides the ramps' beds)."""
    rs = scale(scale_name)
    sc = bed_rules(rs.answer, NAME)
    tiny = preset("tiny")
    slow = tiny.velocity_for_froude(rs.froude_range[0])
    out: list[Run] = []
    if "ramps" in parts:
        for rep in range(replicas or rs.replicas):
            base = _bed(rs, sc.bed, f"resp-r{rep}", rep, slow)
            out += _ramps_and_references(
                rs, base, rep, "ramps", rs.accelerations_m_per_s2, {"cover_d": sc.bed.cover_d}, ""
            )
    if "depth" in parts:
        for cover in rs.covers_d:
            for rep in range(rs.depth_replicas):
                if cover == sc.bed.cover_d:
                    base = _bed(rs, sc.bed, f"resp-r{rep}", rep, slow)  # the ramps' bed
                else:
                    shape = BedShape(sc.bed.length_d, sc.bed.width_d, sc.bed.below_d, cover)
                    base = _bed(rs, shape, f"resp-c{cover:g}-r{rep}", rep, slow)
                out += _ramps_and_references(
                    rs,
                    base,
                    rep,
                    "depth",
                    rs.depth_accelerations_m_per_s2,
                    {"cover_d": cover},
                    f"cover {cover:g} d_p, ",
                )
    if "convergence" in parts and rs.convergence_bed is not None:
        for rep in range(rs.convergence_replicas):
            base = _bed(rs, rs.convergence_bed, f"resp-big-r{rep}", rep, slow)
            out += _ramps_and_references(
                rs,
                base,
                rep,
                "convergence",
                rs.depth_accelerations_m_per_s2,
                {"cover_d": rs.convergence_bed.cover_d, "shape": rs.convergence_bed.describe()},
                "large bed, ",
            )
    if "thesis" in parts:
        v_start = tiny.velocity_for_froude(rs.thesis_initial_froude)
        for rep in range(rs.thesis_replicas):
            base = _bed(rs, sc.bed, f"resp-thesis-r{rep}", rep, slow, settle_m_per_s=v_start)
            base = base.with_changes(intruder={"insertion": "delete"})
            for a in rs.thesis_accelerations_m_per_s2:
                # no lead-in; a hold at the top speed so that the start-up transient
                # (0.2-0.3 D from rest in thesis-small) is seen whatever the rate
                s, p = ramp(
                    rs,
                    base,
                    rs.thesis_initial_froude,
                    rs.froude_range[1],
                    a,
                    f"{base.name}-accelerating-a{a:g}",
                    0.0,
                    rs.thesis_hold_D,
                )
                out.append(
                    Run(
                        NAME,
                        "thesis",
                        f"thesis protocol, {a:g} m/s2 from Fr {rs.thesis_initial_froude:g}",
                        s,
                        {
                            **p,
                            "replica": rep,
                            "part": "thesis",
                            "insertion": "delete",
                            "cover_d": sc.bed.cover_d,
                        },
                    )
                )
    return out


def summarize(folder: StudyFolder) -> dict:
    """``response_report.summarize`` with the folder's scale and its planned runs."""
    name = folder.manifest["scale"]
    return response_report.summarize(folder, scale(name), runs(name))


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=response_report.figures,
        page=response_report.page,
        summary_json=response_report.summary_json,
        about="how granular drag responds to acceleration (response models)",
    ),
)
