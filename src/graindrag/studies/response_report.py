"""Report of the response study (issue 34): ``summary.json``, figures and ``report.html``.

What it computes, from the study folder alone (``report.write`` of the ``response``
study; missing runs are listed and left out of every number):

* **Steady reference per bed.** Each bed has steady references at the two ends of the
  ramps' Froude range. Between them F_steady(Fr) = F_lo + (F_hi - F_lo) g(Fr), g the
  shape of the standard answer study's ensemble steady law (its ``steady_table``,
  interpolated linearly in log Fr, ``added_mass.interpolated_steady``), normalised so
  that g(Fr_lo) = 0 and g(Fr_hi) = 1. A reference whose MSER start sits at its search limit
  (``experiment.steady_error``'s flag) is flagged and its bed left out of every number
  that needs F_steady. A second, *position-matched* reference takes each reference's
  drag at the same displacement (bin means over ``POSITION_BIN_D``, interpolated between
  bin centres) instead of its mean.
* **Model-free added mass** per |a|: at matched Fr (``FR_BINS`` bins over the ramps'
  common range) the accelerating and decelerating ramps of a bed give
  (F_acc - F_dec) / (2 |a|) (no reference needed: the steady drag cancels) and
  (F'_acc - F'_dec) / 2; per bed the mean over the bins, then the mean over beds with a
  t interval (n_beds - 1 degrees of freedom).
* **Response models** fitted to Delta F = F - F_steady(Fr(t)) on the ramp and hold
  samples, binned in travel since the ramp began (``TRAVEL_BIN_D``), weighted by the
  noise of a bin mean; their out-of-sample errors (fit on some beds, predict the others;
  and, separately, leave one |a| out) in units of that noise; parameters with jackknife
  intervals over beds; the one that predicts best chosen (a constant added mass only
  if it predicts as well within the uncertainty).
* The mobilised momentum (the extra drag split into the grains' momentum change and the
  floor's load), the momentum identity's residual per run, the depth and convergence
  parts, and the thesis's protocol.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from html import escape as _escape
from pathlib import Path

import numpy as np
from scipy import stats

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.experiment import steady_error
from graindrag.studies import added_mass, analysis
from graindrag.studies.base import Page
from graindrag.studies.collect import StudyFolder
from graindrag.studies.collect import run_report as _run_report
from graindrag.studies.report import (
    header,
    plain_log_ticks,
)
from graindrag.studies.report import plt as _plt
from graindrag.studies.report import public as _public
from graindrag.studies.report import save as _save
from graindrag.studies.report import table as _table

TRAVEL_BIN_D = 0.02  # travel bins of the fits and of the noise (intruder diameters)
SPLIT_BIN_D = 0.05  # travel bins of the momentum split and the figures
POSITION_BIN_D = 0.1  # the position-matched references' bins
FR_BINS = 8  # Froude bins of the model-free number over the ramps' range
THETA_GRID_D = np.geomspace(0.003, 3.0, 49)  # the models' length scales (D)
ANSWER_SUMMARY = (
    Path(__file__).resolve().parents[3] / "docs" / "studies" / "answer-standard" / "summary.json"
)
FINITE_SIZE_SUMMARY = ANSWER_SUMMARY.parents[1] / "finite-size-standard" / "summary.json"

NOISE_DEFINITION = (
    "the noise of a bin mean: per bed and reference, the steady part of the reference run "
    "(after its MSER-5 start) is cut into bins of the same travel width as the fits' "
    f"({TRAVEL_BIN_D:g} D) and the standard deviation of the bin means taken; pooled over "
    "beds (root mean square) at each end of the Froude range and interpolated linearly in "
    "Fr between them. An error in noise units is the root mean square over the predicted "
    "bins of (binned Delta F - binned prediction) / that noise at the bin's Fr: 1 is a "
    "prediction as good as the bin-to-bin noise within one steady run allows (not a "
    "run-to-run noise); F_steady's own error, an offset per bed, puts a floor above 1 "
    "(error_floor)"
)


# ------------------------------------------------------------------------- data


@dataclass
class Run:
    """One run's series and what the analyses need of its plan."""

    key: str
    label: str
    part: str
    replica: int
    kind: str
    acceleration: float
    fr0: float
    fr1: float
    cover_d: float
    D: float
    m_p_g: float
    m_disp: float  # phi rho_p V (kg)
    phi: float
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    fr: np.ndarray
    F: np.ndarray
    F_mom: np.ndarray
    F_floor: np.ndarray
    contacts: np.ndarray
    comoving: dict
    residual_worst: float
    P: np.ndarray = None  # the free grains' momentum along the motion (kg m/s)
    t0: float = 0.0  # ramp start and end (time since the motion began, s)
    t1: float = 0.0
    s0: float = 0.0  # and travel (m)
    s1: float = 0.0
    v0: float = 0.0
    v1: float = 0.0
    steady: dict = field(default_factory=dict)
    ds: object = None
    friction: float = math.nan  # the grains' friction coefficient

    @property
    def sigma(self):
        """Travel since the ramp began (m)."""
        return self.s - self.s0


def _run(e) -> Run:
    ds, sc, p = e.ds, e.scenario, e.params
    rr = _run_report(e)
    phi = (rr.get("bed") or {}).get("packing_fraction_bulk") or 0.6
    D = sc.intruder.diameter_m
    V = math.pi / 6 * D**3
    x = lambda name: (
        np.asarray(ds[name].values, float) if name in ds else np.full(ds.sizes["time"], np.nan)
    )
    com = {k: x(f"grains_comoving_{k}") for k in (10, 25, 50)}
    kind = p.get("kind", sc.motion.kind)
    r = Run(
        e.key,
        e.label,
        p.get("part", e.variant),
        int(p.get("replica", 0)),
        kind,
        float(p.get("acceleration", 0.0)),
        float(p.get("initial_froude", p.get("froude", 0))),
        float(p.get("final_froude", p.get("froude", 0))),
        float(p.get("cover_d", 0.0)),
        D,
        sc.grain_mass_kg * G,
        phi * sc.grains.density_kg_per_m3 * V,
        float(phi),
        x("time"),
        x("displacement_m"),
        x("vx_m_per_s"),
        x("froude"),
        x("drag_N"),
        x("drag_momentum_N"),
        x("drag_floor_N"),
        x("contacts"),
        com,
        float(ds.attrs.get("momentum_residual_worst", math.nan)),
        ds=ds,
        friction=float(sc.grains.friction),
        P=np.asarray(ds["grains_momentum_kg_m_per_s"].values[:, 0], float)
        if "grains_momentum_kg_m_per_s" in ds
        else None,
    )
    m = sc.motion
    if kind in ("accelerating", "decelerating"):
        r.t0 = m.lead_in_s()
        r.t1 = r.t0 + m.ramp_s()
        r.s0 = m.lead_in_m
        r.s1 = float(m.displacement(r.t1))
        r.v0, r.v1 = m.initial_velocity_m_per_s, m.final_velocity_m_per_s
    else:
        r.v0 = r.v1 = m.velocity_m_per_s
        sv = added_mass.steady_of(ds)
        err, inside = steady_error(ds["drag_star"].values)
        r.steady = dict(
            sv,
            flag_inside=bool(inside),
            relative_error=float(err),
            mean_N=sv["mean"] * r.m_p_g,
            se_N=sv["se"] * r.m_p_g,
        )
    return r


@dataclass
class Bed:
    replica: int
    refs: dict  # Fr -> Run
    ramps: list  # Runs
    fr_lo: float
    fr_hi: float

    def usable(self, strict: bool = True) -> bool:
        """Both references there and (``strict``) steady by ``experiment.steady_error``'s
        flag."""
        return all(
            fr in self.refs and (self.refs[fr].steady.get("flag_inside") or not strict)
            for fr in (self.fr_lo, self.fr_hi)
        )


def families(runs: list[Run], fr_range) -> dict:
    """The runs by family (the ramps part; the depth part per cover; the convergence
    part), each a dict replica -> Bed."""
    out = {}
    for r in runs:
        if r.part == "thesis":
            continue
        fam = ("depth", r.cover_d) if r.part == "depth" else (r.part, None)
        beds = out.setdefault(fam, {})
        b = beds.setdefault(r.replica, Bed(r.replica, {}, [], *fr_range))
        if r.kind == "steady":
            b.refs[r.fr0] = r
        else:
            b.ramps.append(r)
    return out


# ------------------------------------------------------------ steady reference


def steady_shape(fr_lo: float, fr_hi: float, path: Path = ANSWER_SUMMARY):
    """g(Fr) with g(fr_lo) = 0, g(fr_hi) = 1: the shape of the standard answer study's
    ensemble steady law (``steady_table``, interpolated linearly in log Fr and held at its
    end values outside it); linear in log Fr where that file is not there (said)."""
    info = dict(fr_lo=fr_lo, fr_hi=fr_hi)
    try:
        table = json.loads(Path(path).read_text())["steady_table"]
        fr = [r["froude"] for r in table]
        f = [r["fstar"]["mean"] for r in table]
        law = added_mass.interpolated_steady(fr, f)
        lo, hi = float(law(fr_lo)), float(law(fr_hi))
        if not hi != lo:
            raise ValueError("flat")
        info.update(
            source=str(Path(path).relative_to(Path(path).parents[3]))
            if len(Path(path).parents) > 3
            else str(path),
            table_froude=fr,
            table_fstar=f,
            law_at_ends=[lo, hi],
        )

        def g(x, law=law, lo=lo, hi=hi):
            return (law(x) - lo) / (hi - lo)
    except (OSError, KeyError, ValueError):
        info.update(source="fallback: linear in log Fr (the answer study's summary.json not found)")

        def g(x):
            return np.log(np.clip(np.asarray(x, float), 1e-12, None) / fr_lo) / math.log(
                fr_hi / fr_lo
            )

    info["rule"] = (
        "F_steady(Fr) = F_lo + (F_hi - F_lo) g(Fr) per bed, F_lo and F_hi the "
        "bed's steady references (MSER-5 steady means) at Fr "
        f"{fr_lo:g} and {fr_hi:g}, g the shape of the standard answer study's "
        "ensemble steady law (its 45 x 37.5 d_p bed and materials are the standard "
        "scale's, its beds 0-2 the same seeds; at another scale only the shape is "
        "borrowed) interpolated linearly in log Fr, g(Fr_lo) = 0, g(Fr_hi) = 1"
    )
    xs = np.linspace(fr_lo, fr_hi, 9)
    info["g_on_range"] = [[float(a), float(b)] for a, b in zip(xs, g(xs))]
    return g, info


def _profile(ref: Run, col: np.ndarray, width_m: float):
    """The reference's column as a function of displacement: bin means over ``width_m``
    (from the start of the run), interpolated between bin centres, held at the ends."""
    k = np.floor(ref.s / width_m).astype(int)
    n = np.bincount(k)
    tot = np.bincount(k, weights=col)
    ok = n > 0
    c = (np.arange(len(n)) + 0.5)[ok] * width_m
    m = tot[ok] / n[ok]
    return lambda s: np.interp(s, c, m)


class Reference:
    """A bed's F_steady(Fr) (mean references) and F_steady(Fr, s) (position-matched), of
    the drag and of its two parts."""

    def __init__(self, bed: Bed, g):
        self.bed, self.g = bed, g
        lo, hi = bed.refs[bed.fr_lo], bed.refs[bed.fr_hi]
        self.F_lo, self.F_hi = lo.steady["mean_N"], hi.steady["mean_N"]
        self.se_lo = float(lo.steady.get("se_N", 0.0) or 0.0)
        self.se_hi = float(hi.steady.get("se_N", 0.0) or 0.0)
        w = POSITION_BIN_D * lo.D
        self.pos = {
            name: (_profile(lo, getattr(lo, name), w), _profile(hi, getattr(hi, name), w))
            for name in ("F", "F_mom", "F_floor")
        }
        self.mean_parts = {
            name: (
                _steady_part_mean(lo, getattr(lo, name)),
                _steady_part_mean(hi, getattr(hi, name)),
            )
            for name in ("F", "F_mom", "F_floor")
        }

    def __call__(self, fr):
        return self.F_lo + (self.F_hi - self.F_lo) * self.g(fr)

    def se(self, fr):
        """The standard error of F_steady(Fr) from its two references' (independent runs):
        sqrt(((1 - g) se_lo)^2 + (g se_hi)^2): one offset shared by every sample of a bed
        at that Fr."""
        g = np.asarray(self.g(fr), float)
        return np.sqrt(((1 - g) * self.se_lo) ** 2 + (g * self.se_hi) ** 2)

    def at(self, fr, s, name="F"):
        plo, phi_ = self.pos[name]
        a, b = plo(s), phi_(s)
        return a + (b - a) * self.g(fr)


def _steady_part_mean(ref: Run, col):
    i = ref.steady.get("start_index", 0)
    return float(np.nanmean(col[i:]))


def position_variation(bed: Bed) -> dict:
    """How far each reference's drag varies with position (bins of POSITION_BIN_D over its
    steady part: the rms of bin mean / mean - 1) and the correlation of the two references'
    profiles at the same positions (a shared packing makes it positive)."""
    out, prof = {}, {}
    for fr in (bed.fr_lo, bed.fr_hi):
        r = bed.refs[fr]
        i = r.steady.get("start_index", 0)
        w = POSITION_BIN_D * r.D
        k = np.floor(r.s[i:] / w).astype(int)
        n = np.bincount(k)
        m = np.bincount(k, weights=r.F[i:])
        ok = n >= 2
        means = m[ok] / n[ok]
        prof[fr] = dict(zip(np.nonzero(ok)[0], means))
        out[str(fr)] = dict(
            rms_fraction=float(np.std(means) / np.mean(means)) if len(means) > 1 else math.nan,
            bins=int(ok.sum()),
        )
    common = sorted(set(prof[bed.fr_lo]) & set(prof[bed.fr_hi]))
    corr = math.nan
    if len(common) >= 3:
        a = np.array([prof[bed.fr_lo][k] for k in common])
        b = np.array([prof[bed.fr_hi][k] for k in common])
        corr = float(np.corrcoef(a, b)[0, 1])
    out["correlation"] = corr
    out["common_bins"] = len(common)
    return out


def noise_of(beds: list[Bed], width_D: float = TRAVEL_BIN_D) -> dict:
    """The noise of a bin mean of the drag (see NOISE_DEFINITION) at each end of the Froude
    range, and ``at(fr)``."""
    ends = {}
    for fr in (beds[0].fr_lo, beds[0].fr_hi):
        per = []
        for b in beds:
            r = b.refs[fr]
            i = r.steady.get("start_index", 0)
            k = np.floor(r.s[i:] / (width_D * r.D)).astype(int)
            n = np.bincount(k)
            m = np.bincount(k, weights=r.F[i:])
            ok = n > 0
            if ok.sum() >= 3:
                per.append(float(np.std(m[ok] / n[ok], ddof=1)))
        ends[fr] = float(np.sqrt(np.mean(np.square(per)))) if per else math.nan
    frs = sorted(ends)
    vals = [ends[f] for f in frs]
    if not np.all(np.isfinite(vals)):
        fill = np.nanmean(vals) if np.isfinite(vals).any() else 1.0
        vals = [v if np.isfinite(v) else fill for v in vals]
    mpg = beds[0].refs[frs[0]].m_p_g
    return dict(
        width_D=width_D,
        at_ends_N={str(f): ends[f] for f in frs},
        at_ends_m_p_g={str(f): ends[f] / mpg for f in frs},
        at=lambda fr, frs=frs, vals=vals: np.interp(fr, frs, vals),
        definition=NOISE_DEFINITION,
    )


# ---------------------------------------------------------------- statistics


def t_interval(values) -> dict:
    """Mean of independent values (beds) with its standard error and the 95 % t interval
    (n - 1 degrees of freedom); no interval from fewer than two."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    n = len(v)
    if n == 0:
        return dict(mean=math.nan, se=math.nan, n=0, ci95=[math.nan, math.nan])
    if n == 1:
        return dict(mean=float(v[0]), se=math.nan, n=1, ci95=[math.nan, math.nan])
    se = float(v.std(ddof=1) / math.sqrt(n))
    t = float(stats.t.ppf(0.975, n - 1))
    return dict(
        mean=float(v.mean()),
        se=se,
        n=n,
        t=t,
        ci95=[float(v.mean() - t * se), float(v.mean() + t * se)],
    )


def paired(diffs) -> dict:
    """A paired test over beds of per-bed differences (``{bed: difference}`` or a list):
    the mean, its standard error, t = mean / se and the two-sided p of Student's t with
    n - 1 degrees of freedom, the 95 % t interval, and how many beds share the mean's
    sign."""
    per = dict(diffs) if isinstance(diffs, dict) else dict(enumerate(diffs))
    per = {k: float(v) for k, v in per.items() if v is not None and np.isfinite(v)}
    ti = t_interval(per.values())
    out = dict(ti, per_bed=per, t_stat=math.nan, p=math.nan, same_sign=0)
    n, se = ti["n"], ti["se"]
    if n >= 2 and np.isfinite(se):
        if se > 0:
            ts = ti["mean"] / se
        else:  # identical differences: none, or one the beds all share exactly
            ts = 0.0 if ti["mean"] == 0 else math.copysign(math.inf, ti["mean"])
        out["t_stat"] = float(ts)
        out["p"] = float(2 * stats.t.sf(abs(ts), n - 1)) if np.isfinite(ts) else 0.0
    if n:
        out["same_sign"] = int(sum(np.sign(v) == np.sign(ti["mean"]) for v in per.values()))
    return out


def welch(a, b) -> dict:
    """Welch's t test of two independent samples (beds): the difference of means b - a, its
    standard error, Welch-Satterthwaite degrees of freedom and the two-sided p; None below
    two values in either."""
    a = np.asarray([x for x in a if x is not None and np.isfinite(x)], float)
    b = np.asarray([x for x in b if x is not None and np.isfinite(x)], float)
    if len(a) < 2 or len(b) < 2:
        return None
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = math.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1)) if se > 0 else math.inf
    ts = (b.mean() - a.mean()) / se if se > 0 else math.inf
    return dict(
        difference=float(b.mean() - a.mean()),
        se=float(se),
        t_stat=float(ts),
        dof=float(dof),
        p=float(2 * stats.t.sf(abs(ts), dof)),
        n=[len(a), len(b)],
    )


def holm(ps: list) -> list:
    """Holm-Bonferroni adjusted p values (same order)."""
    order = np.argsort(ps)
    m = len(ps)
    adj, run = [math.nan] * m, 0.0
    for rank, i in enumerate(order):
        if not np.isfinite(ps[i]):
            continue
        run = max(run, min(1.0, (m - rank) * ps[i]))
        adj[i] = float(run)
    return adj


def _bin_means(idx, values, nbins):
    n = np.bincount(idx, minlength=nbins)
    s = np.bincount(idx, weights=values, minlength=nbins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return s / n, n


# ---------------------------------------------------------- model-free number


def model_free(beds: list[Bed], refs: dict, position: bool = False) -> dict:
    """Per |a|: (F_acc - F_dec) / (2 |a|) in phi rho_p V at matched Fr (FR_BINS bins over
    the common range; ramp samples only) and (F'_acc - F'_dec) / 2, per bed the mean over
    the bins, then over beds (t interval). F' needs the bed's F_steady (``refs``, mean or
    ``position``-matched); the mass needs none."""
    mags = sorted({abs(r.acceleration) for b in beds for r in b.ramps})
    out = {}
    for mag in mags:
        per_bed, per_bed_fp, bins = {}, {}, {}
        edges = None
        for b in beds:
            acc = [r for r in b.ramps if r.acceleration == mag]
            dec = [r for r in b.ramps if r.acceleration == -mag]
            if not acc or not dec:
                continue
            acc, dec = acc[0], dec[0]
            lo, hi = sorted((acc.fr0, acc.fr1))
            edges = np.linspace(lo, hi, FR_BINS + 1)
            ref = refs.get(b.replica)
            vals, fps = [], []
            for k in range(FR_BINS):
                parts = []
                for r in (acc, dec):
                    m = (r.t > r.t0) & (r.t <= r.t1) & (r.fr >= edges[k]) & (r.fr < edges[k + 1])
                    if m.sum() < 2:
                        break
                    fs = (
                        (ref.at(r.fr[m], r.s[m]) if position else ref(r.fr[m]))
                        if ref is not None
                        else None
                    )
                    parts.append(
                        (r.F[m].mean(), (r.F[m] / fs).mean() if fs is not None else math.nan)
                    )
                if len(parts) < 2:
                    continue
                m_k = (parts[0][0] - parts[1][0]) / (2 * mag) / acc.m_disp
                fp_k = (parts[0][1] - parts[1][1]) / 2
                vals.append(m_k)
                fps.append(fp_k)
                bins.setdefault(k, []).append((m_k, fp_k))
            if vals:
                per_bed[b.replica] = float(np.mean(vals))
                if ref is not None:
                    per_bed_fp[b.replica] = float(np.mean(fps))
        if not per_bed:
            continue
        by_fr = []
        for k in sorted(bins):
            ms, fps = zip(*bins[k])
            by_fr.append(
                dict(
                    froude=[float(edges[k]), float(edges[k + 1])],
                    mass=t_interval(ms),
                    f_prime_half_difference=t_interval(fps),
                )
            )
        out[float(mag)] = dict(
            mass=dict(**t_interval(per_bed.values()), per_bed=per_bed),
            f_prime_half_difference=dict(**t_interval(per_bed_fp.values()), per_bed=per_bed_fp),
            by_froude=by_fr,
            a_over_g=float(mag / G),
        )
    return out


# ---------------------------------------------------------------- the models

MODELS = {
    "constant": dict(
        label="constant added mass", formula="Delta F = m_a a(t)", params=["m_a"], theta=None
    ),
    "mobilised": dict(
        label="mobilised mass building with travel",
        formula="Delta F = m (1 - exp(-s / l)) a(t), s the travel since the ramp began",
        params=["m"],
        theta="l_D",
    ),
    "mobilised_momentum": dict(
        label="mobilised momentum",
        formula="Delta F = d/dt [M(s) (v - v0)], M(s) = m (1 - exp(-s / l))",
        params=["m"],
        theta="l_D",
    ),
    "memory_travel": dict(
        label="linear memory kernel in travel",
        formula="Delta F(s) = m_0 a(s) + (m_1 / l) int exp(-(s - s') / l) a(s') ds'",
        params=["m_0", "m_1"],
        theta="l_D",
    ),
    "memory_time": dict(
        label="linear memory kernel in time",
        formula="Delta F(t) = m_0 a(t) + (m_1 / tau) int exp(-(t - t') / tau) a(t') dt'",
        params=["m_0", "m_1"],
        theta="tau_s",
    ),
    "asymmetric_memory": dict(
        label="memory kernel in travel, separate for acceleration and deceleration",
        formula="the travel kernel's m_0, m_1 separately for a > 0 (m_0+, m_1+) and a < 0 "
        "(m_0-, m_1-), one l",
        params=["m_0+", "m_1+", "m_0-", "m_1-"],
        theta="l_D",
    ),
    "quadratic": dict(
        label="added mass with an |a| a term",
        formula="Delta F = (m_a + c |a| / g) a(t)",
        params=["m_a", "c"],
        theta=None,
    ),
}
CONSTANT = "constant"


def _kernel(x, x0, x1, a, scale):
    """(1/scale) int_{x0}^{min(x, x1)} exp(-(x - x')/scale) a dx' for a constant a on
    [x0, x1]: 0 before x0, a (1 - exp(-(x - x0)/scale)) on the ramp, and
    a (exp(-(x - x1)/scale) - exp(-(x - x0)/scale)) after it."""
    out = np.zeros_like(x)
    on = (x > x0) & (x <= x1)
    out[on] = a * (1 - np.exp(-(x[on] - x0) / scale))
    after = x > x1
    out[after] = a * (np.exp(-(x[after] - x1) / scale) - np.exp(-(x[after] - x0) / scale))
    return out


def basis(r: Run, model: str, theta: float | None) -> np.ndarray:
    """The model's columns at every sample of a run (N per phi rho_p V of amplitude):
    Delta F = columns @ amplitudes."""
    a_t = np.where((r.t > r.t0) & (r.t <= r.t1), r.acceleration, 0.0)
    sig = np.clip(r.sigma, 0.0, None)
    md = r.m_disp
    if model == CONSTANT:
        cols = [a_t]
    elif model == "quadratic":
        cols = [a_t, a_t * np.abs(a_t) / G]
    elif model == "mobilised":
        cols = [a_t * (1 - np.exp(-sig / (theta * r.D)))]
    elif model == "mobilised_momentum":
        l = theta * r.D
        cols = [a_t * (1 - np.exp(-sig / l)) + np.exp(-sig / l) * r.v * (r.v - r.v0) / l]
    elif model in ("memory_travel", "asymmetric_memory"):
        k = _kernel(r.s, r.s0, r.s1, r.acceleration, theta * r.D)
        cols = [a_t, k]
        if model == "asymmetric_memory":
            z = np.zeros_like(a_t)
            cols = cols + [z, z] if r.acceleration > 0 else [z, z] + cols
    elif model == "memory_time":
        cols = [a_t, _kernel(r.t, r.t0, r.t1, r.acceleration, theta)]
    else:
        raise KeyError(model)
    return md * np.column_stack(cols)


class Fitter:
    """The models on a set of ramp runs, binned in travel since the ramp began; what is
    fitted and predicted is the bin mean of Delta F = F - F_steady (``position``: the
    position-matched reference), weighted by 1 / noise^2 of the bin."""

    def __init__(
        self,
        beds: list[Bed],
        refs: dict,
        noise,
        position: bool = False,
        width_D: float = TRAVEL_BIN_D,
    ):
        self.runs = [r for b in beds for r in b.ramps if b.replica in refs]
        self.noise, self.width = noise, width_D
        self.data, self._cache = {}, {}
        v = [r.v0 for r in self.runs] + [r.v1 for r in self.runs]
        self.v_ref = float(np.sqrt(min(v) * max(v))) if v else 1.0
        self.D = self.runs[0].D if self.runs else 1.0
        for r in self.runs:
            ref = refs[r.replica]
            keep = r.sigma >= 0
            idx = np.floor(r.sigma[keep] / (width_D * r.D)).astype(int)
            nb = int(idx.max()) + 1 if len(idx) else 0
            fs = ref.at(r.fr[keep], r.s[keep]) if position else ref(r.fr[keep])
            y, n = _bin_means(idx, r.F[keep] - fs, nb)
            frb, _ = _bin_means(idx, r.fr[keep], nb)
            fsb, _ = _bin_means(idx, fs, nb)
            onb, _ = _bin_means(idx, (r.t[keep] <= r.t1).astype(float), nb)
            ok = n > 0
            self.data[r.key] = dict(
                keep=keep,
                idx=idx,
                nb=nb,
                ok=ok,
                y=y[ok],
                fr=frb[ok],
                fs=fsb[ok],
                sigma=(np.arange(nb)[ok] + 0.5) * width_D,
                noise=noise(frb[ok]),
                on_ramp=onb[ok] >= 0.5,
                fs_se=ref.se(frb[ok]),
                run=r,
            )

    def thetas(self, model):
        t = MODELS[model]["theta"]
        if t is None:
            return [None]
        if t == "tau_s":
            return list(THETA_GRID_D * self.D / self.v_ref)
        return list(THETA_GRID_D)

    def binned_basis(self, r: Run, model, theta):
        key = (r.key, model, theta)
        if key not in self._cache:
            d = self.data[r.key]
            X = basis(r, model, theta)[d["keep"]]
            cols = [_bin_means(d["idx"], X[:, j], d["nb"])[0][d["ok"]] for j in range(X.shape[1])]
            self._cache[key] = np.column_stack(cols)
        return self._cache[key]

    def fit(self, model, runs) -> dict:
        """Least squares over the bins of ``runs`` (weighted by 1 / noise^2) of the
        amplitudes at each length or time scale of the grid; the scale with the least
        residual (``at_edge``: at an end of the grid)."""
        best = None
        runs = [r for r in runs if len(self.data[r.key]["y"])]
        if not runs:
            return None
        for th in self.thetas(model):
            X = np.vstack(
                [self.binned_basis(r, model, th) / self.data[r.key]["noise"][:, None] for r in runs]
            )
            y = np.concatenate([self.data[r.key]["y"] / self.data[r.key]["noise"] for r in runs])
            if not len(y):
                return None
            c, *_ = np.linalg.lstsq(X, y, rcond=None)
            sse = float(np.sum((y - X @ c) ** 2))
            if best is None or sse < best["sse"] - 1e-12 * abs(sse):
                best = dict(coef=c, theta=th, sse=sse, n=len(y))
        grid = self.thetas(model)
        best["at_edge"] = best["theta"] is not None and best["theta"] in (grid[0], grid[-1])
        return best

    def predict(self, model, fit, r: Run) -> np.ndarray:
        return self.binned_basis(r, model, fit["theta"]) @ fit["coef"]

    def residuals(self, model, fit, runs) -> dict:
        """(binned Delta F - binned prediction) / noise per run key (fit None: Delta F = 0)."""
        out = {}
        for r in runs:
            d = self.data[r.key]
            p = self.predict(model, fit, r) if fit is not None else 0.0
            out[r.key] = (d["y"] - p) / d["noise"]
        return out

    def params(self, model, fit) -> dict:
        names = MODELS[model]["params"]
        out = {n: float(c) for n, c in zip(names, fit["coef"])}
        t = MODELS[model]["theta"]
        if t is not None:
            out[t] = float(fit["theta"])
        return out


def _rms(res_list) -> float:
    x = np.concatenate([np.asarray(v, float) for v in res_list]) if res_list else np.array([])
    return float(np.sqrt(np.mean(x**2))) if len(x) else math.nan


def bed_folds(replicas) -> list[tuple[list, list]]:
    """Fit on the rest, predict ``k`` beds: every set of k = max(1, round(n / 3)) beds held
    out (6 beds: the 15 pairs; 2 beds: 1-vs-1 both ways)."""
    reps = sorted(replicas)
    if len(reps) < 2:
        return []
    k = max(1, round(len(reps) / 3))
    return [
        ([b for b in reps if b not in test], list(test)) for test in itertools.combinations(reps, k)
    ]


def magnitude_folds(mags) -> list[tuple[list, float]]:
    """Leave one |a| out: fit on the others, predict it."""
    mags = sorted(mags)
    if len(mags) < 2:
        return []
    return [([m for m in mags if m != test], test) for test in mags]


def _rms_parts(pairs, fitter: "Fitter") -> dict:
    """The rms of (key, residuals) pairs over all bins, over the ramp bins (most of the bin's
    samples on the ramp) and over the hold bins (after it), with the bin counts."""
    out = {}
    for part in ("all", "ramp", "hold"):
        xs = []
        for key, res in pairs:
            res = np.asarray(res, float)
            on = fitter.data[key]["on_ramp"]
            xs.append(res if part == "all" else res[on] if part == "ramp" else res[~on])
        out[part] = _rms(xs)
        out[f"bins_{part}"] = int(sum(len(x) for x in xs))
    return out


def _errors_by_bed(per_bed_pairs, fitter) -> dict:
    """Per bed: its error (rms over its predicted bins) overall, on the ramp bins and on the
    hold bins."""
    out = {"all": {}, "ramp": {}, "hold": {}}
    for b, pairs in per_bed_pairs.items():
        if pairs:
            e = _rms_parts(pairs, fitter)
            for part in out:
                out[part][b] = e[part]
    return out


def compare_models(fitter: Fitter, models=None, linearity: dict | None = None) -> dict:
    """Every model's parameters (fit on all beds; jackknife 95 % intervals over beds), its
    in-sample error and its out-of-sample errors in noise units (bed folds; leave one |a|
    out), each over all bins, the ramp bins and the hold bins, the paired differences over
    beds from the best model, and the chosen one (``choose``; ``linearity``: the model-free
    number's test of an added mass linear in a, ``linearity``)."""
    models = list(models or MODELS)
    runs = fitter.runs
    reps = sorted({r.replica for r in runs})
    mags = sorted({abs(r.acceleration) for r in runs})
    folds, mfolds = bed_folds(reps), magnitude_folds(mags)
    out = {}
    null = {}
    for name in ["none"] + models:
        model = None if name == "none" else name
        row = dict(
            label="no response (Delta F = 0)" if model is None else MODELS[name]["label"],
            formula="Delta F = 0" if model is None else MODELS[name]["formula"],
        )
        full = fitter.fit(model, runs) if model else None
        if model:
            row["params"] = fitter.params(model, full)
            row["theta_at_grid_edge"] = bool(full["at_edge"])
            ins = _rms_parts(list(fitter.residuals(model, full, runs).items()), fitter)
            row["in_sample_error"] = ins["all"]
            row["in_sample_error_ramp"] = ins["ramp"]
            row["in_sample_error_hold"] = ins["hold"]
            row["parameters"] = _jackknife(fitter, model, runs, reps, row["params"])
        # bed folds
        per_bed_res, fold_rows = {b: [] for b in reps}, []
        for train, test in folds:
            tr = [r for r in runs if r.replica in train]
            te = [r for r in runs if r.replica in test]
            if not tr or not te:
                continue
            f = fitter.fit(model, tr) if model else None
            res = fitter.residuals(model, f, te)
            for r in te:
                per_bed_res[r.replica].append((r.key, res[r.key]))
            e = _rms_parts(list(res.items()), fitter)
            fold_rows.append(
                dict(
                    train=train,
                    test=test,
                    error=e["all"],
                    error_ramp=e["ramp"],
                    error_hold=e["hold"],
                    params=fitter.params(model, f) if model else None,
                )
            )
        eb = _errors_by_bed(per_bed_res, fitter)
        tot = _rms_parts([p for v in per_bed_res.values() for p in v], fitter)
        row["bed_folds"] = dict(
            error=tot["all"],
            error_ramp=tot["ramp"],
            error_hold=tot["hold"],
            bins_ramp=tot["bins_ramp"],
            bins_hold=tot["bins_hold"],
            se=t_interval(eb["all"].values())["se"],
            per_bed=eb["all"],
            per_bed_ramp=eb["ramp"],
            per_bed_hold=eb["hold"],
            folds=fold_rows,
            n_folds=len(folds),
        )
        # leave one |a| out
        mrows, mres = [], []
        per_bed_m = {b: [] for b in reps}
        for train, test in mfolds:
            tr = [r for r in runs if abs(r.acceleration) in train]
            te = [r for r in runs if abs(r.acceleration) == test]
            if not tr or not te:
                continue
            f = fitter.fit(model, tr) if model else None
            res = fitter.residuals(model, f, te)
            mres += list(res.items())
            for r in te:
                per_bed_m[r.replica].append((r.key, res[r.key]))
            e = _rms_parts(list(res.items()), fitter)
            mrows.append(
                dict(
                    train=train,
                    test=test,
                    error=e["all"],
                    error_ramp=e["ramp"],
                    error_hold=e["hold"],
                    params=fitter.params(model, f) if model else None,
                )
            )
        em = _errors_by_bed(per_bed_m, fitter)
        tot = _rms_parts(mres, fitter)
        row["magnitude_folds"] = dict(
            error=tot["all"],
            error_ramp=tot["ramp"],
            error_hold=tot["hold"],
            per_bed=em["all"],
            per_bed_ramp=em["ramp"],
            folds=mrows,
            n_folds=len(mfolds),
        )
        (null if model is None else out)[name] = row
    choice = choose(out, null.get("none"), linearity)
    for name, row in out.items():
        row["chosen"] = name == choice["chosen"]
    on = np.concatenate([fitter.data[r.key]["on_ramp"] for r in runs]) if runs else np.array([])
    floor = error_floor(fitter)
    return dict(
        models=out,
        no_response=null["none"],
        selection=choice,
        n_beds=len(reps),
        magnitudes=mags,
        validity=_validity(fitter),
        bins=dict(
            ramp=int(on.sum()),
            hold=int((~on).sum()) if len(on) else 0,
            hold_fraction=float(np.mean(~on)) if len(on) else math.nan,
            rule="a bin is a ramp bin when most of its samples are on the ramp "
            "(t <= the ramp's end), a hold bin otherwise",
        ),
        error_floor=floor,
        fitted_on="Delta F = F - F_steady(Fr(t)) on the ramp and hold samples, bin "
        f"means over {fitter.width:g} D of travel since the ramp began, "
        "weighted by 1 / noise^2 of the bin",
        folds=dict(
            beds=[dict(train=a, test=b) for a, b in folds],
            magnitudes=[dict(train=a, test=b) for a, b in mfolds],
        ),
    )


def error_floor(fitter: Fitter) -> dict:
    """The error in noise units that even the true law would give: the bin's own noise (1)
    and F_steady's error (its two references' standard errors, one offset per bed and Fr
    that the law cannot absorb), sqrt(1 + mean((se_F_steady / noise)^2)) over the bins
    (all, ramp, hold)."""
    out = {}
    for part in ("all", "ramp", "hold"):
        z = []
        for r in fitter.runs:
            d = fitter.data[r.key]
            m = (
                np.ones_like(d["on_ramp"])
                if part == "all"
                else d["on_ramp"]
                if part == "ramp"
                else ~d["on_ramp"]
            )
            z.append((d["fs_se"] / d["noise"])[m])
        z = np.concatenate(z) if z else np.array([])
        out[part] = float(np.sqrt(1 + np.mean(z**2))) if len(z) else math.nan
    mpg = fitter.runs[0].m_p_g if fitter.runs else 1.0
    ses = (
        np.concatenate([fitter.data[r.key]["fs_se"] for r in fitter.runs]) / mpg
        if fitter.runs
        else []
    )
    out["f_steady_se_m_p_g"] = [float(np.min(ses)), float(np.max(ses))] if len(ses) else None
    out["rule"] = (
        "sqrt(1 + mean over the bins of (SE of F_steady at the bin's Fr / the bin noise)^2): "
        "the bin-to-bin noise (1) plus F_steady's error, a per-bed offset the law cannot "
        "absorb (the fits' own parameter errors add more out of sample)"
    )
    return out


_DERIVED = {  # derived parameters reported with their jackknife intervals
    "memory_travel": {"m_0+m_1": ("m_0", "m_1")},
    "memory_time": {"m_0+m_1": ("m_0", "m_1")},
    "asymmetric_memory": {"m_0+ + m_1+": ("m_0+", "m_1+"), "m_0- + m_1-": ("m_0-", "m_1-")},
}


def _jackknife(fitter, model, runs, reps, full) -> dict:
    """Per parameter: the fit on all beds, and the jackknife over beds (leave one bed out):
    SE = sqrt((n-1)/n sum (x_i - mean)^2), interval value +- t(0.975, n-1) SE (length
    scales in log); sums of amplitudes (``_DERIVED``: the long-ramp mass m_0 + m_1) the
    same way. ``at_grid_edge``: how many leave-one-out fits put the length or time scale
    at an end of its grid."""
    per, edges = [], 0
    for b in reps:
        rest = [r for r in runs if r.replica != b]
        if rest and len(reps) > 1:
            f = fitter.fit(model, rest)
            per.append(fitter.params(model, f))
            edges += bool(f["at_edge"])
    full = dict(full)
    for k, (p1, p2) in _DERIVED.get(model, {}).items():
        full[k] = full[p1] + full[p2]
        for p in per:
            p[k] = p[p1] + p[p2]
    out = {}
    n = len(per)
    for k, v in full.items():
        log = k in ("l_D", "tau_s")
        xs = np.array([p[k] for p in per], float)
        if n < 2:
            out[k] = dict(value=v, ci95=[math.nan, math.nan], se=math.nan, jackknife=list(xs))
            continue
        z = np.log(xs) if log else xs
        se = math.sqrt((n - 1) / n * float(np.sum((z - z.mean()) ** 2)))
        t = float(stats.t.ppf(0.975, n - 1))
        c = math.log(v) if log else v
        lo, hi = c - t * se, c + t * se
        out[k] = dict(
            value=v,
            se=se if not log else math.nan,
            se_log=se if log else None,
            ci95=[math.exp(lo), math.exp(hi)] if log else [lo, hi],
            jackknife=[float(x) for x in xs],
        )
        if log:
            out[k]["jackknife_at_grid_edge"] = edges
    return out


P_TEST = 0.05  # the level of every test the selection applies


def choose(models: dict, null: dict | None = None, linearity: dict | None = None) -> dict:
    """The response law (``rule`` says it in words, as applied):

    1. the bed folds test whether a response exists: no response minus the best model
       (each bed's error the rms over the folds that predict it), paired over beds
       (Student's t, n - 1 dof);
    2. every model minus the best, paired the same way: a model whose excess is not
       significant (p >= P_TEST) is not separated from the best by the bed folds;
    3. a constant added mass is kept only if nothing rejects it: not the model-free test
       of an added mass linear in a (``linearity``), nor a significant excess (paired over
       beds) over the best in the bed folds or leaving one |a| out;
    4. otherwise, among the other laws the bed folds do not separate from the best, the
       one with the smallest leave-one-|a|-out error (the bed folds' where there is one
       |a|) and every law whose excess over it is not significant (paired over beds): of
       these the one with the fewest parameters (then the smallest error); listed beside
       it, the models no paired test separates from it."""
    if not models:
        return dict(chosen=None, rule="no models")

    def err(row, what):
        return row[what]["error"]

    scored = {k: err(v, "bed_folds") for k, v in models.items() if np.isfinite(err(v, "bed_folds"))}
    mscored = {
        k: err(v, "magnitude_folds")
        for k, v in models.items()
        if np.isfinite(err(v, "magnitude_folds"))
    }
    if not scored and not mscored:
        return dict(chosen=None, rule="no out-of-sample error (fewer than 2 beds and 2 |a|)")
    by = "bed folds" if scored else "leave one |a| out"
    rows = dict(models, **({"none": null} if null else {}))

    def vs(k, ref, what):
        pk, pb = rows[k][what]["per_bed"], rows[ref][what]["per_bed"]
        return paired({b: pk[b] - pb[b] for b in pk if b in pb})

    def significant(d):
        return bool(np.isfinite(d["p"]) and d["p"] < P_TEST and d["mean"] > 0)

    best = min(scored, key=scored.get) if scored else min(mscored, key=mscored.get)
    best_mag = min(mscored, key=mscored.get) if mscored else None
    paired_bed = {k: vs(k, best, "bed_folds") for k in rows if scored} if scored else {}
    paired_mag = {k: vs(k, best_mag, "magnitude_folds") for k in rows} if best_mag else {}
    response = paired_bed.get("none")
    not_separated = [
        k
        for k in models
        if k == best or not significant(paired_bed.get(k, {"p": math.nan, "mean": 0}))
    ]
    reasons = []
    if CONSTANT in models:
        if linearity and linearity.get("rejects_constant"):
            reasons.append("the model-free test rejects an added mass linear in a")
        if CONSTANT != best and significant(paired_bed.get(CONSTANT, {"p": math.nan, "mean": 0})):
            reasons.append("its bed-fold excess over the best is significant")
        if best_mag and CONSTANT != best_mag and significant(paired_mag[CONSTANT]):
            reasons.append("its leave-one-|a|-out excess over the best is significant")

    def n_par(k):
        return len(MODELS[k]["params"]) + (MODELS[k]["theta"] is not None)

    what = "magnitude_folds" if mscored else "bed_folds"
    errs = mscored or scored
    cands = [k for k in not_separated if k != CONSTANT] or [k for k in models if k != CONSTANT]
    best_pred = min(cands, key=errs.get) if cands else None
    close = [k for k in cands if k == best_pred or not significant(vs(k, best_pred, what))]
    if CONSTANT in models and not reasons:
        chosen = CONSTANT
    else:
        chosen = min(close, key=lambda k: (n_par(k), errs[k]))
    beside = []
    for k in models:
        if k == chosen:
            continue
        d1 = vs(k, chosen, "bed_folds") if scored else None
        d2 = vs(k, chosen, "magnitude_folds") if mscored else None
        sep = (d1 is not None and significant(d1)) or (d2 is not None and significant(d2))
        if not sep and not (k == CONSTANT and reasons):
            beside.append(k)

    # the former one-standard-error bookkeeping, kept (its meaning as computed): models
    # whose mean per-bed excess over the best is no larger than its standard error
    within = [
        k
        for k in scored
        if k == best
        or (np.isfinite(paired_bed[k]["se"]) and paired_bed[k]["mean"] <= paired_bed[k]["se"])
    ]
    diff = dict(mean=math.nan, se=math.nan)
    if CONSTANT in scored and best != CONSTANT:
        d = paired_bed[CONSTANT]
        diff = dict(
            mean=scored[CONSTANT] - scored[best],
            se=d["se"],
            per_bed_mean=d["mean"],
            n=d["n"],
            t_stat=d["t_stat"],
            p=d["p"],
        )
    return dict(
        chosen=chosen,
        smallest_error=best,
        by=by,
        response_exists=dict(
            none_minus_best=response,
            established=bool(response is not None and significant(response)),
        ),
        paired_vs_best=paired_bed,
        paired_vs_best_magnitude=paired_mag,
        best_by_magnitude_folds=best_mag,
        not_separated_by_bed_folds=not_separated,
        bed_folds_separate_laws=len([k for k in not_separated if k in models]) <= 1,
        constant_rejected_by=reasons,
        best_predictor=best_pred,
        not_separated_from_best_predictor=close,
        parameters_counted={k: n_par(k) for k in models},
        not_separated_from_chosen=beside,
        within_one_se_of_best=within,
        simplest_within_one_se=min(within, key=lambda k: (n_par(k), scored[k])) if within else None,
        constant_minus_best=diff,
        chosen_magnitude_fold_error=models[chosen]["magnitude_folds"]["error"],
        level=P_TEST,
        rule=(
            "(1) the bed folds test whether a response exists: no response minus the model "
            "with the smallest bed-fold error, per-bed errors paired over beds (Student's t, "
            "n_beds - 1 dof); (2) each model minus that best, paired the same way: an excess "
            f"with p >= {P_TEST:g} does not separate a model from the best; (3) a constant "
            "added mass is kept only if nothing rejects it: neither the model-free test of "
            "an added mass linear in a (pairs of |a| paired over beds, Holm-adjusted) nor a significant paired excess over the best in the bed folds or "
            "leaving one |a| out; (4) otherwise, among the other laws that the bed folds do "
            "not separate from the best, the one with the smallest leave-one-|a|-out error "
            "and every law whose paired excess over it is not significant: of these the one "
            "with the fewest parameters (then the smallest error); the models that no "
            "paired test separates from it are listed beside it"
        ),
    )


def linearity(mf: dict, constant: dict | None = None) -> dict | None:
    """Is the model-free mass the same at every |a| (an added mass, linear in a)? Paired
    over beds: every pair of magnitudes (mass(a_i) - mass(a_j), Holm-adjusted p), and the
    per-bed least-squares slope of the mass against |a| (mean over beds, Student's t:
    the test the selection uses); (F'_acc - F'_dec) / 2 / |a| per |a| (constant for a
    linear law at the same F_steady); and where the constant added mass's fit
    (``constant``: its ``parameters['m_a']``) lies against each |a|'s interval."""
    mags = sorted(mf)
    if len(mags) < 2:
        return None
    mass = {m: mf[m]["mass"]["per_bed"] for m in mags}
    pairs = []
    for i, j in itertools.combinations(range(len(mags)), 2):
        a, b = mags[i], mags[j]
        d = paired({k: mass[a][k] - mass[b][k] for k in mass[a] if k in mass[b]})
        pairs.append(dict(magnitudes=[a, b], **d))
    for row, q in zip(pairs, holm([r["p"] for r in pairs])):
        row["p_holm"] = q
    slopes = {}
    for k in set.intersection(*(set(v) for v in mass.values())):
        slopes[k] = float(np.polyfit(mags, [mass[m][k] for m in mags], 1)[0])
    slope = paired(slopes)
    per_a = {}
    for m in mags:
        fp = mf[m]["f_prime_half_difference"]
        per_a[m] = dict(t_interval([v / m for v in fp["per_bed"].values()]), a_over_g=m / G)
    out = dict(
        pairs=pairs,
        slope_per_m_per_s2=slope,
        f_prime_half_difference_per_a=per_a,
        rejects_constant=bool(
            any(np.isfinite(r["p_holm"]) and r["p_holm"] < P_TEST for r in pairs)
        ),
        test=f"every pair of |a|: the per-bed difference of the model-free mass, paired over "
        f"beds (Student's t, n_beds - 1 dof), Holm-adjusted over the pairs; rejects an added "
        f"mass linear in a (the same mass at every |a|) where an adjusted p < {P_TEST:g}; "
        "beside it the per-bed least-squares slope of the mass against |a| (paired the same "
        "way)",
    )
    if constant and "m_a" in constant.get("parameters", {}):
        ma = constant["parameters"]["m_a"]
        out["constant_fit"] = dict(
            m_a=ma,
            outside=[
                m
                for m in mags
                if np.isfinite(mf[m]["mass"]["ci95"][0])
                and not (mf[m]["mass"]["ci95"][0] <= ma["value"] <= mf[m]["mass"]["ci95"][1])
            ],
        )
    return out


def _predicted_beds(fitter: Fitter, model: str, beds: list, refs: dict):
    """The beds with every ramp's drag replaced by a model's prediction (fit on every bed):
    F_steady(Fr) + the model's Delta F at every sample."""
    import dataclasses

    f = fitter.fit(model, fitter.runs)
    out = []
    for b in beds:
        if b.replica not in refs:
            continue
        ramps = [
            dataclasses.replace(
                r, F=refs[b.replica](r.fr) + basis(r, model, f["theta"]) @ f["coef"]
            )
            for r in b.ramps
        ]
        out.append(Bed(b.replica, b.refs, ramps, b.fr_lo, b.fr_hi))
    return out


def predicted_model_free(fitter: Fitter, beds: list, refs: dict, models) -> dict:
    """Each model's model-free mass per |a|: ``model_free`` applied to its prediction over
    the actual ramps (what the law says the measured number should be)."""
    out = {}
    for m in models:
        mf = model_free(_predicted_beds(fitter, m, beds, refs), refs)
        out[m] = {mag: v["mass"]["mean"] for mag, v in mf.items()}
    return out


def systematic_misfits(fitter: Fitter, model: str, refs: dict, top: int = 6) -> dict:
    """Where the law (fit on every bed) misses the ramps systematically: per |a|, sign and
    Froude bin (``FR_BINS`` over the ramps' range, ramp samples), per bed the mean of
    (F - F_steady - prediction) / the bin noise at that Fr, then the mean over beds with
    its standard error and t; F' of the data and of the law there. ``largest``: the
    ``top`` largest |mean misfit| in noise units (of a 0.02 D bin mean: a scale, the noise
    of these Fr-bin means is larger at the fast ramps)."""
    f = fitter.fit(model, fitter.runs)
    rows = []
    for a in sorted({r.acceleration for r in fitter.runs}):
        runs = [r for r in fitter.runs if r.acceleration == a]
        lo, hi = sorted((runs[0].fr0, runs[0].fr1))
        edges = np.linspace(lo, hi, FR_BINS + 1)
        per = {k: ([], [], []) for k in range(FR_BINS)}
        for r in runs:
            on = (r.t > r.t0) & (r.t <= r.t1)
            fs = refs[r.replica](r.fr[on])
            pred = (basis(r, model, f["theta"]) @ f["coef"])[on]
            for k in range(FR_BINS):
                m = (r.fr[on] >= edges[k]) & (r.fr[on] < edges[k + 1])
                if m.sum() < 2:
                    continue
                nz = float(fitter.noise(np.mean(r.fr[on][m])))
                per[k][0].append(float(np.mean(r.F[on][m] - fs[m] - pred[m]) / nz))
                per[k][1].append(float(np.mean(r.F[on][m] / fs[m])))
                per[k][2].append(float(np.mean(1 + pred[m] / fs[m])))
        for k, (mis, fd, fl) in per.items():
            if not mis:
                continue
            d = paired(mis)
            rows.append(
                dict(
                    acceleration=float(a),
                    froude=[float(edges[k]), float(edges[k + 1])],
                    misfit_noise_units=d["mean"],
                    se=d["se"],
                    t_stat=d["t_stat"],
                    p=d["p"],
                    n=d["n"],
                    f_prime_data=float(np.mean(fd)),
                    f_prime_law=float(np.mean(fl)),
                )
            )
    big = sorted(rows, key=lambda r: -abs(r["misfit_noise_units"]))[:top]
    return dict(
        model=model,
        rows=rows,
        largest=big,
        rule="per |a|, sign and Fr bin of the ramp samples: per bed the mean of (F - F_steady "
        "- the law's Delta F) / the bin noise at that Fr, then over beds (mean, standard "
        "error, t); the law fit on every bed",
    )


def chosen_law(rm: dict, fitter: Fitter, cover_d: float | None, converged) -> dict | None:
    """What the report says of the chosen law: its parameters, a length scale below the
    fits' bin width read as an upper bound, amplitudes whose interval includes zero, the
    long-ramp mass m_0 + m_1, and its validity as ranges (``converged``: the convergence
    part's verdict, None without its runs)."""
    ch = rm["selection"].get("chosen")
    if not ch:
        return None
    row = rm["models"][ch]
    par = row["parameters"]
    out = dict(model=ch, label=row["label"], parameters=par)
    for k in ("l_D", "tau_s"):
        if k in par:
            v = par[k]
            width = fitter.width if k == "l_D" else fitter.width * fitter.D / fitter.v_ref
            r0 = fitter.runs[0]
            out["length_scale"] = dict(
                name=k,
                value=v["value"],
                ci95=v["ci95"],
                bin_width=width,
                in_grain_diameters=v["value"] * r0.D / _grain_d(r0) if k == "l_D" else None,
                upper_bound=bool(v["value"] < width),
                jackknife_at_grid_edge=v.get("jackknife_at_grid_edge", 0),
            )
    out["includes_zero"] = [
        k
        for k, v in par.items()
        if k not in ("l_D", "tau_s")
        and np.isfinite(v["ci95"][0])
        and v["ci95"][0] <= 0 <= v["ci95"][1]
    ]
    long = [k for k in par if "+" in k and k not in MODELS[ch]["params"]]
    out["long_ramp_mass"] = {k: par[k] for k in long} or {
        k: par[k] for k in ("m", "m_a") if k in par
    }
    v = rm["validity"]
    ag = [abs(x) for x in v["a_over_g"]]
    out["validity"] = dict(
        a_over_g=[min(ag), max(ag)],
        signs=sorted({"+" if x > 0 else "-" for x in v["a_over_g"]}),
        froude=v["froude"],
        ramp_travel_D=[min(v["ramp_travel_D"]), max(v["ramp_travel_D"])],
        travel_since_ramp_start_D=v["travel_since_ramp_start_D"],
        cover_d=cover_d,
        converged=converged,
    )
    return out


def answer_comparison(rm: dict, fitter: Fitter, path: Path = ANSWER_SUMMARY) -> dict | None:
    """The constant added mass here beside the standard answer study's (its
    ``added_mass``), the difference, and the constant fitted on each |a| alone (the answer
    study's fit is carried by its +-10 m/s2 ramps)."""
    try:
        am = json.loads(Path(path).read_text())["added_mass"]
    except (OSError, KeyError, ValueError):
        return None
    c = rm["models"].get(CONSTANT)
    if not c:
        return None
    here = c["parameters"]["m_a"]
    t_here = float(stats.t.ppf(0.975, max(rm["n_beds"] - 1, 1)))
    se_here = (here["ci95"][1] - here["ci95"][0]) / (2 * t_here)
    n_ans = am.get("by_bed", {}).get("n_beds", 3)
    se_ans = am.get("by_bed", {}).get("se") or (am["ci95"][1] - am["ci95"][0]) / (
        2 * float(stats.t.ppf(0.975, n_ans - 1))
    )
    per_mag = {}
    for mag in sorted({abs(r.acceleration) for r in fitter.runs}):
        f = fitter.fit(CONSTANT, [r for r in fitter.runs if abs(r.acceleration) == mag])
        if f:
            per_mag[mag] = float(f["coef"][0])
    amax = max((abs(float(k)) for k in (am.get("by_acceleration") or {})), default=math.inf)
    return dict(
        here=dict(value=here["value"], ci95=here["ci95"], se=se_here),
        answer_study=dict(
            value=am["value"],
            ci95=am["ci95"],
            se=se_ans,
            by_acceleration=am.get("by_acceleration"),
            froude_range=am.get("froude_range"),
        ),
        difference=here["value"] - am["value"],
        difference_se=math.hypot(se_here, se_ans),
        constant_fit_per_magnitude=per_mag,
        why=(
            "the answer study fits one constant by least squares over its ramps' samples "
            "(lead-ins left out) at "
            + ", ".join(f"{k}" for k in (am.get("by_acceleration") or {}))
            + " m/s2 over Fr "
            + "-".join(f"{x:.2g}" for x in (am.get("froude_range") or []))
            + " against its steady law F_steady(v), where a sample's weight grows as a^2 "
            "(its largest |a| carries it); here the ramps are of "
            + ", ".join(f"{m:g}" for m in per_mag)
            + " m/s2 between Fr "
            + "-".join(f"{x:.2g}" for x in rm["validity"]["froude"])
            + ", each followed by a hold (bins the constant predicts as Delta F = 0), "
            "against per-bed references; and the mass falls with |a| (the model-free test), "
            "so a single constant depends on which |a| carry the fit: fitted on the "
            f"largest |a| up to the answer study's own largest ({amax:g} m/s2) it is "
            + (
                f"{per_mag[max(k for k in per_mag if k <= amax)]:.3g}"
                if any(k <= amax for k in per_mag)
                else "n/a"
            )
        ),
    )


def design_confound(rm: dict, fitter: Fitter) -> dict:
    """The ramps' design: every ramp spans the same Fr range, so its travel is
    (v1^2 - v0^2) / (2 |a|): travel x |a| is one number and a law non-linear in a cannot
    be told from a memory in travel. The quadratic law's c and the memory law beside it
    (paired over beds, both folds)."""
    prod = sorted({round(float((r.s1 - r.s0) / r.D * abs(r.acceleration)), 4) for r in fitter.runs})
    out = dict(
        ramp_travel_D_times_a=prod,
        travel_and_a_confounded=bool(len(prod) == 1 or (max(prod) - min(prod)) < 1e-3 * max(prod)),
        what_would_separate="ramps of equal |a| and different lengths (different Fr spans), "
        "or of different |a| and equal lengths: a memory in travel then changes with the "
        "length at fixed |a|, a non-linearity in a does not",
    )
    q, ch = rm["models"].get("quadratic"), rm["selection"].get("chosen")
    if q and ch and ch != "quadratic":
        sel = rm["selection"]
        out["quadratic"] = dict(
            c=q["parameters"]["c"],
            m_a=q["parameters"]["m_a"],
            not_separated_from_chosen="quadratic" in sel.get("not_separated_from_chosen", []),
            bed_folds=[q["bed_folds"]["error"], rm["models"][ch]["bed_folds"]["error"]],
            magnitude_folds=[
                q["magnitude_folds"]["error"],
                rm["models"][ch]["magnitude_folds"]["error"],
            ],
        )
    return out


def _validity(fitter: Fitter) -> dict:
    if not fitter.runs:
        return {}
    frs = np.concatenate([fitter.data[r.key]["fr"] for r in fitter.runs])
    sig = np.concatenate([fitter.data[r.key]["sigma"] for r in fitter.runs])
    return dict(
        froude=[float(frs.min()), float(frs.max())],
        a_over_g=sorted({float(r.acceleration / G) for r in fitter.runs}),
        travel_since_ramp_start_D=[0.0, float(sig.max() + fitter.width / 2)],
        ramp_travel_D=sorted({round(float((r.s1 - r.s0) / r.D), 4) for r in fitter.runs}),
    )


def fitted_law(fitter: Fitter, model: str) -> dict:
    """One model fitted on every bed of a family (the depth covers: the chosen law per
    cover), parameters with jackknife intervals."""
    runs = fitter.runs
    if not runs:
        return None
    f = fitter.fit(model, runs)
    p = fitter.params(model, f)
    return dict(
        model=model,
        parameters=_jackknife(fitter, model, runs, sorted({r.replica for r in runs}), p),
        in_sample_error=_rms(list(fitter.residuals(model, f, runs).values())),
        n_beds=len({r.replica for r in runs}),
    )


# ------------------------------------------------------------ momentum split


def _at(x, xp, fp):
    """fp interpolated at x over the finite samples (NaN: a resumed run's early samples)."""
    ok = np.isfinite(fp)
    return (
        np.interp(x, xp[ok], fp[ok])
        if ok.sum() >= 2
        else np.full_like(np.asarray(x, float), np.nan)
    )


def _ref_momentum_rate(ref: "Reference", sa, sb, fr):
    """The position-matched references' mean dP/dt over travel [sa, sb] (their momentum
    records: Delta P over the time they take to cross it, Delta s / v), mixed in Fr with g."""
    b = ref.bed
    out = []
    for fr_ref in (b.fr_lo, b.fr_hi):
        r = b.refs[fr_ref]
        dp = _at(sb, r.s, r.P) - _at(sa, r.s, r.P)
        out.append(dp * r.v0 / (sb - sa))
    g = ref.g(fr)
    return out[0] + (out[1] - out[0]) * g


def split_edges(r: Run) -> list:
    """The momentum split's bins of one ramp (m of displacement): two of ``SPLIT_BIN_D``
    at the end of the lead-in, the ramp cut into max(3, ramp / SPLIT_BIN_D) equal bins
    (a 20 m/s2 ramp is shorter than one bin), then bins of ``SPLIT_BIN_D`` through the
    hold."""
    w = SPLIT_BIN_D * r.D
    k0 = int(round(min(r.s0, 2 * w) / w))
    edges = [r.s0 - k * w for k in range(k0, 0, -1)]
    n = max(3, int(math.ceil((r.s1 - r.s0) / w - 1e-9)))
    edges += list(np.linspace(r.s0, r.s1, n + 1))
    k = 1
    while r.s1 + k * w <= r.s[-1] + 1e-12 * r.D:
        edges.append(r.s1 + k * w)
        k += 1
    return list(zip(edges[:-1], edges[1:]))


def momentum_split(beds: list[Bed], refs: dict) -> dict:
    """Per ramp (signed a): the extra drag against the position-matched reference and its
    split into the grains' momentum change and the floor's load, binned in travel since the
    ramp began (SPLIT_BIN_D), mean and 95 % interval over beds; and the impulses over the
    ramp and over the hold per (v1 - v0) in phi rho_p V (an impulse mass).

    The momentum part of a bin is exact from the momentum record: Delta P / Delta t of the
    free grains over the bin (the time average of dP/dt; the instantaneous dP/dt of the
    samples carries the floor's per-step fluctuations), less the references' own (their
    Delta P over the same travel per the time they take, mixed in Fr with g); the floor
    part is the extra drag less it (drag = dP/dt + floor load, sample by sample)."""
    out = {}
    for a in sorted({r.acceleration for b in beds for r in b.ramps}):
        per_bin, imp, spans = {}, {"ramp": [], "hold": [], "total": []}, {}
        for b in beds:
            if b.replica not in refs or any(b.refs[f].P is None for f in b.refs):
                continue
            ref = refs[b.replica]
            for r in (x for x in b.ramps if x.acceleration == a):
                if r.P is None:
                    continue
                extra = r.F - ref.at(r.fr, r.s)
                for k, (sa, sb) in enumerate(split_edges(r)):
                    m = (r.s >= sa) & (r.s < sb)
                    if m.sum() < 2:
                        continue
                    ta, tb = np.interp([sa, sb], r.s, r.t)
                    mom = (_at(tb, r.t, r.P) - _at(ta, r.t, r.P)) / (tb - ta)
                    mom -= float(np.mean(_ref_momentum_rate(ref, sa, sb, r.fr[m])))
                    tot = float(np.mean(extra[m]))
                    if np.isfinite(mom):
                        per_bin.setdefault(k, []).append([tot, mom, tot - mom])
                        spans[k] = ((sa - r.s0) / r.D, (sb - r.s0) / r.D, sb <= r.s1 + 1e-12 * r.D)
                dv = r.v1 - r.v0
                for span, (ta, tb) in (
                    ("ramp", (r.t0, r.t1)),
                    ("hold", (r.t1, r.t[-1])),
                    ("total", (r.t0, r.t[-1])),
                ):
                    m = (r.t >= ta) & (r.t <= tb)
                    if m.sum() < 2:
                        continue
                    sa, sb = np.interp([ta, tb], r.t, r.s)
                    j = float(np.trapezoid(extra[m], r.t[m]))
                    dp = _at(tb, r.t, r.P) - _at(ta, r.t, r.P)
                    g = float(ref.g(np.mean(r.fr[m])))
                    dref = [
                        (_at(sb, x.s, x.P) - _at(sa, x.s, x.P))
                        for x in (b.refs[b.fr_lo], b.refs[b.fr_hi])
                    ]
                    jm = dp - (dref[0] + (dref[1] - dref[0]) * g)
                    u = dv * r.m_disp
                    if np.isfinite(jm):
                        imp[span].append([j / u, jm / u, (j - jm) / u])
        if not per_bin:
            continue
        bins = []
        for k in sorted(per_bin):
            v = np.array(per_bin[k])
            lo, hi, on = spans[k]
            bins.append(
                dict(
                    travel_D=float(0.5 * (lo + hi)),
                    travel_range_D=[float(lo), float(hi)],
                    on_ramp=bool(on and hi > 0),
                    extra=t_interval(v[:, 0]),
                    momentum=t_interval(v[:, 1]),
                    floor=t_interval(v[:, 2]),
                )
            )
        impulses = {}
        for span, rows in imp.items():
            if rows:
                v = np.array(rows)
                impulses[span] = dict(
                    extra=t_interval(v[:, 0]),
                    momentum=t_interval(v[:, 1]),
                    floor=t_interval(v[:, 2]),
                )
        first = next((b for b in bins if b["travel_range_D"][0] >= 0 and not b["on_ramp"]), None)
        out[float(a)] = dict(
            bins=bins,
            first_hold_bin=first,
            impulse_mass=impulses,
            unit_bins="N",
            unit_impulse="phi rho_p V (impulse / (v1 - v0))",
        )
    return out


# ------------------------------------------------------------ after the ramp


def after_ramp(beds: list[Bed], refs: dict) -> dict:
    """Issue 34 item 8 from the ramps: the drag over the last half of the hold against the
    reference (does it return?), the intruder's contacts during the ramp against the
    references', and the co-moving grains (faster than 25 % of the intruder) as a mass."""
    out = {}
    for a in sorted({r.acceleration for b in beds for r in b.ramps}):
        hold, cont, como = [], [], []
        for b in beds:
            if b.replica not in refs:
                continue
            ref = refs[b.replica]
            for r in (x for x in b.ramps if x.acceleration == a):
                end = r.s[-1]
                m = r.s >= r.s1 + 0.5 * (end - r.s1)
                if m.sum() >= 2 and end > r.s1:
                    hold.append(float(np.mean(r.F[m] / ref(r.fr[m]) - 1)))
                on = (r.t > r.t0) & (r.t <= r.t1)
                lo, hi = b.refs[b.fr_lo], b.refs[b.fr_hi]
                c_ref = [_steady_part_mean(x, x.contacts) for x in (lo, hi)]
                g = ref.g(r.fr[on])
                if on.sum():
                    cont.append(
                        float(np.mean(r.contacts[on] / (c_ref[0] + (c_ref[1] - c_ref[0]) * g)))
                    )
                    mp = r.m_p_g / G
                    como.append(float(np.nanmean(r.comoving[25][on]) * mp / r.m_disp))
        out[float(a)] = dict(
            hold_end_f_prime_minus_1=t_interval(hold),
            contacts_over_reference=t_interval(cont),
            comoving_25_mass=t_interval(como),
        )
    refs_com = {}
    for fr in (beds[0].fr_lo, beds[0].fr_hi) if beds else ():
        v = [
            _steady_part_mean(b.refs[fr], b.refs[fr].comoving[25])
            * b.refs[fr].m_p_g
            / G
            / b.refs[fr].m_disp
            for b in beds
            if fr in b.refs
        ]
        refs_com[str(fr)] = t_interval(v)
    return dict(
        by_acceleration=out,
        comoving_25_mass_steady=refs_com,
        units="F' - 1 over the last half of the hold; contacts / the references' "
        "(interpolated with g); co-moving grains (faster than 25 % of the "
        "intruder) x m_p in phi rho_p V",
    )


def lead_in_check(beds: list[Bed]) -> dict:
    """The lead-in of a ramp repeats its starting speed's reference (same bed, same
    settled state): the largest |F_ramp - F_ref| / F_ref at the sample times they share."""
    worst, n = 0.0, 0
    for b in beds:
        for r in b.ramps:
            ref = b.refs.get(r.fr0)
            if ref is None:
                continue
            m = r.t < r.t0 - 1e-12
            common, ia, ib = np.intersect1d(
                np.round(r.t[m], 12), np.round(ref.t, 12), return_indices=True
            )
            if len(common):
                n += len(common)
                dif = np.abs(r.F[m][ia] - ref.F[ib]) / np.abs(ref.steady["mean_N"])
                worst = max(worst, float(dif.max()))
    return dict(samples_compared=n, worst_relative_difference=worst if n else None)


# ------------------------------------------------------------------ the parts


def _refs(beds: list[Bed], g, strict: bool = True) -> tuple[dict, list]:
    """Each usable bed's ``Reference`` and the references flagged (not steady, or short of
    the 2 % target). ``strict`` False (a scale whose references have a fixed travel: tiny,
    a smoke test) keeps references flagged not steady, so that every analysis runs;
    otherwise a flagged reference's bed is left out of what needs F_steady."""
    refs, flagged = {}, []
    for b in beds:
        for fr, r in sorted(b.refs.items()):
            s = r.steady
            if not s.get("flag_inside") or s.get("relative_error", 0) >= 0.02:
                flagged.append(
                    dict(
                        key=r.key,
                        replica=b.replica,
                        froude=fr,
                        mser_inside=bool(s.get("flag_inside")),
                        relative_error=s.get("relative_error"),
                        used=bool(s.get("flag_inside")) or not strict,
                    )
                )
        if b.usable(strict):
            refs[b.replica] = Reference(b, g)
    return refs, flagged


def _ref_table(beds: list[Bed]) -> list:
    rows = []
    for b in beds:
        for fr, r in sorted(b.refs.items()):
            s = r.steady
            rows.append(
                dict(
                    replica=b.replica,
                    froude=fr,
                    key=r.key,
                    fstar=s["mean"],
                    se=s["se"],
                    relative_error=s["relative_error"],
                    mser_inside=s["flag_inside"],
                    start_D=s["start_displacement_m"] / r.D,
                    travel_D=float(r.s[-1] / r.D),
                )
            )
    return rows


def _references_summary(beds: list[Bed], strict: bool = True) -> dict:
    out = {}
    for fr in (beds[0].fr_lo, beds[0].fr_hi):
        v = [
            b.refs[fr].steady["mean"]
            for b in beds
            if fr in b.refs and (b.refs[fr].steady.get("flag_inside") or not strict)
        ]
        out[str(fr)] = t_interval(v)
    return out


THESIS_WINDOWS_D = ((0.0, 0.1), (0.1, 0.2), (0.3, 0.7))  # F' averaged over travel from rest
THESIS_TRAVEL_POINTS_D = (0.09, 0.19)  # F' against travel compared across a
SUSTAIN_D = 0.1  # the sustained criterion's window


def _sustained(travel, fp, width_D=SUSTAIN_D, end_D=None):
    """The first travel s (a bin's start) from which the mean F' over [s, s + width_D]
    reaches 1; None (censored) if none does while the window fits in the run."""
    travel, fp = np.asarray(travel, float), np.asarray(fp, float)
    end = travel.max() if end_D is None else end_D
    step = travel[1] - travel[0] if len(travel) > 1 else TRAVEL_BIN_D
    for s in travel - step / 2:
        if s + width_D > end + 1e-9:
            break
        m = (travel >= s) & (travel < s + width_D)
        if m.any() and np.mean(fp[m]) >= 1:
            return float(max(s, 0.0))
    return None


def _window_mean(travel, fp, lo, hi):
    m = (np.asarray(travel) >= lo) & (np.asarray(travel) < hi)
    return float(np.mean(np.asarray(fp)[m])) if m.any() else math.nan


def _small_n(values: dict) -> dict:
    """Mean over beds with a t interval from three beds up; below that the per-bed values
    only (a t(1 dof) interval is 12.7 x the SE wide)."""
    ti = t_interval(values.values())
    if ti["n"] < 3:
        ti["ci95"] = [math.nan, math.nan]
        ti["interval"] = "none: fewer than 3 beds (per-bed values given)"
    return dict(ti, per_bed=dict(values))


def thesis_protocol(runs: list[Run], ramp_refs: dict, fr_hi: float) -> dict | None:
    """The thesis's protocol (insertion by deletion, from rest, no lead-in): F' by Fr (95 %
    intervals over beds from three beds up, per-bed values below), F' by travel from rest,
    the travel over which F' < 1 per bed (sustained: ``_sustained``; censored where the run
    ends first), F' over travel windows, F' at fixed travel across a, and F' at Fr 0.2
    against what the other accelerations' F'(travel) gives at the travel where this one
    reaches it (a travel-controlled start-up transient); beside the thesis's Table 4-1.
    F_steady from the same-seed ramps bed's references (the mean of the other beds'
    where that bed has none)."""
    th = [r for r in runs if r.part == "thesis"]
    if not th:
        return None
    out = {}
    for a in sorted({r.acceleration for r in th}):
        rs = [r for r in th if r.acceleration == a]
        fr_min = min(r.fr0 for r in rs)
        edges = analysis.froude_edges(fr_min * 0.9999, fr_hi * 1.0001, per_decade=5)
        per_bin, curves, flags, bin_s = {}, [], [], {}
        for r in rs:
            ref = ramp_refs.get(r.replica)
            if ref is None and ramp_refs:
                flags.append(r.replica)
                ref = _mean_reference(list(ramp_refs.values()))
            if ref is None:
                continue
            fp = r.F / ref(r.fr)
            ramp = r.t <= r.t1
            for k in range(len(edges) - 1):
                m = ramp & (r.fr >= edges[k]) & (r.fr < edges[k + 1])
                if m.sum() >= 2:
                    per_bin.setdefault(k, {})[r.replica] = float(fp[m].mean())
                    bin_s.setdefault(k, {})[r.replica] = r.s[m] / r.D
            w = TRAVEL_BIN_D * r.D
            idx = np.floor(r.s / w).astype(int)
            fb, n = _bin_means(idx, fp, int(idx.max()) + 1)
            ok = n > 0
            travel = (np.arange(len(fb)) + 0.5)[ok] * TRAVEL_BIN_D
            above = np.nonzero(ok & (fb >= 1))[0]
            curves.append(
                dict(
                    replica=r.replica,
                    travel_D=travel.tolist(),
                    f_prime=fb[ok].tolist(),
                    ramp_end_D=float(r.s1 / r.D),
                    run_travel_D=float(r.s[-1] / r.D),
                    first_passage_D=float(above[0] * TRAVEL_BIN_D) if len(above) else None,
                    sustained_D=_sustained(travel, fb[ok]),
                )
            )
        p = analysis.THESIS_TABLE_4_1.get(a)
        bins = []
        for k in sorted(per_bin):
            c = float(math.sqrt(edges[k] * edges[k + 1]))
            bins.append(
                dict(
                    froude=c,
                    froude_range=[float(edges[k]), float(edges[k + 1])],
                    f_prime=_small_n(per_bin[k]),
                    travel_D=float(np.mean(np.concatenate(list(bin_s[k].values())))),
                    thesis=float(analysis.power_model(dict(a=p[0], b=p[1], c=p[2]), c))
                    if p
                    else None,
                )
            )
        never = [cv["replica"] for cv in curves if cv["sustained_D"] is None]
        per_bed = {cv["replica"]: cv["sustained_D"] for cv in curves}
        censored = {cv["replica"]: cv["run_travel_D"] for cv in curves if cv["sustained_D"] is None}
        reached = [v for v in per_bed.values() if v is not None]
        travel = dict(
            per_bed=per_bed,
            censored_beyond_D=censored,
            first_passage_per_bed={cv["replica"]: cv["first_passage_D"] for cv in curves},
            **(
                t_interval(reached)
                if len(reached) >= 3 and not censored
                else dict(mean=math.nan, se=math.nan, n=len(reached), ci95=[math.nan, math.nan])
            ),
        )
        if censored or len(reached) < 3:
            travel["interval"] = "none: " + (
                "a bed is censored" if censored else "fewer than 3 beds"
            )
        windows = []
        for lo, hi in THESIS_WINDOWS_D:
            vals = {
                cv["replica"]: _window_mean(cv["travel_D"], cv["f_prime"], lo, hi) for cv in curves
            }
            vals = {k: v for k, v in vals.items() if np.isfinite(v)}
            if vals:
                windows.append(dict(travel_D=[lo, hi], f_prime=_small_n(vals)))
        at_travel = {}
        for s in THESIS_TRAVEL_POINTS_D:
            lo, hi = s - TRAVEL_BIN_D / 2, s + TRAVEL_BIN_D / 2
            vals = {
                cv["replica"]: _window_mean(cv["travel_D"], cv["f_prime"], lo, hi) for cv in curves
            }
            at_travel[s] = _small_n({k: v for k, v in vals.items() if np.isfinite(v)})
        end = np.mean([cv["ramp_end_D"] for cv in curves]) if curves else math.nan
        after = {
            cv["replica"]: _window_mean(cv["travel_D"], cv["f_prime"], end, end + SPLIT_BIN_D)
            for cv in curves
        }
        out[float(a)] = dict(
            bins=bins,
            replicas=len(rs),
            travel_below_1_D=travel,
            never_reached_1=never,
            never_reached_1_count=len(never),
            curves=curves,
            windows=windows,
            f_prime_at_travel=at_travel,
            ramp_end_D=float(end),
            after_ramp_end=dict(
                travel_D=[float(end), float(end + SPLIT_BIN_D)],
                f_prime=_small_n({k: v for k, v in after.items() if np.isfinite(v)}),
            ),
            other_beds_reference=flags,
            thesis_table_4_1=dict(a=p[0], b=p[1], c=p[2]) if p else None,
            thesis_f_prime_at_001=analysis.THESIS_F_PRIME.get(a),
            thesis_eqn_4_1_literal_at_001=1 - analysis.THESIS_F_PRIME[a]
            if a in analysis.THESIS_F_PRIME
            else None,
            first_bin=bins[0] if bins else None,
        )
    _travel_controlled(out)
    rmax = analysis.THESIS_MAX_REDUCTION
    fr_lo = min((ref.bed.fr_lo for ref in ramp_refs.values()), default=math.nan)
    return dict(
        by_acceleration=out,
        collapse=_collapse(out),
        steady_reference="F_steady(Fr) of the same-seed bed of the ramps part (its "
        "references at the ends of the ramps' range, g below Fr_lo "
        "from the answer study's law, held below its lowest Fr)",
        steady_reference_caveat=f"below the ramps' lowest Fr ({fr_lo:g}) F_steady "
        "is extrapolated: the shape of the answer study's law scaled to the ramps beds' "
        "references, beds whose intruder was inserted differently (not by deletion) and "
        "that were run with a lead-in; no reference of this protocol's insertion is run",
        travel_rule=f"per bed: the first travel from which F' averaged over the next "
        f"{SUSTAIN_D:g} D ({TRAVEL_BIN_D:g} D bins) reaches 1 (sustained); censored "
        "(> the run's travel) where none does before the run ends; the first-passage bin "
        "(first single bin at 1) beside it",
        thesis_quoted=_thesis_quoted(sorted(out)),
        table_4_1_reading="Table 4-1 is taken as F' itself, F' = a Fr^b + c, as the "
        "thesis's Figure 4-7 draws it over its F' points; its Eqn 4.1 reads F'_total = "
        "F'_steady - F'_unsteady with F'_unsteady = a x^b + c (Eqn 4.2), i.e. F'_total = "
        "1 - (a x^b + c) taken literally",
        friction_case=f"the thesis's largest reduction, {rmax[2]:g} % below steady at "
        f"{rmax[1]:g} m/s2, is its {rmax[0]} case (section 4.1.4, Figure 4-5; no fit is "
        f"tabulated for it); every run here has grain friction "
        f"{', '.join(sorted({f'{r.friction:g}' for r in th}))}, so that case cannot be "
        "compared here; the thesis's baseline fit (Table 4-1) at that acceleration gives "
        + (
            f"{100 * (1 - analysis.THESIS_F_PRIME[rmax[1]]):.1f} % at Fr 0.01"
            if rmax[1] in analysis.THESIS_F_PRIME
            else "no value"
        ),
    )


def _travel_controlled(out: dict) -> None:
    """Per a and Fr bin: F' predicted from the other accelerations' F'(travel) (their bin
    means over beds, interpolated) at the travel this a has at that bin's samples: what a
    start-up transient controlled by travel alone gives (``travel_controlled`` in each
    bin)."""
    pooled = {}
    for a, v in out.items():
        per = {}
        for cv in v["curves"]:
            for s, f in zip(cv["travel_D"], cv["f_prime"]):
                per.setdefault(round(s, 6), []).append(f)
        xs = sorted(per)
        pooled[a] = (np.array(xs), np.array([np.mean(per[x]) for x in xs]))
    for a, v in out.items():
        others = [pooled[b] for b in pooled if b != a]
        if not others:
            continue
        for b in v["bins"]:
            s = b["travel_D"]
            b["travel_controlled"] = float(np.mean([np.interp(s, x, y) for x, y in others]))


def _collapse(out: dict) -> dict:
    """F' at fixed travel across a (the range over a of the mean over beds), and F' at the
    Fr bin nearest 0.2 per a with its travel from rest and the travel-controlled
    prediction."""
    at = {}
    for s in THESIS_TRAVEL_POINTS_D:
        vals = {a: v["f_prime_at_travel"][s]["mean"] for a, v in out.items()}
        vals = {a: x for a, x in vals.items() if np.isfinite(x)}
        at[s] = dict(
            by_acceleration=vals,
            range=[min(vals.values()), max(vals.values())] if vals else None,
        )
    fr02 = {}
    for a, v in out.items():
        if v["bins"]:
            b = min(v["bins"], key=lambda b: abs(math.log(b["froude"] / 0.2)))
            fr02[a] = dict(
                froude=b["froude"],
                f_prime=b["f_prime"]["mean"],
                travel_D=b["travel_D"],
                travel_controlled=b.get("travel_controlled"),
            )
    return dict(
        at_travel=at,
        at_froude_0_2=fr02,
        rule="the travel-controlled prediction: the other accelerations' F'(travel) curves "
        "(mean over beds) interpolated to the travel from rest at which this acceleration "
        "samples the Fr bin, averaged over them",
    )


def _thesis_quoted(accs) -> str:
    """The thesis's numbers compared with (its Table 4-1 fits, F'(0.01) from them, and
    chapter 5's 17.6 %)."""
    rows = [
        f"(a, b, c) = {analysis.THESIS_TABLE_4_1[a]} at {a:g} m/s2, F'(0.01) = "
        f"{analysis.THESIS_F_PRIME[a]:.3f}"
        for a in accs
        if a in analysis.THESIS_TABLE_4_1
    ]
    return (
        "Table 4-1, F' = a Fr^b + c (Eqn 4.2 as F'): "
        + ("; ".join(rows) if rows else "no acceleration of this scale is in the table")
        + f"; chapter 5: {analysis.THESIS_MAX_REDUCTION[2]} % below steady at "
        f"{analysis.THESIS_MAX_REDUCTION[1]:g} m/s2 ({analysis.THESIS_MAX_REDUCTION[0]})"
    )


def _mean_reference(refs: list):
    F_lo = float(np.mean([r.F_lo for r in refs]))
    F_hi = float(np.mean([r.F_hi for r in refs]))
    g = refs[0].g
    return lambda fr: F_lo + (F_hi - F_lo) * g(fr)


def _identified(law: dict | None) -> dict:
    """Whether a law fitted at one cover is determined by its beds: not with fewer than 3
    beds, nor where a leave-one-out fit puts its length scale at the grid's edge, its
    interval spans more than two decades, or an amplitude's 95 % half-width exceeds 3 x
    the largest amplitude."""
    if not law:
        return dict(identified=False, why="no fit")
    par = law["parameters"]
    why = []
    if law["n_beds"] < 3:
        why.append(f"{law['n_beds']} bed(s)")
    amps = {k: v for k, v in par.items() if k not in ("l_D", "tau_s")}
    big = max((abs(v["value"]) for v in amps.values()), default=0.0)
    for k in ("l_D", "tau_s"):
        if k in par:
            v = par[k]
            if v.get("jackknife_at_grid_edge"):
                why.append(
                    f"{v['jackknife_at_grid_edge']} leave-one-out fit(s) with {k} at the grid's edge"
                )
            lo, hi = v["ci95"]
            if np.isfinite(lo) and lo > 0 and hi / lo > 100:
                why.append(f"{k}'s interval spans {math.log10(hi / lo):.1f} decades")
    for k, v in amps.items():
        lo, hi = v["ci95"]
        if np.isfinite(lo) and (hi - lo) / 2 > 3 * big:
            why.append(f"{k}'s interval [{lo:.3g}, {hi:.3g}]")
    return dict(identified=not why, why="; ".join(why))


def _slope_test(xs, ys) -> dict:
    """Least squares y = alpha + beta x over independent values (beds at several covers),
    beta's standard error and the two-sided p of beta = 0 (Student's t, n - 2 dof)."""
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 3 or np.ptp(x) == 0:
        return dict(n=n, slope=math.nan, se=math.nan, p=math.nan)
    beta, alpha = np.polyfit(x, y, 1)
    res = y - (alpha + beta * x)
    s2 = float(np.sum(res**2) / (n - 2))
    se = math.sqrt(s2 / float(np.sum((x - x.mean()) ** 2)))
    tq = float(stats.t.ppf(0.975, n - 2))
    ts = beta / se if se > 0 else (0.0 if beta == 0 else math.inf)
    return dict(
        n=n,
        intercept=float(alpha),
        slope=float(beta),
        se=float(se),
        ci95=[float(beta - tq * se), float(beta + tq * se)],
        t_stat=float(ts),
        p=float(2 * stats.t.sf(abs(ts), n - 2)) if np.isfinite(ts) else 0.0,
        dof=n - 2,
    )


def _depth_verdict(rows: list, mag) -> dict:
    """The per-bed model-free masses at every cover (a cover of one bed counts, marked):
    Welch's t between each pair of covers of the mass and of the mass per column; the
    slope against cover of each (t, n - 2 dof: a constant is slope 0); the three
    hypotheses' fitted lines: a cover-independent mass (the mean), column scaling
    (k x column, least squares through 0) and weak growth (alpha + beta cover)."""
    pts = [r for r in rows if mag in r["model_free"]]
    per = {r["cover_d"]: list(r["model_free"][mag]["per_bed"].values()) for r in pts}
    col = {r["cover_d"]: r["overburden_column"] for r in pts}
    xs = [c for c in per for _ in per[c]]
    ys = [v for c in per for v in per[c]]
    cols = np.array([col[c] for c in xs])
    welch_pairs = []
    for c1, c2 in itertools.combinations(sorted(per), 2):
        w = welch(per[c1], per[c2])
        w2 = welch([v / col[c1] for v in per[c1]], [v / col[c2] for v in per[c2]])
        welch_pairs.append(dict(covers=[c1, c2], mass=w, mass_over_column=w2))
    mass_slope = _slope_test(xs, ys)
    col_slope = _slope_test(xs, np.asarray(ys) / cols)
    k = float(np.sum(cols * ys) / np.sum(cols**2)) if len(ys) else math.nan
    rms = lambda r: float(np.sqrt(np.mean(np.square(r)))) if len(r) else math.nan  # noqa: E731
    ys_a = np.asarray(ys, float)
    lines = dict(
        constant=dict(value=float(np.mean(ys_a)) if len(ys) else math.nan),
        column=dict(k=k),
        linear=dict(intercept=mass_slope.get("intercept"), slope=mass_slope.get("slope")),
    )
    lines["constant"]["rms_residual"] = rms(ys_a - lines["constant"]["value"])
    lines["column"]["rms_residual"] = rms(ys_a - k * cols)
    if np.isfinite(mass_slope["slope"]):
        lines["linear"]["rms_residual"] = rms(
            ys_a - mass_slope["intercept"] - mass_slope["slope"] * np.asarray(xs)
        )
    return dict(
        welch=welch_pairs,
        constant_mass=dict(
            mass_slope,
            consistent=bool(mass_slope["p"] >= P_TEST) if np.isfinite(mass_slope["p"]) else None,
            mean=lines["constant"]["value"],
        ),
        constant_over_column=dict(
            col_slope,
            consistent=bool(col_slope["p"] >= P_TEST) if np.isfinite(col_slope["p"]) else None,
        ),
        column_scaling_excluded=bool(np.isfinite(col_slope["p"]) and col_slope["p"] < P_TEST),
        lines=lines,
        single_bed_covers=[c for c, v in per.items() if len(v) == 1],
        beds=len(ys),
    )


def depth_part(fams: dict, g, chosen: str | None, strict: bool = True) -> dict | None:
    covers = sorted(c for (p, c) in fams if p == "depth")
    if not covers:
        return None
    ramps = fams.get(("ramps", None)) or {}
    ramp_cover = next((r.cover_d for b in ramps.values() for r in b.ramps), None)
    rows = []
    for c in covers:
        beds = list(fams[("depth", c)].values())
        source = f"the depth part's {len(beds)} beds"
        if c == ramp_cover and len(ramps) > len(beds):
            mags = {abs(r.acceleration) for b in beds for r in b.ramps}
            beds = [
                Bed(
                    b.replica,
                    b.refs,
                    [r for r in b.ramps if abs(r.acceleration) in mags],
                    b.fr_lo,
                    b.fr_hi,
                )
                for b in ramps.values()
            ]
            source = (
                f"the ramps part's {len(beds)} beds (the scale's own cover), its "
                + ", ".join(f"+-{m:g}" for m in sorted(mags))
                + " m/s2 ramps"
            )
        refs, flagged = _refs(beds, g, strict)
        mf = model_free(beds, refs)
        r0 = next((r for b in beds for r in b.ramps), None)
        if r0 is None:
            continue
        R = r0.D / 2
        column = 0.75 * (c * _grain_d(r0)) / R  # phi rho_p pi R^2 c / (phi rho_p V)
        law = None
        if chosen and refs:
            fitter = Fitter(beds, refs, noise_of([b for b in beds if b.replica in refs])["at"])
            law = fitted_law(fitter, chosen)
            if law:
                law.update(_identified(law))
        ma = {k: v["mass"] for k, v in mf.items()}
        rows.append(
            dict(
                cover_d=c,
                overburden_column=column,
                displaced=1.0,
                model_free=ma,
                mass_over_column={k: _ratio(v, column) for k, v in ma.items()},
                chosen_law=law,
                references=_references_summary(beds, strict),
                not_steady=flagged,
                beds=len(beds),
                source=source,
            )
        )
    verdict = {
        mag: _depth_verdict(rows, mag) for mag in sorted({k for r in rows for k in r["model_free"]})
    }
    return dict(
        rows=rows,
        verdict=verdict,
        column_rule="the overburden column: the grains above the intruder's top in a "
        "cylinder of its radius, phi rho_p pi R^2 c for a cover c, in units "
        "of the displaced mass phi rho_p V (= 0.75 c / R)",
        test="t-based, on the per-bed model-free masses (every bed at every cover, a cover "
        "of one bed included): the slope of the mass, and of the mass per column, against "
        f"cover (Student's t, n - 2 dof; p >= {P_TEST:g}: consistent with a constant), and "
        "Welch's t between each pair of covers with two beds or more",
    )


def _grain_d(r: Run) -> float:
    return (6 * (r.m_p_g / G) / (math.pi * r.m_disp / (r.phi * math.pi / 6 * r.D**3))) ** (1 / 3)


def _ratio(e: dict, c: float) -> dict:
    """An interval (``t_interval``'s) divided by ``c``: its mean, se, ci95 and per-bed
    values."""

    def div(x):
        return None if x is None else x / c

    out = {}
    for k, v in e.items():
        if k in ("mean", "se"):
            out[k] = div(v)
        elif k == "ci95":
            out[k] = [div(x) for x in v]
        elif k == "per_bed":
            out[k] = {b: div(x) for b, x in v.items()}
        else:
            out[k] = v
    return out


def convergence_part(
    fams: dict, g, std_mf: dict, std_beds: list, strict: bool = True
) -> dict | None:
    big = fams.get(("convergence", None))
    if not big:
        return None
    beds = list(big.values())
    refs, flagged = _refs(beds, g, strict)
    mf = model_free(beds, refs)
    rows = []
    for mag, v in mf.items():
        s = std_mf.get(mag)
        if s:
            for what in ("mass", "f_prime_half_difference"):
                rows.append(
                    dict(
                        quantity=f"model-free {what.replace('_', ' ')}, |a| = {mag:g}",
                        **_rule(s[what], v[what]),
                    )
                )
    st, bg = _references_summary(std_beds, strict), _references_summary(beds, strict)
    for fr in st:
        if fr in bg:
            rows.append(dict(quantity=f"steady reference F* at Fr {fr}", **_rule(st[fr], bg[fr])))
    return dict(
        rows=rows,
        not_steady=flagged,
        beds=len(beds),
        rule="passes when |change| < 1.96 x the combined standard error (the beds' "
        "scatter of each bed, sqrt(se_1^2 + se_2^2)) and |change| < 3 % of the "
        "standard bed's value; the standard bed: every bed of the ramps part",
    )


def _rule(a: dict, b: dict) -> dict:
    ch = b["mean"] - a["mean"]
    se = math.hypot(a["se"], b["se"]) if np.isfinite(a["se"]) and np.isfinite(b["se"]) else math.nan
    rel = ch / a["mean"] if a["mean"] else math.nan
    within_se = bool(abs(ch) < 1.96 * se) if np.isfinite(se) else None
    within_3 = bool(abs(rel) < 0.03) if np.isfinite(rel) else None
    return dict(
        standard=a["mean"],
        standard_se=a["se"],
        large=b["mean"],
        large_se=b["se"],
        change=ch,
        change_relative=rel,
        combined_se=se,
        within_1_96_se=within_se,
        within_3_percent=within_3,
        passes=bool(within_se and within_3) if within_se is not None else None,
    )


SERIES_BATCHES = 20  # batches of the recorded series' momentum check


def series_check(r: Run, batches: int = SERIES_BATCHES) -> dict | None:
    """The recorded series against the momentum balance (issue 34 item 1, its second
    check): the change in the free grains' recorded momentum P over the series against
    the integral of the recorded drag less the floor's load (with the weight and the gas),
    int (F - F_floor) dt, trapezoids between the samples. The samples are instants, so the
    two differ by a sampling error: per sample interval d_i = Delta P_i - trapezoid_i,
    summed in ``batches`` consecutive batches; z = the sum / sqrt(sum of batch sums^2)
    (independent batches: z ~ N(0, 1)) and p two-sided of Student's t (batches - 1 dof)."""
    if r.P is None:
        return None
    ok = np.isfinite(r.P) & np.isfinite(r.F) & np.isfinite(r.F_floor)
    if ok.sum() < 2 * batches + 1:
        return None
    t, P, f = r.t[ok], r.P[ok], (r.F - r.F_floor)[ok]
    d = np.diff(P) - 0.5 * (f[1:] + f[:-1]) * np.diff(t)
    sums = np.array([c.sum() for c in np.array_split(d, batches)])
    total = float(d.sum())
    err = float(np.sqrt(np.sum(sums**2)))
    z = total / err if err > 0 else 0.0
    tb = paired(sums)
    impulse = float(np.sum(0.5 * (np.abs(f[1:]) + np.abs(f[:-1])) * np.diff(t)))
    return dict(
        delta_P=float(P[-1] - P[0]),
        integral=float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t))),
        discrepancy=total,
        sampling_error=err,
        z=float(z),
        p=tb["p"],
        relative_to_impulse=total / impulse if impulse > 0 else math.nan,
        samples=int(ok.sum()),
    )


def series_summary(runs: list[Run]) -> dict:
    per = {r.key: c for r in runs if (c := series_check(r)) is not None}
    zs = np.array([v["z"] for v in per.values()], float)
    ps = np.array([v["p"] for v in per.values()], float)
    return dict(
        per_run=per,
        runs=len(per),
        worst_abs_z=float(np.max(np.abs(zs))) if len(zs) else math.nan,
        rms_z=float(np.sqrt(np.mean(zs**2))) if len(zs) else math.nan,
        below_p05=int(np.sum(ps < 0.05)) if len(ps) else 0,
        expected_below_p05=0.05 * len(ps),
        worst_relative=float(np.max(np.abs([v["relative_to_impulse"] for v in per.values()])))
        if per
        else math.nan,
        rule="per run: Delta P of the free grains over the recorded series against "
        "int (F_drag - F_floor) dt (F_floor: the floor's load with the weight and the "
        f"gas), trapezoids between samples; the difference over its sampling error from "
        f"{SERIES_BATCHES} batches of consecutive sample intervals (z ~ N(0, 1) if the "
        "records agree); rms z near 1 and about 5 % of runs with p < 0.05 is agreement",
    )


def momentum_balance(runs: list[Run]) -> dict:
    per = {
        r.key: dict(label=r.label, part=r.part, worst_residual_fraction=r.residual_worst)
        for r in runs
    }
    w = [
        (v["worst_residual_fraction"], k)
        for k, v in per.items()
        if np.isfinite(v["worst_residual_fraction"])
    ]
    worst = max(w) if w else (math.nan, None)
    return dict(
        per_run=per,
        worst=worst[0],
        worst_run=worst[1],
        series_check=series_summary(runs),
        identity="drag = dP/dt . e + floor load (floor + weight + gas along -e); "
        "momentum_residual_fraction = |residual| / the largest force of the "
        "balance, per sample; the worst over the run in its attrs",
    )


# ------------------------------------------------------------------- summary


def summarize(study: StudyFolder, rs, plan: list) -> dict:
    """Every number of the report, from the study folder, the study's scale ``rs``
    (``response.ResponseScale``) and its planned runs ``plan`` (``response.runs``)."""
    man = study.manifest
    fr_range = tuple(rs.froude_range)
    runs = [_run(e) for e in {e.key + e.params.get("part", ""): e for e in study.select()}.values()]
    uniq = {r.key: r for r in runs}
    g, sinfo = steady_shape(*fr_range)
    strict = rs.reference_travel_D is None
    sinfo["policy"] = (
        "a reference whose MSER-5 start sits at its search limit (experiment.steady_error's "
        "flag) is flagged and its bed left out of every number that needs F_steady; one "
        "short of the 2 % precision target is flagged and kept"
        if strict
        else "smoke-test scale (references of a fixed travel): references flagged not steady are "
        "listed and KEPT, so that every analysis runs; its numbers test the code, not the "
        "physics"
    )
    fams = families(runs, fr_range)
    ramp_beds = list(fams.get(("ramps", None), {}).values())
    # what the study's (fixed) definitions plan, against the results there: a sweep
    # run part by part has only the parts begun in its study.json
    planned = {}
    for r in plan:
        planned.setdefault(r.params["part"], set()).add(r.key)
    missing = [
        dict(key=r.key, part=r.params["part"], label=r.label, replica=r.params.get("replica"))
        for r in plan
        if r.key not in uniq
    ]
    s = dict(
        study=man["study"],
        scale=man["scale"],
        runs=len({r.key for r in plan}),
        runs_done=len(uniq),
        missing=sorted({m["key"] for m in missing}),
        missing_runs=missing,
        parts={p: dict(planned=len(k), done=len(k & set(uniq))) for p, k in planned.items()},
        replicas=len(ramp_beds),
    )
    s["momentum_balance"] = momentum_balance(list(uniq.values()))
    refs, flagged = _refs(ramp_beds, g, strict) if ramp_beds else ({}, [])
    sinfo["per_bed"] = _ref_table(ramp_beds)
    sinfo["not_steady"] = flagged
    sinfo["beds_usable"] = sorted(refs)
    sinfo["references"] = _references_summary(ramp_beds, strict) if ramp_beds else {}
    s["steady_reference"] = sinfo
    usable = [b for b in ramp_beds if b.replica in refs]
    s["noise"] = noise_of(usable) if usable else None
    s["_fams"], s["_refs"], s["_g"], s["_beds"] = fams, refs, g, ramp_beds
    s["_strict"] = strict
    s["model_free_added_mass"] = dict(
        by_magnitude=model_free(ramp_beds, refs),
        unit="mass: (F_acc - F_dec) / (2 |a|) in phi rho_p V (phi the bed's packing fraction, "
        "V the intruder's volume); f_prime_half_difference: (F'_acc - F'_dec) / 2",
        method=f"ramp samples in {FR_BINS} equal Froude bins over the ramps' range; per bed and "
        "bin the accelerating minus the decelerating ramp's mean; per bed the mean over "
        "the bins; the mean over beds with the 95 % t interval (n_beds - 1 degrees of "
        "freedom). The mass needs no steady reference (the steady drag cancels at "
        "matched Fr); F' uses each bed's F_steady (beds with a reference flagged not "
        "steady are left out of F')",
        beds_for_f_prime=sorted(refs),
    )
    mfa = s["model_free_added_mass"]
    mfa["linearity"] = linearity(mfa["by_magnitude"])
    if usable:
        fitter = Fitter(usable, refs, s["noise"]["at"])
        rm = compare_models(fitter, linearity=mfa["linearity"])
        s["response_models"] = rm
        rm["noise_definition"] = NOISE_DEFINITION
        s["_fitter"] = fitter
        chosen = rm["selection"]["chosen"]
        if mfa["linearity"]:
            lin = linearity(mfa["by_magnitude"], rm["models"].get(CONSTANT))
            mfa["linearity"].update(constant_fit=lin.get("constant_fit"))
        pred = predicted_model_free(fitter, usable, refs, list(rm["models"]))
        mfa["predicted_by_model"] = pred
        mfa["predicted_by_chosen"] = pred.get(chosen)
        rm["systematic_misfits"] = {
            m: systematic_misfits(fitter, m, refs) for m in dict.fromkeys([chosen, CONSTANT]) if m
        }
        rm["design"] = design_confound(rm, fitter)
        rm["answer_study"] = answer_comparison(rm, fitter)
        s["momentum_balance"]["mobilised"] = momentum_split(usable, refs)
        s["after_ramp"] = after_ramp(usable, refs)
        s["position_matching"] = position_matching(usable, refs, s, chosen)
    else:
        s["response_models"] = dict(
            models={}, selection=dict(chosen=None, rule="no bed with both steady references")
        )
        chosen = None
        s["momentum_balance"]["mobilised"] = None
        s["after_ramp"] = None
        s["position_matching"] = None
    s["lead_in_check"] = lead_in_check(ramp_beds)
    s["added_mass_vs_cover"] = depth_part(fams, g, chosen, strict)
    s["acceleration_convergence"] = convergence_part(
        fams, g, s["model_free_added_mass"]["by_magnitude"], ramp_beds, strict
    )
    s["thesis_protocol"] = thesis_protocol(list(uniq.values()), refs, fr_range[1])
    s["finite_size_95"] = finite_size_95()
    cv = s["acceleration_convergence"]
    converged = None if not cv else all(r.get("passes") for r in cv["rows"])
    if usable:
        cover = next((r.cover_d for r in s["_fitter"].runs), None)
        s["response_models"]["chosen_law"] = chosen_law(
            s["response_models"], s["_fitter"], cover, converged
        )
    return s


def finite_size_95(path: Path = FINITE_SIZE_SUMMARY) -> dict | None:
    """The finite-size study's verdict on the standard bed under its 95 % rule (its
    ``finite_size.standard_stands_95``, ``standard_95`` and ``drift_from_standard``): which
    of the standard bed's dimensions stand, and the drift of the steady drag from it."""
    try:
        fs = json.loads(Path(path).read_text())["finite_size"]
    except (OSError, KeyError, ValueError):
        return None
    stands = fs.get("standard_stands_95") or {}
    return dict(
        source="docs/studies/finite-size-standard/summary.json",
        standard_stands_95=stands,
        fails=sorted(k for k, v in stands.items() if v is False),
        standard_95=fs.get("standard_95"),
        drift_from_standard=fs.get("drift_from_standard"),
        rule_95=fs.get("rule_95"),
    )


def position_matching(beds: list[Bed], refs: dict, s: dict, chosen: str | None) -> dict:
    """How far the references' drag varies along the bed, and what a position-matched
    reference changes: the model-free F' difference and the constant and chosen laws'
    parameters with each reference."""
    var = {b.replica: position_variation(b) for b in beds}
    mf_pos = model_free(beds, refs, position=True)
    mf = s["model_free_added_mass"]["by_magnitude"]
    fp = {
        mag: dict(
            mean_reference=mf[mag]["f_prime_half_difference"]["mean"],
            position_matched=v["f_prime_half_difference"]["mean"],
            position_matched_ci95=v["f_prime_half_difference"]["ci95"],
        )
        for mag, v in mf_pos.items()
        if mag in mf
    }
    laws = {}
    fpos = Fitter(beds, refs, s["noise"]["at"], position=True)
    for model in dict.fromkeys([CONSTANT, chosen]):
        if model is None:
            continue
        f0 = s["_fitter"].fit(model, s["_fitter"].runs)
        f1 = fpos.fit(model, fpos.runs)
        laws[model] = dict(
            mean_reference=s["_fitter"].params(model, f0),
            position_matched=fpos.params(model, f1),
            error_mean_reference=_rms(
                list(s["_fitter"].residuals(model, f0, s["_fitter"].runs).values())
            ),
            error_position_matched=_rms(list(fpos.residuals(model, f1, fpos.runs).values())),
        )
    rms = [
        v[str(fr)]["rms_fraction"] for v in var.values() for fr in (beds[0].fr_lo, beds[0].fr_hi)
    ]
    return dict(
        per_bed=var,
        rms_fraction_mean=float(np.nanmean(rms)) if rms else math.nan,
        correlation=t_interval([v["correlation"] for v in var.values()]),
        f_prime_half_difference=fp,
        laws=laws,
        bin_D=POSITION_BIN_D,
        rule=f"the position-matched reference: each reference's bin means over "
        f"{POSITION_BIN_D:g} D of its displacement, interpolated between bin "
        "centres to the ramp sample's displacement, combined in Fr with g",
    )


SUMMARY_KEYS = (
    "study",
    "scale",
    "runs",
    "runs_done",
    "missing_runs",
    "parts",
    "replicas",
    "momentum_balance",
    "steady_reference",
    "noise",
    "model_free_added_mass",
    "response_models",
    "position_matching",
    "after_ramp",
    "lead_in_check",
    "added_mass_vs_cover",
    "acceleration_convergence",
    "thesis_protocol",
    "finite_size_95",
)


def summary_json(s: dict) -> dict:
    out = {k: _public(s.get(k)) for k in SUMMARY_KEYS}
    sr = out["steady_reference"]
    if sr:
        sr.pop("table_froude", None)
    return out


# ------------------------------------------------------------------- figures


def _ens_curve(rows, key):
    x = np.array([r[key]["mean"] for r in rows], float)
    lo = np.array([r[key]["ci95"][0] for r in rows], float)
    hi = np.array([r[key]["ci95"][1] for r in rows], float)
    return x, lo, hi


def _binned_over_beds(fitter: Fitter, runs, what, model=None, fit=None, x="sigma"):
    """Per bin index (travel) or per Fr bin: the mean over runs of a binned quantity:
    F' (``what`` = "fprime") of the data or of a model's prediction."""
    per = {}
    for r in runs:
        d = fitter.data[r.key]
        y = d["y"] if model is None else fitter.predict(model, fit, r)
        fp = 1 + y / d["fs"]
        for k, (sg, v) in enumerate(zip(d["sigma"], fp)):
            per.setdefault(round(float(sg), 6), []).append(float(v))
    xs = sorted(per)
    ens = [t_interval(per[k]) for k in xs]
    return np.array(xs), ens


def _mark_flagged(s, ax) -> None:
    """Name on the figure the references above the 2 % precision target (kept)."""
    high = [r for r in s["steady_reference"].get("per_bed", []) if r["relative_error"] >= 0.02]
    if high:
        ax.text(
            0.02,
            0.02,
            "references above 2 %: "
            + ", ".join(f"bed {r['replica']} Fr {r['froude']:g}" for r in high),
            transform=ax.transAxes,
            fontsize=5,
            color="tab:red",
            va="bottom",
        )


def fig_travel(s, out: Path):
    """F' against travel since the ramp began (bins), the hold visible, with the constant
    and the chosen law's predictions (fit on every bed)."""
    fitter = s.get("_fitter")
    rm = s["response_models"]
    chosen = rm["selection"].get("chosen")
    if fitter is None or chosen is None:
        return None
    plt = _plt()
    mags = sorted({abs(r.acceleration) for r in fitter.runs})
    fig, axes = plt.subplots(
        1,
        len(mags),
        figsize=(3.1 * len(mags), 3.2),
        sharey=True,
        constrained_layout=True,
        squeeze=False,
    )
    fits = {m: fitter.fit(m, fitter.runs) for m in dict.fromkeys([CONSTANT, chosen])}
    for ax, mag in zip(axes[0], mags):
        for sign, col, mk in ((1, "tab:red", "o"), (-1, "tab:blue", "s")):
            runs = [r for r in fitter.runs if r.acceleration == sign * mag]
            if not runs:
                continue
            x, ens = _binned_over_beds(fitter, runs, "fprime")
            m = np.array([e["mean"] for e in ens])
            se = np.array([e["se"] if np.isfinite(e["se"]) else 0 for e in ens])
            ax.errorbar(
                x,
                m,
                yerr=se if len(runs) > 1 else None,
                fmt=mk,
                ms=2.5,
                color=col,
                lw=0.6,
                capsize=1.5,
                alpha=0.8,
                label="accelerating" if sign > 0 else "decelerating",
            )
            for model, ls in ((CONSTANT, "--"), (chosen, "-")):
                if model == CONSTANT and chosen == CONSTANT and ls == "-":
                    continue
                xp, ep = _binned_over_beds(fitter, runs, "fprime", model, fits[model])
                ax.plot(xp, [e["mean"] for e in ep], ls, color=col, lw=1.1)
            ramp = np.mean([(r.s1 - r.s0) / r.D for r in runs])
            ax.axvline(ramp, color=col, lw=0.6, ls=":")
        ax.axhline(1, color="k", lw=0.5)
        ax.set_title(rf"$|a| = {mag:g}\ \mathrm{{m\,s^{{-2}}}}$", fontsize=9)
        ax.set_xlabel(r"travel since the ramp began, $s/D$")
    axes[0][0].set_ylabel(r"$F' = F / F_\mathrm{steady}(\mathrm{Fr})$")
    axes[0][0].plot([], [], "k--", lw=1.1, label=r"constant $m_a$")
    if chosen != CONSTANT:
        axes[0][0].plot([], [], "k-", lw=1.1, label=f"chosen: {chosen.replace('_', ' ')}")
    _mark_flagged(s, axes[0][0])
    axes[0][0].legend(fontsize=6)
    return _save(fig, out, "f_prime_travel")


def fig_froude(s, out: Path):
    """F' along the ramps against Fr (ramp samples binned in Fr), with the constant and the
    chosen law's predictions."""
    fitter = s.get("_fitter")
    rm = s["response_models"]
    chosen = rm["selection"].get("chosen")
    if fitter is None or chosen is None:
        return None
    plt = _plt()
    mags = sorted({abs(r.acceleration) for r in fitter.runs})
    fits = {m: fitter.fit(m, fitter.runs) for m in dict.fromkeys([CONSTANT, chosen])}
    fig, axes = plt.subplots(
        1,
        len(mags),
        figsize=(3.1 * len(mags), 3.2),
        sharey=True,
        constrained_layout=True,
        squeeze=False,
    )
    refs = s["_refs"]
    for ax, mag in zip(axes[0], mags):
        for sign, col, mk in ((1, "tab:red", "o"), (-1, "tab:blue", "s")):
            runs = [r for r in fitter.runs if r.acceleration == sign * mag]
            if not runs:
                continue
            lo, hi = sorted((runs[0].fr0, runs[0].fr1))
            edges = np.linspace(lo, hi, FR_BINS + 1)
            per = {k: {"data": [], CONSTANT: [], chosen: []} for k in range(FR_BINS)}
            for r in runs:
                on = (r.t > r.t0) & (r.t <= r.t1)
                fs = refs[r.replica](r.fr[on])
                preds = {m: basis(r, m, fits[m]["theta"])[on] @ fits[m]["coef"] for m in fits}
                for k in range(FR_BINS):
                    mm = (r.fr[on] >= edges[k]) & (r.fr[on] < edges[k + 1])
                    if mm.sum() < 2:
                        continue
                    per[k]["data"].append(float(np.mean(r.F[on][mm] / fs[mm])))
                    for m in fits:
                        per[k][m].append(float(np.mean(1 + preds[m][mm] / fs[mm])))
            ks = [k for k in per if per[k]["data"]]
            xc = 0.5 * (edges[:-1] + edges[1:])[ks]
            ens = [t_interval(per[k]["data"]) for k in ks]
            m = np.array([e["mean"] for e in ens])
            se = np.array([e["se"] if np.isfinite(e["se"]) else 0 for e in ens])
            ax.errorbar(
                xc,
                m,
                yerr=se if len(runs) > 1 else None,
                fmt=mk,
                ms=3,
                color=col,
                capsize=2,
                lw=0.6,
                label="accelerating" if sign > 0 else "decelerating",
            )
            ax.plot(xc, [np.mean(per[k][CONSTANT]) for k in ks], "--", color=col, lw=1.1)
            if chosen != CONSTANT:
                ax.plot(xc, [np.mean(per[k][chosen]) for k in ks], "-", color=col, lw=1.1)
        ax.axhline(1, color="k", lw=0.5)
        ax.set_title(rf"$|a| = {mag:g}\ \mathrm{{m\,s^{{-2}}}}$", fontsize=9)
        ax.set_xlabel(r"$\mathrm{Fr} = 2v/\sqrt{gR}$")
    axes[0][0].set_ylabel(r"$F' = F / F_\mathrm{steady}(\mathrm{Fr})$ (ramp)")
    axes[0][0].plot([], [], "k--", lw=1.1, label=r"constant $m_a$")
    if chosen != CONSTANT:
        axes[0][0].plot([], [], "k-", lw=1.1, label=f"chosen: {chosen.replace('_', ' ')}")
    _mark_flagged(s, axes[0][0])
    axes[0][0].legend(fontsize=6)
    return _save(fig, out, "f_prime_froude")


def fig_split(s, out: Path):
    sp = (s["momentum_balance"] or {}).get("mobilised")
    if not sp:
        return None
    plt = _plt()
    mags = sorted({abs(a) for a in sp})
    fig, axes = plt.subplots(
        1,
        len(mags),
        figsize=(3.1 * len(mags), 3.2),
        sharey=True,
        constrained_layout=True,
        squeeze=False,
    )
    mpg = s["_fitter"].runs[0].m_p_g
    for ax, mag in zip(axes[0], mags):
        for sign, ls in ((1, "-"), (-1, "--")):
            v = sp.get(float(sign * mag))
            if not v:
                continue
            x = np.array([b["travel_D"] for b in v["bins"]])
            for part, col in (("extra", "k"), ("momentum", "tab:orange"), ("floor", "tab:green")):
                m = np.array([b[part]["mean"] for b in v["bins"]], float)
                se = np.array([b[part]["se"] for b in v["bins"]], float)
                ax.plot(x, m / mpg, ls, color=col, lw=1)
                if np.isfinite(se).any():
                    ax.fill_between(x, (m - se) / mpg, (m + se) / mpg, color=col, alpha=0.15, lw=0)
            ends = [(r.s1 - r.s0) / r.D for r in s["_fitter"].runs if r.acceleration == sign * mag]
            if ends:
                ax.axvline(np.mean(ends), color="0.4", lw=0.6, ls=":")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(rf"$|a| = {mag:g}\ \mathrm{{m\,s^{{-2}}}}$", fontsize=9)
        ax.set_xlabel(r"travel since the ramp began, $s/D$")
    axes[0][0].set_ylabel(r"extra drag $\Delta F / (m_p g)$")
    for part, col in (
        ("extra drag", "k"),
        ("grains' momentum change", "tab:orange"),
        ("floor load", "tab:green"),
    ):
        axes[0][0].plot([], [], color=col, label=part)
    axes[0][0].plot([], [], "-", color="0.55", label="accelerating (any colour)")
    axes[0][0].plot([], [], "--", color="0.55", label="decelerating (any colour)")
    axes[0][0].legend(fontsize=6)
    return _save(fig, out, "momentum_split")


def fig_model_free(s, out: Path):
    mf = s["model_free_added_mass"]["by_magnitude"]
    if not mf:
        return None
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.0, 3.2), constrained_layout=True)
    mags = sorted(mf)
    for i, mag in enumerate(mags):
        v = mf[mag]["mass"]
        lo, hi = v["ci95"]
        err = [[v["mean"] - lo], [hi - v["mean"]]] if np.isfinite(lo) else None
        a1.errorbar([mag / G], [v["mean"]], yerr=err, fmt="o", color="k", capsize=3)
        for b, x in mf[mag]["mass"]["per_bed"].items():
            a1.plot([mag / G * 1.03], [x], ".", color="0.6", ms=3)
        c = plt.cm.viridis(0.1 + 0.8 * i / max(len(mags) - 1, 1))
        rows = mf[mag]["by_froude"]
        x = np.array([np.mean(r["froude"]) for r in rows])
        m = np.array([r["f_prime_half_difference"]["mean"] for r in rows], float)
        lo = np.array([r["f_prime_half_difference"]["ci95"][0] for r in rows], float)
        hi = np.array([r["f_prime_half_difference"]["ci95"][1] for r in rows], float)
        a2.plot(x, m, "o-", ms=3, color=c, lw=1, label=rf"$|a| = {mag:g}\ \mathrm{{m\,s^{{-2}}}}$")
        if np.isfinite(lo).any():
            a2.fill_between(x, lo, hi, color=c, alpha=0.2, lw=0)
    a1.axhline(0, color="k", lw=0.5)
    a1.set_xscale("log")
    a1.set_xlim(min(mags) / G / 1.5, max(mags) / G * 1.5)
    plain_log_ticks(a1)
    a1.set_xlabel(r"$|a|/g$")
    a1.set_ylabel(r"$(F_\mathrm{acc} - F_\mathrm{dec}) / (2|a|)\ /\ (\phi\rho_p V)$")
    a2.axhline(0, color="k", lw=0.5)
    a2.set_xlabel(r"$\mathrm{Fr}$")
    a2.set_ylabel(r"$(F'_\mathrm{acc} - F'_\mathrm{dec}) / 2$")
    a2.legend(fontsize=6)
    return _save(fig, out, "model_free_added_mass")


def fig_models(s, out: Path):
    """Left: each model minus the best over the bed folds, paired over beds (mean +- SE of
    the per-bed differences, the beds as dots); right: the leave-one-|a|-out error per
    held-out |a|."""
    rm = s["response_models"]
    if not rm.get("models"):
        return None
    plt = _plt()
    sel = rm["selection"]
    names = ["none"] + list(rm["models"])
    rows = dict(none=rm["no_response"], **rm["models"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.0, 3.2), constrained_layout=True)
    x = np.arange(len(names))
    for i, n in enumerate(names):
        d = (sel.get("paired_vs_best") or {}).get(n)
        if not d or not np.isfinite(d["mean"]):
            continue
        se = d["se"] if np.isfinite(d["se"]) else 0
        a1.errorbar([i], [d["mean"]], yerr=[se], fmt="o", color="k", capsize=2)
        a1.plot([i + 0.15] * len(d["per_bed"]), list(d["per_bed"].values()), ".", color="0.6", ms=3)
    a1.axhline(0, color="k", lw=0.5)
    a1.set_xticks(x, [n.replace("_", "\n") for n in names], fontsize=6)
    a1.set_ylabel("bed-fold error minus the best's (noise units)")
    a1.set_title(f"paired over beds (best: {sel.get('smallest_error')})", fontsize=8)
    ch = sel.get("chosen")
    for ax in (a1, a2):
        if ch:
            ax.axvline(names.index(ch), color="tab:red", lw=0.8, alpha=0.5)
    mags = rm["magnitudes"]
    for j, mag in enumerate(mags):
        c = plt.cm.viridis(0.1 + 0.8 * j / max(len(mags) - 1, 1))
        e = [
            next(
                (f["error"] for f in rows[n]["magnitude_folds"]["folds"] if f["test"] == mag),
                np.nan,
            )
            for n in names
        ]
        a2.plot(
            x + 0.08 * (j - len(mags) / 2),
            e,
            "s",
            color=c,
            ms=4,
            label=rf"held out $|a| = {mag:g}\ \mathrm{{m\,s^{{-2}}}}$",
        )
    a2.plot(x, [rows[n]["magnitude_folds"]["error"] for n in names], "k_", ms=12, label="all |a|")
    fl = (rm.get("error_floor") or {}).get("all")
    if fl and np.isfinite(fl):
        a2.axhline(fl, color="k", lw=0.5, ls=":", label="floor (F_steady's error)")
    a2.set_xticks(x, [n.replace("_", "\n") for n in names], fontsize=6)
    a2.set_ylabel("leave-one-|a|-out error (noise units)")
    a2.legend(fontsize=6)
    return _save(fig, out, "model_errors")


def fig_thesis(s, out: Path):
    th = s.get("thesis_protocol")
    if not th:
        return None
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.0, 3.2), constrained_layout=True)
    accs = sorted(th["by_acceleration"])
    for i, a in enumerate(accs):
        v = th["by_acceleration"][a]
        c = plt.cm.viridis(0.1 + 0.8 * i / max(len(accs) - 1, 1))
        b = v["bins"]
        if b:
            x = np.array([r["froude"] for r in b])
            m, lo, hi = _ens_curve(b, "f_prime")
            n = v["replicas"]
            a1.plot(
                x,
                m,
                "o-",
                ms=3,
                color=c,
                lw=1,
                label=rf"$a = {a:g}\ \mathrm{{m\,s^{{-2}}}}$ ({n} beds)",
            )
            if n >= 3 and np.isfinite(lo).any():
                a1.fill_between(x, lo, hi, color=c, alpha=0.2, lw=0)
            else:  # per-bed curves instead of a t(1 dof) band
                reps = sorted({k for r in b for k in r["f_prime"]["per_bed"]})
                for k in reps:
                    a1.plot(
                        x, [r["f_prime"]["per_bed"].get(k, np.nan) for r in b], ":", color=c, lw=0.7
                    )
            if v["thesis_table_4_1"]:
                t = v["thesis_table_4_1"]
                xx = np.geomspace(max(x.min(), 0.01), x.max(), 100)
                a1.plot(xx, analysis.power_model(t, xx), ":", color=c, lw=1.2)
        for cv in v["curves"]:
            a2.plot(cv["travel_D"], cv["f_prime"], "-", color=c, lw=0.8, alpha=0.8)
        if v["curves"]:
            a2.axvline(np.mean([cv["ramp_end_D"] for cv in v["curves"]]), color=c, lw=0.6, ls=":")
    if any(th["by_acceleration"][a]["thesis_table_4_1"] for a in accs):
        a1.plot([], [], "k:", label="thesis Table 4-1")
    for ax in (a1, a2):
        ax.axhline(1, color="k", lw=0.5)
    a1.set_xscale("log")
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter  # drawing only

    lo_, hi_ = a1.get_xlim()
    ticks = [x for x in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0) if lo_ <= x <= hi_]
    a1.xaxis.set_major_locator(FixedLocator(ticks))
    a1.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    a1.xaxis.set_minor_formatter(NullFormatter())
    a1.set_xlabel(r"$\mathrm{Fr}$")
    a1.set_ylabel(r"$F' = F / F_\mathrm{steady}(\mathrm{Fr})$")
    a1.legend(fontsize=6)
    a2.set_xlim(0, 1.2)
    for i, a in enumerate(accs):
        c = plt.cm.viridis(0.1 + 0.8 * i / max(len(accs) - 1, 1))
        a2.plot([], [], "-", color=c, label=rf"$a = {a:g}\ \mathrm{{m\,s^{{-2}}}}$")
    a2.plot([], [], ":", color="0.4", label="ramp's end")
    a2.legend(fontsize=6, loc="lower right")
    a2.set_xlabel(r"travel from rest, $s/D$")
    a2.set_ylabel(r"$F'$ (bins of %g $D$, one line per bed)" % TRAVEL_BIN_D)
    return _save(fig, out, "thesis_protocol")


def fig_depth(s, out: Path):
    dp = s.get("added_mass_vs_cover")
    if not dp or not dp["rows"]:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.6, 3.2), constrained_layout=True)
    cs = np.array([r["cover_d"] for r in dp["rows"]])
    cc = np.linspace(0, cs.max() * 1.05, 50)
    col_per_d = np.mean([r["overburden_column"] / r["cover_d"] for r in dp["rows"]])
    for mag in sorted({k for r in dp["rows"] for k in r["model_free"]}):
        for r in dp["rows"]:
            v = r["model_free"].get(mag)
            if not v:
                continue
            one = v["n"] < 2
            lo, hi = v["ci95"]
            err = None if one or not np.isfinite(lo) else [[v["mean"] - lo], [hi - v["mean"]]]
            ax.errorbar(
                [r["cover_d"]],
                [v["mean"]],
                yerr=err,
                fmt="o",
                capsize=3,
                color="k",
                mfc="white" if one else "k",
            )
            if one:
                ax.annotate(
                    "n = 1",
                    (r["cover_d"], v["mean"]),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=6,
                )
            ax.plot(
                [r["cover_d"] + 0.25] * len(v["per_bed"]),
                list(v["per_bed"].values()),
                ".",
                color="0.6",
                ms=3,
            )
        ln = dp["verdict"][mag]["lines"]
        ax.plot(
            cc,
            np.full_like(cc, ln["constant"]["value"]),
            "-",
            color="tab:blue",
            lw=1,
            label="cover-independent (mean)",
        )
        ax.plot(
            cc,
            ln["column"]["k"] * col_per_d * cc,
            "--",
            color="tab:red",
            lw=1,
            label=rf"column scaling, ${ln['column']['k']:.2g}\times$ column",
        )
        if ln["linear"].get("slope") is not None and np.isfinite(ln["linear"]["slope"]):
            ax.plot(
                cc,
                ln["linear"]["intercept"] + ln["linear"]["slope"] * cc,
                ":",
                color="tab:green",
                lw=1.2,
                label="linear in cover",
            )
    ax.axhline(1, color="0.5", lw=0.6, ls="-.", label="displaced mass")
    ax.set_xlabel(r"cover above the intruder ($d_p$)")
    ax.set_ylabel(r"model-free added mass / $(\phi\rho_p V)$")
    ax.set_xlim(0, cs.max() * 1.05)
    ax.legend(fontsize=6)
    return _save(fig, out, "added_mass_vs_cover")


# -------------------------------------------------------------------- report


def _ci(e, spec=".3g"):
    if not e or e.get("mean") is None or not np.isfinite(e["mean"]):
        return "n/a"
    lo, hi = e.get("ci95", [math.nan, math.nan])
    if lo is not None and np.isfinite(lo):
        return f"{e['mean']:{spec}} [{lo:{spec}}, {hi:{spec}}]"
    return f"{e['mean']:{spec}} (n = {e.get('n', 1)}: no interval)"


def _param(p, spec=".3g"):
    lo, hi = p["ci95"]
    return f"{p['value']:{spec}}" + (f" [{lo:{spec}}, {hi:{spec}}]" if np.isfinite(lo) else "")


def _pv(d, spec=".3g") -> str:
    """A paired or t-based difference: mean +- SE (t, p; beds sharing its sign)."""
    if not d or d.get("mean") is None or not np.isfinite(d["mean"]):
        return "n/a"
    txt = (
        f"{d['mean']:+{spec}} +- {d['se']:.2g}"
        if np.isfinite(d.get("se") or math.nan)
        else (f"{d['mean']:+{spec}}")
    )
    if d.get("t_stat") is not None and np.isfinite(d.get("t_stat") or math.nan):
        txt += f" (t = {d['t_stat']:.2f}, p = {d['p']:.2g}"
        if d.get("same_sign") is not None and d.get("n"):
            txt += f"; {d['same_sign']} of {d['n']} beds"
        txt += ")"
    return txt


def _lead_models(s) -> list:
    rm = s["response_models"]
    sel = rm.get("selection", {})
    ch = sel.get("chosen")
    if not ch:
        return [f"<b>No response law chosen</b>: {sel.get('rule', 'no ramps')}."]
    out = []
    best = sel["smallest_error"]
    ex = sel.get("response_exists") or {}
    if ex.get("none_minus_best"):
        out.append(
            f"<b>A response exists</b>{'' if ex['established'] else ' (not established)'}: "
            f"no response minus the best law ({best}) over the bed folds, per-bed errors "
            f"paired over beds: {_pv(ex['none_minus_best'])} noise units. "
            f"<b>The bed folds {'separate' if sel['bed_folds_separate_laws'] else 'do not separate'}"
            " the response laws</b>: each minus the best, paired over beds: "
            + "; ".join(
                f"{k} {_pv(v)}" for k, v in sel["paired_vs_best"].items() if k not in ("none", best)
            )
            + f" (not separated from the best at p &lt; {sel['level']:g}: "
            + ", ".join(sel["not_separated_by_bed_folds"])
            + ")."
        )
    mf = rm["models"]
    mags = rm["magnitudes"]
    if len(mags) > 1:
        top = mags[-1]
        fold = {
            k: next((f for f in v["magnitude_folds"]["folds"] if f["test"] == top), None)
            for k, v in mf.items()
        }
        out.append(
            "<b>What discriminates</b>: leaving one |a| out (error per held-out |a|; at "
            f"|a| = {top:g} m/s2: "
            + ", ".join(f"{k} {f['error']:.3g}" for k, f in fold.items() if f)
            + "; paired over beds against the best there, "
            f"{sel['best_by_magnitude_folds']}: "
            + "; ".join(
                f"{k} {_pv(v)}"
                for k, v in sel["paired_vs_best_magnitude"].items()
                if k not in ("none", sel["best_by_magnitude_folds"])
            )
            + "), and the model-free non-linearity in a (below). Constant added mass: "
            + (
                "rejected: " + "; ".join(sel["constant_rejected_by"])
                if sel["constant_rejected_by"]
                else "not rejected by any test"
            )
            + "."
        )
    row = mf[ch]
    law = rm.get("chosen_law") or {}
    txt = (
        f"<b>Law reported: {row['label']}</b> ({_escape(row['formula'])}); "
        + ", ".join(f"{k} = {_param(p)}" for k, p in row["parameters"].items())
        + f" (masses in phi rho_p V, 95 % jackknife intervals over {rm['n_beds']} beds). "
        f"By the rule: {sel['rule']}. Best predictor leaving one |a| out among the laws the "
        f"bed folds leave: {sel['best_predictor']}; not separated from it: "
        + ", ".join(sel["not_separated_from_best_predictor"])
        + f"; not separated from {ch} by any paired test: "
        + (", ".join(sel["not_separated_from_chosen"]) or "none")
        + ". "
    )
    ls = law.get("length_scale")
    if ls and ls["upper_bound"]:
        txt += (
            f"Its {ls['name']} = {ls['value']:.2g} (~{ls['in_grain_diameters'] or math.nan:.2g} d_p) "
            f"is below the fits' {ls['bin_width']:g} bin width: an upper bound (the build-up "
            "is complete within about one bin, not resolved). "
        )
    if law.get("includes_zero"):
        txt += f"The interval of {', '.join(law['includes_zero'])} includes zero. "
    lm = law.get("long_ramp_mass") or {}
    if lm:
        txt += (
            "Long-ramp mass "
            + ", ".join(f"{k} = {_param(v)}" for k, v in lm.items())
            + " (jackknife 95 %). "
        )
    v = law.get("validity")
    if v:
        conv = {
            None: "in a bed not (yet) shown converged (no convergence runs)",
            True: "in a bed whose convergence test passes",
            False: "in a bed whose convergence test fails",
        }[v["converged"]]
        txt += (
            f"Valid for |a|/g = {v['a_over_g'][0]:.2f}-{v['a_over_g'][1]:.2f}, "
            f"{'both signs' if len(v['signs']) == 2 else 'sign ' + v['signs'][0]}, ramps "
            f"between Fr {v['froude'][0]:.2g} and {v['froude'][1]:.2g} of "
            f"{v['ramp_travel_D'][0]:.2g}-{v['ramp_travel_D'][1]:.2g} D, travel since the ramp "
            f"began up to {v['travel_since_ramp_start_D'][1]:.2g} D, cover "
            f"{v['cover_d']:g} d_p, {conv}."
        )
    out.append(txt)
    b, fl = rm["bins"], rm["error_floor"]
    n = s["noise"]
    mpg = s["_fitter"].runs[0].m_p_g
    errs = "; ".join(
        f"{k} {r['bed_folds']['error_ramp']:.3g} / {r['bed_folds']['error_hold']:.3g}"
        for k, r in [("none", rm["no_response"])] + list(mf.items())
    )
    txt = (
        f"<b>Errors, ramp and hold apart</b>: of the {b['ramp'] + b['hold']} fitted bins "
        f"{b['hold']} ({100 * b['hold_fraction']:.0f} %) are hold bins, where every law "
        "predicts little; bed-fold error on the ramp bins / the hold bins: " + errs + ". "
        f"The noise unit is the bin-to-bin standard deviation of {n['width_D']:g} D bin means "
        "within one steady reference (pooled over beds: "
        + ", ".join(f"{float(x) / mpg:.3g} m_p g at Fr {k}" for k, x in n["at_ends_N"].items())
        + "), not a run-to-run noise; F_steady's own error (SE "
        f"{fl['f_steady_se_m_p_g'][0]:.3g}-{fl['f_steady_se_m_p_g'][1]:.3g} m_p g, an offset per "
        f"bed) puts a floor of {fl['all']:.3g} (ramp {fl['ramp']:.3g}, hold {fl['hold']:.3g}) "
        "under any law's error."
    )
    sm = (rm.get("systematic_misfits") or {}).get(ch)
    if sm and sm["largest"]:
        txt += (
            f" Largest systematic misfits of {ch} (mean over beds, noise units of a bin "
            "mean; F' data vs law): "
            + "; ".join(
                f"{r['acceleration']:+g} m/s2, Fr {r['froude'][0]:.2g}-{r['froude'][1]:.2g}: "
                f"{r['misfit_noise_units']:+.2f} (t = {r['t_stat']:.1f}; F' {r['f_prime_data']:.2f} "
                f"vs {r['f_prime_law']:.2f})"
                for r in sm["largest"][:4]
            )
            + "."
        )
    out.append(txt)
    return out


def _lead_model_free(s) -> list:
    mfa = s["model_free_added_mass"]
    mf = mfa["by_magnitude"]
    if not mf:
        return []
    out = [
        "<b>Model-free added mass</b> (F_acc - F_dec)/(2|a|) at matched Fr, phi rho_p V, "
        "mean over beds [95 % t interval]: "
        + "; ".join(
            f"|a| = {m:g} m/s2: {_ci(v['mass'])}, (F'_acc - F'_dec)/2 = "
            f"{_ci(v['f_prime_half_difference'])}"
            for m, v in mf.items()
        )
        + "."
    ]
    lin = mfa.get("linearity")
    if lin:
        pred = mfa.get("predicted_by_chosen") or {}
        ch = s["response_models"]["selection"].get("chosen")
        cf = lin.get("constant_fit") or {}
        txt = (
            "<b>It is not linear in a</b>" if lin["rejects_constant"] else "<b>Linearity in a</b>"
        ) + (
            ": (F'_acc - F'_dec)/2/|a| = "
            + ", ".join(f"{v['mean']:.3g}" for v in lin["f_prime_half_difference_per_a"].values())
            + " per m/s2 at |a| = "
            + ", ".join(f"{m:g}" for m in lin["f_prime_half_difference_per_a"])
            + "; paired over beds, mass(a_i) - mass(a_j): "
            + "; ".join(
                f"{r['magnitudes'][0]:g} - {r['magnitudes'][1]:g}: {_pv(r)}, Holm p = "
                f"{r['p_holm']:.2g}"
                for r in lin["pairs"]
            )
            + f"; slope against |a| {_pv(lin['slope_per_m_per_s2'])} per m/s2. "
        )
        if cf:
            txt += (
                f"The constant added mass's fit, m_a = {_param(cf['m_a'])}, lies outside the "
                + (", ".join(f"|a| = {m:g}" for m in cf["outside"]) or "no")
                + " interval(s)"
                + (
                    ": a model-free rejection of a constant added mass. "
                    if lin["rejects_constant"]
                    else ". "
                )
            )
        if pred:
            txt += (
                f"The reported law ({ch}) predicts, through the same procedure over the actual "
                "ramps: "
                + ", ".join(
                    f"{pred[m]:.3g} (measured {mf[m]['mass']['mean']:.3g})" for m in mf if m in pred
                )
                + ". "
            )
        dz = s["response_models"].get("design") or {}
        if dz.get("travel_and_a_confounded"):
            q = dz.get("quadratic")
            txt += (
                "The design confounds non-linearity in a with memory in travel: every ramp "
                f"spans the same Fr range, so its travel is {dz['ramp_travel_D_times_a'][0]:.3g} "
                "D / |a| (m/s2)"
                + (
                    f"; the quadratic law (c = {_param(q['c'])}) and the memory laws cannot be "
                    "told apart with these ramps"
                    if q
                    else ""
                )
                + f"; what would: {dz['what_would_separate']}."
            )
        out.append(txt)
    ans = s["response_models"].get("answer_study")
    if ans:
        pm = ans["constant_fit_per_magnitude"]
        out.append(
            f"<b>Beside the answer study</b>: constant m_a here {ans['here']['value']:.3g} "
            f"[{ans['here']['ci95'][0]:.3g}, {ans['here']['ci95'][1]:.3g}], the standard answer "
            f"study's {ans['answer_study']['value']:.3g} [{ans['answer_study']['ci95'][0]:.3g}, "
            f"{ans['answer_study']['ci95'][1]:.3g}]: difference {ans['difference']:+.3g} +- "
            f"{ans['difference_se']:.2g}. The constant fitted on each |a| alone here: "
            + ", ".join(f"{m:g} m/s2: {v:.3g}" for m, v in pm.items())
            + (
                "; the answer study's own per-acceleration values: "
                + ", ".join(
                    f"{k}: {v:.3g}"
                    for k, v in (ans["answer_study"]["by_acceleration"] or {}).items()
                )
            )
            + f". Why they can differ: {ans['why']}."
        )
    return out


def _lead_momentum(s) -> list:
    mb = s["momentum_balance"] or {}
    sp = mb.get("mobilised") or {}
    out = []
    if sp:
        ramp = {
            a: v["impulse_mass"].get("ramp") for a, v in sp.items() if v["impulse_mass"].get("ramp")
        }
        mom = [r["momentum"]["mean"] for r in ramp.values()]
        sig = [
            a
            for a, r in ramp.items()
            if np.isfinite(r["floor"]["ci95"][0])
            and (r["floor"]["ci95"][0] > 0 or r["floor"]["ci95"][1] < 0)
        ]
        ar = s.get("after_ramp") or {}
        com = [v["comoving_25_mass"]["mean"] for v in (ar.get("by_acceleration") or {}).values()]
        out.append(
            "<b>Where the extra force goes, over the ramp</b> (impulse of the extra drag over the "
            "ramp per (v1 - v0), phi rho_p V, mean over beds [95 %]): "
            + "; ".join(
                f"{a:+g} m/s2: {_ci(r['extra'])}, grains' momentum {_ci(r['momentum'])}, floor "
                f"{_ci(r['floor'])}"
                for a, r in ramp.items()
            )
            + f". The grains' momentum takes {min(mom):.2g}-{max(mom):.2g} at every |a|, both signs"
            + (
                f" (the co-moving mass along the ramps: {min(com):.2g}-{max(com):.2g})"
                if com
                else ""
            )
            + "; the floor's share is significant only at "
            + (", ".join(f"{a:+g}" for a in sig) or "no acceleration")
            + " m/s2. The hold terms (and the ramp + hold totals, in the table below) are not "
            "resolved: the reference's error over the hold's time, divided by Delta v, swamps them."
        )
    sc = mb.get("series_check") or {}
    if sc.get("runs"):
        out.append(
            f"<b>Momentum balance</b>: the engine's per-step identity holds to {mb['worst']:.2g} of "
            f"the largest force (worst run); over each recorded series, Delta P of the free "
            f"grains against int (F - F_floor) dt agrees within its sampling error: rms z = "
            f"{sc['rms_z']:.2f} over {sc['runs']} runs, worst |z| = {sc['worst_abs_z']:.2f}, "
            f"{sc['below_p05']} with p &lt; 0.05 (about {sc['expected_below_p05']:.1f} expected by "
            f"chance); largest |difference| {100 * sc['worst_relative']:.2g} % of the series' "
            "impulse."
        )
    return out


def _lead_thesis(s) -> list:
    th = s.get("thesis_protocol")
    if not th:
        return []
    txt = []
    for a, v in th["by_acceleration"].items():
        w = "; ".join(
            f"{x['travel_D'][0]:g}-{x['travel_D'][1]:g} D: {_ci(x['f_prime'])}"
            for x in v["windows"]
        )
        tb = v["travel_below_1_D"]
        per = ", ".join(
            f"bed {k}: "
            + (f"{x:.2g}" if x is not None else f"&gt; {tb['censored_beyond_D'][k]:.2g}")
            for k, x in tb["per_bed"].items()
        )
        txt.append(f"a = {a:g} m/s2 ({v['replicas']} beds): F' over {w}; F' &lt; 1 for {per} D")
    col = th["collapse"]
    at = col["at_travel"]
    fr = col["at_froude_0_2"]
    top = max(th["by_acceleration"])
    v10 = th["by_acceleration"][top]
    out = [
        "<b>The thesis's protocol</b> (from rest, insertion by deletion): " + "; ".join(txt) + ". "
        "Against travel F' collapses across a: "
        + "; ".join(
            f"at {s_:g} D F' = {r['range'][0]:.2f}-{r['range'][1]:.2f}"
            for s_, r in at.items()
            if r["range"]
        )
        + ". The thesis's trend with a at fixed Fr is reproduced (at Fr "
        + ", ".join(sorted({f"{v['froude']:.2g}" for v in fr.values()}))
        + ": F' = "
        + ", ".join(f"{v['f_prime']:.2f}" for v in fr.values())
        + " at a = "
        + ", ".join(f"{a:g}" for a in fr)
        + " m/s2) and is what a travel-controlled start-up transient gives: at fixed Fr the travel "
        "from rest scales as 1/a ("
        + ", ".join(f"{v['travel_D']:.2g} D" for v in fr.values())
        + "), and the other accelerations' F'(travel) at that travel predicts "
        + ", ".join(
            f"{v['travel_controlled']:.2f}"
            for v in fr.values()
            if v.get("travel_controlled") is not None
        )
        + f". At {top:g} m/s2 the deficit persists at constant speed after the ramp ends "
        f"({v10['ramp_end_D']:.2g} D): F' = {_ci(v10['after_ramp_end']['f_prime'])} over the next "
        f"{SPLIT_BIN_D:g} D. Caveat: {th['steady_reference_caveat']}."
    ]
    return out


def _lead_depth_convergence(s) -> list:
    out = []
    dp = s.get("added_mass_vs_cover")
    if dp:
        for mag, v in dp["verdict"].items():
            cm, cc = v["constant_mass"], v["constant_over_column"]
            out.append(
                f"<b>Depth</b> (|a| = {mag:g} m/s2, {v['beds']} beds over "
                f"{len(dp['rows'])} covers"
                + (
                    f"; cover(s) {', '.join(f'{c:g}' for c in v['single_bed_covers'])} d_p of one bed"
                    if v["single_bed_covers"]
                    else ""
                )
                + "): the mass per overburden column falls with cover (slope "
                f"{_pv(_slope_as_pv(cc))} per d_p)"
                + (": <b>excludes column scaling</b>" if v["column_scaling_excluded"] else "")
                + f"; the mass's slope {_pv(_slope_as_pv(cm))} per d_p"
                + (
                    ": <b>cannot yet tell a cover-independent mass from weak growth</b>"
                    if cm.get("consistent")
                    else ": it grows with cover"
                )
                + f" (a cover-independent mass would be {cm['mean']:.2g} x the displaced mass)."
            )
    cv = s.get("acceleration_convergence")
    fs = s.get("finite_size_95") or {}
    txt = "<b>Convergence</b>: "
    if not cv:
        txt += "no run of the convergence part is in: <b>the law is not shown converged</b> in bed size"
    else:
        ok = all(r.get("passes") for r in cv["rows"])
        txt += f"the acceleration effect {'passes' if ok else 'does not pass'} the 95 % rule in the larger bed"
    if fs:
        txt += (
            "; the finite-size study's 95 % rule (steady drag): the standard bed's "
            + (
                ", ".join(fs["fails"]) + " does not stand"
                if fs["fails"]
                else "dimensions all stand"
            )
            + " ("
            + ", ".join(
                f"{k} at {v['d']:g} d_p"
                for k, v in (fs.get("standard_95") or {}).items()
                if k in fs["fails"]
            )
            + " needed)"
        )
    out.append(txt + ".")
    return out


def _lead_in_text(c: dict) -> str:
    if not c or not c.get("samples_compared"):
        return "no lead-in sample shares a time with its reference"
    return (
        f"{c['samples_compared']} lead-in samples compared with their starting speed's "
        f"reference at the same times, largest |difference| {c['worst_relative_difference']:.2g} "
        "of the reference's mean (one settled state per bed)"
    )


def _comoving_text(ar: dict) -> str:
    """Issue 34 item 8: the co-moving mass along the accelerating ramps against the steady
    references', beside the drag."""
    acc = {a: v for a, v in ar["by_acceleration"].items() if a > 0}
    st = [v["mean"] for v in ar["comoving_25_mass_steady"].values() if np.isfinite(v["mean"])]
    if not acc or not st:
        return ""
    m = [v["comoving_25_mass"]["mean"] for v in acc.values()]
    lower = float(np.mean(m)) < float(np.mean(st))
    return (
        f"While accelerating the co-moving mass is {min(m):.3g}-{max(m):.3g} phi rho_p V against "
        f"{min(st):.3g}-{max(st):.3g} in the steady references"
        + (
            " (lower on average), yet the drag rises (the model-free mass is positive): fewer grains "
            "moving with the intruder, the thesis's argument, does not imply a lower drag."
            if lower
            else "."
        )
    )


def _g_monotone_text(g_on_range) -> str:
    g = np.array([b for _, b in g_on_range], float)
    if np.all(np.diff(g) >= 0):
        return ""
    i = int(np.argmin(g))
    return (
        f" The borrowed shape is not monotone: g({g_on_range[i][0]:.3g}) = {g[i]:.3f} &lt; 0 "
        "(the answer study's steady law dips below its value at the range's start)."
    )


def _flagged_text(rows) -> str:
    high = [r for r in rows if r["relative_error"] >= 0.02]
    if not high:
        return ""
    return (
        " References above the 2 % precision target (kept; marked in the table and in "
        "figures 1-2): "
        + ", ".join(
            f"bed {r['replica']} at Fr {r['froude']:g} ({100 * r['relative_error']:.1f} %)"
            for r in high
        )
        + "."
    )


def _sections(s) -> tuple[list, list]:
    rm = s["response_models"]
    sel = rm.get("selection", {})
    lead, sec = [], []
    lead += _lead_models(s)
    lead += _lead_model_free(s)
    lead += _lead_momentum(s)
    lead += _lead_thesis(s)
    lead += _lead_depth_convergence(s)
    if s["missing_runs"]:
        parts = ", ".join(f"{p}: {v['done']} of {v['planned']}" for p, v in s["parts"].items())
        lead.append(
            f"<span class='bad'>{len(s['missing'])} runs not finished</span> (done per "
            f"part: {parts}); every number is from the finished runs only."
        )
    # models table
    if rm.get("models"):
        mpg = s["_fitter"].runs[0].m_p_g
        rows = []
        for name, r in [("none", rm["no_response"])] + list(rm["models"].items()):
            par = ", ".join(f"{k} = {_param(p)}" for k, p in r.get("parameters", {}).items())
            rows.append(
                [
                    ("<b>%s</b>" % name) if r.get("chosen") else name,
                    _escape(r["formula"]),
                    par or "-",
                    f"{r.get('in_sample_error', math.nan):.3g}",
                    f"{r['bed_folds']['error']:.3g} ({r['bed_folds']['error_ramp']:.3g} / "
                    f"{r['bed_folds']['error_hold']:.3g})",
                    _pv(sel.get("paired_vs_best", {}).get(name)),
                    f"{r['magnitude_folds']['error']:.3g} ("
                    + ", ".join(f"{f['error']:.3g}" for f in r["magnitude_folds"]["folds"])
                    + ")",
                    _pv(sel.get("paired_vs_best_magnitude", {}).get(name)),
                ]
            )
        sec.append(
            dict(
                title="Response models, chosen by out-of-sample prediction",
                html=(
                    f"<p>Fitted to {rm['fitted_on']}. Folds: {len(rm['folds']['beds'])} bed folds "
                    f"(fit on the rest, predict the held-out beds), {len(rm['folds']['magnitudes'])} "
                    f"leave-one-|a|-out folds. Noise unit: {NOISE_DEFINITION}; measured: "
                    + ", ".join(
                        f"{float(v) / mpg:.3g} m_p g at Fr {k}"
                        for k, v in s["noise"]["at_ends_N"].items()
                    )
                    + ". Parameter intervals: "
                    "jackknife over beds, t(0.975, n_beds - 1) (length and time scales in log). "
                    f"Selection: {sel.get('rule')}.</p>"
                    + _table(
                        [
                            "model",
                            "formula",
                            "parameters (fit on all beds) [95 %]",
                            "in sample",
                            "bed folds (ramp / hold bins)",
                            "bed folds: minus the best, paired over beds",
                            "leave one |a| out (per held-out |a|: "
                            + ", ".join(f"{m:g}" for m in rm["magnitudes"])
                            + ")",
                            "leave one |a| out: minus the best, paired",
                        ],
                        rows,
                    )
                ),
            )
        )
    sr = s["steady_reference"]
    rows = [
        [
            r["replica"],
            f"{r['froude']:g}",
            f"{r['fstar']:.4g} +- {r['se']:.2g}",
            f"{100 * r['relative_error']:.1f} %"
            + (
                " <span class='bad'>(above the 2 % target)</span>"
                if r["relative_error"] >= 0.02
                else ""
            ),
            "yes"
            if r["mser_inside"]
            else "<span class='bad'>no: %s</span>"
            % ("left out" if s["_strict"] else "kept (smoke-test scale)"),
            f"{r['start_D']:.2f}",
            f"{r['travel_D']:.2f}",
        ]
        for r in sr.get("per_bed", [])
    ]
    pm = s.get("position_matching") or {}
    pm_txt = ""
    if pm:
        pm_txt = (
            f"<p>Position matching: each reference's drag in bins of {pm['bin_D']:g} D "
            f"along the bed varies by {100 * pm['rms_fraction_mean']:.2g} % rms about its "
            f"mean; the two references' profiles correlate with r = {_ci(pm['correlation'])}"
            " (mean over beds; a shared packing gives r &gt; 0). With the position-matched "
            "reference: "
            + "; ".join(
                f"(F'_acc - F'_dec)/2 at |a| = {m:g}: {v['mean_reference']:.3g} -> "
                f"{v['position_matched']:.3g}"
                for m, v in pm["f_prime_half_difference"].items()
            )
            + "; "
            + "; ".join(
                f"{k}: "
                + ", ".join(
                    f"{p} {v['mean_reference'][p]:.3g} -> {v['position_matched'][p]:.3g}"
                    for p in v["mean_reference"]
                )
                + f" (in-sample error {v['error_mean_reference']:.3g} -> "
                f"{v['error_position_matched']:.3g})"
                for k, v in pm["laws"].items()
            )
            + ".</p>"
        )
    sec.append(
        dict(
            title="Steady reference",
            html=(
                f"<p>{sr['rule']}; the law's source: {sr['source']}. {sr['policy']}. g over the "
                "range: "
                + ", ".join(f"g({a:.3g}) = {b:.3f}" for a, b in sr["g_on_range"])
                + "."
                + _g_monotone_text(sr["g_on_range"])
                + _flagged_text(sr.get("per_bed", []))
                + "</p>"
                + _table(
                    [
                        "bed",
                        "Fr",
                        "F* (MSER mean +- batch SE)",
                        "relative error",
                        "MSER inside",
                        "steady from (D)",
                        "travel (D)",
                    ],
                    rows,
                )
                + pm_txt
            ),
        )
    )
    mb = s["momentum_balance"]
    sp = mb.get("mobilised") or {}
    rows = []
    for a, v in sp.items():
        for span in ("ramp", "hold", "total"):
            if span in v["impulse_mass"]:
                i = v["impulse_mass"][span]
                rows.append([f"{a:+g}", span, _ci(i["extra"]), _ci(i["momentum"]), _ci(i["floor"])])
    sec.append(
        dict(
            title="Momentum balance and the mobilised momentum",
            html=(
                f"<p>{mb['identity']}. Worst residual fraction over the {len(mb['per_run'])} runs: "
                f"{mb['worst']:.3g} (run {mb['worst_run']}).</p>"
                + (
                    "<p>Where the extra force goes: the impulse of the extra drag (against the "
                    "position-matched reference) over the ramp, over the hold and in all, split into the "
                    "grains' momentum change and the floor's load, divided by (v1 - v0) phi rho_p V "
                    "(an impulse mass; a constant added mass m_a gives m_a over the ramp and 0 over "
                    "the hold); mean over beds [95 % t interval]:</p>"
                    + _table(
                        ["a (m/s2)", "span", "extra drag", "grains' momentum", "floor load"], rows
                    )
                    if rows
                    else ""
                )
            ),
        )
    )
    ar = s.get("after_ramp") or {}
    if ar:
        rows = [
            [
                f"{a:+g}",
                _ci(v["hold_end_f_prime_minus_1"]),
                _ci(v["contacts_over_reference"]),
                _ci(v["comoving_25_mass"]),
            ]
            for a, v in ar["by_acceleration"].items()
        ]
        sec.append(
            dict(
                title="After the ramp (issue 34 item 8)",
                html=(
                    f"<p>{ar['units']}. Co-moving mass in the steady references: "
                    + ", ".join(
                        f"Fr {k}: {_ci(v)}" for k, v in ar["comoving_25_mass_steady"].items()
                    )
                    + ". Lead-in check: "
                    + _lead_in_text(s["lead_in_check"])
                    + ". "
                    + _comoving_text(ar)
                    + "</p>"
                    + _table(
                        [
                            "a (m/s2)",
                            "F' - 1, end of hold",
                            "contacts / reference (ramp)",
                            "co-moving mass (ramp)",
                        ],
                        rows,
                    )
                ),
            )
        )
    dp = s.get("added_mass_vs_cover")
    if dp:

        def law_cell(law):
            if not law:
                return "-"
            par = ", ".join(f"{k} = {_param(p)}" for k, p in law.get("parameters", {}).items())
            if not law.get("identified", True):
                return f"not identified ({_escape(law['why'])}): {par}"
            return par

        rows = [
            [
                f"{r['cover_d']:g}",
                f"{r['overburden_column']:.3g}",
                f"{r['beds']}"
                + (
                    " (n = 1 in the mass)"
                    if any(v["n"] == 1 for v in r["model_free"].values())
                    else ""
                ),
                "; ".join(f"{m:g}: {_ci(v)}" for m, v in r["model_free"].items()),
                "; ".join(f"{m:g}: {_ci(v)}" for m, v in r["mass_over_column"].items()),
                law_cell(r["chosen_law"]),
                _escape(r["source"]),
            ]
            for r in dp["rows"]
        ]
        txt = []
        for m, v in dp["verdict"].items():
            w = "; ".join(
                f"{x['covers'][0]:g} vs {x['covers'][1]:g} d_p: mass {_pv(_welch_as_pv(x['mass']))}, "
                f"per column {_pv(_welch_as_pv(x['mass_over_column']))}"
                for x in v["welch"]
                if x["mass"]
            )
            ln = v["lines"]
            txt.append(
                f"|a| = {m:g}: slope of the mass against cover {_pv(_slope_as_pv(v['constant_mass']))} per d_p, "
                f"of the mass per column {_pv(_slope_as_pv(v['constant_over_column']))} per d_p; Welch: "
                + (w or "no pair of covers with two beds")
                + f"; fitted lines: constant {ln['constant']['value']:.3g} (rms residual "
                f"{ln['constant']['rms_residual']:.2g}), column {ln['column']['k']:.3g} x column "
                f"(rms {ln['column']['rms_residual']:.2g})"
                + (
                    f", linear {ln['linear']['intercept']:.3g} + {ln['linear']['slope']:.3g} c "
                    f"(rms {ln['linear']['rms_residual']:.2g})"
                    if ln["linear"].get("slope") is not None and np.isfinite(ln["linear"]["slope"])
                    else ""
                )
            )
        sec.append(
            dict(
                title="Depth: added mass against cover",
                html=(
                    f"<p>{dp['column_rule']}. Test: {dp['test']}. "
                    + "; ".join(txt)
                    + ".</p>"
                    + _table(
                        [
                            "cover (d_p)",
                            "column / (phi rho_p V)",
                            "beds",
                            "model-free mass",
                            "mass / column",
                            "chosen law",
                            "runs",
                        ],
                        rows,
                    )
                ),
            )
        )
    cv = s.get("acceleration_convergence")
    fs = s.get("finite_size_95") or {}
    fs_txt = ""
    if fs:
        drift = fs.get("drift_from_standard") or {}
        fs_txt = (
            f"<p>The finite-size study under its 95 % rule ({fs['source']}, "
            "finite_size.standard_stands_95): "
            + ", ".join(
                f"{k}: {'stands' if v else 'does not stand'}"
                for k, v in fs["standard_stands_95"].items()
            )
            + "; the drift of the steady drag from the standard bed (drift_from_standard): "
            + "; ".join(
                f"Fr {fr}: "
                + ", ".join(
                    f"{k} {100 * d['change']:+.1f} +- {100 * d['change_se']:.1f} %"
                    + ("" if d.get("passes_95") else " (fails)")
                    for k, d in v.items()
                )
                for fr, v in drift.items()
            )
            + "; the dimensions it asks for (standard_95): "
            + ", ".join(f"{k} {v['d']:g} d_p" for k, v in (fs.get("standard_95") or {}).items())
            + ".</p>"
        )
    if cv:
        rows = [
            [
                r["quantity"],
                f"{r['standard']:.4g} +- {r['standard_se']:.2g}",
                f"{r['large']:.4g} +- {r['large_se']:.2g}",
                f"{100 * r['change_relative']:+.1f} %",
                f"{r['combined_se']:.2g}",
                {
                    True: "<span class='ok'>passes</span>",
                    False: "<span class='bad'>fails</span>",
                    None: "n/a",
                }[r["passes"]],
            ]
            for r in cv["rows"]
        ]
        html = f"<p>{cv['rule']}.</p>" + _table(
            ["quantity", "standard bed", "large bed", "change", "combined SE", "95 % rule"],
            rows,
        )
    else:
        html = (
            "<p><b>The response law is not shown converged</b>: no run of the convergence "
            "part (the larger bed) is in, so every number above holds for the standard bed "
            "only.</p>"
        )
    sec.append(dict(title="Convergence of the acceleration effect", html=html + fs_txt))
    th = s.get("thesis_protocol")
    if th:
        rows = []
        for a, v in th["by_acceleration"].items():
            fb = v["first_bin"]
            tb = v["travel_below_1_D"]
            rows.append(
                [
                    f"{a:g}",
                    v["replicas"],
                    f"{fb['froude']:.3g}: {_ci(fb['f_prime'])}" if fb else "n/a",
                    f"{fb['thesis']:.3f}" if fb and fb["thesis"] is not None else "-",
                    f"{v['thesis_f_prime_at_001']:.3f} (literal Eqn 4.1: "
                    f"{v['thesis_eqn_4_1_literal_at_001']:.3f})"
                    if v["thesis_f_prime_at_001"] is not None
                    else "-",
                    "; ".join(
                        f"{x['travel_D'][0]:g}-{x['travel_D'][1]:g} D: "
                        + (
                            _ci(x["f_prime"])
                            if np.isfinite(x["f_prime"]["ci95"][0])
                            else ", ".join(f"{y:.2f}" for y in x["f_prime"]["per_bed"].values())
                            + " (per bed)"
                        )
                        for x in v["windows"]
                    ),
                    ", ".join(
                        f"bed {k}: "
                        + (
                            f"{x:.2g}"
                            if x is not None
                            else f"&gt; {tb['censored_beyond_D'][k]:.2g}"
                        )
                        for k, x in tb["per_bed"].items()
                    ),
                    f"{v['never_reached_1_count']} of {v['replicas']}"
                    + (
                        f" (bed {', '.join(map(str, v['never_reached_1']))})"
                        if v["never_reached_1"]
                        else ""
                    ),
                ]
            )
        col = th["collapse"]
        sec.append(
            dict(
                title="The thesis's protocol in the standard bed",
                html=(
                    f"<p>Insertion by deletion, from rest, no lead-in. {th['steady_reference']}. "
                    f"<span class='bad'>{th['steady_reference_caveat']}</span>. Travel below "
                    f"F' = 1: {th['travel_rule']}. The thesis: {th['thesis_quoted']}. "
                    f"{th['table_4_1_reading']}. Friction: {th['friction_case']}.</p>"
                    "<p>F' by Fr (the thesis's Table 4-1 axis) is unfair to compare across a: at "
                    "fixed Fr the travel from rest scales as 1/a. F' at fixed travel: "
                    + "; ".join(
                        f"{s_:g} D: "
                        + ", ".join(f"a = {a:g}: {x:.2f}" for a, x in r["by_acceleration"].items())
                        for s_, r in col["at_travel"].items()
                    )
                    + ". At the Fr bin nearest 0.2: "
                    + "; ".join(
                        f"a = {a:g}: F' = {v['f_prime']:.2f} at {v['travel_D']:.2g} D from rest, "
                        f"travel-controlled prediction {v['travel_controlled']:.2f}"
                        for a, v in col["at_froude_0_2"].items()
                        if v.get("travel_controlled") is not None
                    )
                    + f" ({col['rule']}).</p>"
                    + _table(
                        [
                            "a (m/s2)",
                            "beds",
                            "first Fr bin: F' [95 %]",
                            "thesis Table 4-1 there",
                            "thesis F'(0.01)",
                            "F' over travel windows from rest",
                            "travel with F' < 1 from rest (D; sustained, per bed)",
                            "beds never at 1 (sustained)",
                        ],
                        rows,
                    )
                ),
            )
        )
    return lead, sec


def _slope_as_pv(d):
    if not d or d.get("slope") is None:
        return None
    return dict(mean=d["slope"], se=d["se"], t_stat=d.get("t_stat"), p=d.get("p"))


def _welch_as_pv(w):
    if not w:
        return None
    return dict(mean=w["difference"], se=w["se"], t_stat=w["t_stat"], p=w["p"])


FIGURES = (  # (name, drawing function, caption; {chosen}: the chosen law)
    (
        "f_prime_froude",
        "fig_froude",
        "F' = F/F_steady(Fr) along the ramps (ramp samples in Fr bins; red: accelerating, "
        "blue: decelerating), mean over beds, error bars: standard errors over beds; dashed: "
        "the constant added mass's prediction, solid: the chosen law's ({chosen}), both fitted "
        "on every bed. References above the 2 % precision target are named on the figure "
        "(kept in every number).",
    ),
    (
        "f_prime_travel",
        "fig_travel",
        "F' against travel since the ramp began (bins of %g D) through the ramp and the hold "
        "(dotted: the ramp's end), mean over beds, error bars: standard errors over beds; "
        "dashed: constant added mass, solid: the chosen law. References above the 2 %% target "
        "are named on the figure." % TRAVEL_BIN_D,
    ),
    (
        "momentum_split",
        "fig_split",
        "The extra drag (against the position-matched steady reference) and its split into "
        "the grains' momentum change (dP/dt) and the floor's load, in bins of %g D of travel "
        "through the hold and the ramp cut into at least 3 equal bins (a 20 m/s2 ramp is "
        "shorter than one), against travel since the ramp began (negative: the end of the "
        "lead-in), in units of one grain's weight; the momentum part from the momentum record "
        "(Delta P / Delta t over each bin); lines: mean over beds, bands: +- one standard "
        "error over beds; colour: the part (black: the extra drag), solid: accelerating, "
        "dashed: decelerating. {first_hold}" % SPLIT_BIN_D,
    ),
    (
        "model_free_added_mass",
        "fig_model_free",
        "Left: the model-free added mass (F_acc - F_dec)/(2|a|) at matched Fr by |a|/g, mean "
        "over beds with its 95 % t interval (grey: the beds); right: (F'_acc - F'_dec)/2 by "
        "Froude bin, bands: 95 % t intervals over beds (both panels 95 %).",
    ),
    (
        "model_errors",
        "fig_models",
        "Left: each candidate's bed-fold error minus the best's, paired over beds (mean, "
        "error bars: standard error of the per-bed differences; grey: the beds). Right: "
        "the error leaving one |a| out, per held-out |a| (squares) and over all (bars), in "
        "noise units of the bin-to-bin noise of a steady run; dotted: the floor F_steady's "
        "error sets. Red line: the reported law.",
    ),
    (
        "thesis_protocol",
        "fig_thesis",
        "The thesis's protocol: left, F' by Froude number from rest, mean over beds, bands: "
        "95 % t intervals over beds where there are 3 beds or more, the beds' own curves "
        "(thin dotted) below that; dotted: the thesis's Table 4-1 fit "
        "at the same a. Right: F' against travel from rest, one line per bed (dotted: the "
        "ramp's end, the hold after it).",
    ),
    (
        "added_mass_vs_cover",
        "fig_depth",
        "Model-free added mass against the cover (error bars: 95 % t intervals over beds; "
        "open marker: one bed, no interval; grey: the beds), with each scaling hypothesis "
        "fitted to the per-bed values: a cover-independent mass, column scaling (k x the "
        "overburden column) and a mass linear in cover; dash-dotted: the displaced mass.",
    ),
)


def _first_hold_text(s) -> str:
    """Which part carries the extra drag in the first hold bin (issue 34's split), where
    it is significant."""
    sp = (s.get("momentum_balance") or {}).get("mobilised") or {}
    txt = []
    mpg = s["_fitter"].runs[0].m_p_g if s.get("_fitter") else 1.0
    for a, v in sp.items():
        b = v.get("first_hold_bin")
        if not b or not np.isfinite(b["floor"]["ci95"][0]):
            continue
        fl, mo = b["floor"], b["momentum"]
        sig = lambda e: e["ci95"][0] > 0 or e["ci95"][1] < 0  # noqa: E731
        if sig(fl) and not sig(mo) and sig(b["extra"]):
            txt.append(
                f"at {a:+g} m/s2 the floor carries the extra drag in the first hold bin "
                f"({fl['mean'] / mpg:.3g} m_p g [{fl['ci95'][0] / mpg:.3g}, "
                f"{fl['ci95'][1] / mpg:.3g}], the grains' momentum {mo['mean'] / mpg:.3g})"
            )
    return ("In the data: " + "; ".join(txt) + ".") if txt else ""


def figures(s, out) -> list:
    """Every figure that can be drawn: [(name, png path, caption)]."""
    chosen = s["response_models"].get("selection", {}).get("chosen")
    drawn = []
    for name, fn, cap in FIGURES:
        p = globals()[fn](s, Path(out))
        if p:
            cap = cap.replace("{chosen}", str(chosen)).replace("{first_hold}", _first_hold_text(s))
            drawn.append((name, p, cap))
    return drawn


def page(s, folder: StudyFolder) -> Page:
    lead, sections = _sections(s)
    head = header(
        dict(
            study=s["study"],
            scale=s["scale"],
            runs=s["runs"],
            replicas=max(s["replicas"], 1),
            missing=s["missing"],
        ),
        folder,
        "h",
    )
    return Page(
        title=f"How granular drag responds to acceleration ({s['scale']})",
        header=head,
        lead=lead,
        sections=sections,
    )
