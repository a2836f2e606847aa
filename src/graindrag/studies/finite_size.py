"""The finite-size study (issue 13): steady F* at a quasi-static and an inertial Froude
number while one dimension of a base bed at a time (length, width, grains below, cover)
grows by 1.5x steps; the table of changes, the smallest bed from which every further
step passes (the ``standard`` bed and preset), the zone of influence, and where the
thesis's beds stand.  The answer study holds these runs too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graindrag.scenario import preset
from graindrag.studies import added_mass, analysis, beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, groups, uniq
from graindrag.studies.plan import (
    DIMENSIONS,
    BedShape,
    Run,
    bed_base,
    bed_rules,
    scale_of,
    steady_scenario,
)
from graindrag.studies.report import pct, pm, table

NAME = "finite-size"


@dataclass(frozen=True)
class FiniteSizeScale:
    """Steady F* at ``froude`` while one dimension at a time grows by ``factors`` from
    ``base``; ``extra``: further factors for some dimensions (where the table had not
    passed)."""

    base: BedShape
    factors: tuple[float, ...]
    froude: tuple[float, ...]
    extra: tuple[tuple[str, tuple[float, ...]], ...] = ()

    def factors_of(self, dimension: str) -> tuple[float, ...]:
        """The factors the study grows ``dimension`` by."""
        return self.factors + dict(self.extra).get(dimension, ())


SCALES = {
    # the smoke tests' bed; the intruders study's pairs widen and lengthen it as this
    # study grows it (2.5 D across, 2.6 D along: 1.5 x 25 and 1.5 x 26 d_p), so the beds
    # of the fluidised, intruders and finite-size studies are one set, poured once where
    # the tests share a bed cache
    "tiny": FiniteSizeScale(BedShape(26, 25, 2, 2), factors=(1.0, 1.5), froude=(0.3, 3.0)),
    # the first table (2026-12-17): the width's steps at Fr 0.3 (-4.8 +- 4.0 %, +5.9 +-
    # 4.4 %) and the cover's second (F*/z +12.5 +- 3.6 % at Fr 0.3) did not pass; with
    # these levels every step from width 37.5 and cover 11.25 d_p on passes
    "standard": FiniteSizeScale(
        BedShape(30, 25, 5, 5),
        factors=(1.0, 1.5, 2.25),
        froude=(0.3, 3.0),
        extra=(("width", (3.375,)), ("cover", (3.375,))),
    ),
    "quick": FiniteSizeScale(BedShape(30, 25, 5, 5), factors=(1.0, 1.5, 2.25), froude=(0.3, 3.0)),
}
THESIS_BEDS_D = {  # length, width, below, cover in d_p (intruder 5 d_p)
    "thesis (Tables 3-1, 3-3)": dict(length_d=160, width_d=65, below_d=17.5, cover_d=17.5),
    "thesis-small (graindrag's earlier study)": dict(
        length_d=48, width_d=26, below_d=9.5, cover_d=9.5
    ),
}


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Steady runs at the scale's quasi-static and inertial Froude numbers in the base bed
    and in beds with one dimension grown by each factor; ``replicas`` independent beds
    (seeds) of each."""
    fs = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    out = []
    for rep in range(replicas or rules.replicas):
        for dim in DIMENSIONS:
            for f in fs.factors_of(dim):
                shape = fs.base.grown(dim, f)
                slow = min(fs.froude)
                for fr in fs.froude:
                    tag = f"{dim}x{f:g}" if f != 1.0 else "base"  # one base bed for all
                    name = f"fs-{tag}-Fr{fr:g}-r{rep}"
                    base = bed_base(
                        rules,
                        shape,
                        name,
                        rep,
                        slowest_m_per_s=preset("tiny").velocity_for_froude(slow),
                    )
                    out.append(
                        Run(
                            NAME,
                            "baseline",
                            f"{dim} x{f:g}, Fr = {fr:g}" if f != 1.0 else f"base, Fr = {fr:g}",
                            steady_scenario(rules, base, fr, name),
                            {
                                "froude": fr,
                                "acceleration": 0.0,
                                "replica": rep,
                                "dimension": dim if f != 1.0 else "base",
                                "factor": f,
                                "shape": shape.describe(),
                            },
                        )
                    )
    return out


# ============================================================== summary


def finite_size(study: StudyFolder) -> dict | None:
    """The table, the standard bed, the zone of influence and the thesis's beds (None: no
    finite-size run in the folder)."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    rows, runs = [], []
    for (dim, f, fr), g in groups(
        es, lambda e: (e.params["dimension"], e.params["factor"], e.params["froude"])
    ).items():
        st = [added_mass.steady_of(e.ds) for e in g]
        zones = []
        for e in g:
            sc = e.scenario
            z = analysis.zone_of_influence(
                e.ds, sc.motion.velocity_m_per_s, sc.intruder.diameter_m, sc.grains.diameter_m
            )
            zones.append(z)
            runs.append(
                dict(
                    key=e.key,
                    dimension=dim,
                    factor=f,
                    froude=fr,
                    replica=e.params["replica"],
                    steady=_pick(st[g.index(e)]),
                    reach_D=z["reach_D"],
                    surface_speed=z["surface_speed_over_intruder"],
                )
            )
        ok = [s for s in st if s["steady"] or s["mser_inside"]]
        rows.append(
            dict(
                dimension=dim,
                factor=f,
                froude=fr,
                shape=g[0].params["shape"],
                fstar=added_mass.ensemble([s["mean"] for s in ok], [s["se"] for s in ok]),
                not_steady=sum(not s["steady"] for s in st),
                reach_D=added_mass.ensemble([z["reach_D"] for z in zones]),
                surface_speed=added_mass.ensemble(
                    [z["surface_speed_over_intruder"] for z in zones]
                ),
            )
        )
    base_rows = [r for r in rows if r["dimension"] == "base"]
    scale = SCALES[study.manifest["scale"]]
    # the cover sets the intruder's depth, and granular drag grows with depth (F ~ z, the
    # hydrostatic-like law: the depth study's subject), so growing it is not a test of
    # the bed's size: the cover's steps compare F* / z (z the depth of the intruder's
    # centre below the surface), the other dimensions' F*
    table = added_mass.finite_size_table([_per_depth(r, scale.base) for r in rows])
    base = scale.base.describe()
    choice = added_mass.standard_shape(table, base, scale.factors_of)
    # the same table under the 95 % rule (issue 34): the bed it would choose, and whether
    # the standard bed (chosen under the one-SE rule) stands
    choice_95 = added_mass.standard_shape(table, base, scale.factors_of, verdict="passes_95")
    stands = {
        dim: bool(choice_95[dim]["converged"] and choice_95[dim]["d"] <= choice[dim]["d"] + 1e-9)
        for dim in DIMENSIONS
    }
    drift = _drift_from(table, choice)
    zone = []
    for b in base_rows:
        shape = b["shape"]
        zone.append(
            dict(
                froude=b["froude"],
                reach_D=b["reach_D"],
                half_width_D=shape["width_d"] / 2 / 5,
                cover_D=shape["cover_d"] / 5,
                surface_speed=b["surface_speed"],
            )
        )
    tested = {dim: max(scale.factors_of(dim)) * base[f"{dim}_d"] for dim in DIMENSIONS}
    thesis = {
        name: {
            dim: dict(
                d=dims[f"{dim}_d"],
                beyond_tested=dims[f"{dim}_d"] >= tested[dim],
                over_standard=dims[f"{dim}_d"] / choice[dim]["d"],
            )
            for dim in DIMENSIONS
        }
        for name, dims in THESIS_BEDS_D.items()
    }
    return dict(
        rows=rows,
        table=table,
        base=base,
        factors=sorted({f for d in DIMENSIONS for f in scale.factors_of(d)}),
        standard=choice,
        standard_95=choice_95,
        standard_stands_95=stands,
        drift_from_standard=drift,
        zone=zone,
        thesis_beds=thesis,
        runs=runs,
        raw_table=added_mass.finite_size_table(rows),
        rule="a 1.5x step passes when |change| < max(SE of the difference, 3 %), "
        "at every Froude number of the study; for the cover, of F* / z (z the "
        "intruder's depth: drag grows with depth, F ~ z, which is physics, not "
        "a finite-size effect); the rule that chose the standard bed",
        rule_95="the 95 % rule: a step (and the cumulative change from the first level to "
        "the last) passes when |change| < 1.96 SE of the difference (no change resolved "
        "at 95 %) and |change| < 3 %; the SE of the difference is the two levels' "
        "standard errors over beds in quadrature",
    )


def _drift_from(table: dict, choice: dict) -> dict:
    """Per Froude number and dimension, the change from the standard bed's level to the
    largest level tested (every step beyond the standard taken at once), under the 95 %
    rule; None where the standard is the largest level."""
    out = {}
    for fr, per in table.items():
        out[fr] = {}
        for dim, t in per.items():
            lv = t["levels"]
            a = next((x for x in lv if x["factor"] == choice[dim]["factor"]), None)
            b = lv[-1]
            if a is None or a is b or not (a["n"] and b["n"]):
                out[fr][dim] = None
                continue
            ch = (b["mean"] - a["mean"]) / a["mean"]
            se = float(np.hypot(a["se"], b["se"]) / abs(a["mean"]))
            out[fr][dim] = dict(
                from_factor=a["factor"],
                to_factor=b["factor"],
                change=float(ch),
                change_se=se,
                **added_mass._step_95(ch, se, added_mass.RELATIVE_FLOOR),
            )
    return out


def _per_depth(row, base_shape):
    """A finite-size row with, for the cover, F* scaled by z_base / z (z = cover + D/2, the
    depth of the intruder's centre, D = 5 d_p)."""
    if row["dimension"] != "cover":
        return row
    z0 = base_shape.cover_d + 2.5
    z = row["shape"]["cover_d"] + 2.5
    f = dict(row["fstar"])
    for k in ("mean", "se"):
        f[k] = f[k] * z0 / z
    return dict(row, fstar=f)


def _pick(sv):
    return {
        k: sv[k]
        for k in (
            "mean",
            "se",
            "steady",
            "mser_inside",
            "relative_error",
            "start_displacement_m",
            "samples",
        )
    }


# =============================================================== report


def fig_finite_size(fs, out):
    plt = report.plt()
    frs = sorted(fs["table"], key=float)
    fig, axes = plt.subplots(
        1, len(frs), figsize=(3.4 * len(frs), 3.2), constrained_layout=True, squeeze=False
    )
    for ax, fr in zip(axes[0], frs):
        for i, dim in enumerate(DIMENSIONS):
            lv = fs["table"][fr].get(dim, {}).get("levels", [])
            if not lv:
                continue
            f = [x["factor"] for x in lv]
            m = np.array([x["mean"] if x["mean"] is not None else np.nan for x in lv])
            e = np.array([x["se"] if x["se"] is not None else np.nan for x in lv])
            ax.errorbar(
                np.array(f) * (1 + 0.02 * (i - 1.5)),
                m / m[0],
                yerr=e / m[0],
                fmt="o-",
                capsize=2,
                ms=3,
                label=dim,
            )
        ax.axhspan(0.97, 1.03, color="0.85", zorder=0, label="+-3 %")
        ax.set_xscale("log")
        ax.set_xticks(fs["factors"], [f"{f:g}" for f in fs["factors"]])
        ax.minorticks_off()
        ax.set_xlabel("factor on the base bed's dimension")
        ax.set_ylabel("F* / F*(base)  (cover: F*/z / its base value)")
        ax.set_title(f"Fr = {float(fr):g}")
        ax.legend(fontsize=7)
    return report.save(fig, out, "finite_size")


def figures(s, out) -> list:
    fs = s.get("finite_size")
    if not fs:
        return []
    return [
        (
            "finite_size",
            fig_finite_size(fs, out),
            "Steady F* relative to the base bed as one dimension grows (for the cover, "
            "F* per depth of the intruder's centre, F*/z: drag grows with depth); "
            "ensemble means, error bars: standard errors of the replicas' scatter; "
            "grey: +-3 %.",
        )
    ]


def part_page(fs) -> Page:
    """The finite-size section (an empty page without finite-size runs)."""
    out = Page(title="")
    if not fs:
        return out
    rows, crows = [], []
    for fr, per in fs["table"].items():
        for dim, t in per.items():
            for st in t["steps"]:
                measured = np.isfinite(st["change"])
                rows.append(
                    [
                        f"{float(fr):g}",
                        dim,
                        f"{st['from_factor']:g} -> {st['to_factor']:g}",
                        pct(st["change"], "+.1f"),
                        pct(st["change_se"]),
                        pct(st["tolerance"]),
                        _verdict(st["passes"], measured),
                        _verdict(st.get("passes_95", False), measured),
                    ]
                )
            cu = t.get("cumulative")
            if cu:
                crows.append(
                    [
                        f"{float(fr):g}",
                        dim,
                        f"{cu['from_factor']:g} -> {cu['to_factor']:g}",
                        pct(cu["change"], "+.1f"),
                        pct(cu["change_se"]),
                        _verdict(cu["passes_95"], np.isfinite(cu["change"])),
                    ]
                )
    drows = [
        [
            f"{float(fr):g}",
            dim,
            f"{d['from_factor']:g} -> {d['to_factor']:g}",
            pct(d["change"], "+.1f"),
            pct(d["change_se"]),
            _verdict(d["passes_95"], np.isfinite(d["change"])),
        ]
        for fr, per in fs.get("drift_from_standard", {}).items()
        for dim, d in per.items()
        if d
    ]
    std = fs["standard"]
    std95 = fs.get("standard_95", {})
    stands = fs.get("standard_stands_95", {})
    srows = [
        [
            d,
            f"{c['factor']:g}",
            f"{c['d']:.3g}",
            "yes" if c["converged"] else '<span class="bad">no: largest tested</span>',
            ", ".join(f"{g:g}" for g in c.get("not_yet_measured", [])) or "-",
        ]
        + (
            [
                f"{std95[d]['d']:.3g}"
                + ("" if std95[d]["converged"] else " (not converged: largest tested)"),
                '<span class="ok">yes</span>' if stands[d] else '<span class="bad">no</span>',
            ]
            if d in std95
            else ["-", "-"]
        )
        for d, c in std.items()
    ]
    zrows = [
        [
            f"{z['froude']:g}",
            pm(z["reach_D"]),
            f"{z['half_width_D']:.2f}",
            f"{z['cover_D']:.2f}",
            pm(z["surface_speed"]),
        ]
        for z in fs["zone"]
    ]
    trows = [
        [name]
        + [
            f"{v['d']:g} ({v['over_standard']:.2f} x standard"
            f"{', beyond tested' if v['beyond_tested'] else ''})"
            for v in dims.values()
        ]
        for name, dims in fs["thesis_beds"].items()
    ]
    lvl = []
    for r in fs["rows"]:
        lvl.append(
            [
                r["dimension"],
                f"{r['factor']:g}",
                f"{r['froude']:g}",
                pm(r["fstar"]),
                r["not_steady"],
            ]
        )
    out.sections.append(
        dict(
            title="Finite size: the standard bed",
            html=(
                f"<p>Steady F* at Fr = {', '.join(f'{float(f):g}' for f in fs['table'])} while one "
                f"dimension of the base bed ({fs['base']}) grows by {fs['factors']}. Rule: "
                f"{fs['rule']}. The verdicts again under {fs.get('rule_95', 'the 95 % rule')}.</p>"
                + table(
                    [
                        "Fr",
                        "dimension",
                        "step",
                        "change (%)",
                        "SE (%)",
                        "tolerance (%)",
                        "one-SE rule",
                        "95 % rule",
                    ],
                    rows,
                )
                + "<p>The cumulative change over every step of a dimension (first level to "
                "last), under the 95 % rule:</p>"
                + table(["Fr", "dimension", "levels", "change (%)", "SE (%)", "95 % rule"], crows)
                + "<p>The drift beyond the standard bed: the change from its level to the largest "
                "tested, under the 95 % rule:</p>"
                + table(["Fr", "dimension", "levels", "change (%)", "SE (%)", "95 % rule"], drows)
                + "<p>The standard bed (per dimension the smallest level from which every further "
                "step passes; not converged: the largest tested), chosen under the one-SE rule, "
                "and the bed the 95 % rule chooses from the same table:</p>"
                + table(
                    [
                        "dimension",
                        "factor",
                        "d_p",
                        "converged",
                        "planned levels not yet run",
                        "95 % rule: d_p",
                        "standard bed stands",
                    ],
                    srows,
                )
                + "<p>Zone of influence in the base bed (grains faster than 10 % of the intruder, "
                "from its centre, at the end of the run) against the half-width and the cover:</p>"
                + table(
                    ["Fr", "reach (D)", "half-width (D)", "cover (D)", "top-layer speed / v"], zrows
                )
                + "<p>Where the thesis's beds stand (d_p):</p>"
                + table(["bed", *DIMENSIONS], trows)
                + "<details><summary>every level</summary>"
                + table(["dimension", "factor", "Fr", "F*", "runs not steady"], lvl)
                + "</details>"
            ),
        )
    )
    return out


def _verdict(passes, measured) -> str:
    if not measured:
        return '<span class="bad">not measured (runs not steady)</span>'
    return '<span class="ok">passes</span>' if passes else '<span class="bad">fails</span>'


def summarize(folder: StudyFolder) -> dict:
    return dict(beds.summary(folder), finite_size=finite_size(folder))


def summary_json(s) -> dict:
    return dict(beds.summary_head(s), finite_size=report.public(s["finite_size"]))


def page(s, folder: StudyFolder) -> Page:
    return beds.page(
        s,
        folder,
        f"Does acceleration change granular drag? ({s['study']}, {s['scale']})",
        [part_page(s["finite_size"])],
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
        about="steady drag as each dimension of the bed grows: the standard bed",
    ),
)
