"""Read a study folder back and compute every number the figures and the report show."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindrag.results import Results
from graindrag.scenario import Scenario
from graindrag.studies import analysis as A
from graindrag.studies.sweep import result_path


@dataclass
class Entry:
    key: str
    study: str
    variant: str
    label: str
    params: dict
    scenario: Scenario
    ds: object  # xarray.Dataset, or None when the run has no result


class Study:
    """The runs of a study folder and their results (``entries``), read-only."""

    def __init__(self, study_dir):
        self.dir = Path(study_dir)
        self.manifest = json.loads((self.dir / "study.json").read_text())
        cache = {}
        self.entries = []
        for r in self.manifest["runs"]:
            key = r["key"]
            if key not in cache:
                p = result_path(self.dir, key)
                cache[key] = Results.read(p).dataset if p.exists() else None
            self.entries.append(Entry(key, r["study"], r["variant"], r["label"], r["params"],
                                      Scenario.from_toml(r["scenario_toml"]), cache[key]))

    def select(self, study=None, variant=None, kind=None, done=True):
        out = []
        for e in self.entries:
            if study and e.study != study or variant and e.variant != variant:
                continue
            if kind and e.scenario.motion.kind != kind:
                continue
            if done and e.ds is None:
                continue
            out.append(e)
        return out

    @property
    def missing(self):
        return sorted({e.key for e in self.entries if e.ds is None})


def steady_table(entries) -> dict:
    """Steady F* per Froude number (sorted) and the hinge fit."""
    rows = []
    for e in sorted(entries, key=lambda e: e.params["froude"]):
        sv = A.steady_value(e.ds)
        rows.append(dict(froude=e.params["froude"], key=e.key, **sv))
    if not rows:
        return dict(rows=[], fit=None)
    fit = A.steady_fit([r["froude"] for r in rows], [r["mean"] for r in rows],
                       [r["se"] for r in rows])
    return dict(rows=rows, fit=fit)


def unsteady_table(acc_entries, steady) -> dict:
    """Per acceleration: F' binned in Fr, the Eqn 4.2 fit, F' at Fr ~ 0.01."""
    out = {}
    if steady["fit"] is None:
        return out
    model = steady["fit"]["model"]
    fr_max = max(float(e.ds["froude"].values.max()) for e in acc_entries) if acc_entries else 1
    edges = A.froude_edges(0.01, max(fr_max, 0.02) * 1.0001, per_decade=6)
    for e in sorted(acc_entries, key=lambda e: e.params["acceleration"]):
        a = e.params["acceleration"]
        fr, fp = A.unsteady_f_prime(e.ds, model)
        accelerating = e.ds["acceleration_m_per_s2"].values > 0  # not the steady lead-in
        fr, fp = fr[accelerating], fp[accelerating]
        binned = A.bin_in_froude(fr, fp, edges)
        p0 = A.THESIS_TABLE_4_1.get(a, (-0.1, -0.2, 1.0))
        fit = A.power_fit(binned["froude"], binned["mean"], binned["se"], p0=p0)
        low = A.low_froude_f_prime(fr, fp)
        fit001 = float(A.power_model(fit, 0.01)) if fit["ok"] else float("nan")
        reach = float(fr.min()) if len(fr) else float("nan")
        if not reach <= 0.02:  # the fit would be extrapolated: no number is better
            f001, how = float("nan"), f"no sample below Fr = 0.02 (first at Fr = {reach:.3g})"
        elif np.isfinite(fit001):
            f001, how = fit001, "fit at Fr = 0.01"
        elif np.isfinite(low["mean"]):
            f001, how = low["mean"], "mean of F' over Fr < 0.02 (fit ill-determined)"
        else:
            f001, how = float("nan"), "fit ill-determined, < 2 samples below Fr = 0.02"
        out[a] = dict(key=e.key, froude=fr, f_prime=fp, binned=binned, fit=fit, low=low,
                      fit_at_001=fit001, f_prime_001=f001, f_prime_001_how=how,
                      displacement_m=e.ds["displacement_m"].values[accelerating],
                      froude_max=float(fr.max()))
    return out


def summarize(study: Study) -> dict:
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
        z, f = A.vertical_profile(e.ds, sc.intruder_radius_m, sc.grains.diameter_m)
        vert.append(dict(key=e.key, velocity=e.params["velocity"], z=z, f=f,
                         fit=A.power_law_fit(z, f),
                         z_all=(e.ds["depth_m"].values + sc.intruder_radius_m)
                         / sc.grains.diameter_m, f_all=e.ds["drag_star"].values))
    s["vertical"] = vert
    ex = [v["fit"]["exponent"] for v in vert if np.isfinite(v["fit"]["exponent"])]
    s["vertical_exponent"] = (float(np.mean(ex)), float(np.std(ex, ddof=1) / np.sqrt(len(ex)))
                              if len(ex) > 1 else float("nan")) if ex else (np.nan, np.nan)
    # unsteady and parametric, per variant -------------------------------------
    variants = {}
    for var in dict.fromkeys(e.variant for e in study.entries):
        st = steady_table(list({e.key: e for e in study.select(variant=var, kind="steady")}
                               .values()))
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

    for (v1, v2), (r_lo, r_hi) in A.THESIS_REDUCTIONS.items():
        for a, theirs in ((0.1, r_lo), (10.0, r_hi)):
            f1, how1 = fprime(v1, a)
            f2, how2 = fprime(v2, a)
            # (an F' fitted to 0 at Fr = 0.01, as a tiny run's can be, has no reduction)
            ours = 100 * (f1 - f2) / f1 if np.isfinite(f1) and np.isfinite(f2) and f1 != 0 \
                else np.nan
            rows.append(dict(change=f"{v1} -> {v2}", acceleration=a, thesis_percent=theirs,
                             ours_percent=ours, how=how1 if how1 == how2 else f"{how1} / {how2}"))
    var, a, theirs = A.THESIS_MAX_REDUCTION
    f, how = fprime(var, a)
    rows.append(dict(change=f"{var}: below steady", acceleration=a, thesis_percent=theirs,
                     ours_percent=100 * (1 - f) if np.isfinite(f) else np.nan, how=how))
    return rows


def fields(study: Study, s) -> dict:
    """Slice, zone of influence, co-moving grains and fabric from the runs' end frames."""
    out = {}
    steady = {e.key: e for e in study.select(variant="baseline", kind="steady")}
    if steady:
        # the thesis's Fig 3-9 inset is at 0.1 m/s
        e = min(steady.values(), key=lambda e: abs(e.scenario.motion.velocity_m_per_s - 0.1))
        sc = e.scenario
        out["slice"] = dict(key=e.key, label=e.label, speed=sc.motion.velocity_m_per_s,
                            **A.zone_of_influence(e.ds, sc.motion.velocity_m_per_s,
                                                  sc.intruder.diameter_m, sc.grains.diameter_m))
        slowest = min(steady.values(), key=lambda e: e.params["froude"])
        out["comoving_steady"] = slowest.key
    fab = []
    cand = list(steady.values()) + list({e.key: e for e in study.select(
        variant="baseline", kind="accelerating")}.values())
    for e in cand:
        if "contact_normal" not in e.ds:  # LAMMPS runs carry no contact network
            continue
        f = A.fabric(e.ds["contact_normal"].values, e.ds["contact_normal_force_N"].values)
        fab.append(dict(key=e.key, label=e.label, kind=e.scenario.motion.kind,
                        froude_end=float(e.ds["froude"].values[-1]), **f))
    out["fabric"] = fab
    return out


def sweep_wall(sweeps: list, unit: str = "h") -> str:
    """The study's sweeps' wall time for a report, in hours ("h") or minutes ("min"):
    their sum, how many, and how many stopped part way (a sweep's entry is brought up to
    date as each of its runs finishes, so a stopped one counts to its last finished
    run; entries from before that carry only a finished sweep's time)."""
    if not sweeps:
        return "n/a"
    total = sum(w.get("wall_s", 0.0) for w in sweeps) / (3600 if unit == "h" else 60)
    stopped = sum(1 for w in sweeps if w.get("started") and not w.get("finished"))
    out = f"{total:.{2 if unit == 'h' else 1}f} {unit} over {len(sweeps)} sweep(s)"
    return out + (f", {stopped} stopped part way or running (counted to their last "
                  "finished run)" if stopped else "")
