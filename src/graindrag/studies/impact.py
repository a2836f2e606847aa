"""The impact study (``graindrag study impact``; issue 35, item 3): a sphere dropped onto
the bed (``motion.kind = "free"``: it starts resting on the free surface at the speed of
a fall from ``drop_height_m``, no steps spent in the air; 0: released at rest, sinking)
at several drop heights h, intruder densities rho_i and diameters D, each in a few
independent beds, against two laboratory laws:

* **Uehara et al. 2003** (Phys. Rev. Lett. 90, 194301): the final penetration
  d = A mu^-1 (rho_i / rho_g)^(1/2) D^(2/3) H^(1/3), H = h + d the total drop distance,
  mu = tan(theta_r) the medium's angle of repose, A = 0.14 for their media; here
  mu is the angle of repose measured for the same grains (``docs/studies/repose``) and
  rho_g = phi rho_p the **bulk** density of the bed (phi its measured bulk packing
  fraction), as Uehara et al. use the density of the granular medium.  The three
  exponents are fitted freely (least squares of ln d; intervals from the residuals of all
  runs, each bed's run a point of its own, and from the spread of each bed's own fit)
  and A with Uehara's exponents and mu measured;
* **Katsuragi & Durian 2007** (Nature Physics 3, 420): m dv/dt = m g - m v^2 / d_1 - k z
  (z the depth of the intruder's lowest point below the surface, v = dz/dt > 0 down);
  d_1 / D and k / (rho_g g D^2) fitted per run on the moving part of its trajectory,
  and where the law fails (its residual force by phase of the motion);
* the stopping time against the impact speed (nearly constant in both experiments).

And the conditions the comparison rests on: the largest overlap reached (any pair, and
the intruder with a grain, in d_p; ``overlap_cap_d`` is the most the scale allows, which
sets its largest drop height), a **stiffness check** at the largest impact (k_n and k_t
of grains and intruder 4x, dt halved: the same packing, poured with the thesis grains
and resettled with the stiff ones, ``bed.pour_material``) and a **finite-size step** at
the largest impact (the bed 1.5x wider and deeper), each passing when the penetration
changes by less than 3 % at 95 % (the interval of the change inside +-3 %).

Grains: the thesis's (linear spring-dashpot, k_n = 800 N/m, e = 0.7, friction 0.2,
d_p = 1.2 mm, 2500 kg/m3; ``plan.bed_rules``' materials), the intruder of the same
material but its density; dt = 1e-5 s.  Each diameter has its own bed (``Series``: 5 D
wide, the validator's least, periodic in x and z, deep enough for its deepest
penetration with D + 5 d_p to spare), one per replica (seed = replica), every run of a
(bed, D, rho_i) starting from one settled state (``plan.shared_settle``).

Scales:

* ``tiny`` (CI): one bed 20 x 20 x 14 d_p (6,500 grains), D = 4 d_p, rho_i / rho_p = 1.5
  and 4 dropped from 1 and 3 cm: four runs of at most 0.07 s, about a minute of one core
  in all (pour included); no checks.
* ``standard``: rho_i / rho_p = 1, 3, 8, three beds each, h = 0, 0.5, 1, 2, 4, 8 cm (v_0
  up to 1.25 m/s) at D / d_p = 4 and 6, h = 0, 1, 4, 8 cm at D / d_p = 8; the checks at
  the largest impact (D = 8 d_p, rho_i / rho_p = 8, 8 cm).  Reduced from the issue's
  grid, said here and on the page:

  - **D / d_p = 4, 6, 8, not 4 to 12**: a 12 d_p intruder's bed (60 x 60 d_p, 5 D, and
    ~54 deep for its penetration) is ~220,000 grains: each pour ~1e10 particle-steps,
    its 54 runs ~1.2e11, its finite-size bed ~750,000 grains; ~18 CPU-h for that
    diameter alone at 4e6 particle-steps/s.  4 to 8 shortens the D exponent's lever
    arm (ln 2 against ln 3);
  - **four heights at D = 8 d_p** (its runs were a third of the grid's cost);
  - the largest drop, 8 cm: a 4 d_p intruder at rho_i / rho_p = 8 reached a largest
    overlap of 0.06 d_p from 5 cm (0.99 m/s; a short trial), growing about as v_0^2, so
    1.25 m/s is about the 0.1 d_p of ``overlap_cap_d`` (what the runs reach is
    reported, and the stiffness check tests that it does not matter).

  Cost, estimated from the planned beds and runs (2026-12-25): ~1.2e11 particle-steps
  (the 12 pours 4.6e10, of which the finite-size step's three 250,000-grain beds 3.1e10;
  the grid's 144 runs 5.7e10, each to rest: ~0.05 (D / 4 d_p)^(1/2) s, twice that
  sinking from rest; the finite-size runs 0.9e10, the stiffness runs at dt / 2 0.5e10;
  each run's bed stability check, ~0.6 ms of CPU per grain, included): ~5 CPU-h at the
  6.6e6 particle-steps/s of graindrag's rate measurement on one core of the project's
  2-core machine, ~8 CPU-h at the 4e6 a tiny run realised there while the machine was
  busy; ~2.5-4 h on two cores.  The finite-size step is a third of it (doing it at the
  largest 6 d_p impact instead would save ~1.6 CPU-h).  ``graindrag study impact
  --scale standard --dry-run`` gives the framework's upper bound (every run to its
  ``max_time_s`` of 0.3 s: ~12 h).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.scenario import Scenario, preset
from graindrag.studies import beds, report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, run_report, uniq
from graindrag.studies.plan import Run, bed_rules, scale_of, shared_settle

NAME = "impact"

#: Uehara et al. 2003's law: the exponents of rho_i / rho_g, D and H, and its prefactor
UEHARA = {"rho": 0.5, "D": 2.0 / 3.0, "H": 1.0 / 3.0}
UEHARA_A = 0.14
#: the angle of repose measured for the studies' materials (issue 35, item 2)
REPOSE_SUMMARY = (
    Path(__file__).resolve().parents[3] / "docs" / "studies" / "repose" / "summary.json"
)
#: a check passes when its change of the penetration lies inside +-this at 95 %
CHECK_TOLERANCE = 0.03
#: the parts of the study (``Run.variant``)
GRID, FINITE, STIFF = "grid", "finite size", "stiffness"


@dataclass(frozen=True)
class Series:
    """The runs of one intruder diameter (``diameter_d`` = D / d_p) in its own bed
    (``width_D`` D wide in x and z, ``bed_height_d`` d_p deep): every density ratio
    rho_i / rho_p of ``density_ratios`` dropped from every height of
    ``drop_heights_m``."""

    diameter_d: float
    density_ratios: tuple[float, ...]
    drop_heights_m: tuple[float, ...]
    bed_height_d: float
    width_D: float = 5.0


@dataclass(frozen=True)
class ImpactScale:
    """The study at one scale: its ``series``, ``replicas`` beds (seeds 0..n-1), each
    run at most ``max_time_s`` (it ends once at rest: slower than 1 mm/s for 5 ms),
    sampled every ``record_every_steps``; the checks at ``check_at`` = (D / d_p,
    rho_i / rho_p, h in m), the largest impact (None: none): the bed grown
    ``finite_size_factor`` in width and depth, and the contact stiffnesses times
    ``stiffness_factor`` with dt divided by its square root; ``overlap_cap_d``: the
    largest overlap the scale means to allow (in d_p), reported against what the runs
    reached."""

    series: tuple[Series, ...]
    replicas: int
    max_time_s: float
    record_every_steps: int = 20
    check_at: tuple[float, float, float] | None = None
    finite_size_factor: float = 1.5
    stiffness_factor: float = 4.0
    overlap_cap_d: float = 0.1


HEIGHTS_M = (0.0, 0.005, 0.01, 0.02, 0.04, 0.08)
DENSITIES = (1.0, 3.0, 8.0)

SCALES = {
    # one bed for every run (CI time): D = 4 d_p, two densities from two heights (the
    # deepest penetration 7 d_p of 14; at rest by 0.055 s); released at rest (h = 0), the
    # heavier intruder was still creeping at 0.08 s (and cost the most)
    "tiny": ImpactScale(
        series=(Series(4.0, (1.5, 4.0), (0.01, 0.03), bed_height_d=14.0),),
        replicas=1,
        max_time_s=0.07,
    ),
    # the deepest penetration of each D (Uehara's scaling from a 4 d_p trial: 13.7 d_p
    # at rho_i / rho_p = 8 and 5 cm) with D + 5 d_p below it; see the docstring
    "standard": ImpactScale(
        series=(
            Series(4.0, DENSITIES, HEIGHTS_M, bed_height_d=26.0),
            Series(6.0, DENSITIES, HEIGHTS_M, bed_height_d=33.0),
            # four of the heights (a third of the grid's cost was this series' runs)
            Series(8.0, DENSITIES, (0.0, 0.01, 0.04, 0.08), bed_height_d=40.0),
        ),
        replicas=3,
        max_time_s=0.3,
        check_at=(8.0, 8.0, 0.08),
    ),
}


# ================================================================== the runs


def impact_speed(h: float) -> float:
    return math.sqrt(2 * G * h)


def impact_scenario(
    scale_name: str,
    sc: ImpactScale,
    series: Series,
    density_ratio: float,
    h: float,
    replica: int,
    grow: float = 1.0,
    stiffness: float = 1.0,
) -> Scenario:
    """One impact: the thesis grains in the series' bed (grown ``grow`` in width and
    depth), seed = replica, the intruder of D = ``diameter_d`` d_p and rho_i =
    ``density_ratio`` rho_p resting on the surface, released at sqrt(2 g h) downwards;
    ``stiffness``: k_n and k_t of grains and intruder times it, dt over its square root,
    the bed poured with the thesis grains at 1e-5 s (the same packing) and resettled."""
    rules = bed_rules(scale_name, NAME)
    base = preset("tiny")
    d = base.grains.diameter_m
    D = series.diameter_d * d
    width = series.width_D * series.diameter_d * grow
    height = series.bed_height_d * grow
    speeds = [impact_speed(x) for x in series.drop_heights_m if x > 0]
    v_ref = min(min(speeds, default=0.1), 0.1)  # the settle's reference: <= 0.1 m/s
    tag = (
        f"impact-D{series.diameter_d:g}-rho{density_ratio:g}-h{100 * h:g}cm-r{replica}"
        + (f"-grown{grow:g}" if grow != 1 else "")
        + (f"-stiff{stiffness:g}" if stiffness != 1 else "")
    )
    bed = {
        "length_x_m": width * d,
        "length_z_m": width * d,
        "height_m": height * d,
        "seed": replica,
        "max_settle_time_s": 3.0,
        "settle_speed_m_per_s": min(1e-3, 0.1 * v_ref),
    }
    if rules.bed_settle_speed_m_per_s is not None:
        bed["settle_speed_m_per_s"] = rules.bed_settle_speed_m_per_s
    if rules.bed_settle_kinetic_fraction is not None:
        bed["settle_kinetic_fraction"] = rules.bed_settle_kinetic_fraction
    material = {}
    numerics = {}
    if stiffness != 1:
        g0 = base.grains
        bed["pour_material"] = g0.material().model_dump()
        bed["pour_dt_s"] = base.numerics.dt_s
        material = {
            "stiffness_normal_N_per_m": g0.stiffness_normal_N_per_m * stiffness,
            "stiffness_tangential_N_per_m": g0.stiffness_tangential_N_per_m * stiffness,
        }
        numerics = {"dt_s": base.numerics.dt_s / math.sqrt(stiffness)}
    s = base.with_changes(
        name=tag,
        grains=material,
        intruder={
            **material,
            "diameter_m": D,
            "density_kg_per_m3": density_ratio * base.grains.density_kg_per_m3,
            "depth_m": 0.5 * D,
        },
        bed=bed,
        numerics=numerics,
        motion={
            "kind": "free",
            "drop_height_m": h,
            "max_time_s": sc.max_time_s,
            # the run ends before its lowest point comes within 2 d_p of the floor
            "travel_m": (height - 2.0) * d,
            "settle_time_s": rules.settle_time_s,
            "settle_speed_fraction": rules.settle_speed_fraction,
        },
        output={
            "record_every_steps": sc.record_every_steps,
            "checkpoint_every_s": 120.0,
            "end_frame": "slice",
        },
    )
    return shared_settle(s, v_ref)


def _run(scale_name, sc, series, rho, h, rep, part, grow=1.0, stiffness=1.0) -> Run:
    s = impact_scenario(scale_name, sc, series, rho, h, rep, grow, stiffness)
    label = f"D = {series.diameter_d:g} d_p, rho_i/rho_p = {rho:g}, h = {100 * h:g} cm" + (
        "" if part == GRID else f" ({part})"
    )
    return Run(
        NAME,
        part,
        label,
        s,
        dict(
            kind="impact",
            diameter_d=series.diameter_d,
            density_ratio=rho,
            drop_height_m=h,
            impact_speed_m_per_s=impact_speed(h),
            replica=rep,
            bed_width_d=series.width_D * series.diameter_d * grow,
            bed_height_d=series.bed_height_d * grow,
            stiffness_factor=stiffness,
        ),
    )


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Every series' grid (each density from each height, per replica), then the checks
    at ``check_at``: the finite-size step and the stiffness check, per replica (their
    baseline is the grid's run of the same replica)."""
    sc = scale_of(SCALES, scale_name, NAME)
    out = []
    n = replicas or sc.replicas
    for rep in range(n):
        for series in sc.series:
            for rho in series.density_ratios:
                for h in series.drop_heights_m:
                    out.append(_run(scale_name, sc, series, rho, h, rep, GRID))
    if sc.check_at is not None:
        D_d, rho, h = sc.check_at
        (series,) = [x for x in sc.series if x.diameter_d == D_d]
        for rep in range(n):
            out.append(
                _run(scale_name, sc, series, rho, h, rep, FINITE, grow=sc.finite_size_factor)
            )
            out.append(
                _run(scale_name, sc, series, rho, h, rep, STIFF, stiffness=sc.stiffness_factor)
            )
    return out


# ============================================================= the analysis


def mean_ci(values) -> dict:
    """Mean of independent values, its standard error (sd / sqrt n) and Student's 95 %
    interval (n - 1 degrees of freedom); with one value, no interval."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    n = len(v)
    if n == 0:
        return dict(mean=math.nan, se=math.nan, n=0, ci95=[math.nan, math.nan])
    if n == 1:
        return dict(mean=float(v[0]), se=math.nan, n=1, ci95=[math.nan, math.nan])
    se = float(v.std(ddof=1) / math.sqrt(n))
    t = float(stats.t.ppf(0.975, n - 1))
    m = float(v.mean())
    return dict(mean=m, se=se, n=n, ci95=[m - t * se, m + t * se])


def repose_mu(grains: dict, path=REPOSE_SUMMARY) -> dict | None:
    """The measured angle of repose of the material whose grains match ``grains`` (its
    ``[grains]`` fields) in the repose study's ``summary.json``: theta_r and mu =
    tan(theta_r) over its beds with their 95 % intervals; None where none matches or
    the file is absent."""
    p = Path(path)
    if not p.exists():
        return None
    rep = json.loads(p.read_text())
    for key, mat in rep.get("materials", {}).items():
        g = mat.get("grains", {})
        if all(grains.get(k) == v for k, v in g.items() if k in grains):
            a = rep["angle_of_repose"][key]
            mu = a["mu"]
            return dict(
                material=key,
                label=mat.get("label", key),
                source=str(p.relative_to(p.parents[3])) if len(p.parents) > 3 else str(p),
                theta_r_deg=a["theta_r_deg"],
                theta_max_deg=a.get("theta_max_deg"),
                mu=dict(
                    mean=mu["mean"],
                    se=mu["sd"] / math.sqrt(mu["n"]),
                    n=mu["n"],
                    ci95=mu["ci95"],
                ),
                mu_max=a.get("mu_max"),
            )
    return None


def run_row(e) -> dict | None:
    """What one impact run shows: its condition, the final and deepest penetration, the
    stopping time and how the run ended, the bed's bulk density, the largest overlaps,
    the gap left to the floor, and its trajectory (t, z, v with the release at t = 0:
    z = 0, v = v_0) for the Katsuragi-Durian fit."""
    ds, p, sc = e.ds, e.params, e.scenario
    rr = run_report(e)
    fr = rr.get("free") or {}
    d, D = sc.grains.diameter_m, sc.intruder.diameter_m
    mass = sc.intruder.density_kg_per_m3 * math.pi / 6 * D**3
    phi = (rr.get("bed") or {}).get("packing_fraction_bulk")
    phi = float(phi) if phi is not None else math.nan
    v0 = float(p["impact_speed_m_per_s"])
    t = np.concatenate([[0.0], ds["time"].values])
    z = np.concatenate([[0.0], ds["penetration_m"].values])
    v = np.concatenate([[v0], -ds["vy_m_per_s"].values])

    def peak(name):
        return float(np.nanmax(ds[name].values)) if name in ds and ds.sizes["time"] else math.nan

    pen = fr.get("penetration_m")
    bottom = ds["y_m"].values - 0.5 * D
    return dict(
        key=e.key,
        part=e.variant,
        label=e.label,
        diameter_d=float(p["diameter_d"]),
        density_ratio=float(p["density_ratio"]),
        drop_height_m=float(p["drop_height_m"]),
        impact_speed_m_per_s=v0,
        replica=int(p["replica"]),
        D_m=D,
        d_p_m=d,
        mass_kg=mass,
        phi=phi,
        rho_g=phi * sc.grains.density_kg_per_m3,
        rho_i=sc.intruder.density_kg_per_m3,
        penetration_m=float(pen) if pen is not None else math.nan,
        max_penetration_m=float(fr.get("max_penetration_m") or math.nan),
        stopping_time_s=fr.get("stopping_time_s"),
        ended=fr.get("ended"),
        floor_gap_d=float(np.min(bottom) / d) if len(bottom) else math.nan,
        # overlaps in d_p: any pair's is a fraction of the smaller radius (a grain's)
        overlap_any_d=0.5 * peak("max_pair_overlap_fraction"),
        overlap_intruder_d=peak("intruder_overlap_m") / d,
        _t=t,
        _z=z,
        _v=v,
    )


def usable(r) -> bool:
    """A run whose penetration the fits take: it came to rest (not stopped at the
    floor's margin, nor at max_time_s) with a penetration recorded."""
    return r["ended"] == "rest" and np.isfinite(r["penetration_m"]) and r["penetration_m"] > 0


# ---------------------------------------------------------------- Uehara et al.


def uehara_fit(d, rho_ratio, D, H, replica=None) -> dict:
    """Least squares of ln d = c + b_rho ln(rho_i / rho_g) + b_D ln D + b_H ln H over
    the runs (d, D, H in m): each exponent fitted where its variable spans more than 5 %
    (else fixed at Uehara et al.'s, ``fixed``); intervals from the residuals
    (Student's t, n - p degrees of freedom).  With ``replica`` (each run's bed), also
    each bed's own fit and the interval of the exponents over the beds (the beds'
    scatter), where every bed has enough runs."""
    cols = {"rho": np.log(rho_ratio), "D": np.log(D), "H": np.log(H)}
    y = np.log(np.asarray(d, float))
    n = len(y)
    # varied: spanning more than 5 % (the beds' packing fractions alone move rho_i / rho_g
    # by ~1 %: one density in several beds is not a lever arm)
    free = [k for k, c in cols.items() if np.ptp(c) > 0.05]
    fixed = [k for k in cols if k not in free]
    offset = sum(UEHARA[k] * cols[k] for k in fixed) if fixed else np.zeros(n)
    X = np.column_stack([np.ones(n)] + [cols[k] for k in free])
    p = X.shape[1]
    out = dict(n_runs=n, free=free, fixed=fixed)
    if n <= p:
        return dict(out, ok=False, reason=f"{n} runs for {p} parameters")
    beta, *_ = np.linalg.lstsq(X, y - offset, rcond=None)
    resid = y - offset - X @ beta
    dof = n - p
    s2 = float(resid @ resid / dof)
    cov = s2 * np.linalg.inv(X.T @ X)
    t = float(stats.t.ppf(0.975, dof))
    ex = {}
    for i, k in enumerate(free, start=1):
        se = math.sqrt(cov[i, i])
        val = float(beta[i])
        lo, hi = val - t * se, val + t * se
        ex[k] = dict(
            value=val,
            se=se,
            ci95=[lo, hi],
            uehara=UEHARA[k],
            fixed=False,
            uehara_inside=bool(lo <= UEHARA[k] <= hi),
        )
    for k in fixed:
        ex[k] = dict(value=UEHARA[k], fixed=True, uehara=UEHARA[k])
    out.update(
        ok=True,
        exponents=ex,
        intercept=float(beta[0]),
        dof=dof,
        rms_residual=math.sqrt(s2),
    )
    if replica is not None:
        rep = np.asarray(replica)
        per = {}
        for r in np.unique(rep):
            m = rep == r
            if m.sum() > p:
                b, *_ = np.linalg.lstsq(X[m], (y - offset)[m], rcond=None)
                per[int(r)] = {k: float(b[i]) for i, k in enumerate(free, start=1)}
        if len(per) >= 2:
            for k in free:
                ex[k]["over_beds"] = mean_ci([v[k] for v in per.values()])
        out["per_bed"] = per
    return out


def uehara_prefactor(rows, mu: dict | None) -> dict:
    """A = d mu / ((rho_i / rho_g)^(1/2) D^(2/3) H^(1/3)) with Uehara's exponents: per
    bed the mean over its runs of A / mu, then the mean over the beds with its interval
    (the beds' scatter; one bed: the scatter over its runs), times mu measured, whose
    own 95 % half-width is added in quadrature (relative)."""
    if not rows:
        return dict(ok=False, reason="no runs at rest")
    vals = {}
    for r in rows:
        H = r["drop_height_m"] + r["penetration_m"]
        b = r["penetration_m"] / (
            (r["rho_i"] / r["rho_g"]) ** UEHARA["rho"] * r["D_m"] ** UEHARA["D"] * H ** UEHARA["H"]
        )
        vals.setdefault(r["replica"], []).append(b)
    if len(vals) >= 2:
        b_ens = mean_ci([np.mean(v) for v in vals.values()])
        over = "beds"
    else:
        b_ens = mean_ci(next(iter(vals.values())))
        over = "runs of the one bed"
    out = dict(ok=True, A_over_mu=b_ens, interval_over=over, uehara=UEHARA_A)
    if mu is None:
        return dict(out, A=None, note="no angle of repose measured for these grains")
    m = mu["mu"]["mean"]
    rel_b = (b_ens["ci95"][1] - b_ens["mean"]) / b_ens["mean"] if b_ens["n"] > 1 else math.nan
    rel_mu = (mu["mu"]["ci95"][1] - mu["mu"]["ci95"][0]) / 2 / m
    A = b_ens["mean"] * m
    rel = math.sqrt(rel_b**2 + rel_mu**2)
    out["A"] = dict(mean=A, ci95=[A * (1 - rel), A * (1 + rel)], relative_half_width=rel)
    out["A"]["ratio_to_uehara"] = A / UEHARA_A
    out["A"]["uehara_inside"] = bool(out["A"]["ci95"][0] <= UEHARA_A <= out["A"]["ci95"][1])
    return out


def uehara(rows, mu) -> dict:
    """The Uehara comparison of the grid's runs at rest: the free fit and the
    prefactor."""
    rs = [r for r in rows if usable(r)]
    if len(rs) < 2:
        return dict(ok=False, reason=f"{len(rs)} run(s) at rest", rho_g="phi rho_p (bulk)")
    fit = uehara_fit(
        [r["penetration_m"] for r in rs],
        [r["rho_i"] / r["rho_g"] for r in rs],
        [r["D_m"] for r in rs],
        [r["drop_height_m"] + r["penetration_m"] for r in rs],
        replica=[r["replica"] for r in rs],
    )
    return dict(
        fit,
        prefactor=uehara_prefactor(rs, mu),
        mu=None if mu is None else mu["mu"],
        rho_g=(
            "the bed's bulk density phi rho_p (phi: its measured bulk packing fraction), "
            "as Uehara et al. use the density of the granular medium"
        ),
        phi=mean_ci(list({r["replica"]: r["phi"] for r in rs}.values())),
    )


# ------------------------------------------------------- Katsuragi & Durian


def kd_fit(t, z, v, g=G, min_speed=1e-3) -> dict:
    """Katsuragi & Durian's m dv/dt = m g - m v^2 / d_1 - k z fitted to one trajectory
    (t, z depth, v = dz/dt down; samples in time order): over each interval between
    samples while moving down (both ends faster than ``min_speed``), the mean
    acceleration dv/dt = (v_1 - v_0) / (t_1 - t_0) is exact, and the law's mean over the
    interval is g - <v^2> / d_1 - (k/m) <z> (trapezoid means), so least squares of
    g - dv/dt on (<v^2>, <z>) gives c_v = 1 / d_1 and c_z = k / m.  Their standard
    errors from the residuals, scaled by sqrt((1 + r_1) / (1 - r_1)) for the residuals'
    lag-1 autocorrelation r_1 > 0 (a force fluctuation lasts several samples).
    Returns c_v, c_z, their errors, d_1 (m) with its 95 % interval where c_v is
    significantly positive, and the residuals (``_resid``, m/s^2) with their times."""
    t, z, v = (np.asarray(a, float) for a in (t, z, v))
    moving = (v[:-1] > min_speed) & (v[1:] > min_speed)
    # from the first interval moving down (released at rest: once it moves) to the
    # first after it that is not
    first = np.flatnonzero(moving)
    start = first[0] if first.size else len(moving)
    stop = np.flatnonzero(~moving[start:])
    end = start + stop[0] if stop.size else len(moving)
    i = np.arange(start, end)
    if len(i) < 4:
        return dict(ok=False, reason=f"{len(i)} intervals moving down", n=len(i))
    dt = t[i + 1] - t[i]
    acc = (v[i + 1] - v[i]) / dt
    y = g - acc
    v2 = 0.5 * (v[i] ** 2 + v[i + 1] ** 2)
    zm = 0.5 * (z[i] + z[i + 1])
    X = np.column_stack([v2, zm])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    n = len(y)
    dof = n - 2
    s2 = float(resid @ resid / dof)
    cov = s2 * np.linalg.pinv(X.T @ X)
    r1 = float(np.corrcoef(resid[:-1], resid[1:])[0, 1]) if n > 3 and np.std(resid) > 0 else 0.0
    r1 = r1 if np.isfinite(r1) else 0.0
    inflate = math.sqrt((1 + r1) / (1 - r1)) if 0 < r1 < 0.99 else (10.0 if r1 >= 0.99 else 1.0)
    n_eff = max(3, int(n * (1 - r1) / (1 + r1))) if r1 > 0 else n
    tq = float(stats.t.ppf(0.975, max(n_eff - 2, 1)))
    se_v, se_z = (math.sqrt(max(cov[j, j], 0.0)) * inflate for j in (0, 1))
    cv, cz = float(coef[0]), float(coef[1])
    out = dict(
        ok=True,
        n=n,
        c_v=cv,
        c_v_se=se_v,
        c_z=cz,
        c_z_se=se_z,
        t95=tq,
        lag1=r1,
        rms_residual=math.sqrt(s2),
        _resid=resid,
        _t=0.5 * (t[i] + t[i + 1]),
        _y=y,
        _frac=(0.5 * (t[i] + t[i + 1]) - t[start]) / (t[end] - t[start]),
    )
    if cv - tq * se_v > 0:
        lo, hi = cv - tq * se_v, cv + tq * se_v
        out.update(d1_m=1.0 / cv, d1_ci95_m=[1.0 / hi, 1.0 / lo], d1_determined=True)
    else:
        out.update(d1_m=1.0 / cv if cv > 0 else math.inf, d1_determined=False)
    return out


def kd_trajectory(v0: float, d1_m: float, k_over_m: float, t, g=G):
    """z(t), v(t) of m dv/dt = m g - m v^2 / d_1 - k z from z = 0, v = v_0 (v > 0 down),
    integrated to round-off (scipy's DOP853) up to where v first reaches 0, then at rest
    (the law has no backward motion)."""
    from scipy.integrate import solve_ivp

    t = np.asarray(t, float)
    c_v = 0.0 if not np.isfinite(d1_m) else 1.0 / d1_m

    def rhs(_, y):
        return [y[1], g - c_v * y[1] ** 2 - k_over_m * y[0]]

    def stopped(_, y):
        return y[1]

    stopped.terminal, stopped.direction = True, -1
    v_start = max(v0, 1e-12)  # from rest: the first instant's v = 0 is not a stop
    sol = solve_ivp(
        rhs,
        (0.0, float(t.max())),
        [0.0, v_start],
        method="DOP853",
        rtol=1e-11,
        atol=1e-14,
        dense_output=True,
        events=stopped,
    )
    t_end = float(sol.t[-1])
    zt, vt = sol.sol(np.minimum(t, t_end))
    vt = np.where(t >= t_end, 0.0, vt)
    return zt, vt


def katsuragi_durian(rows) -> dict:
    """Per run the K&D fit (``kd_fit``) in the law's own units, d_1 / D and
    k / (rho_g g D^2) (rho_g = phi rho_p, the bulk density); per (D, rho_i) group the
    mean over its runs (heights and beds: the law says both are constants of the
    intruder and medium) with the 95 % interval, and their slope against v_0 (the
    law's constancy); the residual force by phase of the motion (a tenth of its
    duration each, in m g: where the law fails)."""
    per_run, groups = [], {}
    bins = np.linspace(0, 1, 11)
    phase = [[] for _ in range(10)]
    for r in rows:
        if r["ended"] != "rest":
            continue
        f = kd_fit(r["_t"], r["_z"], r["_v"])
        if not f["ok"]:
            continue
        D, m = r["D_m"], r["mass_kg"]
        k = f["c_z"] * m
        norm = r["rho_g"] * G * D**2
        row = dict(
            key=r["key"],
            diameter_d=r["diameter_d"],
            density_ratio=r["density_ratio"],
            drop_height_m=r["drop_height_m"],
            impact_speed_m_per_s=r["impact_speed_m_per_s"],
            replica=r["replica"],
            d1_over_D=f["d1_m"] / D if f["d1_determined"] else None,
            d1_over_D_ci95=[x / D for x in f["d1_ci95_m"]] if f["d1_determined"] else None,
            k_star=k / norm,
            k_star_ci95=[
                (f["c_z"] - f["t95"] * f["c_z_se"]) * m / norm,
                (f["c_z"] + f["t95"] * f["c_z_se"]) * m / norm,
            ],
            rms_residual_over_g=f["rms_residual"] / G,
            lag1=f["lag1"],
            n_intervals=f["n"],
            _fit=f,
        )
        per_run.append(row)
        groups.setdefault((r["diameter_d"], r["density_ratio"]), []).append(row)
        idx = np.clip(np.digitize(f["_frac"], bins) - 1, 0, 9)
        for j in range(10):
            sel = f["_resid"][idx == j]
            if sel.size:
                phase[j].append(float(sel.mean()) / G)
    if not per_run:
        return dict(ok=False, reason="no run at rest with a trajectory to fit")
    out_groups = []
    for (D_d, rho), rs in sorted(groups.items()):
        d1 = [x["d1_over_D"] for x in rs if x["d1_over_D"] is not None]
        ks = [x["k_star"] for x in rs]
        g = dict(
            diameter_d=D_d,
            density_ratio=rho,
            runs=len(rs),
            d1_over_D=mean_ci(d1),
            k_star=mean_ci(ks),
            d1_undetermined=len(rs) - len(d1),
        )
        for name, vals, speeds in (
            (
                "d1_over_D",
                d1,
                [x["impact_speed_m_per_s"] for x in rs if x["d1_over_D"] is not None],
            ),
            ("k_star", ks, [x["impact_speed_m_per_s"] for x in rs]),
        ):
            g[f"{name}_slope_per_m_per_s"] = slope_ci(speeds, vals)
        out_groups.append(g)
    phases = []
    for j in range(10):
        e = mean_ci(phase[j])
        phases.append(
            dict(
                phase=[float(bins[j]), float(bins[j + 1])],
                mean_residual_over_g=e["mean"],
                ci95=e["ci95"],
                runs=e["n"],
                fails=bool(e["n"] > 1 and not (e["ci95"][0] <= 0 <= e["ci95"][1])),
            )
        )
    return dict(
        ok=True,
        law="m dv/dt = m g - m v^2 / d_1 - k z (z: depth of the lowest point, v > 0 down)",
        normalisation="d_1 / D; k / (rho_g g D^2), rho_g = phi rho_p (bulk)",
        all_runs=dict(
            d1_over_D=mean_ci([x["d1_over_D"] for x in per_run if x["d1_over_D"] is not None]),
            k_star=mean_ci([x["k_star"] for x in per_run]),
        ),
        groups=out_groups,
        runs=per_run,
        residual_by_phase=phases,
    )


def slope_ci(x, y) -> dict | None:
    """The least-squares slope of y on x with its 95 % interval (None: fewer than 3
    points or x constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.ptp(x) == 0:
        return None
    r = stats.linregress(x, y)
    t = float(stats.t.ppf(0.975, len(x) - 2))
    return dict(
        value=float(r.slope),
        ci95=[float(r.slope - t * r.stderr), float(r.slope + t * r.stderr)],
        zero_inside=bool(r.slope - t * r.stderr <= 0 <= r.slope + t * r.stderr),
    )


# --------------------------------------------------------------- stopping time


def stopping_time(rows) -> dict:
    """The stopping time (the speed below 1 mm/s for good) per condition, the mean over
    beds with its interval; its power of the impact speed, t_stop ~ v_0^beta, fitted
    over the impacts (v_0 > 0) with one prefactor per (D, rho_i) group (beta = 0:
    constant, as reported in the experiments), and each group's ratio of its longest to
    its shortest mean t_stop over v_0 > 0."""
    rs = [r for r in rows if r["ended"] == "rest" and r["stopping_time_s"] is not None]
    if not rs:
        return dict(ok=False, reason="no run at rest")
    cond = {}
    for r in rs:
        k = (r["diameter_d"], r["density_ratio"], r["drop_height_m"])
        cond.setdefault(k, []).append(r["stopping_time_s"])
    table = [
        dict(
            diameter_d=k[0],
            density_ratio=k[1],
            drop_height_m=k[2],
            impact_speed_m_per_s=impact_speed(k[2]),
            stopping_time_s=mean_ci(v),
        )
        for k, v in sorted(cond.items())
    ]
    imp = [r for r in rs if r["impact_speed_m_per_s"] > 0 and r["stopping_time_s"] > 0]
    out = dict(ok=True, conditions=table)
    keys = sorted({(r["diameter_d"], r["density_ratio"]) for r in imp})
    if len({r["impact_speed_m_per_s"] for r in imp}) >= 2 and len(imp) > len(keys) + 1:
        X = np.column_stack(
            [np.log([r["impact_speed_m_per_s"] for r in imp])]
            + [
                [1.0 if (r["diameter_d"], r["density_ratio"]) == k else 0.0 for r in imp]
                for k in keys
            ]
        )
        y = np.log([r["stopping_time_s"] for r in imp])
        b, *_ = np.linalg.lstsq(X, y, rcond=None)
        res = y - X @ b
        dof = len(y) - X.shape[1]
        cov = float(res @ res / dof) * np.linalg.pinv(X.T @ X)
        t = float(stats.t.ppf(0.975, dof))
        se = math.sqrt(cov[0, 0])
        out["beta"] = dict(
            value=float(b[0]),
            ci95=[float(b[0] - t * se), float(b[0] + t * se)],
            zero_inside=bool(b[0] - t * se <= 0 <= b[0] + t * se),
            runs=len(y),
        )
    spans = []
    for D_d, rho in keys:
        ms = [
            c
            for c in table
            if c["diameter_d"] == D_d and c["density_ratio"] == rho and c["drop_height_m"] > 0
        ]
        if len(ms) >= 2:
            vals = [c["stopping_time_s"]["mean"] for c in ms]
            spans.append(
                dict(
                    diameter_d=D_d,
                    density_ratio=rho,
                    shortest_s=min(vals),
                    longest_s=max(vals),
                    ratio=max(vals) / min(vals),
                    speeds_m_per_s=[ms[0]["impact_speed_m_per_s"], ms[-1]["impact_speed_m_per_s"]],
                )
            )
    out["spans"] = spans
    return out


# --------------------------------------------------------- overlaps and checks


def max_overlap(rows, cap_d: float) -> dict:
    """The largest overlaps the runs reached, in d_p (at the samples): of the intruder
    with a grain, and of any pair (a grain pair where it exceeds the intruder's), over
    the grid and per part, with the run that reached it; and whether the grid stayed
    under ``cap_d``."""
    out = dict(cap_d=cap_d, note="at the samples (every record_every_steps steps)")
    for part in (GRID, STIFF, FINITE):
        rs = [r for r in rows if r["part"] == part and np.isfinite(r["overlap_intruder_d"])]
        if not rs:
            continue
        wi = max(rs, key=lambda r: r["overlap_intruder_d"])
        wa = max(rs, key=lambda r: r["overlap_any_d"])
        out[part] = dict(
            intruder_grain_d=wi["overlap_intruder_d"],
            intruder_grain_run=wi["label"],
            any_pair_d=wa["overlap_any_d"],
            any_pair_run=wa["label"],
            grain_grain_larger=bool(wa["overlap_any_d"] > wi["overlap_intruder_d"] * (1 + 1e-9)),
        )
        heights = sorted({r["drop_height_m"] for r in rs})
        out[part]["by_drop_height"] = [
            dict(
                drop_height_m=h,
                intruder_grain_d=max(
                    r["overlap_intruder_d"] for r in rs if r["drop_height_m"] == h
                ),
                any_pair_d=max(r["overlap_any_d"] for r in rs if r["drop_height_m"] == h),
            )
            for h in heights
        ]
    if GRID in out:
        out["within_cap"] = bool(
            max(out[GRID]["intruder_grain_d"], out[GRID]["any_pair_d"]) <= cap_d
        )
    return out


def change_check(base, test, tolerance: float = CHECK_TOLERANCE) -> dict:
    """The relative change of a mean from ``base`` (values over beds) to ``test``:
    mean(test) / mean(base) - 1 with its 95 % interval (the ratio's error from both
    means' errors, Welch-Satterthwaite degrees of freedom); ``verdict``: "passes" (the
    interval inside +-tolerance), "fails" (outside it entirely), "inconclusive"
    (neither: more beds needed), or "not run"."""
    a = np.asarray([x for x in base if x is not None and np.isfinite(x)], float)
    b = np.asarray([x for x in test if x is not None and np.isfinite(x)], float)
    if len(a) == 0 or len(b) == 0:
        return dict(verdict="not run", tolerance=tolerance, base_n=len(a), test_n=len(b))
    ma, mb = float(a.mean()), float(b.mean())
    va = a.var(ddof=1) / len(a) if len(a) > 1 else math.nan
    vb = b.var(ddof=1) / len(b) if len(b) > 1 else math.nan
    ratio = mb / ma
    rel_var = va / ma**2 + vb / mb**2
    se = ratio * math.sqrt(rel_var) if np.isfinite(rel_var) else math.nan
    out = dict(
        base=dict(mean=ma, se=math.sqrt(va) if np.isfinite(va) else math.nan, n=len(a)),
        test=dict(mean=mb, se=math.sqrt(vb) if np.isfinite(vb) else math.nan, n=len(b)),
        change=ratio - 1,
        tolerance=tolerance,
    )
    if not np.isfinite(se):
        return dict(out, verdict="inconclusive", ci95=[math.nan, math.nan], reason="one bed")
    num = (va / ma**2 + vb / mb**2) ** 2
    den = (va / ma**2) ** 2 / (len(a) - 1) + (vb / mb**2) ** 2 / (len(b) - 1)
    dof = num / den if den > 0 else len(a) + len(b) - 2
    t = float(stats.t.ppf(0.975, max(dof, 1.0)))
    lo, hi = ratio - 1 - t * se, ratio - 1 + t * se
    if -tolerance < lo and hi < tolerance:
        verdict = "passes"
    elif hi < -tolerance or lo > tolerance:
        verdict = "fails"
    else:
        verdict = "inconclusive"
    return dict(out, ci95=[lo, hi], dof=dof, verdict=verdict)


def check(rows, part: str, at) -> dict:
    """A check (``part``: the finite-size step or the stiffness check) against the
    grid's runs of the same condition, bed by bed: the penetration's change (the
    verdict), and the stopping time's and the largest intruder overlap's."""
    if at is None:
        return dict(verdict="not run", reason="no check at this scale")
    D_d, rho, h = at

    def sel(p):
        return [
            r
            for r in rows
            if r["part"] == p
            and r["diameter_d"] == D_d
            and r["density_ratio"] == rho
            and r["drop_height_m"] == h
        ]

    base, test = sel(GRID), sel(part)
    pen = change_check(
        [r["penetration_m"] for r in base if usable(r)],
        [r["penetration_m"] for r in test if usable(r)],
    )
    return dict(
        pen,
        condition=dict(diameter_d=D_d, density_ratio=rho, drop_height_m=h),
        quantity="final penetration",
        stopping_time=change_check(
            [r["stopping_time_s"] for r in base if usable(r)],
            [r["stopping_time_s"] for r in test if usable(r)],
        ),
        overlap_intruder_d=dict(
            base=max((r["overlap_intruder_d"] for r in base), default=math.nan),
            test=max((r["overlap_intruder_d"] for r in test), default=math.nan),
        ),
        beds_base=len(base),
        beds_test=len(test),
    )


def conditions(rows) -> list[dict]:
    """The grid per condition (D, rho_i, h): the penetration over the beds at rest (in
    m and D), the stopping time, the largest intruder overlap and the beds."""
    cond = {}
    for r in rows:
        if r["part"] == GRID:
            cond.setdefault((r["diameter_d"], r["density_ratio"], r["drop_height_m"]), []).append(r)
    out = []
    for (D_d, rho, h), rs in sorted(cond.items()):
        ok = [r for r in rs if usable(r)]
        out.append(
            dict(
                diameter_d=D_d,
                density_ratio=rho,
                drop_height_m=h,
                impact_speed_m_per_s=impact_speed(h),
                penetration_m=mean_ci([r["penetration_m"] for r in ok]),
                penetration_over_D=mean_ci([r["penetration_m"] / r["D_m"] for r in ok]),
                H_m=mean_ci([h + r["penetration_m"] for r in ok]),
                stopping_time_s=mean_ci([r["stopping_time_s"] for r in ok]),
                overlap_intruder_d=max(r["overlap_intruder_d"] for r in rs),
                floor_gap_d=min(r["floor_gap_d"] for r in rs),
                beds=len(rs),
                at_rest=len(ok),
            )
        )
    return out


def summarize(folder: StudyFolder) -> dict:
    s = dict(beds.summary(folder))
    es = uniq(folder.select(study=NAME))
    rows = [run_row(e) for e in es]
    sc = SCALES.get(s["scale"])
    grid = [r for r in rows if r["part"] == GRID]
    grains = es[0].scenario.grains.model_dump(mode="json") if es else {}
    mu = repose_mu(grains)
    s.update(
        angle_of_repose=mu
        if mu is not None
        else dict(note="no angle of repose measured for these grains", source=str(REPOSE_SUMMARY)),
        conditions=conditions(rows),
        uehara=uehara(grid, mu),
        katsuragi_durian=katsuragi_durian(grid),
        stopping_time=stopping_time(grid),
        max_overlap=max_overlap(rows, sc.overlap_cap_d if sc else math.nan),
        finite_size=check(rows, FINITE, sc.check_at if sc else None),
        stiffness_check=check(rows, STIFF, sc.check_at if sc else None),
        not_at_rest=[
            dict(
                label=r["label"],
                replica=r["replica"],
                ended=r["ended"],
                floor_gap_d=r["floor_gap_d"],
            )
            for r in rows
            if r["ended"] != "rest"
        ],
        _rows=rows,
    )
    if sc and sc.check_at:
        s["finite_size"]["factor"] = sc.finite_size_factor
        s["stiffness_check"]["factor"] = sc.stiffness_factor
    return s


def summary_json(s) -> dict:
    kd = dict(s["katsuragi_durian"])
    if kd.get("runs"):
        kd["runs"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in kd["runs"]]
    return dict(
        beds.summary_head(s),
        angle_of_repose=report.public(s["angle_of_repose"]),
        conditions=report.public(s["conditions"]),
        uehara=report.public(s["uehara"]),
        katsuragi_durian=report.public(kd),
        stopping_time=report.public(s["stopping_time"]),
        max_overlap=report.public(s["max_overlap"]),
        finite_size=report.public(s["finite_size"]),
        stiffness_check=report.public(s["stiffness_check"]),
        not_at_rest=report.public(s["not_at_rest"]),
    )


# ================================================================ figures


def _style(D_d, rho, Ds, rhos, plt):
    """One colour per density, one marker per diameter."""
    color = plt.cm.viridis(0.1 + 0.75 * rhos.index(rho) / max(len(rhos) - 1, 1))
    marker = "osD^v"[Ds.index(D_d) % 5]
    return color, marker


def figure_uehara(s, out):
    """(a) the penetration against H = h + d per (D, rho_i), log axes, with the H^(1/3)
    line; (b) the collapse d mu (rho_g / rho_i)^(1/2) D^(-2/3) against H with Uehara's
    A H^(1/3) (A = 0.14) and ours."""
    cs = [c for c in s["conditions"] if c["at_rest"] and np.isfinite(c["penetration_m"]["mean"])]
    if not cs:
        return None
    plt = report.plt()
    rows = {
        (r["diameter_d"], r["density_ratio"], r["drop_height_m"]): r
        for r in s["_rows"]
        if r["part"] == GRID and usable(r)
    }
    phi = s["uehara"].get("phi", {}).get("mean", math.nan) if s["uehara"].get("ok") else math.nan
    rho_p = next(iter(rows.values()))["rho_i"] / next(iter(rows.values()))["density_ratio"]
    rho_g = phi * rho_p
    mu = (s["uehara"].get("mu") or {}).get("mean")
    Ds = sorted({c["diameter_d"] for c in cs})
    rhos = sorted({c["density_ratio"] for c in cs})
    fig, axes = plt.subplots(1, 2, figsize=(7.4, 3.4), constrained_layout=True)
    H_all = []
    for D_d in Ds:
        for rho in rhos:
            g = [c for c in cs if c["diameter_d"] == D_d and c["density_ratio"] == rho]
            if not g:
                continue
            color, mk = _style(D_d, rho, Ds, rhos, plt)
            H = np.array([c["H_m"]["mean"] for c in g])
            dd = np.array([c["penetration_m"]["mean"] for c in g])
            err = np.array([c["penetration_m"]["se"] for c in g])
            err = np.where(np.isfinite(err), err, 0.0)
            H_all += list(H)
            lab = rf"$D/d_p$ = {D_d:g}, $\rho_i/\rho_p$ = {rho:g}"
            axes[0].errorbar(
                H, dd, yerr=err, fmt=mk + "-", color=color, ms=4, lw=0.8, capsize=2, label=lab
            )
            if mu and np.isfinite(rho_g):
                D_m = D_d * next(iter(rows.values()))["d_p_m"]
                scale = (1 / mu) * (rho * rho_p / rho_g) ** 0.5 * D_m ** (2 / 3)
                axes[1].errorbar(
                    H, dd / scale, yerr=err / scale, fmt=mk, color=color, ms=4, capsize=2, label=lab
                )
    if H_all:
        h = np.geomspace(min(H_all) * 0.8, max(H_all) * 1.25, 50)
        ymid = np.exp(np.mean(np.log([c["penetration_m"]["mean"] for c in cs])))
        hmid = np.exp(np.mean(np.log(H_all)))
        axes[0].plot(h, ymid * (h / hmid) ** (1 / 3), "k--", lw=1, label=r"$\propto H^{1/3}$")
        pre = s["uehara"].get("prefactor", {}).get("A") if s["uehara"].get("ok") else None
        axes[1].plot(
            h, UEHARA_A * h ** (1 / 3), "k--", lw=1, label=r"Uehara et al.: $0.14\,H^{1/3}$"
        )
        if pre:
            axes[1].plot(
                h, pre["mean"] * h ** (1 / 3), "r-", lw=1, label=rf"fit: $A$ = {pre['mean']:.3g}"
            )
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        report.plain_log_ticks(ax, "x")
        report.plain_log_ticks(ax, "y")
        ax.set_xlabel(r"$H = h + d$ (m)")
    axes[0].set_ylabel(r"penetration $d$ (m)")
    axes[1].set_ylabel(r"$d\,\mu\,(\rho_g/\rho_i)^{1/2}\,D^{-2/3}$ (m$^{1/3}$)")
    axes[0].legend(fontsize=5.5)
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize=5.5)
    axes[0].set_title("(a) penetration", fontsize=9)
    axes[1].set_title("(b) Uehara et al.'s collapse", fontsize=9)
    return report.save(fig, out, "uehara")


def figure_kd(s, out):
    """The largest impact's trajectory (first bed) with the K&D law fitted to it: depth
    and speed against time, and the law's residual force over m g."""
    kd = s["katsuragi_durian"]
    if not kd.get("ok"):
        return None
    rows = {r["key"]: r for r in s["_rows"]}
    pick = max(
        kd["runs"],
        key=lambda x: (
            x["impact_speed_m_per_s"],
            x["density_ratio"],
            x["diameter_d"],
            -x["replica"],
        ),
    )
    r, f = rows[pick["key"]], pick["_fit"]
    plt = report.plt()
    fig, axes = plt.subplots(1, 3, figsize=(8.4, 2.9), constrained_layout=True)
    t = r["_t"]
    tt = np.linspace(0, t.max(), 400)
    d1 = f["d1_m"] if f["d1_determined"] else math.inf
    zm, vm = kd_trajectory(r["impact_speed_m_per_s"], d1, f["c_z"], tt)
    D = r["D_m"]
    axes[0].plot(t * 1e3, r["_z"] / D, "o", ms=2, color="C0", label="run")
    axes[0].plot(tt * 1e3, zm / D, "k-", lw=1, label="K&D law, fitted")
    axes[0].set_ylabel(r"depth $z/D$")
    axes[1].plot(t * 1e3, r["_v"], "o", ms=2, color="C0", label="run")
    axes[1].plot(tt * 1e3, vm, "k-", lw=1, label="K&D law, fitted")
    axes[1].set_ylabel(r"speed $v$ (m s$^{-1}$)")
    axes[2].plot(f["_t"] * 1e3, f["_resid"] / G, ".", ms=2, color="C3")
    axes[2].axhline(0, color="grey", lw=0.8)
    axes[2].set_ylabel(r"residual force / $mg$")
    for ax in axes:
        ax.set_xlabel(r"$t$ (ms)")
    axes[0].legend(fontsize=6)
    fig.suptitle(
        rf"$D/d_p$ = {r['diameter_d']:g}, $\rho_i/\rho_p$ = {r['density_ratio']:g}, "
        rf"$h$ = {100 * r['drop_height_m']:g} cm, bed {r['replica']}: $d_1/D$ = "
        + (f"{pick['d1_over_D']:.3g}" if pick["d1_over_D"] is not None else "n/a")
        + rf", $k/(\rho_g g D^2)$ = {pick['k_star']:.3g}",
        fontsize=8,
    )
    return report.save(fig, out, "katsuragi_durian")


def figure_stopping(s, out):
    """The stopping time against the impact speed, one line per (D, rho_i)."""
    st = s["stopping_time"]
    if not st.get("ok"):
        return None
    plt = report.plt()
    cs = st["conditions"]
    Ds = sorted({c["diameter_d"] for c in cs})
    rhos = sorted({c["density_ratio"] for c in cs})
    fig, ax = plt.subplots(figsize=(4.4, 3.3), constrained_layout=True)
    for D_d in Ds:
        for rho in rhos:
            g = [c for c in cs if c["diameter_d"] == D_d and c["density_ratio"] == rho]
            if not g:
                continue
            color, mk = _style(D_d, rho, Ds, rhos, plt)
            err = [c["stopping_time_s"]["se"] * 1e3 for c in g]
            ax.errorbar(
                [c["impact_speed_m_per_s"] for c in g],
                [c["stopping_time_s"]["mean"] * 1e3 for c in g],
                yerr=[e if np.isfinite(e) else 0.0 for e in err],
                fmt=mk + "-",
                color=color,
                ms=4,
                lw=0.8,
                capsize=2,
                label=rf"$D/d_p$ = {D_d:g}, $\rho_i/\rho_p$ = {rho:g}",
            )
    ax.set_xlabel(r"impact speed $v_0$ (m s$^{-1}$)")
    ax.set_ylabel(r"stopping time $t_{\rm stop}$ (ms)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=5.5)
    return report.save(fig, out, "stopping_time")


def figures(s, out) -> list:
    n_beds = s["replicas"]
    bars = (
        "error bars: standard error of the mean over the beds"
        if n_beds > 1
        else "one bed: no error bars"
    )
    return [
        x
        for x in (
            (
                "uehara",
                figure_uehara(s, out),
                "(a) Final penetration d against the total drop distance H = h + d per "
                "intruder diameter and density (means over the beds at rest; "
                f"{bars}), log axes, with a line of slope 1/3 (Uehara et al.'s H^(1/3)); "
                "(b) the same scaled by Uehara et al.'s mu^-1 (rho_i/rho_g)^(1/2) D^(2/3) "
                "(mu = tan theta_r measured, rho_g the bed's bulk density), with their "
                "0.14 H^(1/3) (dashed) and the prefactor fitted here (red).",
            ),
            (
                "katsuragi_durian",
                figure_kd(s, out),
                "The largest impact's trajectory (one bed): depth z / D and speed v against "
                "time (points: the run, every sample; line: Katsuragi and Durian's law "
                "m dv/dt = m g - m v^2/d_1 - k z integrated from the impact with d_1 and k "
                "fitted to this run), and the law's residual force over m g per sample "
                "interval.",
            ),
            (
                "stopping_time",
                figure_stopping(s, out),
                f"Stopping time (speed below 1 mm/s for good) against impact speed ({bars}); "
                "v_0 = 0: released at rest on the surface (sinking).",
            ),
        )
        if x[1]
    ]


# =================================================================== page


def _ci(x, spec=".3g"):
    if not x or x.get("mean") is None or not np.isfinite(x["mean"]):
        return "n/a"
    lo, hi = x.get("ci95", [math.nan, math.nan])
    tail = f" [{lo:{spec}}, {hi:{spec}}]" if lo is not None and np.isfinite(lo) else ""
    return f"{x['mean']:{spec}}{tail}"


def _v(x, spec=".3g") -> str:
    """A fitted value (``value`` or ``mean``) with its 95 % interval."""
    val = x.get("value", x.get("mean"))
    lo, hi = x["ci95"]
    return f"{val:{spec}} [{lo:{spec}}, {hi:{spec}}]"


def _scaled(x, f):
    """An interval (``mean_ci``) times f."""
    return dict(x, mean=x["mean"] * f, se=x["se"] * f, ci95=[v * f for v in x["ci95"]])


def _ex(e, spec=".3g"):
    if e.get("fixed"):
        return f"{e['value']:{spec}} (fixed: not varied)"
    lo, hi = e["ci95"]
    out = f"{e['value']:{spec}} [{lo:{spec}}, {hi:{spec}}]"
    if "over_beds" in e and e["over_beds"]["n"] > 1:
        b = e["over_beds"]
        out += f"; over beds {b['ci95'][0]:{spec}} to {b['ci95'][1]:{spec}}"
    return out


def uehara_text(u) -> tuple[str, list, list]:
    """The Uehara section's HTML, its lead sentences and its disagreements."""
    if not u.get("ok"):
        return f"<p class='bad'>No fit: {u.get('reason')}.</p>", [], []
    names = {"rho": "rho_i / rho_g", "D": "D", "H": "H"}
    rows, agree, disagree = [], [], []
    for k in ("rho", "D", "H"):
        e = u["exponents"][k]
        rows.append([names[k], _ex(e), f"{UEHARA[k]:.3g}"])
        if e.get("fixed"):
            continue
        diff = e["value"] - UEHARA[k]
        txt = f"the exponent of {names[k]} is {_v(e)} against Uehara et al.'s {UEHARA[k]:.3g}"
        if e["uehara_inside"]:
            agree.append(txt + " (inside the interval)")
        else:
            disagree.append(
                txt + f": {diff:+.3g} ({100 * diff / UEHARA[k]:+.0f} %), outside the 95 % interval"
            )
    pre = u["prefactor"]
    ptxt = ""
    if pre.get("ok") and pre.get("A"):
        A = pre["A"]
        ptxt = (
            f"<p>Prefactor with Uehara et al.'s exponents and mu = {u['mu']['mean']:.3g} "
            f"[{u['mu']['ci95'][0]:.3g}, {u['mu']['ci95'][1]:.3g}] measured: "
            f"A = {A['mean']:.3g} [{A['ci95'][0]:.3g}, {A['ci95'][1]:.3g}] "
            f"(A / mu = {_ci(pre['A_over_mu'])}, interval over the {pre['interval_over']}; "
            f"mu's interval added in quadrature), {A['ratio_to_uehara']:.2f} times "
            f"Uehara et al.'s {UEHARA_A}.</p>"
        )
        t = f"the prefactor A = {_v(A)} is {A['ratio_to_uehara']:.2f} x Uehara et al.'s {UEHARA_A}"
        (agree if A["uehara_inside"] else disagree).append(
            t + (" (inside the interval)" if A["uehara_inside"] else ", outside the interval")
        )
    html = (
        "<p>Least squares of ln d on ln(rho_i / rho_g), ln D and ln H over the "
        f"{u['n_runs']} runs at rest (rho_g: {u['rho_g']}; phi = {_ci(u['phi'])}); "
        "95 % intervals from the residuals"
        + (" and, after ';', over the beds' own fits" if u.get("per_bed") else "")
        + f"; rms residual of ln d {u['rms_residual']:.3g}.</p>"
        + report.table(["exponent of", "fitted, 95 %", "Uehara et al."], rows)
        + ptxt
    )
    return html, agree, disagree


def kd_text(kd) -> tuple[str, list, list]:
    if not kd.get("ok"):
        return f"<p class='bad'>No fit: {kd.get('reason')}.</p>", [], []
    rows = []
    agree, disagree = [], []
    for g in kd["groups"]:
        sl = g.get("d1_over_D_slope_per_m_per_s")
        slk = g.get("k_star_slope_per_m_per_s")
        rows.append(
            [
                f"{g['diameter_d']:g}",
                f"{g['density_ratio']:g}",
                g["runs"],
                _ci(g["d1_over_D"]),
                _ci(g["k_star"]),
                "n/a" if not sl else _v(sl),
                "n/a" if not slk else _v(slk),
                g["d1_undetermined"],
            ]
        )
        for name, s_ in (("d_1/D", sl), ("k/(rho_g g D^2)", slk)):
            if s_ is None:
                continue
            t = (
                f"{name} at D/d_p = {g['diameter_d']:g}, rho_i/rho_p = "
                f"{g['density_ratio']:g} changes with v_0 at {_v(s_)} per m/s"
            )
            (agree if s_["zero_inside"] else disagree).append(
                t
                + (
                    " (constant within the interval, as the law has it)"
                    if s_["zero_inside"]
                    else ": not a constant of the intruder and medium, as the law has it"
                )
            )
    fails = [p for p in kd["residual_by_phase"] if p["fails"]]
    worst = max(
        kd["residual_by_phase"],
        key=lambda p: (
            abs(p["mean_residual_over_g"]) if np.isfinite(p["mean_residual_over_g"]) else -1
        ),
    )
    ptxt = (
        "<p>The law's residual force (run minus law, over m g), by tenth of each run's "
        "moving time, mean over the runs with its 95 % interval: "
        + ", ".join(
            f"<span class='{'bad' if p['fails'] else 'ok'}'>"
            f"{p['phase'][0]:.1f}-{p['phase'][1]:.1f}: "
            f"{p['mean_residual_over_g']:+.2g}</span>"
            for p in kd["residual_by_phase"]
            if np.isfinite(p["mean_residual_over_g"])
        )
        + ".</p>"
    )
    if fails:
        disagree.append(
            f"the K&D law fails systematically in {len(fails)} of 10 phases of the motion "
            f"(residual interval excluding 0), worst {worst['mean_residual_over_g']:+.2g} m g "
            f"at {worst['phase'][0]:.1f}-{worst['phase'][1]:.1f} of the moving time"
        )
    a = kd["all_runs"]
    html = (
        f"<p>{kd['law']}, fitted per run on its moving part (normalised: {kd['normalisation']}); "
        f"over all {len(kd['runs'])} runs d_1/D = {_ci(a['d1_over_D'])}, "
        f"k/(rho_g g D^2) = {_ci(a['k_star'])}. Per intruder (means over its heights and "
        "beds, 95 % intervals), and the slope against v_0 the law says is zero (one "
        "trajectory cannot test the law: a constant friction fits one exactly, v^2 + 4 g z "
        "being constant along it; the law's test is that d_1 and k stay constants of the "
        "intruder and medium across impact speeds):</p>"
        + report.table(
            [
                "D/d_p",
                "rho_i/rho_p",
                "runs",
                "d_1/D",
                "k/(rho_g g D^2)",
                "d(d_1/D)/dv_0 (s/m)",
                "dk*/dv_0 (s/m)",
                "d_1 undetermined",
            ],
            rows,
        )
        + ptxt
    )
    return html, agree, disagree


def stopping_text(st) -> tuple[str, list, list]:
    if not st.get("ok"):
        return f"<p class='bad'>{st.get('reason')}.</p>", [], []
    agree, disagree = [], []
    rows = [
        [
            f"{c['diameter_d']:g}",
            f"{c['density_ratio']:g}",
            f"{100 * c['drop_height_m']:g}",
            f"{c['impact_speed_m_per_s']:.3g}",
            _ci(_scaled(c["stopping_time_s"], 1e3)),
            c["stopping_time_s"]["n"],
        ]
        for c in st["conditions"]
    ]
    html = report.table(
        ["D/d_p", "rho_i/rho_p", "h (cm)", "v_0 (m/s)", "t_stop (ms), 95 %", "beds"], rows
    )
    b = st.get("beta")
    if b:
        t = f"the stopping time goes as v_0^beta, beta = {_v(b)}, over the impacts"
        html += (
            f"<p>Fitted t_stop ~ v_0^beta, one prefactor per intruder: {t} ({b['runs']} runs).</p>"
        )
        (agree if b["zero_inside"] else disagree).append(
            t
            + (
                " (constant within the interval, as reported in the experiments)"
                if b["zero_inside"]
                else ", not constant as reported in the experiments"
            )
        )
    if st.get("spans"):
        worst = max(st["spans"], key=lambda x: x["ratio"])
        html += (
            "<p>Longest over shortest mean t_stop per intruder over v_0 > 0: "
            + ", ".join(
                f"{x['ratio']:.2f} (D/d_p = {x['diameter_d']:g}, "
                f"rho_i/rho_p = {x['density_ratio']:g})"
                for x in st["spans"]
            )
            + f"; at most {100 * (worst['ratio'] - 1):.0f} % longer.</p>"
        )
    return html, agree, disagree


def checks_text(s) -> tuple[str, list, list]:
    agree, disagree = [], []
    parts = []
    mo = s["max_overlap"]
    if GRID in mo:
        g = mo[GRID]
        cap = mo["cap_d"]
        parts.append(
            f"<p>Largest overlap reached in the grid ({mo['note']}): intruder-grain "
            f"{g['intruder_grain_d']:.3g} d_p ({escape(g['intruder_grain_run'])}), any pair "
            f"{g['any_pair_d']:.3g} d_p ({escape(g['any_pair_run'])}"
            + ("; a grain pair" if g["grain_grain_larger"] else "; the intruder's")
            + f"), against the scale's cap of {cap:g} d_p: "
            + (
                "<span class='ok'>within it</span>"
                if mo.get("within_cap")
                else "<span class='bad'>beyond it</span>"
            )
            + ". Per drop height (intruder-grain, d_p): "
            + ", ".join(
                f"{100 * x['drop_height_m']:g} cm: {x['intruder_grain_d']:.3g}"
                for x in g["by_drop_height"]
            )
            + ".</p>"
        )
        (agree if mo.get("within_cap") else disagree).append(
            f"the largest overlap {max(g['intruder_grain_d'], g['any_pair_d']):.3g} d_p is "
            + ("within" if mo.get("within_cap") else "beyond")
            + f" the {cap:g} d_p cap"
        )
    for key, title in (("stiffness_check", "Stiffness check"), ("finite_size", "Finite-size step")):
        c = s[key]
        if c.get("verdict") == "not run":
            parts.append(f"<p>{title}: not run ({c.get('reason', 'no runs yet')}).</p>")
            continue
        cond = c["condition"]
        what = (
            f"k_n and k_t x{c.get('factor', '?'):g}, dt / {math.sqrt(c.get('factor', 1)):g}"
            if key == "stiffness_check"
            else f"the bed {c.get('factor', '?'):g}x wider and deeper"
        )
        lo, hi = c.get("ci95", [math.nan, math.nan])
        cls = "ok" if c["verdict"] == "passes" else "bad"
        parts.append(
            f"<p>{title} ({what}) at D/d_p = {cond['diameter_d']:g}, rho_i/rho_p = "
            f"{cond['density_ratio']:g}, h = {100 * cond['drop_height_m']:g} cm: the penetration "
            f"changes by {100 * c['change']:+.2f} % [{100 * lo:+.2f}, {100 * hi:+.2f}] "
            f"({c['base']['n']} and {c['test']['n']} beds): "
            f"<span class='{cls}'>{c['verdict']}</span> "
            f"(the rule: inside +-{100 * c['tolerance']:g} % at 95 %); the stopping time by "
            + (
                f"{100 * c['stopping_time']['change']:+.1f} %"
                if "change" in c["stopping_time"]
                else "n/a"
            )
            + f"; the largest intruder overlap {c['overlap_intruder_d']['base']:.3g} -> "
            f"{c['overlap_intruder_d']['test']:.3g} d_p.</p>"
        )
        t = (
            f"{title.lower()}: penetration change {100 * c['change']:+.2f} % "
            f"[{100 * lo:+.2f}, {100 * hi:+.2f}], {c['verdict']}"
        )
        (agree if c["verdict"] == "passes" else disagree).append(t)
    return "".join(parts), agree, disagree


def escape(x) -> str:
    from html import escape as esc

    return esc(str(x))


def conditions_table(s) -> str:
    rows = [
        [
            f"{c['diameter_d']:g}",
            f"{c['density_ratio']:g}",
            f"{100 * c['drop_height_m']:g}",
            f"{c['impact_speed_m_per_s']:.3g}",
            _ci(c["penetration_over_D"]),
            f"{c['overlap_intruder_d']:.3g}",
            f"{c['floor_gap_d']:.3g}",
            f"{c['at_rest']} / {c['beds']}",
        ]
        for c in s["conditions"]
    ]
    return report.table(
        [
            "D/d_p",
            "rho_i/rho_p",
            "h (cm)",
            "v_0 (m/s)",
            "d / D, 95 %",
            "largest overlap (d_p)",
            "least floor gap (d_p)",
            "at rest / beds",
        ],
        rows,
    )


def page(s, folder: StudyFolder) -> Page:
    part = Page(title="")
    mu = s["angle_of_repose"]
    mu_txt = (
        f"<p>The medium's friction in Uehara et al.'s law, mu = tan(theta_r), from the repose "
        f"study ({escape(mu['source'])}, material {escape(mu['material'])}): theta_r = "
        f"{_ci(mu['theta_r_deg'])} deg, mu = {_ci(mu['mu'])} (95 %, over its beds).</p>"
        if mu.get("mu")
        else f"<p class='bad'>{escape(mu.get('note'))} ({escape(mu.get('source'))}): "
        "no prefactor.</p>"
    )
    agree_all, disagree_all = [], []
    sections = [("Runs", mu_txt + conditions_table(s))]
    for title, fn, arg in (
        ("Penetration: Uehara et al. 2003", uehara_text, s["uehara"]),
        ("Trajectories: Katsuragi and Durian 2007", kd_text, s["katsuragi_durian"]),
        ("Stopping time", stopping_text, s["stopping_time"]),
    ):
        html, a, d = fn(arg)
        sections.append((title, html))
        agree_all += a
        disagree_all += d
    html, ok, bad = checks_text(s)
    sections.append(("Overlaps, stiffness and finite size", html))
    if s["not_at_rest"]:
        sections.append(
            (
                "Runs not at rest (left out of the fits)",
                "<ul class='bad'>"
                + "".join(
                    f"<li>{escape(x['label'])}, bed {x['replica']}: ended by {x['ended']} "
                    f"(least floor gap {x['floor_gap_d']:.3g} d_p)</li>"
                    for x in s["not_at_rest"]
                )
                + "</ul>",
            )
        )

    def listed(xs, none):
        return "; ".join(xs) if xs else none

    part.lead.append(
        "<b>Agrees with the laboratory laws</b>: "
        + listed(agree_all, "nothing")
        + ".<br><b>Disagrees</b>: "
        + listed([f"<span class='bad'>{x}</span>" for x in disagree_all], "nothing")
        + "."
    )
    part.lead.append(
        "<b>What the comparison rests on</b>: "
        + listed(ok, "")
        + ("; " if ok and bad else "")
        + listed([f"<span class='bad'>{x}</span>" for x in bad], "")
        + (
            "; the stiffness and finite-size checks were not run at this scale"
            if s["stiffness_check"].get("verdict") == "not run"
            else ""
        )
        + "."
    )
    part.sections = [dict(title=t, html=h) for t, h in sections]
    return beds.page(s, folder, f"Impact of a free intruder ({s['scale']})", [part])


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="a sphere dropped onto the bed against Uehara et al. and Katsuragi-Durian",
    ),
)
