"""The intruders study (``graindrag study intruders``; the thesis's future work, Chapter 6:
"more intruders and the drag on each, staggered arrangements"): two intruders side by
side (across the motion), in tandem (one behind the other) and staggered, at centre
spacings s / D, moving together; the steady drag of each against the single intruder's
in the same bed shape, and the added mass of the closest side-by-side pair against the
single intruder's.

The analysis reads the runs of ``plan.intruders_runs``; ``answer_report`` puts its
section, figure and ``summary.json`` entry (``intruders``) into the study's report.
"""

from __future__ import annotations

import math

import numpy as np

from graindrag.studies import answer as N
from graindrag.studies.depth_report import ramp_effect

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
    q = a["mean"] / b["mean"]
    rel = math.hypot(a["se"] / a["mean"] if a["mean"] else math.nan, b["se"] / b["mean"])
    return dict(mean=q, se=abs(q) * rel)


def intruders(study) -> dict | None:
    """Per arrangement and Froude number the ensemble-mean steady F* of each intruder
    and its ratio to the single intruder's; the ramps' added mass of the single
    intruder and of the closest side-by-side pair (the first intruder's drag)."""
    from graindrag.studies.answer_report import _run_report, _uniq

    es = _uniq([e for e in study.select(study="intruders")])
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
                sv = N.steady_of(_column(e, i))
                rr = _run_report(e).get("steady_stop") or {}
                each = rr.get("per_intruder")  # the run's own stop, per intruder
                ok = sv["steady"] or bool(each[i]["reached"] if each else
                                          (i == 0 and rr.get("reached")))
                if ok or sv["mser_inside"]:
                    per_fr.setdefault(fr, {}).setdefault(i, []).append(sv)
                    if i == 0:
                        groups.setdefault(fr, []).append(dict(sv, key=e.key, froude=fr))
                if not ok:
                    flagged.append(dict(arrangement=_label(k), intruder=WHO[i], froude=fr,
                                        replica=e.params.get("replica", 0),
                                        relative_error=sv["relative_error"],
                                        mser_inside=sv["mser_inside"]))
        for fr in sorted(per_fr):
            each = {WHO[i]: N.ensemble([x["mean"] for x in v], [x["se"] for x in v])
                    for i, v in sorted(per_fr[fr].items())}
            if k[0] == "single":
                single[fr] = each["first"]
            rows.append(dict(arrangement=k[0], label=_label(k), spacing_D=k[1],
                             angle_deg=k[2], froude=fr, fstar=each,
                             replicas=max(x["n"] for x in each.values())))
        ramp_e = [e for e in mine if e.params["kind"] in ("accelerating", "decelerating")]
        if ramp_e:
            phi = float(np.nanmean([_run_report(e).get("bed", {}).get(
                "packing_fraction_bulk", math.nan) for e in ramp_e] or [0.6]))
            r = ramp_effect(ramp_e, dict(sorted(groups.items())),
                            phi if np.isfinite(phi) else 0.6)
            if r is not None:
                ramps[_label(k)] = r
    for row in rows:
        ref = single.get(row["froude"])
        if row["arrangement"] == "single":   # the reference itself: exactly 1
            row["ratio"] = {"first": dict(mean=1.0, se=0.0)}
            continue
        row["ratio"] = {w: (_ratio(v, ref) if ref else None) for w, v in row["fstar"].items()}
    return dict(rows=rows, ramps=ramps, not_steady=flagged,
                note=("s: centre-to-centre spacing over the intruder diameter D; each pair "
                      "in the single intruder's bed lengthened by its offset along the "
                      "motion and widened by its offset across it, so that each intruder's "
                      "periodic image on its far side is as far as the single intruder's; "
                      "in tandem the companion follows the first at s; the two move "
                      "together"))


def figure(ires, out):
    """Steady F* of each intruder over the single intruder's against s / D, one panel
    per arrangement, one colour per Froude number (filled: the first, open: the
    companion)."""
    from graindrag.studies.answer_report import _plt, _save

    rows = [r for r in (ires or {}).get("rows", []) if r["arrangement"] != "single"]
    if not rows:
        return None
    plt = _plt()
    arrs = [a for a in ("side by side", "tandem", "staggered")
            if any(r["arrangement"] == a for r in rows)]
    # each panel its own y scale (side by side spans 0.87-1.02, tandem 0.44-1.06); a
    # panel of one spacing (staggered) narrow, its axis around that spacing
    spacings = {a: sorted({r["spacing_D"] for r in rows if r["arrangement"] == a}) for a in arrs}
    widths = [1.0 if len(spacings[a]) > 1 else 0.45 for a in arrs]
    fig, axes = plt.subplots(1, len(arrs), figsize=(3.4 * sum(widths) + 0.6, 3.2),
                             constrained_layout=True, squeeze=False,
                             gridspec_kw=dict(width_ratios=widths))
    frs = sorted({r["froude"] for r in rows})
    for ax, arr in zip(axes[0], arrs):
        for j, fr in enumerate(frs):
            color = plt.cm.plasma(0.1 + 0.75 * j / max(len(frs) - 1, 1))
            rs = sorted((r for r in rows if r["arrangement"] == arr and r["froude"] == fr),
                        key=lambda r: r["spacing_D"])
            for w, mk in (("first", "o"), ("companion", "s")):
                pts = [(r["spacing_D"], r["ratio"].get(w)) for r in rs if r["ratio"].get(w)]
                if not pts:
                    continue
                x = [p[0] for p in pts]
                ax.errorbar(x, [p[1]["mean"] for p in pts], yerr=[p[1]["se"] for p in pts],
                            fmt=mk + "-", capsize=3, lw=1, color=color,
                            mfc=color if w == "first" else "white",
                            label=f"Fr = {fr:g}, {w}")
        ax.axhline(1, color="grey", lw=0.8)
        ax.set_xlabel("spacing s / D")
        if len(spacings[arr]) == 1:
            s0 = spacings[arr][0]
            ax.set_xlim(s0 - 0.5, s0 + 0.5)
            ax.set_xticks([s0])
        angles = sorted({r["angle_deg"] for r in rows if r["arrangement"] == arr})
        ax.set_title(arr + (f" at {angles[0]:g} deg" if arr == "staggered" and
                            len(angles) == 1 else ""), fontsize=9)
    axes[0][0].set_ylabel("steady F* / F* of the single intruder")
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=6)
    return _save(fig, out, "intruders")


def section(ires, pm, table) -> tuple[str, list[str]]:
    """The report's HTML for the intruders study and its lead sentences."""
    from graindrag.studies.answer_report import short_of_target_html

    rows, lead = [], []
    for r in ires["rows"]:
        f, c = r["fstar"].get("first"), r["fstar"].get("companion")
        q0, q1 = r["ratio"].get("first"), r["ratio"].get("companion")
        fmt = (lambda q: f"{q['mean']:.3f} +- {q['se']:.2g}" if q else "-")
        rows.append([r["label"], f"{r['froude']:g}", pm(f) if f else "-", pm(c) if c else "-",
                     fmt(q0), fmt(q1), r["replicas"]])
        if r["arrangement"] != "single" and q0 and q1:
            lead.append(f"{r['label']}, Fr = {r['froude']:g}: first {q0['mean']:.2f}, "
                        f"companion {q1['mean']:.2f} of the single intruder's drag")
    rrows = []
    for lab, r in ires["ramps"].items():
        am = r["added_mass"]
        rrows.append([lab, ", ".join(f"{a:g}" for a in r["accelerations"]),
                      f"{am['value']:.3g} [{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]",
                      pm(r["f_prime_mean"]), r["runs"]])
    flag = short_of_target_html(
        ires["not_steady"], lambda x: f"{x['arrangement']}, {x['intruder']}, Fr = "
                                      f"{x['froude']:g}, replica {x['replica']}")
    html = (f"<p>Two intruders moving together ({ires['note']}).</p>" +
            table(["arrangement", "Fr", "F* first", "F* companion", "first / single",
                   "companion / single", "replicas"], rows) +
            ("<p>Ramps after a steady lead-in (the first intruder's drag; F_steady from the "
             "steady runs of the same arrangement):</p>" +
             table(["arrangement", "a (m/s2)", "m_a / (phi rho_p V), 95 %", "mean F'",
                    "runs"], rrows) if rrows else "") +
            flag)
    return html, lead
