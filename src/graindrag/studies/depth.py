"""The depth study (``graindrag study depth``; the thesis's future work, Chapter 6): steady
drag against the depth of the intruder's centre below the free surface at a
quasi-static and an inertial Froude number, the fitted law F* = F*_0 + (dF*/dh) h with
its hydrostatic coefficient, and the added mass of the ramps at two depths (does depth
change the acceleration effect?).

The study in one module: its sizes per scale (``SCALES``), its runs, the analysis
(``depth``: the ``summary.json`` entry ``depth``), its figure and its report section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.errors import ConfigError
from graindrag.scenario import preset
from graindrag.studies import added_mass, beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, run_report, uniq
from graindrag.studies.plan import (
    BedShape,
    Run,
    bed_base,
    bed_rules,
    scale_of,
    shared_settle,
    steady_and_ramps,
)

NAME = "depth"


@dataclass(frozen=True)
class DepthScale:
    """One bed of ``height_d`` (the scale's bed's length and width) per replica, the
    intruder's top ``covers_d`` below the surface; steady runs at ``froude`` at every
    depth (``travel_D`` if given, else the scale's rule), and at ``ramp_covers_d`` also
    at ``ramp_froude`` (F_steady over the ramp) and ramps at ``accelerations_m_per_s2``
    over ``ramp_froude_range``; ``replicas`` beds (None: the scale's)."""

    height_d: float
    covers_d: tuple[float, ...]
    froude: tuple[float, ...] = (0.3, 3.0)
    ramp_covers_d: tuple[float, ...] = ()
    ramp_froude: tuple[float, ...] = ()
    accelerations_m_per_s2: tuple[float, ...] = ()
    ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    travel_D: float | None = None
    replicas: int | None = None


SCALES = {
    # Fr 1 and 3, the ramp between them (Fr 0.3's runs were the scale's slowest); 0.6 D:
    # 0.3 D from rest is not steady by MSER (nothing to fit)
    "tiny": DepthScale(
        height_d=13,
        covers_d=(1, 5),
        froude=(1.0, 3.0),
        ramp_covers_d=(1, 5),
        accelerations_m_per_s2=(10.0,),
        ramp_froude_range=(1.0, 3.0),
        travel_D=0.6,
    ),
    # from just submerged (top 1 d_p under the surface) to 5 d_p above the floor of a
    # 40 d_p bed (the thesis's depth); cut to ~5 h on 2 cores (2026-12-17, before any had
    # run): two beds, fewer depths
    "standard": DepthScale(
        height_d=40,
        covers_d=(1, 2.5, 5, 10, 20, 30),
        ramp_covers_d=(2.5, 20),
        ramp_froude=(0.5, 1.0, 1.5),
        accelerations_m_per_s2=(1.0, 10.0),
        replicas=2,
    ),
}


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """In one bed per replica (``height_d`` high, the scale's bed length and width), the
    intruder grown at each depth (its top ``covers_d`` below the surface); steady runs
    at ``froude``, and at ``ramp_covers_d`` the ramps and the steady runs their
    F_steady needs."""
    sc = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    d, D = preset("tiny").grains.diameter_m, preset("tiny").intruder.diameter_m
    slow = preset("tiny").velocity_for_froude(
        min(*sc.froude, *sc.ramp_froude, sc.ramp_froude_range[0])
    )
    out = []
    for rep in range(replicas or sc.replicas or rules.replicas):
        for cover in sc.covers_d:
            below = sc.height_d - cover - D / d
            if below < 1:
                raise ConfigError(
                    "covers_d",
                    cover,
                    f"leaves {below:g} d_p below the intruder in a {sc.height_d:g} d_p bed",
                )
            shape = BedShape(rules.bed.length_d, rules.bed.width_d, below, cover)
            name = f"depth-c{cover:g}-r{rep}"
            base = shared_settle(bed_base(rules, shape, name, rep, slowest_m_per_s=slow), slow)
            ramp = cover in sc.ramp_covers_d
            frs = sorted(
                set(sc.froude)
                | (set(sc.ramp_froude) | {sc.ramp_froude_range[0]} if ramp else set())
            )
            info = {"cover_d": cover, "depth_d": cover + 0.5 * D / d, "replica": rep}
            out += steady_and_ramps(
                rules,
                base,
                NAME,
                rep,
                frs,
                sc.accelerations_m_per_s2 if ramp else (),
                sc.ramp_froude_range,
                info,
                f"cover {cover:g} d_p",
                travel_D=sc.travel_D,
            )
    return out


# ============================================================== summary

HYDROSTATIC = (
    "K = F / (phi rho_p g h pi R^2) (h: depth of the intruder's centre below the "
    "free surface, phi: the bed's bulk packing fraction); K_slope = (dF/dh) / "
    "(phi rho_p g pi R^2) from the fitted line, the part of the drag that grows "
    "like a hydrostatic pressure"
)


def line_fit(x, y, se) -> dict:
    """Weighted least squares y = a + b x (weights 1/se^2 where every se is finite and
    positive, else equal), the errors from the weights scaled up by the reduced chi^2 when
    it exceeds 1 (scatter the error bars do not cover); with 2 points, the errors from the
    points' own."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    se = np.asarray(se, float)
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        return dict(ok=False, reason=f"{n} depth(s)")
    weighted = bool(np.all(np.isfinite(se)) and np.all(se > 0))
    w = 1.0 / se**2 if weighted else np.ones(n)
    A = np.stack([np.ones(n), x], axis=1)
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, b = cov @ (A.T @ (w * y))
    resid = y - (a + b * x)
    dof = n - 2
    chi2 = float(np.sum(w * resid**2))
    if not weighted:  # no error bars: the scatter about the line is the error
        cov = cov * (chi2 / dof) if dof > 0 else cov * math.nan
    elif dof > 0 and chi2 / dof > 1:
        cov = cov * (chi2 / dof)
    return dict(
        ok=True,
        intercept=float(a),
        slope=float(b),
        intercept_se=float(math.sqrt(cov[0, 0])),
        slope_se=float(math.sqrt(cov[1, 1])),
        n=n,
        reduced_chi2=chi2 / dof if dof > 0 else math.nan,
        weighted=weighted,
    )


def point_error(ens: dict) -> float:
    """The error a depth's ensemble mean ``ens`` (``added_mass.ensemble``) carries into the
    fit and the figure: the larger of the beds' scatter (``se``) and the error from the
    runs' own (``within_se``).  Two beds can agree by chance far better than their runs'
    errors allow; such a point would otherwise pull the line as if it were exact."""
    se = ens.get("se")
    w = ens.get("within_se")
    vals = [float(v) for v in (se, w) if v is not None and np.isfinite(v)]
    return max(vals) if vals else math.nan


def _by_depth(depth_d, *columns):
    """The depths and the columns beside them as float arrays, sorted by depth."""
    order = np.argsort(np.asarray(depth_d, float))
    return [np.asarray(c, float)[order] for c in (depth_d, *columns)]


def local_slopes(depth_d, fstar, err) -> list[dict]:
    """The slope dF*/d(h/d_p) between each pair of adjacent depths (sorted by depth),
    its error from the two points' errors in quadrature over the depth step: the shape of
    F*(h) without a law assumed (a line has one slope; a surface or floor effect shows
    as a change of it).  Neighbouring slopes share a point, so they are correlated: compare
    two of them with :func:`slope_change`, not with their errors in quadrature."""
    h, f, e = _by_depth(depth_d, fstar, err)
    out = []
    for i in range(len(h) - 1):
        dh = h[i + 1] - h[i]
        if dh <= 0:
            continue
        out.append(
            dict(
                from_d=float(h[i]),
                to_d=float(h[i + 1]),
                slope_per_d=float((f[i + 1] - f[i]) / dh),
                se=float(math.hypot(e[i], e[i + 1]) / dh),
            )
        )
    return out


def slope_change(depth_d, fstar, err, i: int, j: int) -> dict:
    """Local slope ``j`` minus local slope ``i`` (indices into :func:`local_slopes` of the
    same points) and the ratio s_j / s_i, with their errors from the points' independent
    errors: each slope is a linear combination of the points, so a point the two slopes
    share is counted once, with its weight in both (neighbours are anti-correlated)."""
    h, f, e = _by_depth(depth_d, fstar, err)

    def coeffs(k):
        c = np.zeros(len(h))
        dh = h[k + 1] - h[k]
        if dh <= 0:
            raise ValueError(f"slope_change: depths {h[k]:g} and {h[k + 1]:g} d_p are not distinct")
        c[k], c[k + 1] = -1.0 / dh, 1.0 / dh
        return c

    ci, cj = coeffs(i), coeffs(j)
    si, sj = float(ci @ f), float(cj @ f)
    var = e**2
    vi, vj, cov = (
        float(np.sum(ci**2 * var)),
        float(np.sum(cj**2 * var)),
        float(np.sum(ci * cj * var)),
    )
    d_se = math.sqrt(vi + vj - 2 * cov)
    r = sj / si
    r_se = abs(r) * math.sqrt(max(vj / sj**2 + vi / si**2 - 2 * cov / (si * sj), 0.0))
    return dict(i=i, j=j, difference=sj - si, difference_se=d_se, ratio=r, ratio_se=r_se)


def depth_change(shallow: dict, deep: dict) -> dict | None:
    """The change of the added mass from the shallow to the deep ramps, bed by bed: each
    bed has ramps at both depths, so the difference of its two values cancels what the bed
    adds to both (its packing); the interval is the mean difference +- t(0.975, n - 1)
    times its standard error over the n beds.  ``shallow``, ``deep``: ``added_mass``
    results; None unless two or more beds have a value at both depths."""
    a = ((shallow or {}).get("by_bed") or {}).get("per_bed") or {}
    b = ((deep or {}).get("by_bed") or {}).get("per_bed") or {}
    both = sorted(k for k in set(a) & set(b) if np.isfinite(a[k]) and np.isfinite(b[k]))
    if len(both) < 2:
        return None
    diff = np.array([b[k] - a[k] for k in both], float)
    se = float(np.std(diff, ddof=1) / math.sqrt(len(diff)))
    t = float(stats.t.ppf(0.975, len(diff) - 1))
    m = float(diff.mean())
    return dict(
        per_bed={int(k): float(b[k] - a[k]) for k in both},
        n_beds=len(both),
        mean=m,
        se=se,
        t=t,
        ci95=[m - t * se, m + t * se],
    )


def depth(study: StudyFolder) -> dict | None:
    """Per depth and Froude number the ensemble-mean steady F* and K; per Froude number
    the line F*(h) and K_slope; per ramp depth the added mass (``added_mass.added_mass``)
    with F_steady from the steady runs at that depth (None: no depth run in the
    folder)."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    covers = sorted({e.params["cover_d"] for e in es})
    rows, per_cover, flagged = [], {}, []
    for c in covers:
        steady_e = [e for e in es if e.params["cover_d"] == c and e.params["kind"] == "steady"]
        groups, bad = added_mass.steady_groups(steady_e)
        flagged += [dict(x, cover_d=c) for x in bad]
        per_cover[c] = dict(groups=groups)
        for fr, g in groups.items():
            ens = added_mass.ensemble([x["mean"] for x in g], [x["se"] for x in g])
            runs = [e for e in steady_e if e.key in {x["key"] for x in g}]
            sc = runs[0].scenario
            h = float(np.mean([np.mean(e.ds["depth_m"].values) for e in runs]))
            phi = float(
                np.mean(
                    [run_report(e).get("bed", {}).get("packing_fraction_bulk", 0.6) for e in runs]
                )
            )
            k = float(
                added_mass.hydrostatic_k(
                    ens["mean"] * sc.grain_mass_kg * G,
                    phi,
                    sc.grains.density_kg_per_m3,
                    h,
                    sc.intruder_radius_m,
                )
            )
            rows.append(
                dict(
                    cover_d=c,
                    depth_d=h / sc.grains.diameter_m,
                    depth_m=h,
                    froude=fr,
                    fstar=ens,
                    K=k,
                    packing_fraction=phi,
                    replicas=len(g),
                )
            )
    if not rows:
        return dict(rows=[], laws={}, ramps={}, not_steady=flagged, covers=covers)
    sc = next(e for e in es).scenario
    d, R = sc.grains.diameter_m, sc.intruder_radius_m
    phi = float(np.mean([r["packing_fraction"] for r in rows]))
    # F = F* m_p g: dF/dh = K phi rho_p g pi R^2 (per metre; over d for a slope per d_p)
    to_k = sc.grain_mass_kg / (phi * sc.grains.density_kg_per_m3 * math.pi * R**2)
    laws = {}
    for fr in sorted({r["froude"] for r in rows}):
        rs = [r for r in rows if r["froude"] == fr]
        err = [point_error(r["fstar"]) for r in rs]
        hd, fs = [r["depth_d"] for r in rs], [r["fstar"]["mean"] for r in rs]
        fit = line_fit([r["depth_m"] for r in rs], fs, err)
        if fit["ok"]:
            fit.update(
                slope_per_d=fit["slope"] * d,
                slope_per_d_se=fit["slope_se"] * d,
                K_slope=fit["slope"] * to_k,
                K_slope_se=fit["slope_se"] * to_k,
                intercept_over_deepest=fit["intercept"] / max(r["fstar"]["mean"] for r in rs),
            )
        local = local_slopes(hd, fs, err)
        for x in local:
            x.update(K=x["slope_per_d"] * to_k / d, K_se=x["se"] * to_k / d)
        # each local slope against the one before it and against the steepest
        steep = int(np.argmax([x["slope_per_d"] for x in local])) if local else 0
        changes = [
            dict(slope_change(hd, fs, err, k - 1, k), against="previous")
            for k in range(1, len(local))
        ]
        changes += [
            dict(slope_change(hd, fs, err, steep, k), against="steepest")
            for k in range(len(local))
            if k != steep
        ]
        laws[fr] = dict(
            fit=fit, local=local, local_changes=changes, depth_range_d=[min(hd), max(hd)]
        )
    ramps = {}
    for c in covers:
        ramp_e = [
            e
            for e in es
            if e.params["cover_d"] == c and e.params["kind"] in ("accelerating", "decelerating")
        ]
        r = added_mass.ramp_effect(ramp_e, per_cover[c]["groups"], phi)
        if r is not None:
            s0 = ramp_e[0].scenario
            r["depth_d"] = c + 0.5 * s0.intruder.diameter_m / d
            ramps[c] = r
    verdict = None
    if len(ramps) >= 2:
        (c1, r1), (c2, r2) = sorted(ramps.items())[0], sorted(ramps.items())[-1]
        change = depth_change(r1["added_mass"], r2["added_mass"])
        verdict = dict(
            shallow_cover_d=c1, deep_cover_d=c2, change=change, intervals_apart=None, text=None
        )
        (lo1, hi1), (lo2, hi2) = r1["added_mass"]["ci95"], r2["added_mass"]["ci95"]
        if all(np.isfinite([lo1, hi1, lo2, hi2])):
            verdict["intervals_apart"] = bool(hi1 < lo2 or hi2 < lo1)
        if change is not None:
            lo, hi = change["ci95"]
            verdict["text"] = (
                f"the added mass at cover {c2:g} d_p minus that at {c1:g} d_p, bed by bed "
                f"({change['n_beds']} beds): {change['mean']:.3g} [{lo:.3g}, {hi:.3g}] (95 %); "
                + (
                    "depth changes the added mass"
                    if lo > 0 or hi < 0
                    else "no change of the added mass with depth resolved"
                )
            )
        elif verdict["intervals_apart"] is not None:
            verdict["text"] = (
                (
                    f"depth changes the added mass: the 95 % intervals at cover {c1:g} and "
                    f"{c2:g} d_p do not overlap"
                )
                if verdict["intervals_apart"]
                else (
                    f"no change of the added mass with depth resolved: the 95 % intervals at "
                    f"cover {c1:g} and {c2:g} d_p overlap (one bed: no bed-by-bed difference)"
                )
            )
        else:
            verdict["text"] = (
                f"the added mass at cover {c1:g} and {c2:g} d_p has no "
                "interval (one run per acceleration): whether depth changes "
                "it is not resolved"
            )
    return dict(
        rows=rows,
        laws=laws,
        ramps=ramps,
        not_steady=flagged,
        covers=covers,
        packing_fraction=phi,
        hydrostatic=HYDROSTATIC,
        verdict=verdict,
    )


# =============================================================== report


def figure(dres, out):
    """F* against the depth of the centre per Froude number with the fitted lines; the
    local slopes between adjacent depths (as K); the added mass at each ramp depth with
    its 95 % interval."""
    if not dres or not dres["rows"]:
        return None
    plt = report.plt()
    fig, (ax, lx, bx) = plt.subplots(
        1,
        3,
        figsize=(10.4, 3.3),
        constrained_layout=True,
        gridspec_kw=dict(width_ratios=[1.5, 1.2, 0.8]),
    )
    frs = sorted(dres["laws"])
    for i, fr in enumerate(frs):
        color = plt.cm.plasma(0.1 + 0.75 * i / max(len(frs) - 1, 1))
        rs = sorted((r for r in dres["rows"] if r["froude"] == fr), key=lambda r: r["depth_d"])
        h = np.array([r["depth_d"] for r in rs])
        ax.errorbar(
            h,
            [r["fstar"]["mean"] for r in rs],
            yerr=[point_error(r["fstar"]) for r in rs],
            fmt="o",
            capsize=3,
            color=color,
            label=f"Fr = {fr:g}",
        )
        fit = dres["laws"][fr]["fit"]
        if fit["ok"]:
            x = np.linspace(0, h.max() * 1.05, 50)
            ax.plot(x, fit["intercept"] + fit["slope_per_d"] * x, "-", lw=1, color=color)
        local = dres["laws"][fr].get("local", [])
        if len(local) >= 2:  # a two-depth law has one slope: the line itself
            mid = [0.5 * (x["from_d"] + x["to_d"]) for x in local]
            half = [0.5 * (x["to_d"] - x["from_d"]) for x in local]
            lx.errorbar(
                mid,
                [x["K"] for x in local],
                xerr=half,
                yerr=[x["K_se"] for x in local],
                fmt="o-",
                ms=4,
                lw=0.8,
                capsize=2,
                color=color,
                label=f"Fr = {fr:g}",
            )
    lx.set_xlabel("depth h / d_p (between adjacent depths)")
    lx.set_ylabel("local slope as K")
    lx.set_xlim(left=0)
    if lx.has_data():
        lx.legend(fontsize=7)
    ax.set_xlabel("depth of the intruder's centre h / d_p")
    ax.set_ylabel("steady F* = F / (m_p g)")
    ax.set_xlim(left=0)
    ax.legend(fontsize=7)
    ramps = sorted(dres["ramps"].items())
    for c, r in ramps:
        am = r["added_mass"]
        lo, hi = am["ci95"]
        v = am["value"]
        bx.errorbar(
            [r["depth_d"]],
            [v],
            yerr=[[v - lo if np.isfinite(lo) else 0], [hi - v if np.isfinite(hi) else 0]],
            fmt="s",
            capsize=4,
            color="k",
        )
    bx.axhline(0, color="grey", lw=0.8)
    bx.set_xlabel("depth h / d_p")
    bx.set_ylabel("added mass m_a / (phi rho_p V)")
    if ramps:
        xs = [r["depth_d"] for _, r in ramps]
        bx.set_xlim(min(xs) - 2, max(xs) + 2)
    return report.save(fig, out, "depth")


def section(dres, pm=report.pm, table=report.table) -> tuple[str, list[str]]:
    """The report's HTML for the depth study and its lead sentences."""
    rows = [
        [
            f"{r['cover_d']:g}",
            f"{r['depth_d']:.2f}",
            f"{r['froude']:g}",
            pm(r["fstar"]),
            f"{point_error(r['fstar']):.3g}",
            f"{r['K']:.3g}",
            r["replicas"],
        ]
        for r in dres["rows"]
    ]

    def against_steepest(law, k):
        c = [x for x in law.get("local_changes", []) if x["against"] == "steepest" and x["j"] == k]
        return f"{c[0]['ratio']:.3g} +- {c[0]['ratio_se']:.2g}" if c else "(steepest)"

    local = [
        [
            f"{fr:g}",
            f"{x['from_d']:.1f} - {x['to_d']:.1f}",
            f"{x['slope_per_d']:.3g} +- {x['se']:.2g}",
            f"{x['K']:.3g} +- {x['K_se']:.2g}",
            against_steepest(law, k),
        ]
        for fr, law in dres["laws"].items()
        for k, x in enumerate(law.get("local", []))
    ]
    laws = []
    lead = []
    for fr, law in dres["laws"].items():
        f = law["fit"]
        if not f["ok"]:
            laws.append([f"{fr:g}", "n/a", "n/a", "n/a", f.get("reason", "")])
            continue
        laws.append(
            [
                f"{fr:g}",
                f"{f['intercept']:.3g} +- {f['intercept_se']:.2g}",
                f"{f['slope_per_d']:.3g} +- {f['slope_per_d_se']:.2g}",
                f"{f['K_slope']:.3g} +- {f['K_slope_se']:.2g}",
                f"{law['depth_range_d'][0]:.1f} - {law['depth_range_d'][1]:.1f} d_p, "
                f"{f['n']} depths"
                + (
                    f", reduced chi2 {f['reduced_chi2']:.2g}"
                    if np.isfinite(f["reduced_chi2"])
                    else ""
                ),
            ]
        )
        lead.append(
            f"Fr = {fr:g}: F* = {f['intercept']:.3g} + {f['slope_per_d']:.3g} h/d_p "
            f"(K_slope = {f['K_slope']:.3g} +- {f['K_slope_se']:.2g})"
        )
    rrows = []
    for c, r in sorted(dres["ramps"].items()):
        am = r["added_mass"]
        rrows.append(
            [
                f"{c:g}",
                f"{r['depth_d']:.2f}",
                ", ".join(f"{a:g}" for a in r["accelerations"]),
                f"{am['value']:.3g} [{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]",
                pm(r["f_prime_mean"]),
                r["runs"],
            ]
        )
    flag = beds.short_of_target_html(
        dres["not_steady"],
        lambda x: f"cover {x['cover_d']:g} d_p, Fr = {x['froude']:g}, replica {x['replica']}",
    )
    html = (
        f"<p>Steady F* with the intruder's centre at depth h below the free surface (one "
        f"bed per replica, the intruder grown in place at each depth). {HYDROSTATIC}.</p>"
        + table(
            [
                "cover (d_p)",
                "h (d_p)",
                "Fr",
                "F* +- SE of the beds' mean",
                "error (fit, figure)",
                "K",
                "replicas",
            ],
            rows,
        )
        + "<p>Each point's error is the larger of the beds' scatter (the SE of their mean) "
        "and the error from the runs' own (sqrt(sum se_i^2) / n): two beds can agree "
        "by chance better than their runs allow.</p>"
        "<p>Linear law F* = F*_0 + (dF*/dh) h per Froude number (weighted by those "
        "errors, scaled by the reduced chi^2 where it exceeds 1; with two depths the "
        "line passes through both):</p>"
        + table(["Fr", "F*_0", "dF*/d(h/d_p)", "K_slope", "fit range"], laws)
        + (
            "<p>Local slopes between adjacent depths (no law assumed; a line has one "
            "slope), and each over the steepest (its error counting a shared point once; "
            "neighbouring slopes are anti-correlated):</p>"
            + table(["Fr", "h (d_p)", "dF*/d(h/d_p)", "K local", "over the steepest"], local)
            if local
            else ""
        )
        + (
            "<p>Ramps (after a steady lead-in) at two depths: the added mass with F_steady "
            "interpolated from the steady runs at the same depth, and the mean F' over the "
            "ramp:</p>"
            + table(
                [
                    "cover (d_p)",
                    "h (d_p)",
                    "a (m/s2)",
                    "m_a / (phi rho_p V), 95 %",
                    "mean F'",
                    "runs",
                ],
                rrows,
            )
            if rrows
            else ""
        )
        + (f"<p>{dres['verdict']['text']}.</p>" if dres.get("verdict") else "")
        + flag
    )
    if dres.get("verdict"):
        lead.append(dres["verdict"]["text"])
    return html, lead


def figures(s, out) -> list:
    dres = s.get("depth")
    if not (dres and dres["rows"]):
        return []
    return [
        (
            "depth",
            figure(dres, out),
            "Left: steady drag against the depth of the intruder's centre below the free "
            "surface, one colour per Froude number (ensemble means, error bars: each "
            "point's error, the larger of the beds' scatter and the runs' own), lines: the "
            "weighted linear fits. Middle: the local slope between adjacent depths in "
            "hydrostatic units (K; horizontal bars: the depth step; neighbouring values "
            "share a point). Right: the added mass of the ramps at two depths with its 95 % "
            "interval (over beds where there are two or more).",
        )
    ]


def summarize(folder: StudyFolder) -> dict:
    return dict(beds.summary(folder), depth=depth(folder))


def summary_json(s) -> dict:
    return dict(beds.summary_head(s), depth=report.public(s["depth"]))


def page(s, folder: StudyFolder) -> Page:
    part = Page(title="")
    dres = s["depth"]
    if dres and dres["rows"]:
        html, lead = section(dres)
        part.sections.append(dict(title="Drag against immersion depth", html=html))
        if lead:
            part.lead.append("<b>Depth</b>: " + "; ".join(lead) + ".")
    return beds.page(s, folder, f"Granular drag against immersion depth ({s['scale']})", [part])


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="drag against immersion depth (the thesis's future work)",
    ),
)
