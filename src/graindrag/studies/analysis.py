"""Analyses of drag runs: pure functions of arrays and Results (they never run anything).

Steady state (``steady_value``): the start of the steady part of a run is found by
the MSER-5 rule (White 1997; Hoad, Robinson & Davies 2010): the series is cut
into batches of 5 samples and the truncation point d is the one that minimises
the squared standard error of the mean of what remains, s^2(d) / (n - d), searched
over the first half of the run.  The steady drag is the mean after d; its error is
the standard error from batch means (up to 10 contiguous batches), which accounts
for correlation between neighbouring samples that a plain s / sqrt(n) ignores.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

from graindrag.steady_state import batch_means_se, mser_start

# --------------------------------------------------------- thesis's numbers
THESIS_EXPONENT = 1.3  # Eqn 3.7, Fig 3-13
#: Table 4-1: F'_unsteady = a Fr^b + c per acceleration (m/s^2)
THESIS_TABLE_4_1 = {
    0.1: (-0.0134, -0.4612, 1.0154),
    0.5: (-0.0657, -0.2337, 1.0611),
    1.0: (-0.0948, -0.1986, 1.0861),
    5.0: (-0.3138, -0.0903, 1.3024),
    10.0: (-4.5558, -0.0077, 5.5402),
}
#: section 4.1: drag reduction in percent at Fr = 0.01, (a = 0.1, a = 10 m/s^2), from
#: the first material of the pair to the second
THESIS_REDUCTIONS = {
    ("baseline", "density 5000 kg/m3"): (0.4, 0.2),
    ("baseline", "stiffness 8000 N/m"): (2.8, 3.2),
    ("baseline", "restitution 0.2"): (0.7, 3.2),
    ("friction 0.1", "friction 0.5"): (3.0, 4.4),
}
#: section 4.1.4 / chapter 5: friction 0.5 at a = 10 m/s^2, 17.6 % below steady motion
THESIS_MAX_REDUCTION = ("friction 0.5", 10.0, 17.6)


# ------------------------------------------------------------ statistics


def steady_value(ds, column: str = "drag_star") -> dict:
    """Steady mean of a column after the MSER-5 start, with its batch-means error."""
    y = ds[column].values
    d = mser_start(y)
    tail = y[d:]
    return dict(
        mean=float(tail.mean()),
        se=batch_means_se(tail),
        start_index=int(d),
        start_displacement_m=float(ds["displacement_m"].values[d]),
        samples=len(tail),
    )


def cycle_steady_value(ds, cycle_s: float, column: str = "drag_star") -> dict:
    """Steady mean of a column driven at a period: the mean over whole cycles of
    ``cycle_s`` (counted from the first sample), its error from the cycles' scatter.

    A vibrated floor modulates the drag at its period (or at twice it: a period-doubled
    response, seen at Gamma = 2 and 3). Batch means that cut through the cycles
    take the modulation for noise, and a mean over a part-cycle is biased by the phase
    it ends at. Here each cycle's mean is one sample: MSER (``mser_start`` on the cycle
    means, batch 1) drops the first cycles that are still transient, and the rest give
    the mean and its standard error (std / sqrt n, n >= 2 cycles; else nan)."""
    y = ds[column].values
    t = ds["time"].values
    k = int(np.floor((t[-1] - t[0]) / cycle_s + 1e-9))
    which = np.floor((t - t[0]) / cycle_s + 1e-9).astype(int)
    ids = [i for i in range(k) if np.any(which == i)]  # whole cycles with samples
    means = np.array([y[which == i].mean() for i in ids])
    d = mser_start(means, batch=1) if len(means) >= 4 else 0
    rest = means[d:]
    c0 = ids[d] if len(rest) else k
    first = int(np.argmax(which >= c0)) if len(rest) else 0
    return dict(
        mean=float(rest.mean()) if len(rest) else math.nan,
        se=float(rest.std(ddof=1) / math.sqrt(len(rest))) if len(rest) >= 2 else math.nan,
        start_index=first,
        start_cycle=int(d),
        cycles=int(len(rest)),
        cycle_s=float(cycle_s),
        cycles_in_run=int(len(means)),
        start_displacement_m=float(ds["displacement_m"].values[first]),
        samples=int(np.sum((which >= c0) & (which < k))),
    )


# ----------------------------------------------------------------- steady


def _hinge(fr, f0, s):
    return f0 + s * np.maximum(np.asarray(fr) - 1.0, 0.0)


def steady_fit(froude, fstar, se) -> dict:
    """Plateau F0 and slope s of F*(Fr) = F0 + s max(Fr - 1, 0) (thesis 3.3.1),
    weighted by the errors; ``model(fr)`` is F_steady for F'."""
    fr, f, e = (np.asarray(a, float) for a in (froude, fstar, se))
    e = np.where(np.isfinite(e) & (e > 0), e, np.nanmax(np.r_[e[np.isfinite(e)], 1e-9 * abs(f)]))
    low = fr < 1
    if low.any():
        w = 1 / e[low] ** 2
        f0_guess = float(np.sum(w * f[low]) / w.sum())
    else:
        f0_guess = float(f.min())
    if (fr > 1).any() and len(fr) >= 3:
        (f0, s), cov = curve_fit(_hinge, fr, f, p0=(f0_guess, 1.0), sigma=e)
        df0, ds_ = np.sqrt(np.diag(cov))
    elif (fr > 1).any():  # two points: exact line through them
        f0 = f0_guess if low.any() else float(f[np.argmin(fr)])
        hi = np.argmax(fr)
        s = (f[hi] - f0) / (fr[hi] - 1.0)
        df0, ds_ = float(e[low].min()) if low.any() else float("nan"), float("nan")
    else:
        f0, s, df0, ds_ = f0_guess, 0.0, float(1 / math.sqrt(np.sum(1 / e**2))), float("nan")
    f0, s = float(f0), float(s)
    return dict(
        plateau=f0,
        plateau_se=float(df0),
        slope=s,
        slope_se=float(ds_),
        model=lambda x, f0=f0, s=s: _hinge(x, f0, s),
    )


# --------------------------------------------------------------- vertical


def vertical_profile(ds, radius_m: float, d_m: float, floor_margin_D: float = 1.0):
    """(z / d_p, F*) of a vertical run over the fully-submerged range before the floor.

    z is the depth of the intruder's lowest point below the free surface; fully
    submerged means z >= D (its top below the surface); the floor is felt when the
    lowest point comes within ``floor_margin_D`` diameters of it, and those samples
    are left out.  Samples are averaged in bins of one grain diameter.
    """
    z = ds["depth_m"].values + radius_m
    bottom = ds["y_m"].values - radius_m
    f = ds["drag_star"].values
    keep = (z >= 2 * radius_m) & (bottom >= floor_margin_D * 2 * radius_m)
    zb = np.floor(z[keep] / d_m)
    out_z, out_f = [], []
    for k in np.unique(zb):
        m = zb == k
        out_z.append(float(z[keep][m].mean() / d_m))
        out_f.append(float(f[keep][m].mean()))
    return np.array(out_z), np.array(out_f)


def power_law_fit(z, f) -> dict:
    """F = c z^n by least squares on log F against log z; n with its standard error."""
    z, f = np.asarray(z, float), np.asarray(f, float)
    ok = (z > 0) & (f > 0)
    if ok.sum() < 3:
        return dict(
            exponent=float("nan"),
            exponent_se=float("nan"),
            prefactor=float("nan"),
            points=int(ok.sum()),
        )
    lz, lf = np.log(z[ok]), np.log(f[ok])
    (n, lc), cov = curve_fit(lambda x, n, lc: n * x + lc, lz, lf, p0=(1.0, 0.0))
    return dict(
        exponent=float(n),
        exponent_se=float(math.sqrt(cov[0, 0])),
        prefactor=float(math.exp(lc)),
        points=int(ok.sum()),
    )


# --------------------------------------------------------------- unsteady


def unsteady_f_prime(ds, steady_model):
    """F' = F* / F*_steady(Fr) along an accelerating run."""
    fr = ds["froude"].values
    return fr, ds["drag_star"].values / steady_model(fr)


def bin_in_froude(fr, y, edges) -> dict:
    """Means of y in bins of Fr with batch-means errors (bins with < 2 samples dropped)."""
    fr, y = np.asarray(fr), np.asarray(y)
    centre, mean, se, n = [], [], [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (fr >= lo) & (fr < hi)
        if m.sum() < 2:
            continue
        centre.append(float(np.sqrt(lo * hi)))
        mean.append(float(y[m].mean()))
        se.append(batch_means_se(y[m], 4))
        n.append(int(m.sum()))
    return dict(froude=np.array(centre), mean=np.array(mean), se=np.array(se), n=np.array(n))


def froude_edges(fr_min=0.01, fr_max=10.0, per_decade=5):
    k = int(math.ceil(per_decade * math.log10(fr_max / fr_min)))
    return fr_min * 10 ** (np.arange(k + 1) / per_decade)


def power_fit(x, y, se, p0=(-0.1, -0.2, 1.0)) -> dict:
    """y = a x^b + c (Eqn 4.2) with parameter standard errors; ``ok`` False if it fails."""
    x, y, se = (np.asarray(a, float) for a in (x, y, se))
    se = np.where(np.isfinite(se) & (se > 0), se, np.nan)
    fill = np.nanmedian(se) if np.isfinite(se).any() else 0.01
    se = np.where(np.isfinite(se), se, fill)
    if len(x) < 4:
        return dict(
            ok=False,
            reason=f"{len(x)} binned points for 3 parameters",
            a=np.nan,
            b=np.nan,
            c=np.nan,
            a_se=np.nan,
            b_se=np.nan,
            c_se=np.nan,
        )
    try:
        (a, b, c), cov = curve_fit(
            lambda t, a, b, c: a * t**b + c, x, y, p0=p0, sigma=se, maxfev=20000
        )
        ea, eb, ec = np.sqrt(np.diag(cov))
    except (RuntimeError, ValueError) as exc:
        return dict(
            ok=False,
            reason=str(exc),
            a=np.nan,
            b=np.nan,
            c=np.nan,
            a_se=np.nan,
            b_se=np.nan,
            c_se=np.nan,
        )
    out = dict(
        ok=True,
        reason="",
        a=float(a),
        b=float(b),
        c=float(c),
        a_se=float(ea),
        b_se=float(eb),
        c_se=float(ec),
    )
    if not all(np.isfinite([ea, eb, ec])) or ea > abs(a) or ec > abs(c):
        # a and c trade off against each other (b -> 0 makes a x^b + c a constant):
        # the data do not determine the three parameters
        out.update(
            ok=False, reason=f"ill-determined (a = {a:.3g} +- {ea:.2g}, c = {c:.3g} +- {ec:.2g})"
        )
    return out


def power_model(fit, x):
    return fit["a"] * np.asarray(x, float) ** fit["b"] + fit["c"]


def low_froude_f_prime(fr, fp, fr_hi: float = 0.02) -> dict:
    """Mean F' over Fr < ``fr_hi`` (the thesis's 'at Fr = 0.01'), with its error."""
    m = np.asarray(fr) < fr_hi
    if m.sum() < 2:
        return dict(mean=float("nan"), se=float("nan"), n=int(m.sum()))
    return dict(mean=float(np.mean(fp[m])), se=batch_means_se(fp[m], 4), n=int(m.sum()))


# ----------------------------------------------------------------- fields


def fabric(normals, normal_force) -> dict:
    """Force-weighted fabric tensor R = sum f n n / sum f of contact normals (compressive
    contacts), its eigenvalues (descending) and anisotropy a = (l1 - l3) / (l1 + l2 + l3);
    the angle of the major direction from +x in the x-y plane, degrees."""
    n = np.asarray(normals)
    f = np.clip(np.asarray(normal_force), 0, None)
    if f.sum() <= 0:
        return dict(
            eigenvalues=[np.nan] * 3,
            anisotropy=np.nan,
            major_angle_deg=np.nan,
            contacts=int(len(f)),
        )
    R = np.einsum("k,ki,kj->ij", f, n, n) / f.sum()
    w, v = np.linalg.eigh(R)
    w, v = w[::-1], v[:, ::-1]
    major = v[:, 0] * np.sign(v[0, 0] or 1.0)
    return dict(
        eigenvalues=[float(a) for a in w],
        anisotropy=float((w[0] - w[2]) / w.sum()),
        major_angle_deg=float(np.degrees(np.arctan2(major[1], major[0]))),
        contacts=int(len(f)),
    )


def zone_of_influence(
    ds, speed_m_per_s: float, diameter_m: float, d_m: float, fraction: float = 0.1
) -> dict:
    """From the slice frame: how far from the intruder centre grains move faster than
    ``fraction`` of its speed, and how fast the grains in the top grain layer move."""
    rel = ds["slice_position_m"].values
    v = np.linalg.norm(ds["slice_velocity_m_per_s"].values, axis=1)
    dist = np.linalg.norm(rel, axis=1)
    moving = v > fraction * speed_m_per_s
    reach = float(dist[moving].max()) if moving.any() else 0.0
    top = rel[:, 1] > float(ds["frame_surface_height_m"]) - 1.5 * d_m
    surf = float(v[top].max() / speed_m_per_s) if top.any() else float("nan")
    return dict(
        reach_D=reach / diameter_m,
        surface_speed_over_intruder=surf,
        surface_undisturbed=bool(np.isfinite(surf) and surf < fraction),
        fraction=fraction,
    )


#: the thesis's F'(Fr = 0.01) per acceleration, from its Table 4-1 fits
THESIS_F_PRIME = {
    a: power_model(dict(a=p[0], b=p[1], c=p[2]), 0.01) for a, p in THESIS_TABLE_4_1.items()
}
