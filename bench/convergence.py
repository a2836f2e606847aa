"""Order of convergence of the tangential response with dt, both integrators (issue 12.1).

    .venv/bin/python bench/convergence.py [--out bench/convergence]

Oblique impact: a grain arrives at the floor (touching it at t = 0) with velocity
(0.05, -0.1, 0) m/s and no spin, no gravity, friction 1000 (it sticks: the
tangential spring carries the whole tangential force).  While it sticks, the
contact point's tangential velocity u = v_x + r w_z is a damped oscillator of its
own, on m_t = m / 3.5 with k_t and eta_t = xt eta_n, over the contact time t_c of
the normal one; the exact rebound u(t_c) is analytic.  Errors of u, of the spin
w_z and of v_x after the rebound, at dt = t_c / (N + offset), N = 20 ... 640:

* offset 0: the contact ends at a step (the thesis's generic case: the phase of
  the end within a step is arbitrary);
* offset 0.5: it ends mid-step.

for the thesis's law (e = 0.7, xt = 0.5) and an elastic one (e = 1, no dashpots:
the law is then smooth but for the tangential spring force dropping to zero at
separation, which a mid-step end integrates to second order in Verlet).

Sustained contact (no contact start or end): the grain resting on the floor under
gravity, started at u = 1e-4 m/s, v_y = 1e-4 m/s; u and v_y after 2.25 tangential
periods against the two damped oscillators: the schemes' own orders for each
spring.

Observed order between successive N: log2(error(N) / error(2N)); a fit of
log|error| against log dt over N >= 80 (AB4's sustained tangential error changes
sign near N = 40: pre-asymptotic below).  Writes ``<out>.json`` and ``<out>.md``.
Seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from pathlib import Path

import numpy as np

import graindrag as gd

D = 1.2e-3
R = 0.5 * D
MASS = 2500 * math.pi / 6 * D**3
NS = (20, 40, 80, 160, 320, 640)


def oscillator(x0, v0, w0, zeta, t):
    """Velocity at t of x'' = -w0^2 x - 2 zeta w0 x' from (x0, v0)."""
    wd = w0 * math.sqrt(1 - zeta**2)
    e = math.exp(-zeta * w0 * t)
    # x = e (A cos + B sin), A = x0, B = (v0 + zeta w0 x0) / wd
    a, b = x0, (v0 + zeta * w0 * x0) / wd
    return e * (
        (-zeta * w0 * a + wd * b) * math.cos(wd * t) + (-zeta * w0 * b - wd * a) * math.sin(wd * t)
    )


def params(mat):
    zeta = gd.damping_ratio(mat.restitution)
    kn, kt = mat.stiffness_normal_N_per_m, mat.stiffness_tangential_N_per_m
    eta_n = 2 * zeta * math.sqrt(kn * MASS)
    m_t = MASS / 3.5
    return dict(
        zeta=zeta,
        w_n=math.sqrt(kn / MASS),
        w_t=math.sqrt(kt / m_t),
        zeta_t=mat.tangential_damping_ratio * eta_n / (2 * math.sqrt(kt * m_t)),
        t_c=gd.contact_time(kn, MASS, zeta),
    )


def make(mat, pos, vel, dt, integrator, gravity):
    st = gd.State.spheres(np.array([pos]), R, [mat], velocity_m_per_s=np.array([vel]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D),
            [mat],
            dt,
            gravity_m_per_s2=gravity,
            integrator=integrator,
            allow_unstable_dt=True,
        )


def impact(integrator, n, mat, offset, v=(0.05, -0.1)):
    p = params(mat)
    dt = p["t_c"] / (n + offset)
    sim = make(mat, [10 * D, R, 10 * D], [v[0], v[1], 0.0], dt, integrator, (0, 0, 0))
    sim.run(int(1.3 * p["t_c"] / dt) + 5)
    assert sim.position_m[0, 1] > R
    u_end = oscillator(0.0, v[0], p["w_t"], p["zeta_t"], p["t_c"])
    impulse = MASS / 3.5 * (u_end - v[0])  # J = m_t (u_end - u_0)
    vel, w = sim.velocity_m_per_s[0], sim.omega_rad_per_s[0]
    inertia = 0.4 * MASS * R**2
    return dict(
        u=vel[0] + R * w[2] - u_end,
        spin=w[2] - R * impulse / inertia,
        vx=vel[0] - (v[0] + impulse / MASS),
        u_exact=u_end,
        dt=dt,
    )


def sustained(integrator, n, mat, periods=2.25, u0=1e-4, vy0=1e-4):
    p = params(mat)
    dt = 2 * math.pi / p["w_t"] / n
    y0 = R - MASS * 9.81 / mat.stiffness_normal_N_per_m
    sim = make(mat, [10 * D, y0, 10 * D], [u0, vy0, 0.0], dt, integrator, (0, -9.81, 0))
    steps = int(round(periods * n))
    sim.run(steps)
    t = steps * dt
    vel, w = sim.velocity_m_per_s[0], sim.omega_rad_per_s[0]
    return dict(
        u=vel[0] + R * w[2] - oscillator(0.0, u0, p["w_t"], p["zeta_t"], t),
        vy=vel[1] - oscillator(0.0, vy0, p["w_n"], p["zeta"], t),
        dt=dt,
    )


def orders(errors):
    e = np.abs(np.asarray(errors, float))
    return [float(x) for x in np.log2(e[:-1] / e[1:])]


def fit(dts, errors):
    dts, e = np.asarray(dts), np.abs(np.asarray(errors))
    sel = slice(2, None)  # N >= 80
    return float(np.polyfit(np.log(dts[sel]), np.log(e[sel]), 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="bench/convergence")
    a = ap.parse_args(argv)
    t0 = time.time()
    mats = {
        "thesis (e = 0.7, xt = 0.5)": gd.thesis_grain(friction=1e3),
        "elastic (e = 1, no dashpots)": gd.thesis_grain(
            friction=1e3, restitution=1.0, tangential_damping_ratio=0.0
        ),
    }
    out = dict(N=list(NS), impact=[], sustained=[], date=time.strftime("%Y-%m-%d"))
    for name, mat in mats.items():
        for offset in (0.0, 0.5):
            for ig in ("verlet", "ab4"):
                rs = [impact(ig, n, mat, offset) for n in NS]
                rec = dict(
                    material=name, offset=offset, integrator=ig, u_exact=rs[0]["u_exact"], u0=0.05
                )
                for q in ("u", "spin", "vx"):
                    errs = [r[q] for r in rs]
                    rec[q] = dict(
                        errors=errs, orders=orders(errs), fit=fit([r["dt"] for r in rs], errs)
                    )
                out["impact"].append(rec)
        for ig in ("verlet", "ab4"):
            rs = [sustained(ig, n, mat) for n in NS]
            rec = dict(material=name, integrator=ig)
            for q in ("u", "vy"):
                errs = [r[q] for r in rs]
                rec[q] = dict(
                    errors=errs, orders=orders(errs), fit=fit([r["dt"] for r in rs], errs)
                )
            out["sustained"].append(rec)
    # the thesis's dt against the floor contact (t_c = 1.68e-4 s: N = 16.8)
    thesis = gd.thesis_grain(friction=1e3)
    p = params(thesis)
    n_thesis = p["t_c"] / 1e-5
    out["thesis_dt"] = dict(
        steps_per_floor_contact=n_thesis,
        **{ig: impact(ig, n_thesis, thesis, 0.0)["u"] / 0.05 for ig in ("verlet", "ab4")},
    )
    out["seconds"] = time.time() - t0
    Path(a.out + ".json").write_text(json.dumps(out, indent=1))
    Path(a.out + ".md").write_text(markdown(out))
    print(markdown(out))


def markdown(o):
    ns = o["N"]
    lines = [
        "# Order of convergence of the tangential response",
        "",
        f"{o['date']}; {o['seconds']:.0f} s.  dt = t_c / (N + offset), N = "
        + ", ".join(map(str, ns))
        + ".  Orders between successive N; fit of log |error| "
        "on log dt over N >= 80.",
        "",
        "## Oblique impact on the floor, sticking: tangential rebound u = v_x + r w_z",
        "",
        "| law | offset | integrator | error of u at N = 20 ... 640 (m/s) | orders | "
        "fit | spin fit |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in o["impact"]:
        lines.append(
            f"| {r['material']} | {r['offset']} | {r['integrator']} | "
            + " ".join(f"{e:+.2e}" for e in r["u"]["errors"])
            + " | "
            + " ".join(f"{x:.2f}" for x in r["u"]["orders"])
            + f" | {r['u']['fit']:.2f} | {r['spin']['fit']:.2f} |"
        )
    lines += [
        "",
        "u_exact = "
        + ", ".join(sorted({f"{r['u_exact']:.5f}" for r in o["impact"]}))
        + " m/s (from u_0 = 0.05 m/s).",
        "",
        "## Sustained contact (resting grain), 2.25 tangential periods",
        "",
        "| law | integrator | spring | errors | orders | fit |",
        "|---|---|---|---|---|---|",
    ]
    for r in o["sustained"]:
        for q, lab in (("u", "tangential"), ("vy", "normal")):
            lines.append(
                f"| {r['material']} | {r['integrator']} | {lab} | "
                + " ".join(f"{e:+.2e}" for e in r[q]["errors"])
                + " | "
                + " ".join(f"{x:.2f}" for x in r[q]["orders"])
                + f" | {r[q]['fit']:.2f} |"
            )
    t = o["thesis_dt"]
    lines += [
        "",
        f"At the thesis's dt = 1e-5 s ({t['steps_per_floor_contact']:.1f} steps per "
        f"floor contact) the tangential rebound error is {100 * t['verlet']:+.2f} % of "
        f"u_0 with Verlet and {100 * t['ab4']:+.2f} % with AB4.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
