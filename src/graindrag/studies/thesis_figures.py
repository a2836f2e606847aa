"""The thesis's figures of Chapters 3 and 4, redrawn from a study (PNG at 130 dpi and PDF).

Each function draws one figure, named after its counterpart in the thesis, and
returns its caption; ``draw_all`` writes them all into ``<study>/figures``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graindrag import bed
from graindrag.experiment import immersed_state
from graindrag.kernels.contact import damping_coefficient, hooke_history_law
from graindrag.materials import damping_ratio, thesis_grain
from graindrag.studies import analysis
from graindrag.studies.report import plt as _plt
from graindrag.studies.report import save

PAIRS = {  # thesis figure: (panel a, panel b)
    "fig4_2_density": ("baseline", "density 5000 kg/m3"),
    "fig4_3_stiffness": ("baseline", "stiffness 8000 N/m"),
    "fig4_4_restitution": ("baseline", "restitution 0.2"),
    "fig4_5_friction": ("friction 0.1", "friction 0.5"),
}
PAIR_TITLES = {"baseline": "baseline (2500 kg/m3, 800 N/m, e = 0.7, mu = 0.2)"}


def _save(fig, out: Path, name: str):
    return save(fig, out, name, dpi=130)


def _acc_colors(accs):
    plt = _plt()
    accs = sorted(accs)
    return {a: plt.cm.plasma(0.1 + 0.75 * i / max(len(accs) - 1, 1)) for i, a in enumerate(accs)}


def fig3_9_velocity_slice(study, s, out):
    f = s["fields"].get("slice")
    if not f:
        return None
    e = next(e for e in study.entries if e.key == f["key"])
    plt = _plt()
    ds, sc = e.ds, e.scenario
    d, D = sc.grains.diameter_m, sc.intruder.diameter_m
    rel = ds["slice_position_m"].values / d
    v = np.linalg.norm(ds["slice_velocity_m_per_s"].values, axis=1) / f["speed"]
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    sca = ax.scatter(
        rel[:, 0],
        rel[:, 1],
        c=np.clip(v, 1e-3, None),
        s=14,
        cmap="inferno",
        norm=__import__("matplotlib.colors").colors.LogNorm(1e-3, 1.5),
    )
    ax.add_patch(plt.Circle((0, 0), 0.5 * D / d, color="tab:cyan", alpha=0.6))
    ax.add_patch(plt.Circle((0, 0), f["reach_D"] * D / d, fill=False, ls="--", color="k"))
    top = float(ds["frame_surface_height_m"]) / d
    ax.axhline(top, color="tab:green", lw=1)
    ax.text(rel[:, 0].min(), top + 0.2, "free surface", color="tab:green", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(rel[:, 0].min() - 1, rel[:, 0].max() + 1)
    ax.set_ylim(rel[:, 1].min() - 1, max(rel[:, 1].max(), top) + 1.5)
    ax.set_xlabel("x - x_intruder (d_p)")
    ax.set_ylabel("y - y_intruder (d_p)")
    fig.colorbar(sca, ax=ax, label="|v| / v_intruder")
    ax.set_title(
        f"Fig 3-9: |v| on the mid-plane slice, {e.label} (v = {f['speed']:.3g} m/s)\n"
        f"dashed: reach of |v| > {f['fraction']:g} v_intruder",
        fontsize=9,
    )
    _save(fig, out, "fig3_9_velocity_slice")
    return (
        f"Velocity magnitude of the grains within 0.5 d_p of the mid-plane through the "
        f"intruder at the end of the steady run {e.label}. The zone where grains move faster "
        f"than {f['fraction']:g} of the intruder reaches {f['reach_D']:.2f} D from its centre; "
        f"the fastest grain of the top layer moves at {f['surface_speed_over_intruder']:.3g} "
        f"of the intruder's speed (surface "
        f"{'undisturbed' if f['surface_undisturbed'] else 'DISTURBED'} by this criterion)."
    )


def fig3_11_steady(s, out):
    st = s["steady"]
    if not st["rows"]:
        return None
    plt = _plt()
    fr = np.array([r["froude"] for r in st["rows"]])
    m = np.array([r["mean"] for r in st["rows"]])
    e = np.array([r["se"] for r in st["rows"]])
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    ax.errorbar(fr, m, yerr=e, fmt="o", capsize=3, label="graindrag (block averages)")
    x = np.logspace(np.log10(fr.min() / 1.5), np.log10(fr.max() * 1.5), 200)
    fit = st["fit"]
    ax.plot(
        x,
        fit["model"](x),
        "k--",
        lw=1,
        label=f"plateau {fit['plateau']:.1f}, slope {fit['slope']:.1f} above Fr = 1",
    )
    ax.set_xscale("log")
    ax.set_xlabel("Fr = 2v / sqrt(gR)")
    ax.set_ylabel("F* = F / (m_p g)")
    ax.set_title("Fig 3-11: steady drag against Froude number")
    ax.legend()
    _save(fig, out, "fig3_11_steady_drag")
    return (
        "Steady drag F* against Fr; each point is the mean after the MSER-5 start of the "
        "steady part, with its batch-means standard error; dashed: F* = F0 + s max(Fr - 1, 0)."
    )


def fig3_13_vertical(s, out):
    if not s["vertical"]:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for i, v in enumerate(sorted(s["vertical"], key=lambda v: v["velocity"])):
        c = plt.cm.viridis(0.1 + 0.7 * i / max(len(s["vertical"]) - 1, 1))
        ok = v["z_all"] > 0
        ax.plot(
            v["z_all"][ok], np.clip(v["f_all"][ok], 1e-3, None), "-", color=c, lw=0.6, alpha=0.4
        )
        ax.plot(v["z"], v["f"], "o", ms=3, color=c, label=f"v = {v['velocity']:g} m/s")
        fit = v["fit"]
        if np.isfinite(fit["exponent"]):
            ax.plot(
                v["z"],
                fit["prefactor"] * v["z"] ** fit["exponent"],
                "--",
                color=c,
                label=f"  fit n = {fit['exponent']:.2f} +- {fit['exponent_se']:.2f}",
            )
    z = np.array([z for v in s["vertical"] for z in v["z"]])
    if z.size:
        zz = np.linspace(z.min(), z.max(), 10)
        f0 = np.median([v["f"][0] for v in s["vertical"] if v["f"].size])
        ax.plot(zz, f0 * (zz / zz[0]) ** analysis.THESIS_EXPONENT, "k:", label="thesis slope 1.3")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("z / d_p (depth of the intruder's lowest point)")
    ax.set_ylabel("F* (upward force / m_p g)")
    ax.set_title("Fig 3-13: vertical penetration")
    ax.legend(fontsize=7)
    _save(fig, out, "fig3_13_vertical")
    return (
        "Force on the intruder pushed down at constant speed against the depth of its lowest "
        "point. Points: means over 1 d_p bins of the fully submerged range before the floor "
        "is felt (lowest point more than 1 D above it), where the power law is fitted; thin "
        "lines: the whole run."
    )


def _unsteady_axes(ax, var, s, colors, fits=False):
    u = s["variants"].get(var, {}).get("unsteady", {})
    st = s["variants"].get(var, {}).get("steady", {})
    if st and st.get("rows") and st["fit"]:
        fr = np.array([r["froude"] for r in st["rows"]])
        fp = np.array([r["mean"] for r in st["rows"]]) / st["fit"]["model"](fr)
        ep = np.array([r["se"] for r in st["rows"]]) / st["fit"]["model"](fr)
        ax.errorbar(fr, fp, yerr=ep, fmt="s", color="k", ms=4, capsize=2, label="a = 0 (steady)")
    for a, d in sorted(u.items()):
        b = d["binned"]
        ax.errorbar(
            b["froude"],
            b["mean"],
            yerr=b["se"],
            fmt="o",
            ms=3,
            capsize=2,
            color=colors[a],
            label=f"a = {a:g} m/s2",
        )
        if fits and d["fit"]["ok"]:
            x = np.logspace(
                np.log10(max(b["froude"].min(), 1e-3)), np.log10(b["froude"].max()), 100
            )
            ax.plot(x, analysis.power_model(d["fit"], x), ":", color=colors[a])
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("Fr")
    ax.set_ylabel("F' = F / F_steady(Fr)")


def fig4_1_unsteady(s, out, fits=False, name="fig4_1_unsteady"):
    u = s["variants"].get("baseline", {}).get("unsteady", {})
    if not u:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    _unsteady_axes(ax, "baseline", s, _acc_colors(u), fits=fits)
    ax.legend(fontsize=7)
    ax.set_title(
        "Fig 4-7: F' with the fits of Eqn 4.2"
        if fits
        else "Fig 4-1: accelerating intruders, F' against Fr"
    )
    _save(fig, out, name)
    if fits:
        return "F' binned in Fr (points) with F' = a Fr^b + c fitted per acceleration (dotted)."
    return (
        "F' = F*/F*_steady(Fr) of intruders accelerated from Fr = 0.01, binned in Fr (6 bins "
        "per decade, batch-means errors); F*_steady from the steady fit of the same material."
    )


def fig4_parametric(s, out, name):
    a_var, b_var = PAIRS[name]
    if not any(s["variants"].get(v, {}).get("unsteady") for v in (a_var, b_var)):
        return None
    plt = _plt()
    accs = set()
    for v in (a_var, b_var):
        accs |= set(s["variants"].get(v, {}).get("unsteady", {}))
    colors = _acc_colors(accs)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True, constrained_layout=True)
    for ax, var, tag in zip(axes, (a_var, b_var), "ab"):
        _unsteady_axes(ax, var, s, colors)
        ax.set_title(f"({tag}) {PAIR_TITLES.get(var, var)}", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Fig {name[3]}-{name[5]}: {name.split('_', 2)[2]}")
    _save(fig, out, name)
    return f"F' against Fr for (a) {a_var} and (b) {b_var}; one property changed at a time."


def fig4_6_comoving(study, s, out):
    runs = []
    key = s["fields"].get("comoving_steady")
    if key:
        runs.append(next(e for e in study.entries if e.key == key))
    runs += sorted(
        {e.key: e for e in study.select(variant="baseline", kind="accelerating")}.values(),
        key=lambda e: e.params["acceleration"],
    )
    if not runs:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for i, e in enumerate(runs):
        c = plt.cm.plasma(0.1 + 0.75 * i / max(len(runs) - 1, 1))
        ds = e.ds
        for ax, xname, xs in (
            (axes[0], "time (s)", ds["time"].values),
            (
                axes[1],
                "displacement (D)",
                ds["displacement_m"].values / e.scenario.intruder.diameter_m,
            ),
        ):
            ax.plot(
                xs,
                ds["grains_comoving_50"].values,
                "-",
                color=c,
                lw=1.2,
                label=f"{e.label}" if ax is axes[0] else None,
            )
            ax.plot(xs, ds["grains_comoving_25"].values, "--", color=c, lw=0.7)
            ax.set_xlabel(xname)
    axes[0].set_xscale("symlog", linthresh=1e-3)
    axes[0].set_ylabel("grains with v_x > 0.5 v_intruder (solid), > 0.25 (dashed)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig 4-6: grains moving with the intruder")
    _save(fig, out, "fig4_6_comoving")
    return (
        "Number of grains whose velocity along the motion exceeds 50 % (solid) and 25 % "
        "(dashed) of the intruder's, against time and against displacement, for the "
        "slowest steady run and each accelerating run."
    )


def fig_displacement(study, s, out):
    """Beyond the thesis: F' against displacement, accelerating vs steady from rest."""
    u = s["variants"].get("baseline", {}).get("unsteady", {})
    st = s["variants"].get("baseline", {}).get("steady", {})
    if not u or not st.get("rows"):
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    colors = _acc_colors(u)
    D = None
    for a, d in sorted(u.items()):
        e = next(e for e in study.entries if e.key == d["key"])
        D = e.scenario.intruder.diameter_m
        ax.plot(
            d["displacement_m"] / D,
            d["f_prime"],
            "-",
            color=colors[a],
            lw=1,
            label=f"a = {a:g} m/s2",
        )
    model = st["fit"]["model"]
    for r in st["rows"]:
        e = next(e for e in study.entries if e.key == r["key"])
        D = e.scenario.intruder.diameter_m
        ds = e.ds
        ax.plot(
            ds["displacement_m"].values / D,
            ds["drag_star"].values / model(r["froude"]),
            color="grey",
            lw=0.7,
            alpha=0.7,
        )
    ax.plot([], [], color="grey", label="steady runs from rest (each Fr)")
    ax.axhline(1, color="k", lw=0.6)
    ax.set_xlabel("intruder displacement (D)")
    ax.set_ylabel("F'")
    ax.set_title("Acceleration effect or start-up transient?")
    ax.legend(fontsize=7)
    _save(fig, out, "extra_f_prime_vs_displacement")
    return (
        "F' against displacement for the accelerating runs (colours) and for the steady runs, "
        "which also start from rest (grey): where the accelerating curves stay on the grey "
        "band, the reduced drag is the build-up of drag after the start, not an effect of the "
        "acceleration itself."
    )


def fig_force_chains(study, s, out):
    steady = {
        e.key: e
        for e in study.select(variant="baseline", kind="steady")
        if "contact_normal" in e.ds
    }
    acc = {
        e.key: e
        for e in study.select(variant="baseline", kind="accelerating")
        if "contact_normal" in e.ds
    }
    if not steady:
        return None
    plt = _plt()
    picks = [min(steady.values(), key=lambda e: e.params["froude"])]
    if acc:
        picks.append(max(acc.values(), key=lambda e: e.params["acceleration"]))
    fig, axes = plt.subplots(
        1, len(picks), figsize=(5.5 * len(picks), 4.6), constrained_layout=True, squeeze=False
    )
    for ax, e in zip(axes[0], picks):
        ds = e.ds
        d = e.scenario.grains.diameter_m
        D = e.scenario.intruder.diameter_m
        p = ds["contact_position_m"].values / d
        n = ds["contact_normal"].values
        f = np.clip(ds["contact_normal_force_N"].values, 0, None)
        # contacts near the mid-plane, drawn as segments along the normal (the branch)
        m = np.abs(p[:, 2]) < 1.0
        fm = f[m]
        strong = fm > fm.mean() if fm.size else fm
        from matplotlib.collections import LineCollection  # lazily: the [studies] extra

        top = fm.max() if fm.size and fm.max() > 0 else 1.0
        for sel, alpha, col in ((~strong, 0.15, "grey"), (strong, 0.9, "tab:red")):
            pp, nn = p[m][sel], n[m][sel]
            segs = np.stack([pp[:, :2] - 0.5 * nn[:, :2], pp[:, :2] + 0.5 * nn[:, :2]], axis=1)
            ax.add_collection(
                LineCollection(segs, linewidths=0.4 + 2.5 * fm[sel] / top, colors=col, alpha=alpha)
            )
        ax.autoscale()
        ax.add_patch(plt.Circle((0, 0), 0.5 * D / d, color="tab:cyan", alpha=0.5))
        ax.set_aspect("equal")
        ax.set_xlabel("x (d_p, from the intruder)")
        ax.set_ylabel("y (d_p)")
        fab = analysis.fabric(ds["contact_normal"].values, ds["contact_normal_force_N"].values)
        ax.set_title(
            f"{e.label} (end: Fr = {float(ds['froude'].values[-1]):.2g})\n"
            f"fabric anisotropy {fab['anisotropy']:.3f}, major axis "
            f"{fab['major_angle_deg']:.0f} deg",
            fontsize=8,
        )
    fig.suptitle("Force chains around the intruder (red: above mean normal force)")
    _save(fig, out, "extra_force_chains")
    return (
        "Contact network within 1 d_p of the mid-plane and 2 D of the intruder at the end of "
        "a steady and an accelerating run, line width proportional to the normal force; "
        "strong chains (force above the mean) in red, the rest faded. The fabric tensor is "
        "weighted by normal force."
    )


def fig3_2_contact_law(out):
    """The contact law itself (kernels.contact.hooke_history_law, the function the engine
    compiles): normal force against overlap through a collision, and the tangential
    force against tangential displacement with the Coulomb cap."""
    plt = _plt()
    m = thesis_grain()
    d = 1.2e-3
    mass = m.density_kg_per_m3 * np.pi / 6 * d**3
    meff = 0.5 * mass
    kn, kt = m.stiffness_normal_N_per_m, m.stiffness_tangential_N_per_m
    eta = damping_coefficient(damping_ratio(m.restitution), kn, meff)
    # a head-on collision at 0.1 m/s, integrated with the law itself
    dt, x, v = 1e-7, d, -0.1
    rows = []
    while True:
        r = x
        if r >= d and v > 0:
            break
        if r < d:
            f = hooke_history_law(
                r,
                0.0,
                0.0,
                r * r,
                d,
                v,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                meff,
                kn,
                kt,
                eta,
                m.tangential_damping_ratio,
                m.friction,
                False,
                0.0,
                0.0,
                0.0,
                dt,
                False,
            )[0]
        else:
            f = 0.0
        rows.append((d - r, f))
        v += f / meff * dt
        x += v * dt
    ov, fn = np.array(rows).T
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    a1.plot(ov / d * 100, fn * 1e3, "-")
    a1.plot(ov / d * 100, kn * ov * 1e3, "k--", lw=0.8, label="spring alone, k_n delta")
    a1.set_xlabel("overlap delta (% of d_p)")
    a1.set_ylabel("normal force (mN)")
    a1.set_title("normal (Eqn 3.2): head-on at 0.1 m/s (no clamp)", fontsize=9)
    a1.legend()
    # tangential: a contact pressed with a fixed overlap, sheared at constant speed
    delta = 0.002 * d
    h = np.zeros(3)
    xs, ft = [], []
    for k in range(1000):
        out_ = hooke_history_law(
            d - delta,
            0.0,
            0.0,
            (d - delta) ** 2,
            d,
            0.0,
            0.0,
            1e-3,
            0.0,
            0.0,
            0.0,
            meff,
            kn,
            kt,
            eta,
            m.tangential_damping_ratio,
            m.friction,
            False,
            h[0],
            h[1],
            h[2],
            1e-6,
            True,
        )
        h = np.array(out_[6:9])
        xs.append((k + 1) * 1e-9)
        ft.append(-out_[2])
    a2.plot(np.array(xs) * 1e9, np.array(ft) * 1e3)
    a2.axhline(m.friction * kn * delta * 1e3, color="k", ls="--", lw=0.8, label="mu F_n")
    a2.set_xlabel("tangential displacement (nm)")
    a2.set_ylabel("tangential force (mN)")
    a2.set_title("tangential (Eqn 3.3): spring + dashpot, Coulomb cap", fontsize=9)
    a2.legend()
    fig.suptitle("Fig 3-2: the linear spring-dashpot law (thesis grain, one contact)")
    _save(fig, out, "fig3_2_contact_law")
    return (
        "The contact law evaluated by the very function the engine compiles: the normal "
        "force through a head-on collision (hysteresis from the dashpot), and the tangential "
        "force of a contact sheared at constant speed, growing with the spring until the "
        "Coulomb cap mu F_n holds it."
    )


def _setup_axes(ax, x, r, lx, ly_top, centre, R, d, plane, title):
    from matplotlib.collections import EllipseCollection  # lazily: the [studies] extra

    a, b = plane
    ec = EllipseCollection(
        2 * r / d,
        2 * r / d,
        0,
        units="xy",
        offsets=x[:, [a, b]] / d,
        transOffset=ax.transData,
        facecolors=plt_color(x[:, 1] / ly_top),
        edgecolors="none",
        alpha=0.8,
    )
    ax.add_collection(ec)
    import matplotlib.pyplot as plt  # lazily: the [studies] extra

    ax.add_patch(plt.Circle((centre[a] / d, centre[b] / d), R / d, color="tab:red", alpha=0.9))
    ax.set_xlim(0, lx / d)
    ax.set_ylim(0, ly_top / d + 2 if b == 1 else None)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)


def plt_color(v):
    import matplotlib.pyplot as plt  # lazily: the [studies] extra

    return plt.cm.YlOrBr(0.25 + 0.6 * np.clip(v, 0, 1))


def fig_setup(study, out, kind, name, figno):
    """Simulation set-up (Figs 3-6 and 3-12): the bed and the intruder, from the cache."""
    es = study.select(variant="baseline", kind=kind)
    if not es:
        return None
    sc = es[0].scenario
    got = bed.cached(sc)
    if got is None:
        return None
    grains, rep = got
    st, centre = immersed_state(sc, grains, rep["free_surface_m"])
    plt = _plt()
    d, R = sc.grains.diameter_m, sc.intruder_radius_m
    x, r = st.position_m[:-1], st.radius_m[:-1]
    top = rep["free_surface_m"]
    near = np.abs(x[:, 2] - centre[2]) < 0.5 * d
    fig, (a1, a2) = plt.subplots(
        1,
        2,
        figsize=(11, 4),
        constrained_layout=True,
        gridspec_kw={"width_ratios": [sc.bed.length_x_m, sc.bed.length_z_m]},
    )
    _setup_axes(
        a1,
        x[near],
        r[near],
        sc.bed.length_x_m,
        top,
        centre,
        R,
        d,
        (0, 1),
        f"side (x-y) slice through the intruder, {rep['n_grains']:,} grains, "
        f"free surface {top / d:.1f} d_p",
    )
    near_x = np.abs(x[:, 0] - centre[0]) < 0.5 * d
    _setup_axes(
        a2, x[near_x], r[near_x], sc.bed.length_z_m, top, centre, R, d, (2, 1), "end (z-y) slice"
    )
    for a, lab in ((a1, "x (d_p)"), (a2, "z (d_p)")):
        a.set_xlabel(lab)
        a.set_ylabel("y (d_p)")
    arrow = (0, -1) if kind == "vertical" else (1, 0)
    a1.annotate(
        "",
        xy=(centre[0] / d + 4 * arrow[0] + 3 * arrow[0], centre[1] / d + 7 * arrow[1]),
        xytext=(centre[0] / d, centre[1] / d),
        arrowprops=dict(arrowstyle="->", lw=2),
    )
    fig.suptitle(
        f"Fig {figno}: simulation set-up ({'vertical' if kind == 'vertical' else 'horizontal'}"
        f" motion), periodic in x and z, floor at y = 0"
    )
    _save(fig, out, name)
    return (
        f"The poured, settled bed ({sc.bed.length_x_m / d:.0f} x {sc.bed.length_z_m / d:.0f} "
        f"d_p footprint, packing fraction {rep['packing_fraction_bulk']:.3f}, coordination "
        f"{rep['coordination_number']:.2f}) with the intruder in place; grains within 0.5 d_p"
        " of the section planes, shaded by height."
    )


def fig3_10_velocity_profiles(study, out):
    es = list(
        {
            e.key: e
            for e in study.select(variant="baseline")
            if e.scenario.motion.kind in ("accelerating", "steady")
        }.values()
    )
    if not es:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    for e in sorted(es, key=lambda e: (e.scenario.motion.kind, e.label)):
        ds = e.ds
        style = "-" if e.scenario.motion.kind == "accelerating" else ":"
        ax.plot(ds["time"].values, ds["froude"].values, style, lw=1, label=e.label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time since the start (s)")
    ax.set_ylabel("Fr")
    ax.legend(fontsize=6, ncol=2)
    ax.set_title("Fig 3-10: intruder velocity profiles (v = v_i + a t; dotted: steady)")
    _save(fig, out, "fig3_10_velocity_profiles")
    return "Froude number of the intruder against time for every baseline run."


def draw_all(study, s, out) -> dict:
    """Every figure; returns {name: (png path, caption)} for those that could be drawn."""
    out = Path(out)
    figs = {}

    def add(name, caption):
        if caption:
            figs[name] = (out / f"{name}.png", caption)

    add("fig3_2_contact_law", fig3_2_contact_law(out))
    add("fig3_6_setup", fig_setup(study, out, "steady", "fig3_6_setup", "3-6 / 3-8"))
    add("fig3_9_velocity_slice", fig3_9_velocity_slice(study, s, out))
    add("fig3_10_velocity_profiles", fig3_10_velocity_profiles(study, out))
    add("fig3_11_steady_drag", fig3_11_steady(s, out))
    add(
        "fig3_12_vertical_setup",
        fig_setup(study, out, "vertical", "fig3_12_vertical_setup", "3-12"),
    )
    add("fig3_13_vertical", fig3_13_vertical(s, out))
    add("fig4_1_unsteady", fig4_1_unsteady(s, out))
    for name in PAIRS:
        add(name, fig4_parametric(s, out, name))
    add("fig4_6_comoving", fig4_6_comoving(study, s, out))
    add("fig4_7_fit", fig4_1_unsteady(s, out, fits=True, name="fig4_7_fit"))
    add("extra_f_prime_vs_displacement", fig_displacement(study, s, out))
    add("extra_force_chains", fig_force_chains(study, s, out))
    return figs
