"""The answer study (issue 13): does acceleration change granular drag?  In the bed the
finite-size table chose, each run on independent beds (replicas): steady runs over the
Froude range (adaptive length), accelerating and decelerating runs with steady lead-ins,
the material variants (each pouring its own bed), and vertical runs in beds of growing
width; at ``tiny`` and ``standard`` scale it holds the finite-size and insertion
studies' runs too.

Its report leads with the added mass and its sign and keeps every disagreement with the
thesis in view.  Every number is an ensemble mean over independent beds (replicas) with
the standard error of their scatter; where a study has one replica the error is the
within-run batch-means error and the report says so.  The methods are in
``added_mass``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.scenario import preset
from graindrag.studies import added_mass, analysis, beds, finite_size, insertion, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, groups, run_report, uniq
from graindrag.studies.plan import (
    BedShape,
    Run,
    bed_base,
    bed_rules,
    ramp_runs,
    scale_of,
    slug,
    steady_scenario,
)
from graindrag.studies.report import pm, public, span, table

NAME = "answer"


@dataclass(frozen=True)
class AnswerScale:
    """The answer study's runs at one scale (its bed and replicas: ``plan.BED_RULES``):
    steady runs at ``steady_froude``; ramps from ``initial_froude`` to ``final_froude``
    at ``accelerations_m_per_s2`` and ``decelerations`` (Fr from, Fr to, |a| m/s2);
    the ``variants`` (``plan.VARIANTS``) other than the baseline at ``variant_froude``
    and ``variant_accelerations_m_per_s2``; vertical runs in beds ``vertical_widths_d``
    wide and ``vertical_height_d`` high at ``vertical_speed_m_per_s``."""

    steady_froude: tuple[float, ...]
    accelerations_m_per_s2: tuple[float, ...]
    decelerations: tuple[tuple[float, float, float], ...]
    variants: tuple[str, ...]
    variant_froude: tuple[float, ...]
    variant_accelerations_m_per_s2: tuple[float, ...]
    vertical_widths_d: tuple[float, ...]
    vertical_height_d: float
    vertical_speed_m_per_s: float
    initial_froude: float = 0.01
    final_froude: float = 1.5
    with_parts: bool = True  # the study holds the finite-size and insertion runs
    # fewer replicas for some runs: (name, n) keeps the replicas 0..n-1 of the runs whose
    # "variant: label" is name, or of every run of a variant when name is "variant:" (n =
    # 0 drops them); dropping runs leaves the others' digests, and so their finished
    # results, as they are
    replica_limits: tuple[tuple[str, int], ...] = ()


SCALES = {
    "tiny": AnswerScale(
        steady_froude=(0.3, 1.0, 3.0),
        accelerations_m_per_s2=(10.0,),
        decelerations=((1.5, 0.3, 10.0),),
        variants=("baseline",),
        variant_froude=(),
        variant_accelerations_m_per_s2=(),
        vertical_widths_d=(25,),
        vertical_height_d=12,
        vertical_speed_m_per_s=0.2,
        initial_froude=0.3,
        final_froude=1.5,
    ),
    "standard": AnswerScale(
        steady_froude=(0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0),
        accelerations_m_per_s2=(0.1, 1.0, 10.0),
        decelerations=((1.5, 0.01, 1.0), (1.5, 0.01, 10.0)),
        # cut to the issue's ~20 CPU-hours (2026-12-17, after 79 runs had finished): the
        # ramps start at Fr 0.1 (a 0.5 D lead-in at Fr 0.01 is 1.4 CPU-h a run, the ramp
        # itself minutes); no steady run at Fr 0.01 (2.9-11.5 CPU-h each) and one at 0.03;
        # the friction variants on two beds, the 60 d_p vertical bed on one. The beds
        # still settle for Fr 0.01 (the decelerations end there), so no finished run's
        # digest changed
        initial_froude=0.1,
        replica_limits=(
            ("baseline: steady Fr = 0.01", 0),
            ("baseline: steady Fr = 0.03", 1),
            ("friction 0.1:", 2),
            ("friction 0.5:", 2),
            ("baseline: vertical, width 60 d_p", 1),
        ),
        variants=("baseline", "friction 0.1", "friction 0.5"),
        variant_froude=(0.1, 1.0, 3.0),
        variant_accelerations_m_per_s2=(10.0,),
        vertical_widths_d=(25, 40, 60),
        vertical_height_d=40,
        vertical_speed_m_per_s=0.1,
    ),
    # a first measurement of the added mass in the finite-size study's base bed (not yet
    # proven free of finite-size effects), over Fr 0.3 - 1.5, where runs are cheap: the
    # sign both ways (accelerating 1 and 10 m/s^2 from Fr 0.3, decelerating back to it)
    "quick": AnswerScale(
        steady_froude=(0.3, 0.5, 1.0, 1.5, 2.0, 3.0),
        accelerations_m_per_s2=(1.0, 10.0),
        decelerations=((1.5, 0.3, 1.0), (1.5, 0.3, 10.0)),
        variants=("baseline",),
        variant_froude=(),
        variant_accelerations_m_per_s2=(),
        vertical_widths_d=(),
        vertical_height_d=40,
        vertical_speed_m_per_s=0.1,
        initial_froude=0.3,
        final_froude=1.5,
        with_parts=False,
    ),
}


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Every run of the study at a scale (with the finite-size and insertion runs where
    ``with_parts``), each on ``replicas`` independent beds (the scale's by default)."""
    sc = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    tiny = preset("tiny")
    slowest = tiny.velocity_for_froude(
        min(sc.initial_froude, min(sc.steady_froude), *(d[1] for d in sc.decelerations))
    )
    out = (
        finite_size.runs(scale_name, replicas) + insertion.runs(scale_name, replicas)
        if sc.with_parts
        else []
    )
    for rep in range(replicas or rules.replicas):
        for variant in sc.variants:
            base = bed_base(
                rules,
                rules.bed,
                f"answer-{slug(variant)}-r{rep}",
                rep,
                variant,
                slowest_m_per_s=slowest,
            )
            frs = sc.steady_froude if variant == "baseline" else sc.variant_froude
            for fr in frs:
                out.append(
                    Run(
                        NAME,
                        variant,
                        f"steady Fr = {fr:g}",
                        steady_scenario(rules, base, fr, f"{base.name}-steady-Fr{fr:g}"),
                        {"froude": fr, "acceleration": 0.0, "replica": rep, "kind": "steady"},
                    )
                )
            accs = (
                sc.accelerations_m_per_s2
                if variant == "baseline"
                else sc.variant_accelerations_m_per_s2
            )
            decs = sc.decelerations if variant == "baseline" else ()
            out += ramp_runs(
                rules, base, rep, variant, accs, decs, (sc.initial_froude, sc.final_froude), NAME
            )
        for w in sc.vertical_widths_d:
            shape = BedShape(max(w, 25.0), w, 0.0, 0.0)
            base = bed_base(rules, rules.bed, f"answer-vertical-w{w:g}-r{rep}", rep)
            d, D = base.grains.diameter_m, base.intruder.diameter_m
            h = sc.vertical_height_d * d
            v = sc.vertical_speed_m_per_s
            s = base.with_changes(
                bed={"length_x_m": shape.length_d * d, "length_z_m": w * d, "height_m": h},
                intruder={"depth_m": 0.5 * D},
                motion={
                    "kind": "vertical",
                    "velocity_m_per_s": v,
                    "travel_m": h - D - d,
                    "steady_error_fraction": None,
                    "min_travel_m": 0.0,
                },
                output={"record_every_steps": max(1, rules.record_every_steps // 2)},
            )
            out.append(
                Run(
                    NAME,
                    "baseline",
                    f"vertical, width {w:g} d_p",
                    s,
                    {"velocity": v, "width_d": w, "replica": rep, "kind": "vertical"},
                )
            )
    return [r for r in out if r.study != NAME or _within_replica_limits(sc, r)]


def _within_replica_limits(sc: AnswerScale, r: Run) -> bool:
    name = f"{r.variant}: {r.label}"
    for prefix, n in sc.replica_limits:  # a whole "variant: label", or "variant:" for all
        if name == prefix or (prefix.endswith(":") and name.startswith(prefix)):
            return r.params.get("replica", 0) < n
    return True


# ============================================================== summary

STEADY_MODEL = (
    "F_steady(Fr) for F' and the added mass: the ensemble-mean steady F* "
    "interpolated linearly in log Fr between the measured Froude numbers (held at "
    "the end values outside them): no law fitted over the range, only the "
    "interpolation between its points assumed. A misfit of this reference (or a "
    "drag that differs between the ramps' and the steady runs' travel and history) "
    "common to accelerating and decelerating runs adds to the one's m_a and takes "
    "from the other's: their agreement, and the fit with a common offset, test "
    "it. Ramp samples outside the measured Froude range are left out of the "
    "added-mass fit and of F' (the report counts them)"
)


def answer(study: StudyFolder) -> dict | None:
    """Per variant the steady law (ensemble table, three-regime and hinge fits), the
    added mass of the ramps and F' along them; per bed width the vertical exponent
    (None: no answer run in the folder)."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    out = dict(variants={})
    for var, ve in groups(es, lambda e: e.variant).items():
        steady_e = [e for e in ve if e.params.get("kind") == "steady"]
        ramp_e = [e for e in ve if e.params.get("kind") in ("accelerating", "decelerating")]
        by_fr, flagged = added_mass.steady_groups(steady_e)
        steady_rows = []
        for fr, g in by_fr.items():
            ens = added_mass.ensemble([x["mean"] for x in g], [x["se"] for x in g])
            e0 = next(e for e in steady_e if e.key == g[0]["key"])
            sc = e0.scenario
            phi = run_report(e0).get("bed", {}).get("packing_fraction_bulk", 0.6)
            depth = float(np.mean(e0.ds["depth_m"].values))
            k = added_mass.hydrostatic_k(
                ens["mean"] * sc.grain_mass_kg * G,
                phi,
                sc.grains.density_kg_per_m3,
                depth,
                sc.intruder_radius_m,
            )
            steady_rows.append(
                dict(
                    froude=fr,
                    fstar=ens,
                    K=float(k),
                    packing_fraction=phi,
                    depth_m=depth,
                    replicas=len(g),
                )
            )
        fr = [r["froude"] for r in steady_rows]
        mean = [r["fstar"]["mean"] for r in steady_rows]
        se = [r["fstar"]["se"] for r in steady_rows]
        kumar = (
            added_mass.kumar_fit(fr, mean, se)
            if len(fr) >= 6
            else dict(ok=False, reason=(f"{len(fr)} Froude numbers"))
        )
        hinge = analysis.steady_fit(fr, mean, se) if fr else None
        model = added_mass.interpolated_steady(fr, mean) if fr else None
        vres = dict(
            steady=steady_rows,
            not_steady=flagged,
            kumar=kumar,
            hinge=hinge,
            steady_model=STEADY_MODEL,
        )
        if model is not None and ramp_e:
            sc0 = ramp_e[0].scenario
            m_p_g = sc0.grain_mass_kg * G
            phi = np.mean([r["packing_fraction"] for r in steady_rows]) if steady_rows else 0.6
            V = math.pi / 6 * sc0.intruder.diameter_m**3
            m_disp = phi * sc0.grains.density_kg_per_m3 * V
            ramps = []
            fprime = {}
            lo, hi = min(fr) * (1 - 1e-9), max(fr) * (1 + 1e-9)
            outside = total = 0
            for e in ramp_e:
                r = added_mass.ramp_samples(e.ds)
                inside = (r["froude"] >= lo) & (r["froude"] <= hi)
                outside += int(np.sum(~inside))
                total += len(inside)
                r = {k: x[inside] for k, x in r.items()}
                r["acceleration"] = e.params["acceleration"]
                r["replica"] = e.params.get("replica", 0)
                if len(r["froude"]):  # a ramp wholly outside the range is not in the fit
                    ramps.append(r)
                fp = e.ds["drag_star"].values / model(e.ds["froude"].values)
                frv = e.ds["froude"].values
                acc = (e.ds["acceleration_m_per_s2"].values != 0) & (frv >= lo) & (frv <= hi)
                fprime.setdefault(e.params["acceleration"], []).append(
                    dict(
                        froude=e.ds["froude"].values[acc],
                        f_prime=fp[acc],
                        displacement_D=e.ds["displacement_m"].values[acc] / sc0.intruder.diameter_m,
                        replica=e.params.get("replica", 0),
                        lead_in_D=e.params.get("lead_in_D"),
                    )
                )
            steady_groups = [[x for x in g] for g in by_fr.values()]
            vres["added_mass"] = added_mass.added_mass(
                ramps, steady_groups, added_mass.interpolated_steady, m_p_g, m_disp
            )
            for part, keep in (
                ("accelerating", lambda r: r["acceleration"] > 0),
                ("decelerating", lambda r: r["acceleration"] < 0),
            ):
                sub = [r for r in ramps if keep(r)]
                if sub:
                    one = added_mass.added_mass(
                        sub, steady_groups, added_mass.interpolated_steady, m_p_g, m_disp
                    )
                    vres["added_mass"][f"{part}_only"] = dict(
                        value=one["value"], ci95=one["ci95"], n_runs=one["n_runs"]
                    )
            am = vres["added_mass"]
            am["displaced_mass_kg"] = m_disp
            am["intruder_diameter_m"] = sc0.intruder.diameter_m
            am["with_offset"] = added_mass.added_mass_with_offset(ramps, model, m_p_g, m_disp)
            fit_lo = min((float(r["froude"].min()) for r in ramps), default=math.nan)
            fit_hi = max((float(r["froude"].max()) for r in ramps), default=math.nan)
            if np.isfinite(fit_lo) and fit_hi > fit_lo:
                mid = math.sqrt(fit_lo * fit_hi)
                am["froude_windows"] = added_mass.added_mass_in_windows(
                    ramps, model, m_p_g, m_disp, [fit_lo, mid, fit_hi * (1 + 1e-9)]
                )
            am["residuals"] = added_mass.ramp_offsets(ramps, model, m_p_g, m_disp, am["value"])
            am["froude_range"] = [fit_lo, fit_hi]  # the ramps' samples in the fit
            am["steady_froude_range"] = [float(min(fr)), float(max(fr))]
            am["ramp_samples_outside_range"] = [outside, total]
            vres["f_prime"] = _f_prime_table(fprime)
            vres["_fprime_raw"] = fprime
            vres["_ramps"] = ramps
            vres["_model"] = model
            vres["_m"] = (m_p_g, m_disp)
        out["variants"][var] = vres
    # vertical -------------------------------------------------------------
    vert = {}
    for w, g in groups(
        [e for e in es if e.params.get("kind") == "vertical"], lambda e: e.params["width_d"]
    ).items():
        fits, prof = [], []
        for e in g:
            sc = e.scenario
            z, f = analysis.vertical_profile(e.ds, sc.intruder_radius_m, sc.grains.diameter_m)
            fits.append(analysis.power_law_fit(z, f))
            prof.append((z, f))
        vert[w] = dict(
            exponent=added_mass.ensemble(
                [x["exponent"] for x in fits], [x["exponent_se"] for x in fits]
            ),
            fit_range_d=[
                float(min(p[0].min() for p in prof if len(p[0]))),
                float(max(p[0].max() for p in prof if len(p[0]))),
            ]
            if any(len(p[0]) for p in prof)
            else None,
            replicas=len(g),
            _profiles=prof,
            _fits=fits,
        )
    out["vertical"] = dict(sorted(vert.items()))
    return out


def _f_prime_table(fprime) -> dict:
    """Per acceleration: F' binned in Fr, per replica and then their ensemble."""
    out = {}
    for a, reps in sorted(fprime.items()):
        reps = [r for r in reps if len(r["froude"])]
        if not reps:  # no sample inside the measured steady range
            continue
        lo = min(float(np.min(r["froude"])) for r in reps if len(r["froude"]))
        hi = max(float(np.max(r["froude"])) for r in reps if len(r["froude"]))
        edges = analysis.froude_edges(max(lo, 1e-3) * 0.9999, hi * 1.0001, per_decade=5)
        per = [analysis.bin_in_froude(r["froude"], r["f_prime"], edges) for r in reps]
        centres = sorted({float(c) for p in per for c in p["froude"]})
        rows = []
        for c in centres:
            vals = [
                float(p["mean"][list(p["froude"]).index(c)]) for p in per if c in list(p["froude"])
            ]
            ses = [
                float(p["se"][list(p["froude"]).index(c)]) for p in per if c in list(p["froude"])
            ]
            rows.append(dict(froude=c, **added_mass.ensemble(vals, ses)))
        first = [r for r in rows if r["froude"] <= 2 * lo]
        fb = first[0] if first else None
        p = analysis.THESIS_TABLE_4_1.get(a) if a > 0 else None
        for r in rows:  # the thesis's Table 4-1 fit at the same Froude number
            r["thesis"] = (
                float(analysis.power_model(dict(a=p[0], b=p[1], c=p[2]), r["froude"]))
                if p
                else None
            )
        out[a] = dict(
            bins=rows,
            lead_in_D=reps[0]["lead_in_D"],
            replicas=len(reps),
            first_bin=fb,
            thesis_f_prime_at_001=analysis.THESIS_F_PRIME.get(a) if p else None,
        )
    return out


def planned(manifest: dict) -> dict | None:
    """What the study's own manifest planned (not today's presets, which may have moved
    on): the ramps' Froude range, the replicas of most run groups ("variant: label"),
    the groups planned with fewer, and the groups the scale's replica limits left out
    entirely (0: in no manifest, so named from the preset)."""
    runs = [r for r in manifest.get("runs", []) if r.get("study") == "answer"]
    if not runs:
        return None
    counts: dict[str, int] = {}
    for r in runs:
        g = f"{r['variant']}: {r['label']}"
        counts[g] = counts.get(g, 0) + 1
    most = max(counts.values())
    ramps = [r["params"] for r in runs if r["params"].get("kind") == "accelerating"]
    limits = []
    for var in dict.fromkeys(r["variant"] for r in runs):
        mine = {g: n for g, n in counts.items() if g.startswith(f"{var}: ")}
        if len(set(mine.values())) == 1 and next(iter(mine.values())) < most:
            limits.append(dict(runs=f"{var}:", replicas=next(iter(mine.values()))))  # all
        else:
            limits += [dict(runs=g, replicas=n) for g, n in mine.items() if n < most]
    sc = SCALES.get(manifest.get("scale"))
    for prefix, n in sc.replica_limits if sc else ():
        if n == 0 and not any(g.startswith(prefix) for g in counts):
            limits.append(dict(runs=prefix, replicas=0))
    return dict(
        ramps_froude=[
            min(p["initial_froude"] for p in ramps),
            max(p["final_froude"] for p in ramps),
        ]
        if ramps
        else None,
        replicas=most,
        replica_limits=sorted(limits, key=lambda x: x["runs"]),
    )


def summarize(folder: StudyFolder) -> dict:
    """The head (``beds.summary``), the finite-size and insertion parts, this study's
    and what its manifest planned."""
    s = beds.summary(folder)
    s["finite_size"] = finite_size.finite_size(folder)
    s["insertion"] = insertion.insertion(folder)
    s["answer"] = answer(folder)
    s["plan"] = planned(folder.manifest)
    return s


def summary_json(s) -> dict:
    """The summary.json of the issue: finite_size, insertion, replicas, added_mass,
    steady_regimes, f_prime, vertical_exponent (and the rest, JSON-ready)."""
    base = (s.get("answer") or {}).get("variants", {}).get("baseline", {})
    am = base.get("added_mass")
    return dict(
        beds.summary_head(s),
        finite_size=public(s["finite_size"]),
        insertion=public(s["insertion"]),
        added_mass=public(am) if am else None,
        steady_regimes=public(base.get("kumar")) if base else None,
        steady_model=STEADY_MODEL,
        steady_table=public(base.get("steady")) if base else None,
        not_steady=public(base.get("not_steady")) if base else None,
        f_prime=public(base.get("f_prime")) if base else None,
        variants={
            v: dict(
                added_mass=public(r.get("added_mass")),
                f_prime=public(r.get("f_prime")),
                steady=public(r.get("steady")),
            )
            for v, r in ((s.get("answer") or {}).get("variants") or {}).items()
            if v != "baseline"
        },
        vertical_exponent={
            str(w): public(
                dict(exponent=v["exponent"], fit_range_d=v["fit_range_d"], replicas=v["replicas"])
            )
            for w, v in ((s.get("answer") or {}).get("vertical") or {}).items()
        },
        thesis_vertical_exponent=analysis.THESIS_EXPONENT,
        plan=s.get("plan"),
    )


# =============================================================== report


def _acc_color(a, accs):
    plt = report.plt()
    accs = sorted(set(accs))
    i = accs.index(a)
    return plt.cm.viridis(0.05 + 0.85 * i / max(len(accs) - 1, 1))


def fig_steady(v, out, name="steady_law"):
    plt = report.plt()
    t = v["steady"]
    fr = np.array([r["froude"] for r in t])
    m = np.array([r["fstar"]["mean"] for r in t])
    e = np.array([r["fstar"]["se"] for r in t])
    fig, ax = plt.subplots(figsize=(5.2, 3.6), constrained_layout=True)
    ax.errorbar(fr, m, yerr=e, fmt="o", capsize=3, color="k", label="graindrag (ensemble)")
    x = np.logspace(np.log10(fr.min() / 1.3), np.log10(fr.max() * 1.3), 300)
    if v["kumar"].get("ok"):
        ax.plot(
            x,
            v["kumar"]["model"](x),
            "-",
            color="tab:red",
            lw=1,
            label="three regimes (Kumar et al. 2017)",
        )
    if v["hinge"]:
        ax.plot(
            x,
            v["hinge"]["model"](x),
            ":",
            color="tab:blue",
            lw=1,
            label="thesis's form: plateau, linear above Fr = 1",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Fr = 2v / sqrt(gR)")
    ax.set_ylabel("F* = F / (m_p g)")
    ax.legend(fontsize=7)
    return report.save(fig, out, name)


def fig_f_prime(v, out):
    plt = report.plt()
    fp = v["f_prime"]
    accs = list(fp)
    fig, ax = plt.subplots(figsize=(5.6, 3.8), constrained_layout=True)
    for a in accs:
        c = _acc_color(a, accs)
        b = fp[a]["bins"]
        x = np.array([r["froude"] for r in b])
        y = np.array([r["mean"] for r in b])
        e = np.array([r["se"] for r in b])
        kind = "accelerating" if a > 0 else "decelerating"
        ax.errorbar(
            x,
            y,
            yerr=e,
            fmt="o-" if a > 0 else "s--",
            ms=3,
            capsize=2,
            color=c,
            lw=0.8,
            label=f"{kind} {abs(a):g} m/s2",
        )
        if a > 0 and abs(a) in analysis.THESIS_TABLE_4_1:
            p = analysis.THESIS_TABLE_4_1[abs(a)]
            xx = np.logspace(np.log10(max(x.min(), 0.01)), np.log10(x.max()), 100)
            ax.plot(
                xx,
                analysis.power_model(dict(a=p[0], b=p[1], c=p[2]), xx),
                ":",
                color=c,
                lw=1.2,
                label=f"thesis Table 4-1, {a:g} m/s2",
            )
    ax.axhline(1, color="k", lw=0.6)
    ax.set_xscale("log")
    report.plain_log_ticks(ax)
    ax.set_xlabel("Fr")
    ax.set_ylabel("F' = F* / F*_steady(Fr)")
    ax.legend(fontsize=6, ncol=2)
    return report.save(fig, out, "f_prime")


def fig_added_mass(v, out):
    plt = report.plt()
    m_p_g, m_disp = v["_m"]
    model = v["_model"]
    accs = sorted({r["acceleration"] for r in v["_ramps"]})
    fig, ax = plt.subplots(figsize=(5.2, 3.6), constrained_layout=True)
    labelled = set()
    for r in v["_ramps"]:
        resid = (r["drag_N"] - m_p_g * model(r["froude"])) / (m_disp * G)
        a = r["acceleration"]
        ax.errorbar(
            [np.mean(r["a"]) / G],
            [np.mean(resid)],
            yerr=[np.std(resid) / math.sqrt(max(len(resid) / 20, 1))],
            fmt="o",
            color=_acc_color(a, accs),
            capsize=2,
            ms=4,
            label=None if a in labelled else f"{a:+g} m/s2",
        )
        labelled.add(a)
    am = v["added_mass"]
    x = np.linspace(-max(abs(a) for a in accs), max(abs(a) for a in accs), 10) / G
    ax.plot(x, am["value"] * x, "k-", lw=1, label=f"m_a = {am['value']:.3g} phi rho_p V")
    shown = False
    for lim in am["ci95"]:
        if lim is not None and np.isfinite(lim):
            ax.plot(x, lim * x, "k:", lw=0.7, label=None if shown else "95 % interval")
            shown = True
    ax.set_xlabel("a / g")
    ax.set_ylabel("(F - F_steady(v)) / (phi rho_p V g)")
    ax.legend(fontsize=7)
    return report.save(fig, out, "added_mass")


def fig_vertical(vert, out):
    plt = report.plt()
    fig, ax = plt.subplots(figsize=(5.2, 3.6), constrained_layout=True)
    ws = list(vert)
    for i, w in enumerate(ws):
        c = plt.cm.cividis(0.1 + 0.8 * i / max(len(ws) - 1, 1))
        for (z, f), fit in zip(vert[w]["_profiles"], vert[w]["_fits"]):
            ax.plot(z, f, "o", ms=2, color=c, alpha=0.6)
        ax.plot(
            [], [], "o", color=c, label=f"width {float(w):g} d_p: n = {pm(vert[w]['exponent'])}"
        )
    allz = np.concatenate(
        [p[0] for w in ws for p in vert[w]["_profiles"] if len(p[0])] or [np.array([1.0])]
    )
    if allz.size > 1:
        zz = np.linspace(allz.min(), allz.max(), 10)
        f0 = np.median([p[1][0] for w in ws for p in vert[w]["_profiles"] if len(p[1])])
        ax.plot(zz, f0 * (zz / zz[0]) ** analysis.THESIS_EXPONENT, "k:", label="thesis slope 1.3")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("z / d_p (depth of the lowest point)")
    ax.set_ylabel("F*")
    ax.legend(fontsize=7)
    return report.save(fig, out, "vertical")


def _added_mass_lead(am) -> str:
    """The report's lead on the added mass: the value with its bed-level interval, then
    what it rests on (the a^2 weighting, the Froude windows, a common offset, what the
    smallest acceleration resolves)."""
    lo, hi = am["ci95"]
    beds = am.get("by_bed") or {}
    txt = (
        f"<b>Added (virtual) mass: m_a = {am['value']:.3g} phi rho_p V, 95 % interval "
        f"[{lo:.3g}, {hi:.3g}]</b> from {am['n_runs']} accelerating and decelerating runs "
        f"(lead-ins left out); the interval {am.get('interval', '')}"
        + (
            " (per bed: " + ", ".join(f"{v:.3g}" for v in beds["per_bed"].values()) + ")"
            if beds.get("per_bed")
            else ""
        )
        + (
            f"; a bootstrap over runs within each acceleration, which ignores that a "
            f"bed's runs share its packing, gives [{am['ci95_run_bootstrap'][0]:.3g}, "
            f"{am['ci95_run_bootstrap'][1]:.3g}]"
            if beds and np.all(np.isfinite(am.get("ci95_run_bootstrap", [math.nan])))
            else ""
        )
        + f". Its sign is <b>{am['sign']}</b>. The thesis's Eqn 4.1 has a negative "
        "virtual mass (drag lowered by acceleration); added-mass studies (Aguilar &amp; "
        "Goldman 2016; Athani &amp; Rognon 2019) a positive one."
    )
    txt += "".join(
        f" {part.capitalize()} runs alone: m_a = {am[part + '_only']['value']:.3g}"
        f" [{am[part + '_only']['ci95'][0]:.3g}, {am[part + '_only']['ci95'][1]:.3g}]"
        f" ({am[part + '_only']['n_runs']} runs)."
        for part in ("accelerating", "decelerating")
        if part + "_only" in am
    )
    by = am.get("by_acceleration") or {}
    if by:
        txt += (
            " The least-squares estimate weights each sample by a^2, so the largest "
            "|a| carries it; per nominal acceleration: "
            + ", ".join(
                f"{float(a):+g} m/s2: {v:.3g}"
                for a, v in sorted(by.items(), key=lambda x: float(x[0]))
            )
            + "."
        )
    res = am.get("residuals") or {}
    for a, r in sorted(res.items(), key=lambda x: abs(float(x[0]))):
        if r["residual_fraction"] and abs(r["term_fraction"]) < 0.02:
            trav = (
                [t / am["intruder_diameter_m"] for t in r["travel_m"]]
                if am.get("intruder_diameter_m")
                else []
            )
            txt += (
                f" At {float(a):+g} m/s2 the term m_a a is {100 * r['term_fraction']:+.2g} % "
                f"of the steady drag, while these ramps' drag departs from the steady "
                f"reference by "
                + ", ".join(f"{100 * x:+.2g} %" for x in r["residual_fraction"])
                + (f" over {span(trav)} D of ramp" if trav else "")
                + ": an acceleration this small is below what the steady reference resolves, "
                "so it neither tests nor contradicts a constant m_a."
            )
    wo = am.get("with_offset") or {}
    if np.isfinite(wo.get("value", math.nan)):
        txt += (
            f" Fitted with a common offset c of the ramps' drag from the steady "
            f"reference (F - F_steady = m_a a + c, which a misfit of the steady reference "
            f"common to accelerating and decelerating runs would be): m_a = "
            f"{wo['value']:.3g}, c = {100 * wo['offset_fraction']:+.2g} % of the steady "
            "drag."
        )
    win = am.get("froude_windows") or []
    if len(win) > 1:
        txt += (
            " By Froude window of the ramps (both kinds / accelerating / decelerating): "
            + "; ".join(
                f"Fr {w['froude'][0]:.2g}-{w['froude'][1]:.2g}: {w['both']:.3g} / "
                f"{w['accelerating']:.3g} / {w['decelerating']:.3g}"
                for w in win
            )
            + f". So one constant m_a is an average over Fr {am['froude_range'][0]:.2g}-"
            f"{am['froude_range'][1]:.2g}, not a constant the runs show."
        )
    txt += f" {STEADY_MODEL}" + (
        f": {am['ramp_samples_outside_range'][0]} of {am['ramp_samples_outside_range'][1]} "
        f"ramp samples lay outside the steady runs' Fr {am['steady_froude_range'][0]:g}-"
        f"{am['steady_froude_range'][1]:g}."
        if am.get("ramp_samples_outside_range", [0])[0]
        else "."
    )
    return txt


def part_page(s) -> Page:
    """The answer's lead (the added mass, F' at the ramps' start, the plan's cuts), its
    disagreements with the thesis, and its steady-law and vertical sections."""
    out = Page(title="")
    ans = s["answer"]
    base = (ans or {}).get("variants", {}).get("baseline", {})
    am = base.get("added_mass")
    if am and np.isfinite(am["value"]):
        lo, hi = am["ci95"]
        out.lead.append(_added_mass_lead(am))
        if lo > 0:
            out.disagreements.append(
                f"Sign of the virtual mass: ours is positive (m_a = {am['value']:.3g}"
                f" phi rho_p V, 95 % [{lo:.3g}, {hi:.3g}]); the thesis's is negative."
            )
    elif ans is not None:
        out.lead.append(
            "<b>Added mass: not measured yet</b> (no finished accelerating run "
            "with a steady law to compare with)."
        )
    if base.get("f_prime"):
        rows = []
        for a, t in base["f_prime"].items():
            fb = t["first_bin"]
            th = fb.get("thesis") if fb else None
            rows.append(
                [
                    f"{'accelerating' if a > 0 else 'decelerating'} {abs(a):g}",
                    f"{t['lead_in_D']:g}",
                    t["replicas"],
                    f"{fb['froude']:.3g}" if fb else "n/a",
                    pm(fb) if fb else "n/a",
                    f"{th:.3f}" if th is not None else "-",
                    f"{t['thesis_f_prime_at_001']:.3f}"
                    if t["thesis_f_prime_at_001"] is not None
                    else "-",
                ]
            )
            if (
                fb
                and th is not None
                and np.isfinite(fb["mean"])
                and fb.get("se")
                and abs(fb["mean"] - th) > 2 * fb["se"]
            ):
                res = ((am or {}).get("residuals") or {}).get(float(a)) or {}
                small = res and abs(res.get("term_fraction", 1.0)) < 0.02
                out.disagreements.append(
                    f"F' at the start of the {a:g} m/s2 ramp: ours {pm(fb)} at "
                    f"Fr = {fb['froude']:.3g}, the thesis's Table 4-1 fit there "
                    f"{th:.3f} (difference {fb['mean'] - th:+.3f})"
                    + (
                        f"; at this acceleration m_a a is "
                        f"{100 * res['term_fraction']:.2g} % of the drag, so the "
                        "difference measures how far these ramps' drag sits from "
                        "the steady reference, not an effect of acceleration."
                        if small
                        else "."
                    )
                )
        out.lead.append(
            "<b>F' with steady lead-ins</b> at the first Froude bin of each ramp:"
            + table(
                [
                    "run",
                    "lead-in (D)",
                    "replicas",
                    "Fr",
                    "F'",
                    "thesis (Table 4-1) at this Fr",
                    "thesis at Fr = 0.01",
                ],
                rows,
            )
        )

    if ans:
        for var, v in ans["variants"].items():
            if not v["steady"]:
                continue
            rows = [
                [f"{r['froude']:g}", pm(r["fstar"]), f"{r['K']:.3g}", r["replicas"]]
                for r in v["steady"]
            ]
            k = v["kumar"]
            kt = (
                (
                    f"plateau {k['plateau']:.3g} +- {k['plateau_se']:.2g} up to Fr_1 = "
                    f"{k['froude_1']:.3g} +- {k['froude_1_se']:.2g}; slope {k['slope']:.3g} +- "
                    f"{k['slope_se']:.2g}; quadratic from Fr_2 = {k['froude_2']:.3g} +- "
                    f"{k['froude_2_se']:.2g} (coefficient {k['quadratic']:.3g} +- "
                    f"{k['quadratic_se']:.2g})"
                )
                if k.get("ok")
                else f"three-regime fit not determined ({k.get('reason')})"
            )
            flag = "".join(
                f"<li>Fr = {x['froude']:g}, replica {x['replica']}: relative error "
                f"{100 * x['relative_error']:.1f} % after {x['travel_D']:.2f} D"
                f"{'' if x['mser_inside'] else ', MSER start at its limit'}</li>"
                for x in v["not_steady"]
            )
            out.sections.append(
                dict(
                    title=f"Steady law ({var})",
                    html=(
                        "<p>F* divides the drag by the weight of one grain, m_p g. K = F / (phi rho_p g "
                        f"h pi R^2) with h the depth of the centre. {kt}.</p>"
                        + table(["Fr", "F*", "K", "replicas"], rows)
                        + (
                            f"<p class='bad'>Not steady (left out of the fits when MSER's start is at its "
                            f"limit; kept, flagged, when only the 2 % target was missed):</p><ul>{flag}</ul>"
                            if flag
                            else ""
                        )
                    ),
                )
            )
        if ans["vertical"]:
            rows = [
                [
                    f"{float(w):g}",
                    pm(v["exponent"]),
                    v["replicas"],
                    f"{v['fit_range_d'][0]:.1f} - {v['fit_range_d'][1]:.1f}"
                    if v["fit_range_d"]
                    else "n/a",
                ]
                for w, v in ans["vertical"].items()
            ]
            widest = max(ans["vertical"], key=float)
            ex = ans["vertical"][widest]["exponent"]
            if ex["n"] and np.isfinite(ex["mean"]):
                tol = 2 * ex["se"] if ex.get("se") and np.isfinite(ex["se"]) else 0.1 * 1.3
                reached = abs(ex["mean"] - analysis.THESIS_EXPONENT) <= tol
                diff = ex["mean"] - analysis.THESIS_EXPONENT
                verdict = (
                    f"In the widest bed ({float(widest):g} d_p) n = {pm(ex)}: the "
                    f"thesis's {analysis.THESIS_EXPONENT} is "
                    + (
                        "reached (within 2 SE)."
                        if reached
                        else f"NOT reached (a difference of {diff:+.2f})."
                    )
                )
                if not reached:
                    out.disagreements.append(
                        f"Vertical exponent: {pm(ex)} in a {float(widest):g} d_p "
                        f"wide bed against the thesis's {analysis.THESIS_EXPONENT}."
                    )
            else:
                verdict = "No vertical run has finished."
            out.sections.append(
                dict(
                    title="Vertical penetration",
                    html=(
                        "<p>F = c z^n fitted over the fully submerged range before the floor is felt "
                        f"(thesis: n = {analysis.THESIS_EXPONENT} in an 80 d_p wide bed). {verdict}</p>"
                        + table(["width (d_p)", "n", "replicas", "fit range z (d_p)"], rows)
                    ),
                )
            )
    plan = s.get("plan")
    if plan and plan["replica_limits"]:
        out.lead.append(
            "<b>Plan, cut to its CPU budget:</b> "
            + (
                f"ramps over Fr {plan['ramps_froude'][0]:g}-{plan['ramps_froude'][1]:g}; "
                if plan["ramps_froude"]
                else ""
            )
            + f"{plan['replicas']} replicas except "
            + "; ".join(
                f"\u201c{x['runs']}\u201d: "
                + ("not run" if x["replicas"] == 0 else f"{x['replicas']}")
                for x in plan["replica_limits"]
            )
            + "."
        )
    return out


def figures(s, out) -> list:
    """The finite-size and insertion parts' figures, then the steady law, F' and the added
    mass (baseline) and the vertical runs'."""
    figs = finite_size.figures(s, out) + insertion.figures(s, out)
    ans = s["answer"]
    if not ans:
        return figs
    for var, v in ans["variants"].items():
        if not v["steady"] or var != "baseline":
            continue
        figs.append(
            (
                "steady_law",
                fig_steady(v, out),
                "Steady drag against Froude number (log axes), ensemble means "
                "with standard errors; red: the three-regime fit; blue dotted: the "
                "thesis's plateau-and-line form.",
            )
        )
        if v.get("f_prime"):
            figs.append(
                (
                    "f_prime",
                    fig_f_prime(v, out),
                    "F' = F*/F*_steady(Fr) along the ramps after their steady lead-ins, "
                    "binned in Fr (ensemble means and standard errors; one colour per "
                    "acceleration); dotted: the thesis's Table 4-1 fit for the same "
                    "acceleration.",
                )
            )
            figs.append(
                (
                    "added_mass",
                    fig_added_mass(v, out),
                    "Drag above the steady reference during each ramp (the mean over "
                    "the ramp, one point per run, one colour per nominal acceleration) "
                    "against the acceleration; error bars: the standard deviation of "
                    "the residual over the square root of the samples / 20 (within one "
                    "run, not the scatter between runs); line: the fitted m_a, dotted: "
                    "its 95 % interval over beds.",
                )
            )
    if ans["vertical"]:
        figs.append(
            (
                "vertical",
                fig_vertical(ans["vertical"], out),
                "Force on the intruder pushed down at constant speed against depth "
                "for each bed width (log axes); dotted: slope 1.3 (thesis).",
            )
        )
    return figs


def page(s, folder: StudyFolder) -> Page:
    ans = part_page(s)
    return beds.page(
        s,
        folder,
        f"Does acceleration change granular drag? ({s['study']}, {s['scale']})",
        [finite_size.part_page(s["finite_size"]), insertion.part_page(s["insertion"]), ans],
    )


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="does acceleration change granular drag? (the added mass)",
    ),
)
