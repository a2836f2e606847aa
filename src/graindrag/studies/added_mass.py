"""The added-mass methods behind the answer (issue 13) and the studies after it: pure
functions of arrays and run datasets, and of a study's runs (``steady_groups``,
``ramp_effect``).

* ``ensemble``: mean of independent replicas and its standard error (the run-to-run
  scatter; with one replica the within-run batch-means error, flagged);
* ``steady_of``: a steady run's F* after the MSER-5 start, flagged ``steady = False``
  when the start sits at MSER's search limit or the relative error misses its target;
* ``finite_size_table`` / ``standard_shape``: F* as one bed dimension at a time grows,
  the change per 1.5x step against max(SE of the difference, 3 %), and the smallest
  bed that passes;
* ``buildup_fit``: F(s) = F_ss (1 - exp(-s / lambda)) over a steady run from rest;
* ``kumar_fit``: F*(Fr) in three regimes (Kumar, Reddy, Takada & Hayakawa 2017):
  a plateau up to Fr_1, linear from Fr_1, and a quadratic term from Fr_2, the two
  crossovers free;
* ``added_mass``: F(t) = F_steady(v(t)) + m_a a(t) by least squares over the
  accelerating and decelerating phases (lead-ins left out), in units of the mass of
  grains the intruder displaces, phi rho_p V, with a bootstrap interval over runs;
* ``hydrostatic_k``: K = F / (phi rho_p g h pi R^2);
* ``ratio_se``: the error of a ratio of two independent values;
* ``steady_groups``: a study's steady runs per Froude number, the runs not steady
  flagged; ``ramp_effect``: the added mass and mean F' of a bed's ramps.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.studies import analysis
from graindrag.studies.collect import run_report

G = STANDARD_GRAVITY_M_PER_S2
RELATIVE_FLOOR = 0.03  # the finite-size table's 3 %


# ------------------------------------------------------------------ ensembles


def ensemble(values, within_se=None) -> dict:
    """Mean of independent replicas, the standard error from their scatter
    (std / sqrt n), and n; with one replica, its own (within-run) error and
    ``scatter = False``. With several and ``within_se`` (each replica's own error, in
    the order of ``values``) also ``within_se``, the mean's error from the replicas' own
    errors, sqrt(sum se_i^2) / n: with two replicas the scatter can fall far below it by
    chance (two values that happen to agree), which a reader then sees."""
    ok = [i for i, x in enumerate(values) if np.isfinite(x)]
    v = np.asarray([values[i] for i in ok], float)
    n = len(v)
    if n == 0:
        return dict(mean=math.nan, se=math.nan, n=0, scatter=False)
    if n == 1:
        se = float(within_se[0]) if within_se is not None and len(within_se) else math.nan
        return dict(mean=float(v[0]), se=se, n=1, scatter=False)
    out = dict(mean=float(v.mean()), se=float(v.std(ddof=1) / math.sqrt(n)), n=n, scatter=True)
    if within_se is not None and len(within_se) == len(values):
        w = np.asarray([within_se[i] for i in ok], float)
        if np.all(np.isfinite(w)):
            out["within_se"] = float(math.sqrt(float(np.sum(w**2))) / n)
    return out


def steady_of(ds, target: float = 0.02) -> dict:
    """Steady F* of one run (``analysis.steady_value``) with its flags: ``mser_inside``
    (the MSER-5 start lies inside its search range), ``relative_error``, and ``steady``
    (both: inside, and error below ``target``)."""
    sv = analysis.steady_value(ds)
    n = len(ds["drag_star"].values)
    limit = (n // 5) // 2 * 5
    inside = sv["start_index"] < limit or sv["start_index"] == 0
    rel = abs(sv["se"] / sv["mean"]) if sv["mean"] else math.inf
    return dict(
        sv,
        mser_inside=bool(inside),
        relative_error=float(rel),
        steady=bool(inside and rel < target),
    )


def cycle_steady_of(ds, cycle_s: float, target: float = 0.02) -> dict:
    """``steady_of`` for a run driven at a period (a vibrated floor): the whole-cycle
    mean (``analysis.cycle_steady_value``) with the same flags; ``mser_inside``: the
    MSER start lies inside its search range (the first half of the cycles, its last
    cycle excluded, as ``steady_of``), with at least 2 cycles left."""
    sv = analysis.cycle_steady_value(ds, cycle_s)
    limit = sv["cycles_in_run"] // 2
    inside = sv["cycles"] >= 2 and (sv["start_cycle"] < limit or sv["start_cycle"] == 0)
    rel = abs(sv["se"] / sv["mean"]) if sv["mean"] and np.isfinite(sv["se"]) else math.inf
    return dict(
        sv,
        mser_inside=bool(inside),
        relative_error=float(rel),
        steady=bool(inside and rel < target),
    )


# --------------------------------------------------------------- finite size


def _step_95(ch: float, se: float, floor: float) -> dict:
    """The 95 % rule of a relative change ``ch`` with standard error ``se``: it passes
    when |change| < 1.96 se (no change resolved at 95 %) and |change| < ``floor``."""
    measured = bool(np.isfinite(ch) and np.isfinite(se))
    within_se = bool(abs(ch) < 1.96 * se) if measured else None
    within_floor = bool(abs(ch) < floor) if np.isfinite(ch) else None
    return dict(
        within_1_96_se=within_se,
        within_floor=within_floor,
        passes_95=bool(within_se and within_floor),
    )


def finite_size_table(rows: list[dict], floor: float = RELATIVE_FLOOR) -> dict:
    """``rows``: dict(dimension, factor, froude, fstar (ensemble dict)) with the base
    (factor 1) under every dimension.  Per Froude number and dimension, the levels in
    order and, for each step to the next level, the relative change and its error with
    two verdicts: ``passes``, the rule that chose the standard bed (|change| < max(SE of
    the difference, ``floor``): one SE), and ``passes_95``, the 95 % rule (|change| <
    1.96 SE of the difference and < ``floor``, ``_step_95``); and ``cumulative``: the
    change from the first level to the last, all steps taken at once, under the 95 %
    rule (a drift of steps that each pass can add up)."""
    out = {}
    for fr in sorted({r["froude"] for r in rows}):
        per = {}
        for dim in dict.fromkeys(r["dimension"] for r in rows if r["dimension"] != "base"):
            levels = sorted(
                (
                    r
                    for r in rows
                    if r["froude"] == fr and (r["dimension"] == dim or r["dimension"] == "base")
                ),
                key=lambda r: r["factor"],
            )

            def change(a, b):
                fa, fb = a["fstar"], b["fstar"]
                if fa["n"] and fb["n"]:
                    ch = (fb["mean"] - fa["mean"]) / fa["mean"]
                    se = math.hypot(fa["se"], fb["se"]) / abs(fa["mean"])
                    return float(ch), float(se)
                return math.nan, math.nan  # a level without a steady run: not measured

            steps = []
            for a, b in zip(levels, levels[1:]):
                ch, se = change(a, b)
                tol = max(se if np.isfinite(se) else 0.0, floor)
                steps.append(
                    dict(
                        from_factor=a["factor"],
                        to_factor=b["factor"],
                        change=ch,
                        change_se=se,
                        tolerance=float(tol),
                        passes=bool(abs(ch) < tol),
                        **_step_95(ch, se, floor),
                    )
                )
            cumulative = None
            if len(levels) > 2:
                ch, se = change(levels[0], levels[-1])
                cumulative = dict(
                    from_factor=levels[0]["factor"],
                    to_factor=levels[-1]["factor"],
                    change=ch,
                    change_se=se,
                    **_step_95(ch, se, floor),
                )
            per[dim] = dict(
                levels=[
                    dict(factor=r["factor"], shape=r.get("shape"), **r["fstar"]) for r in levels
                ],
                steps=steps,
                cumulative=cumulative,
            )
        out[fr] = per
    return out


def standard_shape(table: dict, base: dict, factors, verdict: str = "passes") -> dict:
    """Per dimension the smallest factor from which every further 1.5x step passes at
    every Froude number (``converged``; a step passing before one that fails is not
    convergence); where the last step fails, the largest tested (``converged`` False).
    ``base``: the base shape in d_p (length_d, width_d, below_d, cover_d); ``factors``:
    the factors tested, or a function of the dimension giving them; ``verdict``: the
    steps' rule, ``"passes"`` (one SE, the rule that chose the standard bed) or
    ``"passes_95"``."""
    choice = {}
    for dim in ("length", "width", "below", "cover"):
        planned = factors(dim) if callable(factors) else factors
        # the levels measured at every Froude number (a planned level not yet run is no
        # evidence either way)
        dim_factors = [
            f
            for f in planned
            if table
            and all(
                any(lv["factor"] == f for lv in per.get(dim, {}).get("levels", []))
                for per in table.values()
            )
        ] or list(planned)

        def passes_from(f):
            out = []
            for fr, per in table.items():
                step = next(
                    (s for s in per.get(dim, {}).get("steps", []) if s["from_factor"] == f), None
                )
                out.append(step is not None and bool(step[verdict]))
            return bool(out) and all(out)

        ok = None
        for k in range(len(dim_factors) - 2, -1, -1):  # from the last step back
            if not passes_from(dim_factors[k]):
                break
            ok = dim_factors[k]
        f = ok if ok is not None else dim_factors[-1]
        choice[dim] = dict(
            factor=f,
            d=base[f"{dim}_d"] * f,
            converged=ok is not None,
            not_yet_measured=[g for g in planned if g not in dim_factors],
        )
    return choice


# -------------------------------------------------------------------- build-up


def _rise(s, f_ss, lam):
    return f_ss * (1 - np.exp(-s / lam))


def buildup_fit(displacement_m, drag, diameter_m: float) -> dict:
    """F(s) = F_ss (1 - exp(-s / lambda)) by least squares over a run from rest;
    lambda in metres and in intruder diameters, with standard errors; ``f0_over_fss``:
    the drag of the first 2 % of D travelled over F_ss (1 for no build-up at all)."""
    s, f = np.asarray(displacement_m, float), np.asarray(drag, float)
    ok = np.isfinite(s) & np.isfinite(f)
    s, f = s[ok], f[ok]
    if len(s) < 8:
        return dict(
            ok=False,
            lambda_m=math.nan,
            lambda_se_m=math.nan,
            lambda_D=math.nan,
            lambda_se_D=math.nan,
            f_ss=math.nan,
            f_ss_se=math.nan,
            f0_over_fss=math.nan,
        )
    f_ss0 = float(f[len(f) // 2 :].mean())
    try:
        (f_ss, lam), cov = curve_fit(
            _rise,
            s,
            f,
            p0=(f_ss0, 0.1 * diameter_m),
            bounds=([0, 1e-9], [10 * abs(f_ss0) + 1e-30, 10.0]),
        )
        ef, el = np.sqrt(np.diag(cov))
        good = True
    except (RuntimeError, ValueError):
        f_ss, lam, ef, el, good = f_ss0, math.nan, math.nan, math.nan, False
    first = f[s <= max(0.02 * diameter_m, s.min())]
    return dict(
        ok=bool(good),
        lambda_m=float(lam),
        lambda_se_m=float(el),
        lambda_D=float(lam / diameter_m),
        lambda_se_D=float(el / diameter_m),
        f_ss=float(f_ss),
        f_ss_se=float(ef),
        f0_over_fss=float(first.mean() / f_ss) if len(first) and f_ss else math.nan,
    )


# ------------------------------------------------------------------ steady law


def _kumar(fr, f0, fr1, s, fr2, c):
    fr = np.asarray(fr, float)
    return f0 + s * np.maximum(fr - fr1, 0.0) + c * np.maximum(fr - fr2, 0.0) ** 2


def kumar_fit(froude, fstar, se) -> dict:
    """F*(Fr) = F0 + s max(Fr - Fr1, 0) + c max(Fr - Fr2, 0)^2: a plateau, a linear and a
    quadratic regime (Kumar et al. 2017), Fr1 < Fr2 free, weighted by ``se``; parameter
    standard errors from the covariance; ``ok`` False where it is ill-determined."""
    fr, f, e = (np.asarray(a, float) for a in (froude, fstar, se))
    e = np.where(np.isfinite(e) & (e > 0), e, np.nanmax(np.r_[e[np.isfinite(e)], 0.01 * abs(f)]))
    names = ("plateau", "froude_1", "slope", "froude_2", "quadratic")
    nan = {k: math.nan for k in names} | {f"{k}_se": math.nan for k in names}
    if len(fr) < 6:
        return dict(ok=False, reason=f"{len(fr)} Froude numbers for 5 parameters", **nan)
    low = fr < 1
    f0 = float(np.average(f[low], weights=1 / e[low] ** 2)) if low.any() else float(f.min())
    best = None
    for fr1 in (0.3, 0.6, 1.0, 1.5):  # a few starts: the hinges make the cost non-smooth
        for fr2 in (2.0, 3.0, 5.0):
            if fr2 <= fr1:
                continue
            try:
                p, cov = curve_fit(
                    _kumar,
                    fr,
                    f,
                    p0=(f0, fr1, 1.0, fr2, 0.1),
                    sigma=e,
                    bounds=(
                        [-np.inf, 1e-3, -np.inf, 1e-3, -np.inf],
                        [np.inf, 50, np.inf, 50, np.inf],
                    ),
                    maxfev=20000,
                )
            except (RuntimeError, ValueError):
                continue
            chi2 = float(np.sum(((f - _kumar(fr, *p)) / e) ** 2))
            if best is None or chi2 < best[0]:
                best = (chi2, p, cov)
    if best is None:
        return dict(ok=False, reason="no fit converged", **nan)
    chi2, p, cov = best
    err = np.sqrt(np.clip(np.diag(cov), 0, None))
    out = dict(zip(names, map(float, p))) | {f"{k}_se": float(v) for k, v in zip(names, err)}
    determined = bool(
        np.all(np.isfinite(err)) and err[0] < abs(p[0]) and err[1] < p[1] and err[3] < p[3]
    )
    out.update(
        ok=bool(determined and p[1] < p[3]), reason="", chi2_per_dof=chi2 / max(len(fr) - 5, 1)
    )
    if p[1] >= p[3]:
        out["reason"] = "the crossovers came out in the wrong order"
    elif not determined:  # e.g. a crossover at the end of the measured range
        out["reason"] = (
            f"ill-determined (Fr_1 = {p[1]:.3g} +- {err[1]:.2g}, Fr_2 = "
            f"{p[3]:.3g} +- {err[3]:.2g}): the Froude range does not fix them"
        )
    out["model"] = lambda x, p=tuple(p): _kumar(x, *p)
    return out


def interpolated_steady(froude, fstar, se=None):
    """F*_steady(Fr): the measured steady values interpolated linearly in log Fr (held at
    the end values outside the measured range; ``se`` unused: the interpolation passes
    through the values, so that it is a ``fit_steady`` of :func:`added_mass`)."""
    fr = np.asarray(froude, float)
    f = np.asarray(fstar, float)
    order = np.argsort(fr)
    lfr, f = np.log(fr[order]), f[order]

    def model(x):
        return np.interp(np.log(np.clip(np.asarray(x, float), 1e-12, None)), lfr, f)

    return model


def hydrostatic_k(drag_N, packing_fraction, density_kg_per_m3, depth_m, radius_m):
    """K = F / (phi rho_p g h pi R^2), h the depth of the intruder's centre."""
    return np.asarray(drag_N, float) / (
        packing_fraction * density_kg_per_m3 * G * depth_m * math.pi * radius_m**2
    )


# ------------------------------------------------------------------ added mass


def ramp_samples(ds) -> dict:
    """The samples of an accelerating or decelerating run during its ramp (the lead-in
    and the steady tail left out): Fr, v, a and the drag."""
    a = ds["acceleration_m_per_s2"].values
    m = a != 0
    return dict(
        froude=ds["froude"].values[m],
        speed=ds["vx_m_per_s"].values[m],
        a=a[m],
        drag_N=ds["drag_N"].values[m],
        displacement_m=ds["displacement_m"].values[m],
    )


def added_mass_of(runs: list[dict], steady_model, m_p_g: float) -> float:
    """Least squares m_a over the ramps of ``runs`` (each ``ramp_samples``):
    sum a (F - F_steady) / sum a^2, F_steady = m_p g F*_steady(Fr)."""
    num = den = 0.0
    for r in runs:
        resid = r["drag_N"] - m_p_g * steady_model(r["froude"])
        num += float(np.sum(r["a"] * resid))
        den += float(np.sum(r["a"] ** 2))
    return num / den if den > 0 else math.nan


def added_mass(
    ramp_runs: list[dict],
    steady_groups: list[list[dict]],
    fit_steady,
    m_p_g: float,
    displaced_mass_kg: float,
    n_boot: int = 400,
    seed: int = 0,
) -> dict:
    """m_a in units of the displaced mass phi rho_p V with a 95 % interval.  Where the
    ramps come from two or more beds (``replica``), the interval is the bed-level one
    (:func:`added_mass_by_bed`): the pooled value +- t x the per-bed values' standard
    error.  Otherwise (and kept as ``ci95_run_bootstrap``) a bootstrap that resamples the
    ramp runs (within each acceleration) and, per Froude number, the steady replicas that
    F_steady is refitted from.

    ``ramp_runs``: dicts of ``ramp_samples`` plus ``acceleration`` (the run's nominal a);
    ``steady_groups``: per Froude number the replicas' dict(froude, mean, se);
    ``fit_steady(froude, mean, se) -> model``.
    """

    def model_of(groups):
        fr = [g[0]["froude"] for g in groups]
        mean = [np.mean([x["mean"] for x in g]) for g in groups]
        se = [
            (np.std([x["mean"] for x in g], ddof=1) / math.sqrt(len(g)))
            if len(g) > 1
            else g[0]["se"]
            for g in groups
        ]
        return fit_steady(fr, mean, se)

    if not ramp_runs or not steady_groups:
        return dict(value=math.nan, ci95=[math.nan, math.nan], n_runs=len(ramp_runs))
    model = model_of(steady_groups)
    value = added_mass_of(ramp_runs, model, m_p_g) / displaced_mass_kg
    per_acc = {}
    for r in ramp_runs:
        per_acc.setdefault(r["acceleration"], []).append(r)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(n_boot):
        runs = [g[i] for g in per_acc.values() for i in rng.integers(0, len(g), len(g))]
        groups = [[g[i] for i in rng.integers(0, len(g), len(g))] for g in steady_groups]
        try:
            boot.append(added_mass_of(runs, model_of(groups), m_p_g) / displaced_mass_kg)
        except (RuntimeError, ValueError, TypeError):
            continue
    boot = np.asarray([b for b in boot if np.isfinite(b)])
    # an acceleration with one run has no run-to-run scatter to resample: the bootstrap
    # would give an interval of zero width for it, so no interval is given
    single = any(len(g) < 2 for g in per_acc.values())
    ci = (
        [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
        if len(boot) > 20 and not single
        else [math.nan, math.nan]
    )
    by_acc = {a: added_mass_of(g, model, m_p_g) / displaced_mass_kg for a, g in per_acc.items()}
    # the interval: over beds where the runs come from two or more (runs on one bed share
    # its packing, so their scatter understates the bed-to-bed one)
    beds = (
        added_mass_by_bed(
            ramp_runs, steady_groups, fit_steady, m_p_g, displaced_mass_kg, value=value
        )
        if len({r.get("replica", 0) for r in ramp_runs}) > 1
        else None
    )
    ci_runs = ci
    if beds is not None:
        ci = beds["ci95"]
        interval = (
            f"over {beds['n_beds']} beds: the pooled value +- t(0.975, "
            f"{beds['n_beds'] - 1}) x the standard error of the per-bed values"
        )
    else:
        interval = (
            "a bootstrap over the runs of one bed (within-bed scatter only)"
            if not single
            else "none (one run per acceleration)"
        )
    return dict(
        value=float(value),
        ci95=ci,
        unit="phi rho_p V (mass of grains displaced)",
        interval=interval,
        ci95_run_bootstrap=ci_runs,
        by_bed=beds,
        n_runs=len(ramp_runs),
        n_boot=int(len(boot)),
        by_acceleration=by_acc,
        sign="positive (drag raised while accelerating)"
        if ci[0] > 0
        else "negative (drag lowered while accelerating)"
        if ci[1] < 0
        else (
            "not resolved (one run per acceleration: no interval)"
            if single and beds is None
            else "not resolved (the interval includes 0)"
        ),
    )


def _steady_model_of_bed(steady_groups, replica, fit_steady):
    """F_steady from one bed's own steady runs; a Froude number that bed has no steady
    run at takes the other beds' mean (``steady_groups``: per Fr the replicas' rows with
    ``replica``)."""
    fr, mean = [], []
    for g in steady_groups:
        own = [x["mean"] for x in g if x.get("replica", 0) == replica]
        fr.append(g[0]["froude"])
        mean.append(np.mean(own) if own else np.mean([x["mean"] for x in g]))
    return fit_steady(fr, mean, None)


def added_mass_by_bed(
    ramp_runs: list[dict],
    steady_groups: list[list[dict]],
    fit_steady,
    m_p_g: float,
    displaced_mass_kg: float,
    value: float | None = None,
) -> dict:
    """The bed-level interval of m_a.  A study's ramps and steady runs on one replica start
    from one poured bed, so they are not independent of each other: the independent unit
    is the bed.  Per bed, m_a from its own ramps against its own steady runs; the interval
    is ``value`` (the pooled estimate; the beds' mean if None) +- t(0.975, n_beds - 1)
    times the standard error of the per-bed values."""
    from scipy import stats  # lazily: the [studies] extra

    beds = sorted({r.get("replica", 0) for r in ramp_runs})
    per_bed = {}
    for b in beds:
        model = _steady_model_of_bed(steady_groups, b, fit_steady)
        per_bed[b] = (
            added_mass_of([r for r in ramp_runs if r.get("replica", 0) == b], model, m_p_g)
            / displaced_mass_kg
        )
    vals = np.array([v for v in per_bed.values() if np.isfinite(v)])
    centre = float(np.mean(vals)) if value is None else float(value)
    if len(vals) < 2:
        return dict(
            per_bed=per_bed, n_beds=len(vals), se=math.nan, ci95=[math.nan, math.nan], t=math.nan
        )
    se = float(np.std(vals, ddof=1) / math.sqrt(len(vals)))
    t = float(stats.t.ppf(0.975, len(vals) - 1))
    return dict(
        per_bed={int(k): float(v) for k, v in per_bed.items()},
        n_beds=len(vals),
        se=se,
        t=t,
        ci95=[centre - t * se, centre + t * se],
        beds_positive=int(np.sum(vals > 0)),
    )


def added_mass_with_offset(
    ramp_runs: list[dict], steady_model, m_p_g: float, displaced_mass_kg: float
) -> dict:
    """m_a with a common offset c of the drag from the steady reference, fitted together:
    F - F_steady = m_a a + c.  An offset (the ramps' drag above or below the steady runs'
    whatever the acceleration: a longer travel, a different history) adds to the
    accelerating runs' m_a and takes from the decelerating runs'; with both in the fit it
    is separated from m_a.  ``c`` in m_p g and as a fraction of the mean F_steady."""
    a_all, r_all, fs_all = [], [], []
    for r in ramp_runs:
        fs = m_p_g * steady_model(r["froude"])
        a_all.append(r["a"])
        r_all.append(r["drag_N"] - fs)
        fs_all.append(fs)
    if not a_all:
        return dict(value=math.nan, offset_m_p_g=math.nan, offset_fraction=math.nan)
    a, res, fs = np.concatenate(a_all), np.concatenate(r_all), np.concatenate(fs_all)
    if len(np.unique(np.sign(a))) < 2:
        return dict(
            value=math.nan,
            offset_m_p_g=math.nan,
            offset_fraction=math.nan,
            reason="needs accelerating and decelerating ramps",
        )
    X = np.column_stack([a, np.ones_like(a)])
    (m, c), *_ = np.linalg.lstsq(X, res, rcond=None)
    return dict(
        value=float(m / displaced_mass_kg),
        offset_m_p_g=float(c / m_p_g),
        offset_fraction=float(c / np.mean(fs)),
    )


def added_mass_in_windows(
    ramp_runs: list[dict], steady_model, m_p_g: float, displaced_mass_kg: float, edges
) -> list[dict]:
    """m_a over Froude windows [edges[i], edges[i+1]) of the ramps (is one constant m_a a
    description, or does it change along the ramp?), accelerating and decelerating
    together and apart."""
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):

        def cut(r, lo=lo, hi=hi):
            m = (r["froude"] >= lo) & (r["froude"] < hi)
            return {k: (v[m] if isinstance(v, np.ndarray) else v) for k, v in r.items()}

        part = [cut(r) for r in ramp_runs]
        part = [r for r in part if len(r["a"])]
        row = dict(froude=[float(lo), float(hi)], n_samples=int(sum(len(r["a"]) for r in part)))
        for name, keep in (
            ("both", lambda r: True),
            ("accelerating", lambda r: r["acceleration"] > 0),
            ("decelerating", lambda r: r["acceleration"] < 0),
        ):
            sub = [r for r in part if keep(r)]
            row[name] = (
                added_mass_of(sub, steady_model, m_p_g) / displaced_mass_kg if sub else math.nan
            )
        rows.append(row)
    return rows


def ramp_offsets(
    ramp_runs: list[dict], steady_model, m_p_g: float, displaced_mass_kg: float, m_a: float
) -> dict:
    """Per nominal acceleration: the mean of F - F_steady - m_a a over its ramps as a
    fraction of F_steady (what the fitted m_a leaves), the acceleration term m_a a as the
    same fraction (the effect a ramp has to resolve), and the ramps' travel in D."""
    out = {}
    for acc in sorted({r["acceleration"] for r in ramp_runs}):
        rs = [r for r in ramp_runs if r["acceleration"] == acc]
        left, term, travel = [], [], []
        for r in rs:
            fs = m_p_g * steady_model(r["froude"])
            left.append(float(np.mean((r["drag_N"] - fs - m_a * displaced_mass_kg * r["a"]) / fs)))
            term.append(float(np.mean(m_a * displaced_mass_kg * r["a"] / fs)))
            if "displacement_m" in r and len(r["displacement_m"]):
                travel.append(float(np.ptp(r["displacement_m"])))
        out[float(acc)] = dict(
            residual_fraction=left, term_fraction=float(np.mean(term)), travel_m=travel
        )
    return out


def ratio_se(a: float, b: float, se_a: float, se_b: float) -> float:
    """The error of a / b from the errors ``se_a`` and ``se_b`` of two independent values
    (first order); nan where a is 0."""
    if not a:
        return math.nan
    return abs(a / b) * math.hypot(se_a / a, se_b / b)


# ------------------------------------------------------------ a study's runs


def steady_groups(entries, cycle_s=None):
    """Per Froude number the replicas' steady values, the runs not steady flagged.
    ``cycle_s(e)``: the period a run is driven at (None: not driven), whose steady value
    is then the whole-cycle mean (:func:`cycle_steady_of`), flagged by its own error
    only (the run's own stop, by batch means, does not see the cycles)."""
    groups, flagged = {}, []
    for e in entries:
        cyc = cycle_s(e) if cycle_s else None
        sv = cycle_steady_of(e.ds, cyc) if cyc else steady_of(e.ds)
        rr = run_report(e).get("steady_stop") or {}
        steady = sv["steady"] if (not rr or cyc) else bool(rr.get("reached") or sv["steady"])
        row = dict(
            froude=e.params["froude"],
            mean=sv["mean"],
            se=sv["se"],
            key=e.key,
            replica=e.params.get("replica", 0),
            steady=steady,
            relative_error=sv["relative_error"],
            mser_inside=sv["mser_inside"],
            cycles=sv.get("cycles"),
            travel_D=float(e.ds["displacement_m"].values[-1] / e.scenario.intruder.diameter_m),
        )
        if steady or sv["mser_inside"]:
            groups.setdefault(row["froude"], []).append(row)
        if not steady:
            flagged.append(row)
    return dict(sorted(groups.items())), flagged


def ramp_effect(ramp_e, groups, phi) -> dict | None:
    """The added mass (:func:`added_mass`) and mean F' of the ramps ``ramp_e``, with
    F_steady interpolated from the steady ``groups`` (Froude number -> runs) of the same
    bed and condition; None without ramps or with fewer than two steady speeds."""
    if not ramp_e or len(groups) < 2:
        return None
    fr = list(groups)
    mean = [float(np.mean([x["mean"] for x in g])) for g in groups.values()]
    model = interpolated_steady(fr, mean)
    s0 = ramp_e[0].scenario
    m_p_g = s0.grain_mass_kg * G
    m_disp = phi * s0.grains.density_kg_per_m3 * math.pi / 6 * s0.intruder.diameter_m**3
    samples, fprime = [], []
    for e in ramp_e:
        r = ramp_samples(e.ds)
        r["acceleration"] = e.params["acceleration"]
        r["replica"] = e.params.get("replica", 0)
        samples.append(r)
        if len(r["froude"]):
            fprime.append(float(np.mean(r["drag_N"] / (m_p_g * model(r["froude"])))))
    am = added_mass(samples, [list(g) for g in groups.values()], interpolated_steady, m_p_g, m_disp)
    ramp_fr = np.concatenate([r["froude"] for r in samples]) if samples else np.array([])
    return dict(
        added_mass=am,
        f_prime_mean=ensemble(fprime),
        froude_range=(
            [float(ramp_fr.min()), float(ramp_fr.max())] if ramp_fr.size else [math.nan, math.nan]
        ),  # the ramps' samples
        steady_froude_range=[float(min(fr)), float(max(fr))],  # F_steady's runs
        accelerations=sorted({e.params["acceleration"] for e in ramp_e}),
        runs=len(ramp_e),
    )
