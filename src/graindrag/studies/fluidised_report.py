"""The fluidised study (``graindrag study fluidised``; the thesis's future work, Chapter 6:
"a fluidised bed and its effect on the drag reduction"): the steady drag and the
acceleration effect (added mass, mean F') of the intruder in the bed as poured, under a
vertically vibrated floor at each Gamma, and blown through by a prescribed upward gas
flow at each U / U_mf, in the same bed.

Both ways of fluidising are labelled as what they are: the vibration is the floor's
sinusoidal motion (``graindrag.floor``); the gas is one-way coupled (``graindrag.gas``:
a drag law at the local voidage, the gas itself not solved).  The analysis reads the
runs of ``plan.fluidised_runs``; ``answer_report`` puts its section, figure and
``summary.json`` entry (``fluidised``) into the study's report.
"""

from __future__ import annotations

import math

import numpy as np

from graindrag.studies import answer as N
from graindrag.studies.depth_report import ramp_effect

KINDS = {"none": "as poured", "vibrated": "vibrated floor", "gas": "gas flow (one-way coupled)"}


def _key(p):
    return (p["condition"], float(p.get("gamma", 0.0)), float(p.get("u_over_umf", 0.0)))


def _label(key):
    kind, gam, q = key
    if kind == "vibrated":
        return f"vibrated, Gamma = {gam:g}"
    if kind == "gas":
        return f"gas, U = {q:g} U_mf (nominal)"
    return "as poured"


def _finite_mean(rows) -> list:
    """Column means over the finite entries (None where a column has none)."""
    ok = np.isfinite(rows)
    n = ok.sum(axis=0)
    tot = np.where(ok, rows, 0.0).sum(axis=0)
    return [float(t / c) if c else None for t, c in zip(tot, n)]


# the cycle a vibrated bed's drag repeats over, in floor periods: at Gamma = 2 and 3 the
# standard runs' per-period means alternate high and low (a period-doubled response)
CYCLE_PERIODS = 2


def _cycle_s(e):
    """The cycle of a run on a vibrated floor (``CYCLE_PERIODS`` floor periods), else
    None."""
    from graindrag.studies.answer_report import _run_report

    fl = _run_report(e).get("floor") or {}
    f = fl.get("frequency_hz")
    return CYCLE_PERIODS / f if f else None


def _vibrated_ramps(ramp_e, r):
    """The ramps' result with, on a vibrated floor, how many floor periods a ramp lasts
    (``ramp_floor_periods``, the shortest) and ``phase_dominated``: fewer than two cycles.
    Its samples then see part of a cycle, and the drag's swing over a cycle (the std of
    its phase-binned mean: 0.4 of the drag at Gamma = 0.5, 1-1.6 at Gamma = 2-3 in the
    standard runs at Fr 3) outweighs the m_a a term (about 0.15 of it for m_a = 3 phi
    rho_p V at 10 m/s^2): that added mass measures the vibration's phase, not the
    acceleration, and the beds, started in phase, do not show it in their scatter."""
    if r is None:
        return None
    cyc = [_cycle_s(e) for e in ramp_e]
    if not any(cyc):
        return r
    spans = []
    for e, c in zip(ramp_e, cyc):
        a = e.ds["acceleration_m_per_s2"].values
        t = e.ds["time"].values[a != 0]
        if c and t.size:
            spans.append((float(t[-1] - t[0]), c))
    periods = min(s / (c / CYCLE_PERIODS) for s, c in spans) if spans else math.nan
    return dict(r, ramp_floor_periods=float(periods),
                phase_dominated=bool(not periods >= 2 * CYCLE_PERIODS))


def fluidised(study) -> dict | None:
    """Per condition and Froude number the ensemble-mean steady F* and its ratio to the
    bed as poured; per condition the ramps' added mass and mean F'; the gas runs' U / U_mf
    at the bed's measured packing, the vibrated runs' Gamma."""
    from graindrag.studies.answer_report import _run_report, _steady_groups, _uniq

    es = _uniq([e for e in study.select(study="fluidised")])
    if not es:
        return None
    keys = sorted({_key(e.params) for e in es}, key=lambda k: (list(KINDS).index(k[0]),
                                                                k[1], k[2]))
    conditions, flagged = {}, []
    for k in keys:
        mine = [e for e in es if _key(e.params) == k]
        steady_e = [e for e in mine if e.params["kind"] == "steady"]
        groups, bad = _steady_groups(steady_e, cycle_s=_cycle_s)
        flagged += [dict(x, condition=_label(k)) for x in bad]
        reps = [_run_report(e) for e in mine]
        phi = float(np.nanmean([r.get("bed", {}).get("packing_fraction_bulk", math.nan)
                                for r in reps] or [math.nan]))
        gas = [r["gas"] for r in reps if r.get("gas")]
        steady = {fr: N.ensemble([x["mean"] for x in g], [x["se"] for x in g])
                  for fr, g in groups.items()}
        ramp_e = [e for e in mine if e.params["kind"] in ("accelerating", "decelerating")]
        profs = [r["bed_profile"] for r in reps if r.get("bed_profile")]
        profile = None
        if profs:
            n = min(len(p["y_m"]) for p in profs)
            tem = np.array([[np.nan if t is None else t for t in p[
                "granular_temperature_m2_per_s2"][:n]] for p in profs], float)
            profile = dict(y_m=profs[0]["y_m"][:n], runs=len(profs),
                           snapshots=int(sum(p["snapshots"] for p in profs)),
                           packing_fraction=np.mean([p["packing_fraction"][:n] for p in profs],
                                                    axis=0).tolist(),
                           granular_temperature_m2_per_s2=_finite_mean(tem))
        conditions[k] = dict(
            kind=k[0], label=_label(k), gamma=k[1], u_over_umf_nominal=k[2],
            u_over_umf=(float(np.mean([g["u_over_u_mf"] for g in gas])) if gas else None),
            u_mf_law_m_per_s=(float(np.mean([g["u_mf_law_m_per_s"] for g in gas]))
                              if gas else None),
            u_mf_ergun_m_per_s=(float(np.mean([g["u_mf_ergun_m_per_s"] for g in gas]))
                                if gas else None),
            drag_law=gas[0]["drag_law"] if gas else None,
            # the share of the free grains' weight the gas carries at the motion's start
            # (each run's report), over the condition's runs: [min, max]
            weight_carried_fraction=(
                [float(min(w)), float(max(w))] if (w := [
                    g["weight_carried_fraction"] for g in gas
                    if np.isfinite(g.get("weight_carried_fraction", math.nan))]) else None),
            packing_fraction=phi, steady=steady, profile=profile,
            ramps=_vibrated_ramps(ramp_e, ramp_effect(ramp_e, groups,
                                                      phi if np.isfinite(phi) else 0.6)),
            runs=len(mine))
    ref = conditions.get(("none", 0.0, 0.0))
    for c in conditions.values():
        c["ratio"] = {}
        if ref is None:
            continue
        for fr, ens in c["steady"].items():
            r0 = ref["steady"].get(fr)
            if r0 is None or not (r0["mean"] > 0):
                continue
            c["ratio"][fr] = dict(mean=ens["mean"] / r0["mean"],
                                  se=_ratio_se(ens, r0, ens["se"], r0["se"]))
            # the same from the runs' own errors (``ensemble``'s within_se; one run: its se)
            w = [e.get("within_se", e["se"] if e["n"] == 1 else math.nan) for e in (ens, r0)]
            if ens["mean"] and all(np.isfinite(w)):
                c["ratio"][fr]["within_se"] = _ratio_se(ens, r0, *w)
    return dict(conditions=[dict(c, key=list(k)) for k, c in conditions.items()],
                not_steady=flagged,
                note=("vibrated: the floor moves as y = A (1 - cos 2 pi f t) (LAMMPS wiggle), "
                      "Gamma = A (2 pi f)^2 / g, its steady drag the mean over whole cycles "
                      f"of {CYCLE_PERIODS} floor periods (the drag repeats over two at Gamma = 2 "
                      "and 3: a period-doubled response), its error from the cycles' scatter; "
                      "gas: a prescribed uniform upward flow, "
                      "one-way coupled (the drag law at each grain's cell voidage, the gas "
                      "not solved), U_mf that of the law at the bed's bulk packing"))


def figure(fres, out):
    """Steady F* over the bed as poured against Gamma and against U / U_mf, one colour
    per Froude number; the added mass per condition with its 95 % interval."""
    from graindrag.studies.answer_report import _plt, _save

    if not fres or not fres["conditions"]:
        return None
    plt = _plt()
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(9.6, 3.2), constrained_layout=True)
    conds = fres["conditions"]
    frs = sorted({fr for c in conds for fr in c["ratio"]})
    for i, fr in enumerate(frs):
        color = plt.cm.plasma(0.1 + 0.75 * i / max(len(frs) - 1, 1))
        for axis, kind, xof in ((ax, "vibrated", lambda c: c["gamma"]),
                                (bx, "gas", lambda c: c["u_over_umf"]
                                 if c["u_over_umf"] is not None else c["u_over_umf_nominal"])):
            pts = [(0.0, 1.0, 0.0)] + sorted(
                (xof(c), c["ratio"][fr]["mean"], c["ratio"][fr]["se"]) for c in conds
                if c["kind"] == kind and fr in c["ratio"])
            x, y, e = (np.array(v) for v in zip(*pts))
            axis.errorbar(x, y, yerr=e, fmt="o-", capsize=3, lw=1, color=color,
                          label=f"Fr = {fr:g}")
    for axis, xl in ((ax, "Gamma = A (2 pi f)^2 / g (vibrated floor)"),
                     (bx, "U / U_mf (gas flow, one-way coupled)")):
        axis.axhline(1, color="grey", lw=0.8)
        axis.set_xlabel(xl)
        axis.set_ylabel("steady F* / F* as poured")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    xs, labels = [], []
    for j, c in enumerate(conds):
        r = c.get("ramps")
        if not r:
            continue
        am = r["added_mass"]
        lo, hi = am["ci95"]
        v = am["value"]
        cx.errorbar([j], [v], yerr=[[v - lo if np.isfinite(lo) else 0],
                                    [hi - v if np.isfinite(hi) else 0]],
                    fmt="s", capsize=4, color="k")
        xs.append(j)
        labels.append(c["label"].replace(" (nominal)", ""))
    cx.axhline(0, color="grey", lw=0.8)
    cx.set_xticks(xs, labels, rotation=30, ha="right", fontsize=7)
    cx.set_ylabel("added mass m_a / (phi rho_p V)")
    return _save(fig, out, "fluidised")


def profile_figure(fres, out):
    """The bed's packing fraction and granular temperature against height just before
    the intruder moves, one line per condition (mean over its runs)."""
    from graindrag.studies.answer_report import _plt, _save

    conds = [c for c in (fres or {}).get("conditions", []) if c.get("profile")]
    if not conds:
        return None
    plt = _plt()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.0, 3.4), constrained_layout=True,
                                 sharey=True)
    for i, c in enumerate(conds):
        p = c["profile"]
        color = plt.cm.viridis(0.1 + 0.8 * i / max(len(conds) - 1, 1))
        d = p["y_m"][1] - p["y_m"][0] if len(p["y_m"]) > 1 else 1.0
        y = np.array(p["y_m"]) / d
        phi = np.array(p["packing_fraction"])
        t = np.array([np.nan if v is None else v for v in p["granular_temperature_m2_per_s2"]])
        ax.plot(phi, y, "-", color=color, lw=1.2, label=c["label"].replace(" (nominal)", ""))
        ok = np.isfinite(t) & (t > 0)
        bx.plot(t[ok], y[ok], "o-", ms=2.5, color=color, lw=1)
    ax.set_xlabel("packing fraction (layers of 1 d_p)")
    ax.set_ylabel("height y / d_p")
    bx.set_xscale("log")
    bx.set_xlabel("granular temperature T (m^2/s^2)")
    ax.legend(fontsize=7)
    return _save(fig, out, "fluidised_profiles")


def _ratio_se(a: dict, b: dict, se_a: float, se_b: float) -> float:
    """The error of a["mean"] / b["mean"] from errors ``se_a`` and ``se_b`` of the two
    (independent; first order)."""
    if not a["mean"]:
        return math.nan
    return abs(a["mean"] / b["mean"]) * math.hypot(se_a / a["mean"], se_b / b["mean"])


def _condition_cell(c: dict) -> str:
    """The report table's cell saying what a condition is (its gas or vibration)."""
    if c["kind"] == "vibrated":
        return f"Gamma = {c['gamma']:g}"
    if c["kind"] != "gas" or c["u_over_umf"] is None:
        return "-"
    cell = (f"U/U_mf = {c['u_over_umf']:.2f} ({c['drag_law']}; U_mf "
            f"{c['u_mf_law_m_per_s']:.3g} m/s, Ergun's {c['u_mf_ergun_m_per_s']:.3g} m/s")
    if c.get("weight_carried_fraction"):
        lo, hi = c["weight_carried_fraction"]
        cell += f"; the gas carries {lo:.3f} - {hi:.3f} of the weight at the start"
    return cell + ")"


def section(fres, pm, table) -> tuple[str, list[str]]:
    """The report's HTML for the fluidised study and its lead sentences."""
    from graindrag.studies.answer_report import short_of_target_html

    rows, lead = [], []
    for c in fres["conditions"]:
        extra = _condition_cell(c)
        for fr, ens in c["steady"].items():
            q = c["ratio"].get(fr)
            rows.append([c["label"], extra, f"{fr:g}", pm(ens),
                         (f"{q['mean']:.3f} +- {q['se']:.2g}"
                          + (f" (from the runs' own errors: +- {q['within_se']:.2g})"
                             if ens["n"] > 1 and q.get("within_se", 0) > q["se"] else ""))
                         if q else "-", ens["n"]])
    rrows = []
    for c in fres["conditions"]:
        r = c.get("ramps")
        if not r:
            continue
        am = r["added_mass"]
        n_per = r.get("ramp_floor_periods")
        phase = ("" if not r.get("phase_dominated") else
                 f" (NOT a measurement: the shortest ramp lasts {n_per:.2g} floor periods, "
                 "the vibration's phase dominates)" if n_per is not None and np.isfinite(n_per)
                 else " (NOT a measurement: no ramp samples to time against the floor)")
        rrows.append([c["label"], ", ".join(f"{a:g}" for a in r["accelerations"]),
                      f"{am['value']:.3g} [{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]" + phase,
                      pm(r["f_prime_mean"]), r["runs"]])
        if not phase:
            lead.append(f"{c['label']}: m_a = {am['value']:.3g} phi rho_p V "
                        f"[{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]")
    flag = short_of_target_html(
        fres["not_steady"], lambda x: f"{x['condition']}, Fr = {x['froude']:g}, replica "
                                      f"{x['replica']}")
    html = (f"<p>The same bed as poured, vibrated and blown through by a gas ({fres['note']}). "
            "The vibration or the gas starts when the intruder is inserted and runs for a "
            "fixed time before it moves (a fluidised bed never settles).</p>" +
            table(["condition", "", "Fr", "steady F*", "F* / F* as poured", "replicas"], rows) +
            ("<p>Ramps after a steady lead-in: the added mass with F_steady interpolated from "
             "the steady runs under the same condition, and the mean F' over the ramp:</p>" +
             table(["condition", "a (m/s2)", "m_a / (phi rho_p V), 95 %", "mean F'", "runs"],
                   rrows) if rrows else "") +
            flag)
    return html, lead
