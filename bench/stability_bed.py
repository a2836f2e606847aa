"""Stability of the coded schemes, from the pair to a poured bed (issue 12, item 1).

    .venv/bin/python bench/stability_bed.py [--width-d 12] [--layers 10] [--out PREFIX]

1. Pair limits at the thesis's damping (``integrators.stability_limit``), and the
   coded model against the real law: a grain resting on the floor (friction 1000,
   sticking), started sliding, its tangential mode's amplitude factor per step
   measured and compared with ``integrators.growth_per_step``.
2. A bed of thesis grains poured from a jittered cubic lattice (``width_d`` x
   ``width_d`` diameters, ``layers`` layers, velocity Verlet at 1e-5 s for 0.6 s),
   its linearised contact network: omega_max by Lanczos (convergence with the
   iteration count; dense eigenvalues for beds up to 1,500 grains), the binding mode
   and dt limit of each integrator (``stability.check_bed``).
3. The settled bed, its velocities set to zero (a few grains roll freely on the
   floor for ever: no rolling resistance) and every grain nudged by ~1e-6 m/s (and
   1e-6/r rad/s), continued
   with its tangential histories for t = 0.02 s at dt = f x the predicted limit
   (f = 0.8 ... 1.2) and at the thesis's 1e-5 s: kinetic energy at t over that at 0
   and the rms angular frequency of the velocity field, sqrt(x.Ax / x.x) for the
   mass-weighted velocities x, over omega_max, its largest over the second half of
   the run.  Stable: the nudge's fast modes are damped within ~1e-4 s, the slow ones
   are left (~4 % of the start, rms frequency ~0.02 omega_max); unstable: the
   growing top mode fills the bed (rms frequency 0.25 to 1 omega_max, the energy
   growing until sliding contacts cap it).  Criterion: rms frequency above
   ``THRESHOLD`` = 0.1 omega_max.  The bracket is the largest dt seen stable and
   the smallest seen unstable.  ``--from-json`` re-renders a result file.

Writes ``<out>.json`` and ``<out>.md``.  Minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import graindrag as gd
from graindrag import stability
from graindrag.integrators import growth_per_step, stability_limit

D = 1.2e-3
R = 0.5 * D
FACTORS = (0.8, 0.9, 0.95, 0.98, 1.02, 1.05, 1.1, 1.2)
THRESHOLD = 0.1  # rms frequency of the velocity field / omega_max: above = unstable


def pour(width_d, layers, seed=0, t_s=0.6):
    """Pour and settle for t_s (velocity Verlet, 1e-5 s).  A few grains end up rolling
    freely on the floor (a zero-frequency mode, no rolling resistance): the at-rest
    runs stop them first (``resumed``)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * D, length_z_m=width_d * D)
    rng = np.random.default_rng(seed)
    pos = gd.cubic_lattice(box, R, 1.05 * D, layers)
    pos += rng.uniform(-0.02 * D, 0.02 * D, pos.shape)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.02, pos.shape))
    sim = gd.Simulation(st, box, [m], 1e-5)
    sim.run(int(round(t_s / 1e-5)))
    return sim


def resumed(sim, integrator, dt, seed=1, perturb=1e-6):
    """The bed continued with another integrator and dt, tangential histories kept,
    every velocity and spin set to zero (stopping the free rollers on the floor), then
    every grain nudged by ~``perturb`` m/s and ~``perturb``/r rad/s."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        new = gd.Simulation(
            sim.state,
            sim.box,
            [gd.thesis_grain()],
            dt,
            integrator=integrator,
            allow_unstable_dt=True,
            max_overlap_fraction=1.0,
        )
    saved = dict(sim.checkpoint())
    if integrator == "ab4":
        zeros = np.zeros((3, sim.n, 3))
        saved.update(
            integrator_hist_v=zeros,
            integrator_hist_a=zeros,
            integrator_hist_alpha=zeros,
            integrator_counters=np.array([0, 0]),
        )
    new.restore(saved)
    rng = np.random.default_rng(seed)
    new.engine.v[:] = rng.normal(0, perturb, new.engine.v.shape)
    new.engine.omega[:] = rng.normal(0, perturb / R, new.engine.omega.shape)
    return new


def kinetic_ratio(sim, integrator, dt, omega_max, t_s=0.02, samples=20):
    """The nudged bed over t_s, sampled ``samples`` times: returns (KE(t_s) / KE(0), the
    largest rms frequency of the velocity field over omega_max in the second half).
    The nudge puts energy in every mode; the fast ones are damped within ~1e-4 s
    (zeta omega ~ 2e4 /s at the top), so a stable bed keeps only slow modes (rms
    frequency ~0.02 omega_max); an unstable one fills with the growing top mode (0.25
    to 1: the energy spreads as sliding contacts cap it)."""
    new = resumed(sim, integrator, dt)

    def ke():
        d = new.diagnostics()
        return d["kinetic_translational_J"] + d["kinetic_rotational_J"]

    k0 = ke()
    n = max(int(round(t_s / dt)) // samples, 1)
    top = 0.0
    try:
        for q in range(samples):
            new.run(n)
            if q >= samples // 2:
                top = max(top, stability.rms_frequency(new) / omega_max)
    except gd.SimulationBlowUp:
        return math.inf, math.inf
    return float(ke() / k0), top


def sheared_grain_growth(integrator, h, steps=400):
    m = gd.thesis_grain(friction=1e3)
    mass = gd.State.spheres(np.zeros((1, 3)), R, [m]).mass_kg[0]
    st = gd.State.spheres(
        np.array([[10 * D, R - mass * 9.81 / 800, 10 * D]]),
        R,
        [m],
        velocity_m_per_s=np.array([[1e-4, 0.0, 0.0]]),
    )
    dt = h / math.sqrt(3.5 * 700 / mass)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D),
            [m],
            dt,
            integrator=integrator,
            allow_unstable_dt=True,
            max_overlap_fraction=1.0,
        )
    amp = []
    for _ in range(steps):
        sim.step()
        amp.append(float(np.linalg.norm(sim.engine.neighbours.floor_hist[0])))
    amp = np.array(amp)
    p = int(math.ceil(2 * math.pi / h)) + 1
    env = np.array([amp[k : k + p].max() for k in range(0, len(amp) - p, p)])
    ok = np.flatnonzero((env < 1e4 * env[1]) & (env > 1e-8 * env[1]))
    ok = ok[ok >= 1]
    ok = ok[: np.argmax(np.diff(np.r_[ok, 10**9]) > 1) + 1]
    return math.exp(np.polyfit(ok * p, np.log(env[ok]), 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width-d", type=float, default=12)
    ap.add_argument("--layers", type=int, default=10)
    ap.add_argument("--out", default="bench/stability-bed")
    ap.add_argument("--t-s", type=float, default=0.02, help="physical time of each at-rest run")
    ap.add_argument("--from-json", help="re-render this result file (no runs)")
    a = ap.parse_args(argv)
    if a.from_json:
        write(json.loads(Path(a.from_json).read_text()), a.out)
        return
    t_start = time.time()
    zeta = gd.damping_ratio(0.7)
    mass = 2500 * math.pi / 6 * D**3
    out = dict(
        meta=dict(
            python=sys.version.split()[0],
            numpy=np.__version__,
            machine=platform.machine(),
            graindrag=gd.__version__,
            date=time.strftime("%Y-%m-%d"),
        )
    )

    # 1. pair limits and the model against the real law
    pair = {}
    for ig in ("verlet", "ab4"):
        pair[ig] = dict(
            normal=stability_limit(ig, zeta, "normal"),
            tangential=stability_limit(ig, zeta, "tangential"),
            normal_undamped=stability_limit(ig, 0.0, "normal"),
            tangential_undamped=stability_limit(ig, 0.0, "tangential"),
        )
    w_n = math.sqrt(1600 / mass)  # grain-grain normal
    w_t = math.sqrt(7 * 700 / mass)  # grain-grain tangential, 1.75 w_n
    out["pair"] = dict(
        zeta=zeta,
        limits=pair,
        omega_n_grain_grain=w_n,
        omega_t_grain_grain=w_t,
        omega_n_dt_at_1e_5=w_n * 1e-5,
        omega_t_dt_at_1e_5=w_t * 1e-5,
        old_ab4_model_tangential=stability_limit("ab4", zeta, "normal"),
    )
    sheared = []
    for ig, hs in (("ab4", (0.50, 0.55, 0.57, 0.59, 0.60, 0.62)), ("verlet", (1.70, 1.75, 1.78))):
        for h in hs:
            sheared.append(
                dict(
                    integrator=ig,
                    omega_t_dt=h,
                    measured=sheared_grain_growth(ig, h),
                    model=growth_per_step(ig, h, zeta, "tangential"),
                    old_model=(growth_per_step(ig, h, zeta, "normal") if ig == "ab4" else None),
                )
            )
    out["sheared_grain"] = sheared
    print("pair done", time.time() - t_start, flush=True)

    # 2. the poured bed
    t0 = time.time()
    sim = pour(a.width_d, a.layers)
    diag = sim.diagnostics()
    net = stability.network_of(sim)
    nfloor = int(np.sum(net.j == sim.n))
    z = np.bincount(net.i, minlength=sim.n) + np.bincount(net.j[net.j < sim.n], minlength=sim.n)
    out["bed"] = dict(
        grains=sim.n,
        width_d=a.width_d,
        lattice_layers=a.layers,
        pour_s=time.time() - t0,
        settle_time_s=sim.time_s,
        contacts=net.n_contacts,
        floor_contacts=nfloor,
        mean_contacts_per_grain=float(z.mean()),
        max_contacts=int(z.max()),
        kinetic_J_per_grain_over_mgd=(
            (diag["kinetic_translational_J"] + diag["kinetic_rotational_J"])
            / sim.n
            / (mass * 9.81 * D)
        ),
    )
    conv = []
    for it in (10, 20, 40, 60, 100):
        t1 = time.time()
        r = stability.largest_frequency(net, iterations=it, tol=1e-12)
        conv.append(
            dict(
                iterations=r["iterations"],
                omega_max=r["omega_max_rad_per_s"],
                residual=r["residual"],
                seconds=time.time() - t1,
            )
        )
    out["lanczos"] = conv
    if sim.n <= 1500:
        t1 = time.time()
        w2 = np.linalg.eigvalsh(net.dense())
        out["dense_omega_max"] = float(math.sqrt(w2.max()))
        out["dense_seconds"] = time.time() - t1
    print("bed done", sim.n, time.time() - t_start, flush=True)

    # 3. at-rest runs around each prediction, and at the thesis's dt
    runs = {}
    w_max = conv[-1]["omega_max"]
    for ig in ("verlet", "ab4"):
        rep = stability.check_bed(sim, ig, 1e-5, raise_error=False)
        pred = rep["dt_limit_s"]
        ladder = []
        for f in FACTORS:
            r, late = kinetic_ratio(sim, ig, f * pred, w_max, a.t_s)
            ladder.append(dict(factor=f, dt_s=f * pred, kinetic_ratio=r, rms_frequency=late))
            print(ig, f, r, late, flush=True)
        thesis, thesis_late = kinetic_ratio(sim, ig, 1e-5, w_max, a.t_s)
        runs[ig] = dict(
            predicted_dt_limit_s=pred,
            mode=rep["mode"],
            limit=rep["limit"],
            binding_omega=rep["binding_omega_rad_per_s"],
            zeta=rep["zeta"],
            normal_share=rep["normal_share"],
            rotation_share=rep["rotation_share"],
            ladder=ladder,
            thesis_dt=dict(
                omega_dt=rep["omega_dt"],
                limit=rep["limit"],
                predicted_stable=bool(rep["omega_dt"] <= rep["limit"]),
                kinetic_ratio=thesis,
                rms_frequency=thesis_late,
            ),
        )
    out["bed_runs"] = runs
    out["omega_max_over_pair"] = dict(
        normal=conv[-1]["omega_max"] / w_n, tangential=conv[-1]["omega_max"] / w_t
    )
    out["seconds"] = time.time() - t_start
    write(out, a.out)


def classify(out):
    """Stable / unstable by ``THRESHOLD``, and the brackets."""
    out["threshold"] = THRESHOLD
    for run in out["bed_runs"].values():
        for x in run["ladder"]:
            x["stable"] = bool(x["rms_frequency"] < THRESHOLD)
        stable = [x["dt_s"] for x in run["ladder"] if x["stable"]]
        unstable = [x["dt_s"] for x in run["ladder"] if not x["stable"]]
        run["largest_stable_dt_s"] = max(stable) if stable else None
        run["smallest_unstable_dt_s"] = min(unstable) if unstable else None
        run["thesis_dt"]["measured_stable"] = bool(run["thesis_dt"]["rms_frequency"] < THRESHOLD)
    return out


def write(out, prefix):
    classify(out)
    Path(prefix).parent.mkdir(parents=True, exist_ok=True)
    Path(prefix + ".json").write_text(json.dumps(out, indent=1, default=float))
    Path(prefix + ".md").write_text(markdown(out))
    print(markdown(out))


def markdown(o):
    p, b = o["pair"], o["bed"]
    lines = [
        "# Stability: pair model, real law, poured bed",
        "",
        f"{o['meta']['date']}, graindrag {o['meta']['graindrag']}, numpy "
        f"{o['meta']['numpy']}; {o['seconds']:.0f} s in all.",
        "",
        f"## Pair limits (omega dt) at the thesis's damping zeta = {p['zeta']:.4f}",
        "",
        "| integrator | normal | tangential | normal, undamped | tangential, undamped |",
        "|---|---|---|---|---|",
    ]
    for ig, lim in p["limits"].items():
        lines.append(
            f"| {ig} | {lim['normal']:.3f} | {lim['tangential']:.3f} | "
            f"{lim['normal_undamped']:.3f} | {lim['tangential_undamped']:.3f} |"
        )
    lines += [
        "",
        f"Thesis pair at dt = 1e-5 s: omega_n dt = {p['omega_n_dt_at_1e_5']:.3f}, "
        f"omega_t dt = {p['omega_t_dt_at_1e_5']:.3f}.",
        "",
        "Sheared grain on the floor (real law): amplitude factor per step",
        "",
        "| integrator | omega_t dt | measured | coded-scheme model | AB4-integrated xi |",
        "|---|---|---|---|---|",
    ]
    for s in o["sheared_grain"]:
        old = f"{s['old_model']:.4f}" if s["old_model"] is not None else "-"
        lines.append(
            f"| {s['integrator']} | {s['omega_t_dt']:.2f} | {s['measured']:.4f} | "
            f"{s['model']:.4f} | {old} |"
        )
    lines += [
        "",
        f"## Poured bed: {b['grains']} thesis grains, {b['contacts']} contacts "
        f"({b['floor_contacts']} with the floor), {b['mean_contacts_per_grain']:.2f} per "
        f"grain on average, at most {b['max_contacts']}",
        "",
        f"Settled {b['settle_time_s']:.2f} s (Verlet, 1e-5 s) to a kinetic energy of "
        f"{b['kinetic_J_per_grain_over_mgd']:.1e} m g d per grain (mostly grains rolling "
        "freely on the floor; stopped before the at-rest runs).",
        "",
        "| Lanczos iterations | omega_max (rad/s) | residual bound (relative) | s |",
        "|---|---|---|---|",
    ]
    for c in o["lanczos"]:
        lines.append(
            f"| {c['iterations']} | {c['omega_max']:.6g} | {c['residual']:.1e} | "
            f"{c['seconds']:.2f} |"
        )
    if "dense_omega_max" in o:
        lines.append(
            f"| dense eigvalsh | {o['dense_omega_max']:.6g} | | {o['dense_seconds']:.1f} |"
        )
    r = o["omega_max_over_pair"]
    lines += [
        "",
        f"omega_max = {r['normal']:.2f} x the pair's normal frequency, "
        f"{r['tangential']:.2f} x its tangential one.",
        "",
    ]
    for ig, run in o["bed_runs"].items():
        th = run["thesis_dt"]
        lines += [
            f"### {ig}",
            "",
            f"Binding mode: {run['mode']} (omega = {run['binding_omega']:.5g} rad/s, "
            f"zeta = {run['zeta']:.3f}, normal share {run['normal_share']:.3f}, "
            f"rotation share {run['rotation_share']:.2f}); limit omega dt = "
            f"{run['limit']:.3f}; predicted largest stable dt "
            f"**{run['predicted_dt_limit_s']:.4g} s**.",
            "",
            "| dt / predicted | dt (s) | KE(t) / KE(0) | rms frequency / omega_max | |",
            "|---|---|---|---|---|",
        ]
        for x in run["ladder"]:
            lines.append(
                f"| {x['factor']:.2f} | {x['dt_s']:.4g} | {x['kinetic_ratio']:.3g} | "
                f"{x['rms_frequency']:.3g} | {'at rest' if x['stable'] else 'grows'} |"
            )
        lo, hi = run["largest_stable_dt_s"], run["smallest_unstable_dt_s"]
        lines += [
            "",
            f"Bracket: largest dt seen stable {lo if lo is None else f'{lo:.4g}'} s, "
            f"smallest seen unstable {hi if hi is None else f'{hi:.4g}'} s; predicted "
            f"{run['predicted_dt_limit_s']:.4g} s.",
            "",
            f"At the thesis's dt = 1e-5 s: omega dt = {th['omega_dt']:.3f} against the "
            f"limit {th['limit']:.3f}: predicted "
            f"{'stable' if th['predicted_stable'] else 'unstable'}; measured KE(t)/KE(0) "
            f"{th['kinetic_ratio']:.3g}, rms frequency {th['rms_frequency']:.3g} omega_max "
            f"({'at rest' if th['measured_stable'] else 'grows'}).",
            "",
        ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
