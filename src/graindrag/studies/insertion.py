"""The insertion study (issue 13): steady runs from rest in the finite-size study's base
bed, one per way of putting the intruder in (``delete`` the grains it overlaps, ``grow``
it in place, ``pour_around`` it) and replica; the drag's build-up F(s) = F_ss (1 -
exp(-s / lambda)) and the method of least artefact.  The answer study holds these runs
too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.studies import added_mass, beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, groups, run_report, uniq
from graindrag.studies.plan import BedShape, Run, bed_base, bed_rules, scale_of, steady_scenario
from graindrag.studies.report import pm, table

NAME = "insertion"
METHODS = ("delete", "grow", "pour_around")


@dataclass(frozen=True)
class InsertionScale:
    """Steady runs from rest at ``froude`` in ``bed`` (the finite-size study's base)."""

    froude: float
    bed: BedShape


SCALES = {
    "tiny": InsertionScale(1.0, BedShape(26, 25, 2, 2)),
    "standard": InsertionScale(0.3, BedShape(30, 25, 5, 5)),
    "quick": InsertionScale(0.3, BedShape(30, 25, 5, 5)),
}


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Steady runs from rest at the scale's Froude number, one per insertion method and
    replica (each its own bed seed), for the drag build-up fit."""
    ins = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    out = []
    for rep in range(replicas or rules.replicas):
        for how in METHODS:
            name = f"insertion-{how}-r{rep}"
            base = bed_base(rules, ins.bed, name, rep)
            s = steady_scenario(rules, base, ins.froude, name)
            # the build-up needs the run from rest at full resolution, and no early stop
            D = base.intruder.diameter_m
            s = s.with_changes(
                intruder={"insertion": how},
                motion={
                    "steady_error_fraction": None,
                    "min_travel_m": 0.0,
                    "travel_m": s.motion.travel_m
                    if rules.travel_D_fixed
                    else min(2.0 * D, s.motion.travel_m),
                },
            )
            out.append(
                Run(
                    NAME,
                    "baseline",
                    f"{how}, Fr = {ins.froude:g}",
                    s,
                    {"froude": ins.froude, "acceleration": 0.0, "replica": rep, "insertion": how},
                )
            )
    return out


# ============================================================== summary


def insertion(study: StudyFolder) -> dict | None:
    """Per insertion method the build-up length, F(0) / F_ss and the transient, and the
    method of least artefact (None: no insertion run in the folder)."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    out = {}
    for how, g in groups(es, lambda e: e.params["insertion"]).items():
        D = g[0].scenario.intruder.diameter_m
        fits, curves = [], []
        for e in sorted(g, key=lambda e: e.params["replica"]):
            s, f = e.ds["displacement_m"].values, e.ds["drag_N"].values
            fit = added_mass.buildup_fit(s, f, D)
            fits.append(fit)
            curves.append((s, f))
        grid = np.linspace(0, min(c[0].max() for c in curves), 200)
        mean_curve = np.mean([np.interp(grid, s, f) for s, f in curves], axis=0)
        ens_fit = added_mass.buildup_fit(grid, mean_curve, D)
        f_ss = ens_fit["f_ss"]
        transient = (
            float(np.trapezoid(np.abs(mean_curve - f_ss), grid) / (f_ss * D))
            if np.isfinite(f_ss) and f_ss
            else math.nan
        )
        rr = [run_report(e) for e in g]
        out[how] = dict(
            lambda_D=added_mass.ensemble(
                [x["lambda_D"] for x in fits], [x["lambda_se_D"] for x in fits]
            ),
            lambda_D_of_mean_curve=ens_fit["lambda_D"],
            lambda_se_D_of_mean_curve=ens_fit["lambda_se_D"],
            f0_over_fss=added_mass.ensemble([x["f0_over_fss"] for x in fits]),
            transient_D=transient,
            replicas=len(g),
            grains_deleted=added_mass.ensemble(
                [r.get("insertion", {}).get("grains_deleted", math.nan) for r in rr]
            ),
            depth_reached_m=added_mass.ensemble(
                [r.get("insertion", {}).get("depth_m", math.nan) for r in rr]
            ),
            settle_time_s=added_mass.ensemble(
                [r.get("settle", {}).get("time_s", math.nan) for r in rr]
            ),
            froude=g[0].params["froude"],
            per_replica=[report.jsonable(f) for f in fits],
            _curve=(grid / D, mean_curve / f_ss if f_ss else mean_curve),
            _fit=ens_fit,
        )
    best = min(
        out, key=lambda k: out[k]["transient_D"] if np.isfinite(out[k]["transient_D"]) else math.inf
    )
    return dict(
        methods=out,
        least_artefact=best,
        rule="least artefact: the smallest integrated departure of the ensemble-mean "
        "drag from its steady value, int |F - F_ss| ds / (F_ss D), over the run "
        "from rest (a build-up from a void and an overshoot from compressed "
        "grains count alike)",
    )


# =============================================================== report


def fig_insertion(ins, out):
    plt = report.plt()
    fig, ax = plt.subplots(figsize=(5.2, 3.4), constrained_layout=True)
    for how, m in ins["methods"].items():
        s, f = m["_curve"]
        (line,) = ax.plot(s, f, lw=1, label=f"{how}: lambda = {pm(m['lambda_D'])} D")
        fit = m["_fit"]
        if fit["ok"]:
            ax.plot(s, 1 - np.exp(-s / fit["lambda_D"]), "--", color=line.get_color(), lw=0.8)
    ax.axhline(1, color="k", lw=0.6)
    ax.set_xlabel("s / D (distance travelled from rest)")
    ax.set_ylabel("F / F_ss (ensemble mean)")
    ax.legend(fontsize=7)
    return report.save(fig, out, "insertion")


def figures(s, out) -> list:
    ins = s.get("insertion")
    if not ins:
        return []
    return [
        (
            "insertion",
            fig_insertion(ins, out),
            "Ensemble-mean drag from rest over its steady value for each insertion "
            "method; dashed: the fitted rise 1 - exp(-s / lambda).",
        )
    ]


def part_page(ins) -> Page:
    """The insertion section (an empty page without insertion runs)."""
    out = Page(title="")
    if not ins:
        return out
    rows = [
        [
            how,
            pm(m["lambda_D"]),
            f"{m['lambda_D_of_mean_curve']:.3g} +- {m['lambda_se_D_of_mean_curve']:.2g}",
            pm(m["f0_over_fss"]),
            f"{m['transient_D']:.3g}",
            pm(m["grains_deleted"], ".0f"),
            pm(m["settle_time_s"]),
        ]
        for how, m in ins["methods"].items()
    ]
    out.sections.append(
        dict(
            title="Insertion",
            html=(
                f"<p>Steady runs from rest at Fr = {next(iter(ins['methods'].values()))['froude']:g}"
                f"; F(s) = F_ss (1 - exp(-s / lambda)) fitted per replica and to the ensemble-mean "
                f"curve. {ins['rule']}. Least artefact: <b>{ins['least_artefact']}</b>.</p>"
                + table(
                    [
                        "method",
                        "lambda (D), replicas",
                        "lambda (D), mean curve",
                        "F(0) / F_ss",
                        "transient (D)",
                        "grains deleted",
                        "settle (s)",
                    ],
                    rows,
                )
            ),
        )
    )
    return out


def summarize(folder: StudyFolder) -> dict:
    return dict(beds.summary(folder), insertion=insertion(folder))


def summary_json(s) -> dict:
    return dict(beds.summary_head(s), insertion=report.public(s["insertion"]))


def page(s, folder: StudyFolder) -> Page:
    return beds.page(
        s,
        folder,
        f"Does acceleration change granular drag? ({s['study']}, {s['scale']})",
        [part_page(s["insertion"])],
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
        about="the drag's build-up from rest for each way of inserting the intruder",
    ),
)
