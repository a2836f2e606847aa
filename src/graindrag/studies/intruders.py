"""The intruders study (``graindrag study intruders``; the thesis's future work, Chapter 6:
"more intruders and the drag on each, staggered arrangements"): two intruders side by
side (across the motion), in tandem (one behind the other) and staggered, at centre
spacings s / D, moving together; the steady drag of each against the single intruder's
in the same bed shape, and the added mass of the closest side-by-side pair against the
single intruder's.

The study in one module: its sizes per scale (``SCALES``), its runs, the analysis
(``intruders``: the ``summary.json`` entry ``intruders``), its figure and its report
section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.scenario import preset
from graindrag.studies import added_mass, beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, run_report, uniq
from graindrag.studies.plan import BedShape, Run, bed_base, bed_rules, scale_of, steady_and_ramps

NAME = "intruders"


@dataclass(frozen=True)
class IntrudersScale:
    """A second intruder beside the first (``side_D``: centre spacings across the
    motion, in D), behind it (``tandem_D``: along), and staggered ((spacing in D, angle
    from the motion in degrees) in ``staggered``); each pair in the scale's bed
    lengthened or widened by the spacing (so that each intruder's periodic image on its
    far side is as far as the single intruder's); steady runs at ``froude``
    (``travel_D`` if given), ramps at ``accelerations_m_per_s2`` over
    ``ramp_froude_range`` of the single intruder and of the closest side-by-side pair;
    the single intruder in the scale's bed is the reference; ``replicas`` beds (None:
    the scale's)."""

    side_D: tuple[float, ...] = ()
    tandem_D: tuple[float, ...] = ()
    staggered: tuple[tuple[float, float], ...] = ()
    froude: tuple[float, ...] = (0.3, 3.0)
    accelerations_m_per_s2: tuple[float, ...] = ()
    ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    travel_D: float | None = None
    replicas: int | None = None


SCALES = {
    # (Fr 3 only: the Fr 1 runs were three quarters of the smoke run's steps; CI time);
    # the pairs widen and lengthen the bed as the finite-size study grows it (one set of
    # beds)
    "tiny": IntrudersScale(side_D=(2.5,), tandem_D=(2.6,), froude=(3.0,), travel_D=0.6),
    # cut to ~5 h on 2 cores (2026-12-17, before any had run): two beds, fewer spacings
    "standard": IntrudersScale(
        side_D=(1.2, 1.5, 2.0, 3.0, 5.0),
        tandem_D=(1.5, 2.0, 3.0),
        staggered=((2.0, 45.0),),
        froude=(0.3, 3.0),
        accelerations_m_per_s2=(10.0,),
        replicas=2,
    ),
}


def arrangements(sc: IntrudersScale) -> list[dict]:
    """The study's arrangements: the single intruder, then each pair (the companion's
    offset from the first intruder in D)."""
    out = [dict(arrangement="single", spacing_D=0.0, angle_deg=0.0, along_D=0.0, across_D=0.0)]
    for sp in sc.side_D:
        out.append(
            dict(arrangement="side by side", spacing_D=sp, angle_deg=90.0, along_D=0.0, across_D=sp)
        )
    for sp in sc.tandem_D:
        out.append(
            dict(arrangement="tandem", spacing_D=sp, angle_deg=0.0, along_D=-sp, across_D=0.0)
        )
    for sp, ang in sc.staggered:
        a = math.radians(ang)
        out.append(
            dict(
                arrangement="staggered",
                spacing_D=sp,
                angle_deg=ang,
                along_D=-sp * math.cos(a),
                across_D=sp * math.sin(a),
            )
        )
    return out


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """The single intruder in the scale's bed, and each arrangement of
    :func:`arrangements` in that bed lengthened by |along| and widened by |across| (one
    bed each, per replica); steady runs at ``froude``; ramps of the single intruder and
    of the closest side-by-side pair."""
    sc = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    tiny = preset("tiny")
    D_d = tiny.intruder.diameter_m / tiny.grains.diameter_m
    slow = tiny.velocity_for_froude(min(*sc.froude, sc.ramp_froude_range[0]))
    closest = min(sc.side_D) if sc.side_D else None
    out = []
    for rep in range(replicas or sc.replicas or rules.replicas):
        for arr in arrangements(sc):
            shape = BedShape(
                rules.bed.length_d + abs(arr["along_D"]) * D_d,
                rules.bed.width_d + abs(arr["across_D"]) * D_d,
                rules.bed.below_d,
                rules.bed.cover_d,
            )
            tag = (
                "single"
                if arr["arrangement"] == "single"
                else f"{arr['arrangement'].replace(' ', '')}-s{arr['spacing_D']:g}-a{arr['angle_deg']:g}"
            )
            base = bed_base(rules, shape, f"intr-{tag}-r{rep}", rep, slowest_m_per_s=slow)
            if arr["arrangement"] != "single":
                D = base.intruder.diameter_m
                base = base.with_changes(
                    companions=[{"along_m": arr["along_D"] * D, "across_m": arr["across_D"] * D}]
                )
            info = dict(arr, replica=rep, shape=shape.describe())
            label = (
                "single intruder"
                if arr["arrangement"] == "single"
                else f"{arr['arrangement']} at {arr['spacing_D']:g} D"
                + (f", {arr['angle_deg']:g} deg" if arr["arrangement"] == "staggered" else "")
            )
            ramp = sc.accelerations_m_per_s2 and (
                arr["arrangement"] == "single"
                or (arr["arrangement"] == "side by side" and arr["spacing_D"] == closest)
            )
            frs = sorted(set(sc.froude) | ({*sc.ramp_froude_range} if ramp else set()))
            out += steady_and_ramps(
                rules,
                base,
                NAME,
                rep,
                frs,
                sc.accelerations_m_per_s2 if ramp else (),
                sc.ramp_froude_range,
                info,
                label,
                travel_D=sc.travel_D,
            )
    return out


# ============================================================== summary

WHO = ("first", "companion")


def _key(p):
    return (p["arrangement"], float(p["spacing_D"]), float(p["angle_deg"]))


def _label(key):
    arr, sp, ang = key
    if arr == "single":
        return "single intruder"
    return f"{arr}, s = {sp:g} D" + (f", {ang:g} deg" if arr == "staggered" else "")


def _column(e, i):
    """The run's dataset with intruder i's drag as its drag_star (i = 0: the first)."""
    if i == 0:
        return e.ds
    return e.ds.assign(drag_star=("time", e.ds["intruder_drag_star"].values[:, i]))


def _ratio(a, b):
    if not (b["mean"] and np.isfinite(b["mean"]) and np.isfinite(a["mean"])):
        return None
    return dict(
        mean=a["mean"] / b["mean"], se=added_mass.ratio_se(a["mean"], b["mean"], a["se"], b["se"])
    )


def intruders(study: StudyFolder) -> dict | None:
    """Per arrangement and Froude number the ensemble-mean steady F* of each intruder
    and its ratio to the single intruder's; the ramps' added mass of the single
    intruder and of the closest side-by-side pair (the first intruder's drag)."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    order = ("single", "side by side", "tandem", "staggered")
    keys = sorted({_key(e.params) for e in es}, key=lambda k: (order.index(k[0]), k[1], k[2]))
    rows, flagged, ramps = [], [], {}
    single = {}
    for k in keys:
        mine = [e for e in es if _key(e.params) == k]
        steady_e = [e for e in mine if e.params["kind"] == "steady"]
        n_int = 1 if k[0] == "single" else 2
        per_fr = {}
        groups = {}
        for e in steady_e:
            fr = e.params["froude"]
            for i in range(n_int):
                sv = added_mass.steady_of(_column(e, i))
                rr = run_report(e).get("steady_stop") or {}
                each = rr.get("per_intruder")  # the run's own stop, per intruder
                ok = sv["steady"] or bool(
                    each[i]["reached"] if each else (i == 0 and rr.get("reached"))
                )
                if ok or sv["mser_inside"]:
                    per_fr.setdefault(fr, {}).setdefault(i, []).append(sv)
                    if i == 0:
                        groups.setdefault(fr, []).append(dict(sv, key=e.key, froude=fr))
                if not ok:
                    flagged.append(
                        dict(
                            arrangement=_label(k),
                            intruder=WHO[i],
                            froude=fr,
                            replica=e.params.get("replica", 0),
                            relative_error=sv["relative_error"],
                            mser_inside=sv["mser_inside"],
                        )
                    )
        for fr in sorted(per_fr):
            each = {
                WHO[i]: added_mass.ensemble([x["mean"] for x in v], [x["se"] for x in v])
                for i, v in sorted(per_fr[fr].items())
            }
            if k[0] == "single":
                single[fr] = each["first"]
            rows.append(
                dict(
                    arrangement=k[0],
                    label=_label(k),
                    spacing_D=k[1],
                    angle_deg=k[2],
                    froude=fr,
                    fstar=each,
                    replicas=max(x["n"] for x in each.values()),
                )
            )
        ramp_e = [e for e in mine if e.params["kind"] in ("accelerating", "decelerating")]
        if ramp_e:
            phi = float(
                np.nanmean(
                    [
                        run_report(e).get("bed", {}).get("packing_fraction_bulk", math.nan)
                        for e in ramp_e
                    ]
                    or [0.6]
                )
            )
            r = added_mass.ramp_effect(
                ramp_e, dict(sorted(groups.items())), phi if np.isfinite(phi) else 0.6
            )
            if r is not None:
                ramps[_label(k)] = r
    for row in rows:
        ref = single.get(row["froude"])
        if row["arrangement"] == "single":  # the reference itself: exactly 1
            row["ratio"] = {"first": dict(mean=1.0, se=0.0)}
            continue
        row["ratio"] = {w: (_ratio(v, ref) if ref else None) for w, v in row["fstar"].items()}
    return dict(
        rows=rows,
        ramps=ramps,
        not_steady=flagged,
        note=(
            "s: centre-to-centre spacing over the intruder diameter D; each pair "
            "in the single intruder's bed lengthened by its offset along the "
            "motion and widened by its offset across it, so that each intruder's "
            "periodic image on its far side is as far as the single intruder's; "
            "in tandem the companion follows the first at s; the two move "
            "together"
        ),
    )


# =============================================================== report


def figure(ires, out):
    """Steady F* of each intruder over the single intruder's against s / D, one panel
    per arrangement, one colour per Froude number (filled: the first, open: the
    companion)."""
    rows = [r for r in (ires or {}).get("rows", []) if r["arrangement"] != "single"]
    if not rows:
        return None
    plt = report.plt()
    arrs = [
        a
        for a in ("side by side", "tandem", "staggered")
        if any(r["arrangement"] == a for r in rows)
    ]
    # each panel its own y scale (side by side spans 0.87-1.02, tandem 0.44-1.06); a
    # panel of one spacing (staggered) narrow, its axis around that spacing
    spacings = {a: sorted({r["spacing_D"] for r in rows if r["arrangement"] == a}) for a in arrs}
    widths = [1.0 if len(spacings[a]) > 1 else 0.45 for a in arrs]
    fig, axes = plt.subplots(
        1,
        len(arrs),
        figsize=(3.4 * sum(widths) + 0.6, 3.2),
        constrained_layout=True,
        squeeze=False,
        gridspec_kw=dict(width_ratios=widths),
    )
    frs = sorted({r["froude"] for r in rows})
    for ax, arr in zip(axes[0], arrs):
        for j, fr in enumerate(frs):
            color = plt.cm.plasma(0.1 + 0.75 * j / max(len(frs) - 1, 1))
            rs = sorted(
                (r for r in rows if r["arrangement"] == arr and r["froude"] == fr),
                key=lambda r: r["spacing_D"],
            )
            for w, mk in (("first", "o"), ("companion", "s")):
                pts = [(r["spacing_D"], r["ratio"].get(w)) for r in rs if r["ratio"].get(w)]
                if not pts:
                    continue
                x = [p[0] for p in pts]
                ax.errorbar(
                    x,
                    [p[1]["mean"] for p in pts],
                    yerr=[p[1]["se"] for p in pts],
                    fmt=mk + "-",
                    capsize=3,
                    lw=1,
                    color=color,
                    mfc=color if w == "first" else "white",
                    label=f"Fr = {fr:g}, {w}",
                )
        ax.axhline(1, color="grey", lw=0.8)
        ax.set_xlabel("spacing s / D")
        if len(spacings[arr]) == 1:
            s0 = spacings[arr][0]
            ax.set_xlim(s0 - 0.5, s0 + 0.5)
            ax.set_xticks([s0])
        angles = sorted({r["angle_deg"] for r in rows if r["arrangement"] == arr})
        ax.set_title(
            arr + (f" at {angles[0]:g} deg" if arr == "staggered" and len(angles) == 1 else ""),
            fontsize=9,
        )
    axes[0][0].set_ylabel("steady F* / F* of the single intruder")
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=6)
    return report.save(fig, out, "intruders")


def section(ires, pm=report.pm, table=report.table) -> tuple[str, list[str]]:
    """The report's HTML for the intruders study and its lead sentences."""
    rows, lead = [], []
    for r in ires["rows"]:
        f, c = r["fstar"].get("first"), r["fstar"].get("companion")
        q0, q1 = r["ratio"].get("first"), r["ratio"].get("companion")
        fmt = lambda q: f"{q['mean']:.3f} +- {q['se']:.2g}" if q else "-"
        rows.append(
            [
                r["label"],
                f"{r['froude']:g}",
                pm(f) if f else "-",
                pm(c) if c else "-",
                fmt(q0),
                fmt(q1),
                r["replicas"],
            ]
        )
        if r["arrangement"] != "single" and q0 and q1:
            lead.append(
                f"{r['label']}, Fr = {r['froude']:g}: first {q0['mean']:.2f}, "
                f"companion {q1['mean']:.2f} of the single intruder's drag"
            )
    rrows = []
    for lab, r in ires["ramps"].items():
        am = r["added_mass"]
        rrows.append(
            [
                lab,
                ", ".join(f"{a:g}" for a in r["accelerations"]),
                f"{am['value']:.3g} [{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]",
                pm(r["f_prime_mean"]),
                r["runs"],
            ]
        )
    flag = beds.short_of_target_html(
        ires["not_steady"],
        lambda x: (
            f"{x['arrangement']}, {x['intruder']}, Fr = {x['froude']:g}, replica {x['replica']}"
        ),
    )
    html = (
        f"<p>Two intruders moving together ({ires['note']}).</p>"
        + table(
            [
                "arrangement",
                "Fr",
                "F* first",
                "F* companion",
                "first / single",
                "companion / single",
                "replicas",
            ],
            rows,
        )
        + (
            "<p>Ramps after a steady lead-in (the first intruder's drag; F_steady from the "
            "steady runs of the same arrangement):</p>"
            + table(
                ["arrangement", "a (m/s2)", "m_a / (phi rho_p V), 95 %", "mean F'", "runs"], rrows
            )
            if rrows
            else ""
        )
        + flag
    )
    return html, lead


def figures(s, out) -> list:
    ires = s.get("intruders")
    if not (ires and ires["rows"]):
        return []
    return [
        (
            "intruders",
            figure(ires, out),
            "Steady drag of each of two intruders moving together over the single "
            "intruder's, against their centre spacing s / D: side by side (across the "
            "motion), in tandem (the companion behind) and staggered; one colour per Froude "
            "number, filled: the first intruder, open: the companion (ensemble means, error "
            "bars: standard errors).",
        )
    ]


def summarize(folder: StudyFolder) -> dict:
    return dict(beds.summary(folder), intruders=intruders(folder))


def summary_json(s) -> dict:
    return dict(beds.summary_head(s), intruders=report.public(s["intruders"]))


def page(s, folder: StudyFolder) -> Page:
    part = Page(title="")
    ires = s["intruders"]
    if ires and ires["rows"]:
        html, lead = section(ires)
        part.sections.append(dict(title="Two intruders", html=html))
        if lead:
            part.lead.append("<b>Two intruders</b>: " + "; ".join(lead) + ".")
    return beds.page(s, folder, f"Granular drag on two intruders ({s['scale']})", [part])


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="the drag on each of two intruders (the thesis's future work)",
    ),
)
