"""The thesis's studies (Chapters 3 and 4): ``steady``, ``vertical``, ``unsteady``,
``parametric``, and ``thesis`` (all four), with their report: our numbers beside the
thesis's, every difference stated.

The scales:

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
* parametric variants (``plan.VARIANTS``) each pour their own bed at every scale (the
  packing of friction 0.5 is not that of friction 0.2).

The report never hides a disagreement: where our value lies outside the thesis's by more
than two of our standard errors (or 10 % where we have no error) it says so in red.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from html import escape

import jinja2
import numpy as np

from graindrag.errors import ConfigError
from graindrag.scenario import Scenario, preset
from graindrag.studies import analysis, report, thesis_figures
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, sweep_wall
from graindrag.studies.plan import STIFF_DT_S, VARIANTS, Run, scale_of, slug

#: the thesis's four studies (``thesis``: all of them)
PARTS = ("steady", "vertical", "unsteady", "parametric")


# ================================================================== runs


@dataclass(frozen=True)
class ThesisScale:
    name: str
    bed_preset: str
    steady_froude: tuple[float, ...]
    travel_D: float  # travel of steady runs, intruder diameters
    accelerations_m_per_s2: tuple[float, ...]
    parametric_accelerations_m_per_s2: tuple[float, ...]
    parametric_steady_froude: tuple[float, ...]
    vertical_bed_d: tuple[float, float, float]  # length x, length z, height in d_p
    vertical_speeds_m_per_s: tuple[float, ...]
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
    "tiny": ThesisScale(
        "tiny",
        "tiny",
        steady_froude=(0.3, 1.0, 3.0),
        travel_D=0.3,
        # (CI time: the baseline's a = 1 ramp, the scale's slowest, and the
        # variants' Fr = 1 runs left out)
        accelerations_m_per_s2=(5.0, 10.0),
        # one acceleration per variant (its a = 1 run, ~17,500 steps, was the
        # slowest of the scale's runs)
        parametric_accelerations_m_per_s2=(10.0,),
        parametric_steady_froude=(3.0,),
        # (0.4 m/s: the push at 0.1 m/s was the scale's slowest run, 76 s, and
        # 0.2 m/s the next, 20 % of the scale's particle-steps: CI time)
        vertical_bed_d=(26, 26, 16),
        vertical_speeds_m_per_s=(0.4,),
        unsteady_froude_max=1.0,
        settle_time_s=0.005,
        record_every_steps=50,
        vertical_record_every_steps=25,
        # a smoke test of the pipeline: the immersed bed settles for
        # settle_time_s only (to 10 % of a Fr = 0.01 intruder, 0.086 mm/s, would
        # take ~0.4 s of settling per accelerating run)
        settle_speed_fraction=0.0,
        # the smoke test's beds settle to 1e-5 m_p g d_p and 3 mm/s: 20,000
        # steps instead of 28,000 for the same packing (0.5998 both); the
        # intruder keeps the default 0.05 s growth (grown in 0.01 - 0.03 s it
        # left a void or a pushed bed: F* = 0 or -220 over the first 0.02 Fr)
        bed_settle_kinetic_fraction=1e-5,
        bed_settle_speed_m_per_s=3e-3,
        # the growth (5,500 of a run's 5,750-10,300 steps, 18,300 of the stiff
        # variant's) once per bed: the baseline's five runs and each variant's
        # two start from one immersion (CI time)
        shared_immersion=True,
    ),
    "small": ThesisScale(
        "small",
        "small",
        steady_froude=(0.03, 0.1, 0.3, 1.0, 3.0, 10.0),
        travel_D=1.0,
        accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
        parametric_accelerations_m_per_s2=(1.0, 10.0),
        parametric_steady_froude=(0.3, 1.0, 3.0),
        vertical_bed_d=(26, 26, 40),
        vertical_speeds_m_per_s=(0.05, 0.2),
    ),
    "thesis": ThesisScale(
        "thesis",
        "thesis",
        steady_froude=(0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0),
        travel_D=1.0,
        accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
        parametric_accelerations_m_per_s2=(0.1, 0.5, 1.0, 5.0, 10.0),
        parametric_steady_froude=(0.01, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0),
        vertical_bed_d=(80, 80, 140),
        vertical_speeds_m_per_s=(0.05, 0.1, 0.2, 0.5),
    ),
}


def scale(name: str) -> ThesisScale:
    return scale_of(SCALES, name, "thesis")


def base_scenario(sc: ThesisScale) -> Scenario:
    base = preset(sc.bed_preset)
    changes = dict(
        motion={
            "settle_time_s": sc.settle_time_s,
            "settle_speed_fraction": sc.settle_speed_fraction,
        },
        output={"record_every_steps": sc.record_every_steps, "checkpoint_every_s": 120.0},
    )
    bed = {
        k: v
        for k, v in (
            ("settle_kinetic_fraction", sc.bed_settle_kinetic_fraction),
            ("settle_speed_m_per_s", sc.bed_settle_speed_m_per_s),
        )
        if v is not None
    }
    if bed:
        changes["bed"] = bed
    if sc.shared_immersion:
        if sc.settle_speed_fraction != 0:
            raise ConfigError(
                "shared_immersion",
                True,
                "the settle would depend on each run's speed (settle_speed_fraction > 0)",
            )
        changes["motion"]["settle_reference_speed_m_per_s"] = base.velocity_for_froude(
            sc.initial_froude
        )
    return base.with_changes(**changes)


def variant_scenario(sc: ThesisScale, variant: str) -> Scenario:
    base = base_scenario(sc)
    change = VARIANTS[variant]
    if not change:
        return base
    sections = {"grains": change}  # the variant pours its own bed
    if "stiffness_normal_N_per_m" in change:
        sections["numerics"] = {"dt_s": STIFF_DT_S}
    return base.with_changes(name=f"{base.name}-{slug(variant)}", **sections)


def steady_runs(sc: ThesisScale, variant="baseline", froude=None, study="steady") -> list[Run]:
    base = variant_scenario(sc, variant)
    D = base.intruder.diameter_m
    runs = []
    for fr in froude or sc.steady_froude:
        v = base.velocity_for_froude(fr)
        s = base.with_changes(
            name=f"{base.name}-steady-Fr{fr:g}",
            motion={"kind": "steady", "velocity_m_per_s": v, "travel_m": sc.travel_D * D},
        )
        runs.append(Run(study, variant, f"Fr = {fr:g}", s, {"froude": fr, "acceleration": 0.0}))
    return runs


def accelerating_runs(
    sc: ThesisScale,
    variant="baseline",
    accelerations=None,
    study="unsteady",
    lead_in_D: float = 0.0,
) -> list[Run]:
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
        s = base.with_changes(
            name=f"{base.name}-accelerating-a{a:g}",
            motion={
                "kind": "accelerating",
                "initial_velocity_m_per_s": v0,
                "acceleration_m_per_s2": a,
                "travel_m": travel,
                "lead_in_m": lead,
            },
            output={"record_every_steps": every},
        )
        runs.append(
            Run(
                study,
                variant,
                f"a = {a:g} m/s2",
                s,
                {"acceleration": a, "initial_froude": sc.initial_froude, "lead_in_D": lead_in_D},
            )
        )
    return runs


def vertical_runs(sc: ThesisScale) -> list[Run]:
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
            output={"record_every_steps": sc.vertical_record_every_steps},
        )
        runs.append(Run("vertical", "baseline", f"v = {v:g} m/s", s, {"velocity": v}))
    return runs


def runs(name: str, scale_name: str, lead_in_D: float = 0.0) -> list[Run]:
    """Every run of the study ``name`` (one of ``PARTS``, or ``thesis`` = all) at a scale
    (duplicates share a key and run once); ``lead_in_D`` gives the accelerating runs a
    steady lead-in of that many intruder diameters."""
    sc = scale(scale_name)
    out: list[Run] = []
    for n in PARTS if name == "thesis" else (name,):
        if n == "steady":
            out += steady_runs(sc)
        elif n == "vertical":
            out += vertical_runs(sc)
        elif n == "unsteady":
            out += accelerating_runs(sc, lead_in_D=lead_in_D) + steady_runs(sc, study="unsteady")
        elif n == "parametric":
            for variant in VARIANTS:
                out += accelerating_runs(
                    sc,
                    variant,
                    sc.parametric_accelerations_m_per_s2,
                    study="parametric",
                    lead_in_D=lead_in_D,
                )
                out += steady_runs(sc, variant, sc.parametric_steady_froude, study="parametric")
    return out


# ============================================================== summary


def steady_table(entries) -> dict:
    """Steady F* per Froude number (sorted) and the hinge fit."""
    rows = []
    for e in sorted(entries, key=lambda e: e.params["froude"]):
        sv = analysis.steady_value(e.ds)
        rows.append(dict(froude=e.params["froude"], key=e.key, **sv))
    if not rows:
        return dict(rows=[], fit=None)
    fit = analysis.steady_fit(
        [r["froude"] for r in rows], [r["mean"] for r in rows], [r["se"] for r in rows]
    )
    return dict(rows=rows, fit=fit)


def unsteady_table(acc_entries, steady) -> dict:
    """Per acceleration: F' binned in Fr, the Eqn 4.2 fit, F' at Fr ~ 0.01."""
    out = {}
    if steady["fit"] is None:
        return out
    model = steady["fit"]["model"]
    fr_max = max(float(e.ds["froude"].values.max()) for e in acc_entries) if acc_entries else 1
    edges = analysis.froude_edges(0.01, max(fr_max, 0.02) * 1.0001, per_decade=6)
    for e in sorted(acc_entries, key=lambda e: e.params["acceleration"]):
        a = e.params["acceleration"]
        fr, fp = analysis.unsteady_f_prime(e.ds, model)
        accelerating = e.ds["acceleration_m_per_s2"].values > 0  # not the steady lead-in
        fr, fp = fr[accelerating], fp[accelerating]
        binned = analysis.bin_in_froude(fr, fp, edges)
        p0 = analysis.THESIS_TABLE_4_1.get(a, (-0.1, -0.2, 1.0))
        fit = analysis.power_fit(binned["froude"], binned["mean"], binned["se"], p0=p0)
        low = analysis.low_froude_f_prime(fr, fp)
        fit001 = float(analysis.power_model(fit, 0.01)) if fit["ok"] else float("nan")
        reach = float(fr.min()) if len(fr) else float("nan")
        if not reach <= 0.02:  # the fit would be extrapolated: no number is better
            f001, how = float("nan"), f"no sample below Fr = 0.02 (first at Fr = {reach:.3g})"
        elif np.isfinite(fit001):
            f001, how = fit001, "fit at Fr = 0.01"
        elif np.isfinite(low["mean"]):
            f001, how = low["mean"], "mean of F' over Fr < 0.02 (fit ill-determined)"
        else:
            f001, how = float("nan"), "fit ill-determined, < 2 samples below Fr = 0.02"
        out[a] = dict(
            key=e.key,
            froude=fr,
            f_prime=fp,
            binned=binned,
            fit=fit,
            low=low,
            fit_at_001=fit001,
            f_prime_001=f001,
            f_prime_001_how=how,
            displacement_m=e.ds["displacement_m"].values[accelerating],
            froude_max=float(fr.max()),
        )
    return out


def summarize(study: StudyFolder) -> dict:
    """Everything the report and the figures need, computed once."""
    s = dict(name=study.manifest["study"], scale=study.manifest["scale"], missing=study.missing)
    # steady (baseline) -----------------------------------------------------
    steady_entries = [e for e in study.select(variant="baseline", kind="steady")]
    uniq = {e.key: e for e in steady_entries}
    s["steady"] = steady_table(list(uniq.values()))
    # vertical ----------------------------------------------------------------
    vert = []
    for e in study.select(study="vertical"):
        sc = e.scenario
        z, f = analysis.vertical_profile(e.ds, sc.intruder_radius_m, sc.grains.diameter_m)
        vert.append(
            dict(
                key=e.key,
                velocity=e.params["velocity"],
                z=z,
                f=f,
                fit=analysis.power_law_fit(z, f),
                z_all=(e.ds["depth_m"].values + sc.intruder_radius_m) / sc.grains.diameter_m,
                f_all=e.ds["drag_star"].values,
            )
        )
    s["vertical"] = vert
    ex = [v["fit"]["exponent"] for v in vert if np.isfinite(v["fit"]["exponent"])]
    s["vertical_exponent"] = (
        (
            float(np.mean(ex)),
            float(np.std(ex, ddof=1) / np.sqrt(len(ex))) if len(ex) > 1 else float("nan"),
        )
        if ex
        else (np.nan, np.nan)
    )
    # unsteady and parametric, per variant -------------------------------------
    variants = {}
    for var in dict.fromkeys(e.variant for e in study.entries):
        st = steady_table(
            list({e.key: e for e in study.select(variant=var, kind="steady")}.values())
        )
        acc = list({e.key: e for e in study.select(variant=var, kind="accelerating")}.values())
        variants[var] = dict(steady=st, unsteady=unsteady_table(acc, st))
    s["variants"] = variants
    s["reductions"] = reductions(variants)
    # fields ------------------------------------------------------------------
    s["fields"] = fields(study, s)
    return s


def reductions(variants) -> list[dict]:
    """The thesis's drag reductions at Fr = 0.01 beside ours (percent; F' at Fr = 0.01 from
    the Eqn 4.2 fit, or where that is ill-determined from the data at the lowest Fr)."""
    rows = []

    def fprime(var, a):
        u = variants.get(var, {}).get("unsteady", {}).get(a)
        if u is None:
            return np.nan, "not run"
        return u["f_prime_001"], u["f_prime_001_how"]

    for (v1, v2), (r_lo, r_hi) in analysis.THESIS_REDUCTIONS.items():
        for a, theirs in ((0.1, r_lo), (10.0, r_hi)):
            f1, how1 = fprime(v1, a)
            f2, how2 = fprime(v2, a)
            # (an F' fitted to 0 at Fr = 0.01, as a tiny run's can be, has no reduction)
            ours = (
                100 * (f1 - f2) / f1 if np.isfinite(f1) and np.isfinite(f2) and f1 != 0 else np.nan
            )
            rows.append(
                dict(
                    change=f"{v1} -> {v2}",
                    acceleration=a,
                    thesis_percent=theirs,
                    ours_percent=ours,
                    how=how1 if how1 == how2 else f"{how1} / {how2}",
                )
            )
    var, a, theirs = analysis.THESIS_MAX_REDUCTION
    f, how = fprime(var, a)
    rows.append(
        dict(
            change=f"{var}: below steady",
            acceleration=a,
            thesis_percent=theirs,
            ours_percent=100 * (1 - f) if np.isfinite(f) else np.nan,
            how=how,
        )
    )
    return rows


def fields(study: StudyFolder, s) -> dict:
    """Slice, zone of influence, co-moving grains and fabric from the runs' end frames."""
    out = {}
    steady = {e.key: e for e in study.select(variant="baseline", kind="steady")}
    if steady:
        # the thesis's Fig 3-9 inset is at 0.1 m/s
        e = min(steady.values(), key=lambda e: abs(e.scenario.motion.velocity_m_per_s - 0.1))
        sc = e.scenario
        out["slice"] = dict(
            key=e.key,
            label=e.label,
            speed=sc.motion.velocity_m_per_s,
            **analysis.zone_of_influence(
                e.ds, sc.motion.velocity_m_per_s, sc.intruder.diameter_m, sc.grains.diameter_m
            ),
        )
        slowest = min(steady.values(), key=lambda e: e.params["froude"])
        out["comoving_steady"] = slowest.key
    fab = []
    cand = list(steady.values()) + list(
        {e.key: e for e in study.select(variant="baseline", kind="accelerating")}.values()
    )
    for e in cand:
        if "contact_normal" not in e.ds:  # LAMMPS runs carry no contact network
            continue
        f = analysis.fabric(e.ds["contact_normal"].values, e.ds["contact_normal_force_N"].values)
        fab.append(
            dict(
                key=e.key,
                label=e.label,
                kind=e.scenario.motion.kind,
                froude_end=float(e.ds["froude"].values[-1]),
                **f,
            )
        )
    out["fabric"] = fab
    return out


# =============================================================== report

SCALE_NOTES = {
    "tiny": (
        "Scale tiny: a 26 x 26 x 10 d_p bed (the intruder only 5 d_p below the surface), "
        "0.3 diameters of travel, accelerations up to Fr = 1 and few points per curve. "
        "It checks that every study, fit and figure works; its numbers are not expected "
        "to match the thesis."
    ),
    "small": (
        "Scale small: a 48 x 26 x 24 d_p bed (the thesis's: 160 x 65 x 40), vertical bed "
        "26 x 26 x 40 d_p (thesis: 80 x 80 x 140), fewer Froude numbers and "
        "accelerations, parametric variants on the baseline bed."
    ),
    "thesis": "Scale thesis: the thesis's beds and sweeps.",
}


def _fmt(x, spec=".3g"):
    return (
        "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)
    )


def _verdict(ours, theirs, se=None, rel=0.1):
    if ours is None or not np.isfinite(ours):
        return "not measured", "bad"
    tol = 2 * se if se is not None and np.isfinite(se) and se > 0 else rel * abs(theirs)
    diff = ours - theirs
    pct = f" ({100 * diff / theirs:+.0f} %)" if theirs else ""
    if abs(diff) <= tol:
        return f"agrees within {'2 SE' if se else f'{rel:.0%}'}", "ok"
    return f"DISAGREES by {diff:+.3g}{pct}", "bad"


def comparison_rows(s) -> list[dict]:
    rows = []
    n, se = s["vertical_exponent"]
    v, c = _verdict(n, analysis.THESIS_EXPONENT, se)
    rows.append(
        dict(
            what="vertical penetration exponent n (F ~ z^n)",
            thesis="1.3",
            ours=f"{_fmt(n)} +- {_fmt(se)}",
            verdict=v,
            cls=c,
        )
    )
    st = s["steady"]
    if st["fit"]:
        f = st["fit"]
        rows.append(
            dict(
                what="steady plateau F0 (Fr < 1)",
                thesis="constant (no value given)",
                ours=f"{_fmt(f['plateau'])} +- {_fmt(f['plateau_se'])}",
                verdict="-",
                cls="",
            )
        )
        rows.append(
            dict(
                what="steady slope dF*/dFr above Fr = 1",
                thesis="linear increase (no value given)",
                ours=f"{_fmt(f['slope'])} +- {_fmt(f['slope_se'])}",
                verdict="increases" if f["slope"] > 0 else "DOES NOT INCREASE",
                cls="ok" if f["slope"] > 0 else "bad",
            )
        )
    base = s["variants"].get("baseline", {}).get("unsteady", {})
    for a, (ta, tb, tc) in analysis.THESIS_TABLE_4_1.items():
        theirs = ta * 0.01**tb + tc
        u = base.get(a)
        ours = u["f_prime_001"] if u else None
        v, c = _verdict(ours, theirs)
        how = u["f_prime_001_how"] if u else "not run at this scale"
        rows.append(
            dict(
                what=f"F'(Fr = 0.01) at a = {a:g} m/s2 (thesis: its Table 4-1 fit; ours: {how})",
                thesis=f"{theirs:.3f}",
                ours=_fmt(ours),
                verdict=v,
                cls=c,
            )
        )
    return rows


def _reduction_rows(s):
    out = []
    for r in s["reductions"]:
        ours = r["ours_percent"]
        if ours is None or not np.isfinite(ours):
            v, c = "not measured", "bad"
        else:
            diff = ours - r["thesis_percent"]
            ok = abs(diff) <= max(1.0, 0.25 * abs(r["thesis_percent"]))
            v = "agrees (within 1 point or 25 %)" if ok else f"DISAGREES by {diff:+.1f} points"
            c = "ok" if ok else "bad"
        out.append(
            dict(
                change=r["change"],
                acceleration=f"{r['acceleration']:g}",
                thesis=f"{r['thesis_percent']:.1f}",
                ours=_fmt(ours, ".1f"),
                how=r["how"],
                verdict=v,
                cls=c,
            )
        )
    return out


def _fit_rows(s):
    fits = {}
    for var, d in s["variants"].items():
        rows = []
        for a, u in sorted(d["unsteady"].items()):
            f = u["fit"]
            t = analysis.THESIS_TABLE_4_1.get(a)
            pm = (
                (lambda k: f"{f[k]:.4g} +- {f[k + '_se']:.2g}")
                if np.isfinite(f["a"])
                else (lambda k: "fit failed")
            )
            rows.append(
                dict(
                    acc=f"{a:g}",
                    a=pm("a"),
                    b=pm("b"),
                    c=pm("c"),
                    f001=_fmt(u["fit_at_001"]),
                    low=f"{_fmt(u['low']['mean'])} +- {_fmt(u['low']['se'], '.2g')}",
                    frmax=_fmt(u["froude_max"]),
                    thesis=(
                        f"{t[0]}, {t[1]}, {t[2]} ({t[0] * 0.01 ** t[1] + t[2]:.3f})"
                        if t and var == "baseline"
                        else "-"
                    )
                    + ("" if f["ok"] else f"; ours: {f['reason']}"),
                )
            )
        if rows:
            fits[var] = rows
    return fits


SECTIONS = {  # the page's sections before the figures (jinja, the numbers of ``_page_data``)
    "Our numbers beside the thesis's": """<table><tr><th class="l">quantity</th><th>thesis</th><th>graindrag</th><th class="l">verdict</th></tr>
{% for r in comparison %}<tr><td class="l">{{ r.what }}</td><td>{{ r.thesis }}</td><td>{{ r.ours }}</td>
<td class="l {{ r.cls }}">{{ r.verdict }}</td></tr>
{% endfor %}</table>""",
    "Steady drag (Fig 3-11)": """<p>Steady state starts where the MSER-5 rule puts it (the truncation that minimises the standard
error of the remaining mean, searched over the first half of each run); errors are batch-means
standard errors. Fit: F* = F0 + s max(Fr - 1, 0).</p>
<table><tr><th>Fr</th><th>F*</th><th>+-</th><th>steady from (mm)</th><th>samples</th></tr>
{% for r in steady %}<tr><td>{{ "%.3g"|format(r.froude) }}</td><td>{{ "%.2f"|format(r.mean) }}</td>
<td>{{ "%.2f"|format(r.se) }}</td><td>{{ "%.2f"|format(r.start_displacement_m * 1000) }}</td>
<td>{{ r.samples }}</td></tr>{% endfor %}</table>""",
    "Accelerating intruders: Eqn 4.2 fits (Table 4-1)": """<p>F'_unsteady = a Fr^b + c fitted to the binned F' of each acceleration (weights: the bins'
errors). F'(0.01) is the fit at Fr = 0.01; "F' Fr&lt;0.02" the mean of the raw samples there.</p>
{% for var, rows in fits.items() %}<h3>{{ var }}</h3>
<table><tr><th>a (m/s2)</th><th>a</th><th>b</th><th>c</th><th>F'(0.01)</th><th>F' Fr&lt;0.02</th>
<th>Fr reached</th><th class="l">thesis a, b, c (F'(0.01))</th></tr>
{% for r in rows %}<tr><td>{{ r.acc }}</td><td>{{ r.a }}</td><td>{{ r.b }}</td><td>{{ r.c }}</td>
<td>{{ r.f001 }}</td><td>{{ r.low }}</td><td>{{ r.frmax }}</td><td class="l">{{ r.thesis }}</td></tr>
{% endfor %}</table>{% endfor %}""",
    "Parametric study: drag reductions at Fr = 0.01": """<table><tr><th class="l">change</th><th>a (m/s2)</th><th>thesis (%)</th><th>graindrag (%)</th>
<th class="l">from</th><th class="l">verdict</th></tr>
{% for r in reductions %}<tr><td class="l">{{ r.change }}</td><td>{{ r.acceleration }}</td>
<td>{{ r.thesis }}</td><td>{{ r.ours }}</td><td class="l">{{ r.how }}</td>
<td class="l {{ r.cls }}">{{ r.verdict }}</td></tr>{% endfor %}</table>""",
    "Vertical penetration (Fig 3-13)": """<table><tr><th>v (m/s)</th><th>exponent n</th><th>+-</th><th>points</th></tr>
{% for r in vertical %}<tr><td>{{ r.v }}</td><td>{{ r.n }}</td><td>{{ r.se }}</td><td>{{ r.points }}</td></tr>
{% endfor %}</table>""",
    "Force-chain fabric": """<p>Force-weighted fabric tensor of the contact normals within 2 D of the intruder at the end of
each run; anisotropy = (l1 - l3) / trace; angle of the major axis from the direction of motion in
the x-y plane.</p>
<table><tr><th class="l">run</th><th>Fr at the end</th><th>contacts</th><th>anisotropy</th>
<th>major axis (deg)</th></tr>
{% for r in fabric %}<tr><td class="l">{{ r.label }} ({{ r.kind }})</td><td>{{ "%.3g"|format(r.froude_end) }}</td>
<td>{{ r.contacts }}</td><td>{{ "%.3f"|format(r.anisotropy) }}</td><td>{{ "%.0f"|format(r.major_angle_deg) }}</td></tr>
{% endfor %}</table>""",
}
RUNS = """<p>Each run is keyed by its scenario digest; its results are <code>runs/KEY.nc</code> (netCDF,
with the scenario and provenance in its attributes).</p>
{% for r in runs %}<details><summary><code>{{ r.key }}</code> {{ r.study }} / {{ r.variant }} /
{{ r.label }} {{ r.timing }}</summary><pre>{{ r.toml }}</pre></details>
{% endfor %}"""


def _render(text: str, **data) -> str:
    return jinja2.Environment(autoescape=True).from_string(text).render(**data)


def page(s, folder: StudyFolder) -> Page:
    """The report: the comparison with the thesis, the steady, unsteady, parametric and
    vertical tables, the fabric, and every run's scenario (after the figures)."""
    man = folder.manifest
    seen, runs_ = set(), []
    for e in folder.entries:
        if e.key in seen:
            continue
        seen.add(e.key)
        t = man.get("timings", {}).get(e.key, {})
        timing = (
            f"({t['wall_s']:.0f} s)"
            if "wall_s" in t
            else (f"(FAILED: {t['error']})" if "error" in t else "(not run)")
        )
        runs_.append(
            dict(
                key=e.key,
                study=e.study,
                variant=e.variant,
                label=e.label,
                timing=timing,
                toml=e.scenario.to_toml(),
            )
        )
    missing = s["missing"]
    head = (
        f"<p>graindrag {escape(str(man.get('graindrag_version')))}; {len(seen)} runs "
        f"({len(seen) - len(missing)} with results"
        + (
            f',\n<span class="bad">{len(missing)} missing: {escape(", ".join(missing))}</span>'
            if missing
            else ""
        )
        + f");\nmachine: {escape(report.machine(man))}; sweep wall time "
        f"{escape(sweep_wall(man.get('sweeps', []), 'min'))}.</p>\n"
        f"<p>{escape(SCALE_NOTES.get(s['scale'], ''))}</p>"
    )
    data = dict(
        comparison=comparison_rows(s),
        steady=s["steady"]["rows"],
        fits=_fit_rows(s),
        reductions=_reduction_rows(s),
        vertical=[
            dict(
                v=f"{v['velocity']:g}",
                n=_fmt(v["fit"]["exponent"]),
                se=_fmt(v["fit"]["exponent_se"]),
                points=v["fit"]["points"],
            )
            for v in s["vertical"]
        ],
        fabric=s["fields"].get("fabric", []),
    )
    return Page(
        title=f"study {s['name']}, scale {s['scale']}",
        header=head,
        sections=[dict(title=t, html=_render(x, **data)) for t, x in SECTIONS.items()],
        appendix=[dict(title="Runs", html=_render(RUNS, runs=runs_))],
    )


def figures(s, out) -> list:
    """The thesis's figures (``thesis_figures.draw_all``)."""
    return [(name, p, c) for name, (p, c) in thesis_figures.draw_all(s["_folder"], s, out).items()]


def _summarize(folder: StudyFolder) -> dict:
    return dict(summarize(folder), _folder=folder)


def summary_json(s) -> dict:
    """The report's numbers (no sample series): the steady table and fit, the vertical
    exponents, per variant the steady table and each acceleration's Eqn 4.2 fit and
    F'(0.01), the reductions beside the thesis's, and the fabric."""
    unsteady_keys = (
        "key",
        "fit",
        "low",
        "fit_at_001",
        "f_prime_001",
        "f_prime_001_how",
        "froude_max",
    )
    return report.public(
        dict(
            study=s["name"],
            scale=s["scale"],
            runs_missing=len(s["missing"]),
            steady=s["steady"],
            vertical=[
                dict(key=v["key"], velocity=v["velocity"], fit=v["fit"]) for v in s["vertical"]
            ],
            vertical_exponent=dict(zip(("mean", "se"), s["vertical_exponent"])),
            thesis_vertical_exponent=analysis.THESIS_EXPONENT,
            variants={
                var: dict(
                    steady=d["steady"],
                    unsteady={
                        a: {k: u[k] for k in unsteady_keys} for a, u in d["unsteady"].items()
                    },
                )
                for var, d in s["variants"].items()
            },
            reductions=s["reductions"],
            fabric=s["fields"].get("fabric", []),
        )
    )


def _study(name: str, about: str) -> Study:
    return Study(
        name=name,
        scales=SCALES,
        runs=lambda scale_name, lead_in_D=0.0: runs(name, scale_name, lead_in_D),
        summarize=_summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        options=("lead_in_D",),
        about=about,
    )


STUDIES = (
    _study("steady", "steady drag against Froude number (Fig 3-11)"),
    _study("vertical", "vertical penetration (Fig 3-13)"),
    _study("unsteady", "accelerating intruders (Eqn 4.2, Table 4-1)"),
    _study("parametric", "the material variants' drag reductions (thesis 4.1)"),
    _study("thesis", "the thesis's four studies together"),
)
