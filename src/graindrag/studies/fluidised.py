"""The fluidised study (``graindrag study fluidised``; the thesis's future work, Chapter 6:
"a fluidised bed and its effect on the drag reduction"): the steady drag and the
acceleration effect (added mass, mean F') of the intruder in the bed as poured, under a
vertically vibrated floor at each Gamma, and blown through by a prescribed upward gas
flow at each U / U_mf, in the same bed.

Both ways of fluidising are labelled as what they are: the vibration is the floor's
sinusoidal motion (``graindrag.floor``); the gas is one-way coupled (``graindrag.gas``:
a drag law at the local voidage, the gas itself not solved).  The study in one module:
its sizes per scale (``SCALES``), its runs, the analysis (``fluidised``: the
``summary.json`` entry ``fluidised``), its figures and its report section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.gas import minimum_fluidisation
from graindrag.scenario import preset
from graindrag.studies import added_mass, beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, run_report, uniq
from graindrag.studies.plan import (
    Run,
    bed_base,
    bed_rules,
    scale_of,
    shared_settle,
    steady_and_ramps,
)

NAME = "fluidised"
NOMINAL_PACKING = 0.6


@dataclass(frozen=True)
class FluidisedScale:
    """In the scale's bed: the bed as poured ("none"), vertically vibrated at each
    ``gammas`` (at ``frequency_hz``) and blown through by a gas at each ``u_over_umf`` (of
    the ``drag_law``'s U_mf at a nominal bulk packing of 0.6; the runs report it at the
    bed's measured one); steady runs at ``froude`` (``travel_D`` if given) and ramps at
    ``accelerations_m_per_s2`` over ``ramp_froude_range`` in each; the vibration or gas on
    for ``time_s`` before the intruder moves; ``replicas`` beds (None: the scale's)."""

    gammas: tuple[float, ...]
    u_over_umf: tuple[float, ...]
    frequency_hz: float = 50.0
    drag_law: str = "di_felice"
    froude: tuple[float, ...] = (0.3, 3.0)
    accelerations_m_per_s2: tuple[float, ...] = ()
    ramp_froude_range: tuple[float, float] = (0.3, 1.5)
    time_s: float = 0.1
    travel_D: float | None = None
    replicas: int | None = None


SCALES = {
    # steady runs 0.6 D (0.3 D is not steady by MSER) at Fr 1 and 3, the ramp between
    # them: the cheapest speeds that give both
    "tiny": FluidisedScale(
        gammas=(2.0,),
        u_over_umf=(0.8,),
        froude=(1.0, 3.0),
        accelerations_m_per_s2=(10.0,),
        ramp_froude_range=(1.0, 3.0),
        time_s=0.02,
        travel_D=0.6,
    ),
    # cut to ~5 h on 2 cores (2026-12-17, before any had run): two beds, fewer conditions
    "standard": FluidisedScale(
        gammas=(0.5, 2.0, 3.0),
        u_over_umf=(0.4, 0.8, 1.2),
        froude=(0.3, 0.5, 1.0, 1.5, 3.0),
        accelerations_m_per_s2=(10.0,),
        replicas=2,
    ),
}


def conditions(sc: FluidisedScale, grains) -> list[dict]:
    """The study's conditions: none, each vibration, each gas flow (the scenario sections
    they change and the parameters that name them)."""
    out = [dict(condition="none", label="as poured", changes={}, gamma=0.0, u_over_umf=0.0)]
    w = 2 * math.pi * sc.frequency_hz
    for gam in sc.gammas:
        amp = gam * STANDARD_GRAVITY_M_PER_S2 / w**2
        out.append(
            dict(
                condition="vibrated",
                label=f"vibrated, Gamma = {gam:g}",
                gamma=gam,
                u_over_umf=0.0,
                amplitude_m=amp,
                changes={
                    "floor": {
                        "vibration_amplitude_m": amp,
                        "vibration_frequency_hz": sc.frequency_hz,
                        "vibration_time_s": sc.time_s,
                    }
                },
            )
        )
    u_mf = minimum_fluidisation(
        sc.drag_law, 1 - NOMINAL_PACKING, grains.diameter_m, grains.density_kg_per_m3
    )
    for q in sc.u_over_umf:
        out.append(
            dict(
                condition="gas",
                label=f"gas, U = {q:g} U_mf",
                gamma=0.0,
                u_over_umf=q,
                u_mf_nominal_m_per_s=u_mf,
                changes={
                    "gas": {
                        "superficial_velocity_m_per_s": q * u_mf,
                        "drag_law": sc.drag_law,
                        "flow_time_s": sc.time_s,
                    }
                },
            )
        )
    return out


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """In the scale's bed (one per replica, shared by every condition: the vibration and
    the gas start with the experiment), steady runs at ``froude`` and ramps at
    ``accelerations_m_per_s2`` under each of :func:`conditions`."""
    sc = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    slow = preset("tiny").velocity_for_froude(min(*sc.froude, sc.ramp_froude_range[0]))
    out = []
    for rep in range(replicas or sc.replicas or rules.replicas):
        base0 = shared_settle(
            bed_base(rules, rules.bed, f"fluid-r{rep}", rep, slowest_m_per_s=slow), slow
        )
        for cond in conditions(sc, base0.grains):
            base = base0.with_changes(**cond["changes"]) if cond["changes"] else base0
            tag = (
                cond["condition"]
                + (f"-G{cond['gamma']:g}" if cond["gamma"] else "")
                + (f"-U{cond['u_over_umf']:g}" if cond["u_over_umf"] else "")
            )
            info = {k: v for k, v in cond.items() if k not in ("changes", "label")}
            info["replica"] = rep
            frs = sorted(
                set(sc.froude)
                | (
                    {sc.ramp_froude_range[0], sc.ramp_froude_range[1]}
                    if sc.accelerations_m_per_s2
                    else set()
                )
            )
            out += steady_and_ramps(
                rules,
                base,
                NAME,
                rep,
                frs,
                sc.accelerations_m_per_s2,
                sc.ramp_froude_range,
                info,
                cond["label"],
                travel_D=sc.travel_D,
                steady_name=f"fluid-{tag}-r{rep}",
            )
    return out


# ============================================================== summary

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
    fl = run_report(e).get("floor") or {}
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
    return dict(
        r, ramp_floor_periods=float(periods), phase_dominated=bool(not periods >= 2 * CYCLE_PERIODS)
    )


def fluidised(study: StudyFolder) -> dict | None:
    """Per condition and Froude number the ensemble-mean steady F* and its ratio to the
    bed as poured; per condition the ramps' added mass and mean F'; the gas runs' U / U_mf
    at the bed's measured packing, the vibrated runs' Gamma."""
    es = uniq(study.select(study=NAME))
    if not es:
        return None
    keys = sorted({_key(e.params) for e in es}, key=lambda k: (list(KINDS).index(k[0]), k[1], k[2]))
    conditions, flagged = {}, []
    for k in keys:
        mine = [e for e in es if _key(e.params) == k]
        steady_e = [e for e in mine if e.params["kind"] == "steady"]
        groups, bad = added_mass.steady_groups(steady_e, cycle_s=_cycle_s)
        flagged += [dict(x, condition=_label(k)) for x in bad]
        reps = [run_report(e) for e in mine]
        phi = float(
            np.nanmean(
                [r.get("bed", {}).get("packing_fraction_bulk", math.nan) for r in reps]
                or [math.nan]
            )
        )
        gas = [r["gas"] for r in reps if r.get("gas")]
        steady = {
            fr: added_mass.ensemble([x["mean"] for x in g], [x["se"] for x in g])
            for fr, g in groups.items()
        }
        ramp_e = [e for e in mine if e.params["kind"] in ("accelerating", "decelerating")]
        profs = [r["bed_profile"] for r in reps if r.get("bed_profile")]
        profile = None
        if profs:
            n = min(len(p["y_m"]) for p in profs)
            tem = np.array(
                [
                    [np.nan if t is None else t for t in p["granular_temperature_m2_per_s2"][:n]]
                    for p in profs
                ],
                float,
            )
            profile = dict(
                y_m=profs[0]["y_m"][:n],
                runs=len(profs),
                snapshots=int(sum(p["snapshots"] for p in profs)),
                packing_fraction=np.mean(
                    [p["packing_fraction"][:n] for p in profs], axis=0
                ).tolist(),
                granular_temperature_m2_per_s2=_finite_mean(tem),
            )
        conditions[k] = dict(
            kind=k[0],
            label=_label(k),
            gamma=k[1],
            u_over_umf_nominal=k[2],
            u_over_umf=(float(np.mean([g["u_over_u_mf"] for g in gas])) if gas else None),
            u_mf_law_m_per_s=(
                float(np.mean([g["u_mf_law_m_per_s"] for g in gas])) if gas else None
            ),
            u_mf_ergun_m_per_s=(
                float(np.mean([g["u_mf_ergun_m_per_s"] for g in gas])) if gas else None
            ),
            drag_law=gas[0]["drag_law"] if gas else None,
            # the share of the free grains' weight the gas carries at the motion's start
            # (each run's report), over the condition's runs: [min, max]
            weight_carried_fraction=(
                [float(min(w)), float(max(w))]
                if (
                    w := [
                        g["weight_carried_fraction"]
                        for g in gas
                        if np.isfinite(g.get("weight_carried_fraction", math.nan))
                    ]
                )
                else None
            ),
            packing_fraction=phi,
            steady=steady,
            profile=profile,
            ramps=_vibrated_ramps(
                ramp_e, added_mass.ramp_effect(ramp_e, groups, phi if np.isfinite(phi) else 0.6)
            ),
            runs=len(mine),
        )
    ref = conditions.get(("none", 0.0, 0.0))
    for c in conditions.values():
        c["ratio"] = {}
        if ref is None:
            continue
        for fr, ens in c["steady"].items():
            r0 = ref["steady"].get(fr)
            if r0 is None or not (r0["mean"] > 0):
                continue
            c["ratio"][fr] = dict(
                mean=ens["mean"] / r0["mean"],
                se=added_mass.ratio_se(ens["mean"], r0["mean"], ens["se"], r0["se"]),
            )
            # the same from the runs' own errors (``ensemble``'s within_se; one run: its se)
            w = [e.get("within_se", e["se"] if e["n"] == 1 else math.nan) for e in (ens, r0)]
            if ens["mean"] and all(np.isfinite(w)):
                c["ratio"][fr]["within_se"] = added_mass.ratio_se(ens["mean"], r0["mean"], *w)
    return dict(
        conditions=[dict(c, key=list(k)) for k, c in conditions.items()],
        not_steady=flagged,
        note=(
            "vibrated: the floor moves as y = A (1 - cos 2 pi f t) (LAMMPS wiggle), "
            "Gamma = A (2 pi f)^2 / g, its steady drag the mean over whole cycles "
            f"of {CYCLE_PERIODS} floor periods (the drag repeats over two at Gamma = 2 "
            "and 3: a period-doubled response), its error from the cycles' scatter; "
            "gas: a prescribed uniform upward flow, "
            "one-way coupled (the drag law at each grain's cell voidage, the gas "
            "not solved), U_mf that of the law at the bed's bulk packing"
        ),
    )


# =============================================================== report


def figure(fres, out):
    """Steady F* over the bed as poured against Gamma and against U / U_mf, one colour
    per Froude number; the added mass per condition with its 95 % interval."""
    if not fres or not fres["conditions"]:
        return None
    plt = report.plt()
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(9.6, 3.2), constrained_layout=True)
    conds = fres["conditions"]
    frs = sorted({fr for c in conds for fr in c["ratio"]})
    for i, fr in enumerate(frs):
        color = plt.cm.plasma(0.1 + 0.75 * i / max(len(frs) - 1, 1))
        for axis, kind, xof in (
            (ax, "vibrated", lambda c: c["gamma"]),
            (
                bx,
                "gas",
                lambda c: (
                    c["u_over_umf"] if c["u_over_umf"] is not None else c["u_over_umf_nominal"]
                ),
            ),
        ):
            pts = [(0.0, 1.0, 0.0)] + sorted(
                (xof(c), c["ratio"][fr]["mean"], c["ratio"][fr]["se"])
                for c in conds
                if c["kind"] == kind and fr in c["ratio"]
            )
            x, y, e = (np.array(v) for v in zip(*pts))
            axis.errorbar(
                x, y, yerr=e, fmt="o-", capsize=3, lw=1, color=color, label=f"Fr = {fr:g}"
            )
    for axis, xl in (
        (ax, "Gamma = A (2 pi f)^2 / g (vibrated floor)"),
        (bx, "U / U_mf (gas flow, one-way coupled)"),
    ):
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
        cx.errorbar(
            [j],
            [v],
            yerr=[[v - lo if np.isfinite(lo) else 0], [hi - v if np.isfinite(hi) else 0]],
            fmt="s",
            capsize=4,
            color="k",
        )
        xs.append(j)
        labels.append(c["label"].replace(" (nominal)", ""))
    cx.axhline(0, color="grey", lw=0.8)
    cx.set_xticks(xs, labels, rotation=30, ha="right", fontsize=7)
    cx.set_ylabel("added mass m_a / (phi rho_p V)")
    return report.save(fig, out, "fluidised")


def profile_figure(fres, out):
    """The bed's packing fraction and granular temperature against height just before
    the intruder moves, one line per condition (mean over its runs)."""
    conds = [c for c in (fres or {}).get("conditions", []) if c.get("profile")]
    if not conds:
        return None
    plt = report.plt()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.0, 3.4), constrained_layout=True, sharey=True)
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
    return report.save(fig, out, "fluidised_profiles")


def _condition_cell(c: dict) -> str:
    """The report table's cell saying what a condition is (its gas or vibration)."""
    if c["kind"] == "vibrated":
        return f"Gamma = {c['gamma']:g}"
    if c["kind"] != "gas" or c["u_over_umf"] is None:
        return "-"
    cell = (
        f"U/U_mf = {c['u_over_umf']:.2f} ({c['drag_law']}; U_mf "
        f"{c['u_mf_law_m_per_s']:.3g} m/s, Ergun's {c['u_mf_ergun_m_per_s']:.3g} m/s"
    )
    if c.get("weight_carried_fraction"):
        lo, hi = c["weight_carried_fraction"]
        cell += f"; the gas carries {lo:.3f} - {hi:.3f} of the weight at the start"
    return cell + ")"


def section(fres, pm=report.pm, table=report.table) -> tuple[str, list[str]]:
    """The report's HTML for the fluidised study and its lead sentences."""
    rows, lead = [], []
    for c in fres["conditions"]:
        extra = _condition_cell(c)
        for fr, ens in c["steady"].items():
            q = c["ratio"].get(fr)
            rows.append(
                [
                    c["label"],
                    extra,
                    f"{fr:g}",
                    pm(ens),
                    (
                        f"{q['mean']:.3f} +- {q['se']:.2g}"
                        + (
                            f" (from the runs' own errors: +- {q['within_se']:.2g})"
                            if ens["n"] > 1 and q.get("within_se", 0) > q["se"]
                            else ""
                        )
                    )
                    if q
                    else "-",
                    ens["n"],
                ]
            )
    rrows = []
    for c in fres["conditions"]:
        r = c.get("ramps")
        if not r:
            continue
        am = r["added_mass"]
        n_per = r.get("ramp_floor_periods")
        phase = (
            ""
            if not r.get("phase_dominated")
            else f" (NOT a measurement: the shortest ramp lasts {n_per:.2g} floor periods, "
            "the vibration's phase dominates)"
            if n_per is not None and np.isfinite(n_per)
            else " (NOT a measurement: no ramp samples to time against the floor)"
        )
        rrows.append(
            [
                c["label"],
                ", ".join(f"{a:g}" for a in r["accelerations"]),
                f"{am['value']:.3g} [{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]" + phase,
                pm(r["f_prime_mean"]),
                r["runs"],
            ]
        )
        if not phase:
            lead.append(
                f"{c['label']}: m_a = {am['value']:.3g} phi rho_p V "
                f"[{am['ci95'][0]:.3g}, {am['ci95'][1]:.3g}]"
            )
    flag = beds.short_of_target_html(
        fres["not_steady"],
        lambda x: f"{x['condition']}, Fr = {x['froude']:g}, replica {x['replica']}",
    )
    html = (
        f"<p>The same bed as poured, vibrated and blown through by a gas ({fres['note']}). "
        "The vibration or the gas starts when the intruder is inserted and runs for a "
        "fixed time before it moves (a fluidised bed never settles).</p>"
        + table(["condition", "", "Fr", "steady F*", "F* / F* as poured", "replicas"], rows)
        + (
            "<p>Ramps after a steady lead-in: the added mass with F_steady interpolated from "
            "the steady runs under the same condition, and the mean F' over the ramp:</p>"
            + table(
                ["condition", "a (m/s2)", "m_a / (phi rho_p V), 95 %", "mean F'", "runs"], rrows
            )
            if rrows
            else ""
        )
        + flag
    )
    return html, lead


def figures(s, out) -> list:
    fres = s.get("fluidised")
    if not (fres and fres["conditions"]):
        return []
    return [
        (
            "fluidised",
            figure(fres, out),
            "Left: steady drag in a bed on a vertically vibrated floor over the drag in the "
            "bed as poured, against Gamma, one colour per Froude number (ensemble means, "
            "error bars: standard errors). Middle: the same against U / U_mf of a "
            "prescribed upward gas flow (one-way coupled). Right: the added mass of the "
            "ramps under each condition with its 95 % interval (over beds where there are two "
            "or more).",
        ),
        (
            "fluidised_profiles",
            profile_figure(fres, out),
            "The bed's packing fraction (left) and granular temperature T = <|v - <v>|^2> "
            "/ 3 (right, log axis) in layers of one grain diameter, just before the "
            "intruder moves: as poured one snapshot of the settled bed, vibrated over the "
            "last period and with the gas over the last 1000 steps (10 snapshots); the "
            "mean over each condition's runs.",
        ),
    ]


def summarize(folder: StudyFolder) -> dict:
    return dict(beds.summary(folder), fluidised=fluidised(folder))


def summary_json(s) -> dict:
    return dict(beds.summary_head(s), fluidised=report.public(s["fluidised"]))


def page(s, folder: StudyFolder) -> Page:
    part = Page(title="")
    fres = s["fluidised"]
    if fres and fres["conditions"]:
        html, lead = section(fres)
        part.sections.append(dict(title="Drag in a fluidised bed", html=html))
        if lead:
            part.lead.append("<b>Fluidised</b>: " + "; ".join(lead) + ".")
    return beds.page(s, folder, f"Granular drag in a fluidised bed ({s['scale']})", [part])


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="drag in a vibrated or gas-fluidised bed (the thesis's future work)",
    ),
)
