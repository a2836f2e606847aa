"""A released body on the CPU engine against the CUDA engine (run under the CUDA simulator
by tests/physics/test_free_intruders.py, or on a real GPU):

    python bench/cuda/free_gpu_check.py STEPS [--held]   -> one JSON line of differences

A driven 3 d body above a few grains on the floor is released with a downward velocity,
its rotation free, and pulled by a spring to a moving point plus a constant force
(``Simulation.release``, ``Simulation.apply_force`` with a function and a constant): it
falls into the grains; after STEPS the positions, velocities, spins and the body's
contact force on both engines, the momentum balance's residual on the CUDA engine, and a
checkpoint of the CUDA run continued on the CPU engine (the portable state).  With
``--held`` the body's y and z are held (``Simulation.hold_axes``): how far they moved on
either engine (0), the holds' forces compared, and the continued run still held."""

import json
import sys
import time

import numpy as np

import graindrag as gd

D = 1.2e-3


def system(device, held=False):
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    pos = gd.cubic_lattice(box, D / 2, 1.02 * D, 1)[::3]
    rng = np.random.default_rng(1)
    pos = pos + rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    n = len(pos)
    big = 1.5 * D
    # held: lowered into the grains (it stays at this height; free, it falls into them)
    lift = 0.5 * D if held else 0.6 * D
    centre = np.array([4 * D, 0.5 * D + big + lift, 4 * D])
    st = gd.State(
        np.vstack([pos, centre]),
        np.zeros((n + 1, 3)),
        np.zeros((n + 1, 3)),
        np.append(np.full(n, D / 2), big),
        np.append(np.full(n, 2500 * np.pi / 6 * D**3), 2500 * 4 / 3 * np.pi * big**3),
        np.append(np.zeros(n, np.int64), 1),
        np.append(np.zeros(n, bool), True),
    )
    sim = gd.Simulation(st, box, [m, m], 1e-5, device=device, damping="lammps_gran")
    return sim, n, centre


def drive(sim, k, centre, held=False):
    # held: thrown along x only, its y and z held where the grains touch it (just above)
    v = [0.05, 0.0, 0.0] if held else [0.05, -0.3, 0.0]
    sim.release([k], velocity_m_per_s=v)
    x0 = centre.copy()
    sim.apply_force([k], lambda t, x, v: 5.0 * (x0 + np.array([0.2 * t, 0, 0]) - x))
    sim.apply_force([k], [1e-4, 0.0, -2e-4])
    if held:
        sim.hold_axes([k], ["y", "z"])


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    held = "--held" in sys.argv
    steps = int(args[0]) if args else 150
    t0 = time.time()
    out = {}
    runs = {}
    for device in ("cpu", "cuda"):
        sim, k, centre = system(device, held)
        drive(sim, k, centre, held)
        sim.run(steps)
        runs[device] = sim
    a, b = runs["cpu"], runs["cuda"]
    k = a.n - 1
    out["moved_over_d"] = float(np.abs(a.position_m[k] - system("cpu", held)[2]).max() / D)
    out["contacts"] = int(a.contacts_of(k))
    out["max_dx_over_d"] = float(np.abs(a.unwrapped_position_m - b.unwrapped_position_m).max() / D)
    vmax = float(np.abs(a.velocity_m_per_s).max())
    out["max_dv_over_vmax"] = float(np.abs(a.velocity_m_per_s - b.velocity_m_per_s).max() / vmax)
    wmax = float(np.abs(a.omega_rad_per_s).max())
    out["spin"] = float(np.abs(a.omega_rad_per_s[k]).max())
    out["max_dw_over_wmax"] = float(np.abs(a.omega_rad_per_s - b.omega_rad_per_s).max() / wmax)
    fa, fb = a.contact_force_of(k), b.contact_force_of(k)
    out["contact_force"] = float(np.abs(fa).max())
    out["max_df_over_f"] = float(np.abs(fa - fb).max() / np.abs(fa).max())
    out["applied_diff"] = float(np.abs(a.applied_force_N - b.applied_force_N).max())
    bal = b.momentum_balance()
    out["balance_residual_over_driven"] = float(
        np.abs(bal["residual"]).max() / np.abs(bal["driven"]).max()
    )
    out["balance_driven_vs_contact"] = float(np.abs(bal["driven"] - fb).max() / np.abs(fb).max())
    if held:
        c0 = system("cpu", held)[2]
        out["held_moved"] = float(np.abs(a.unwrapped_position_m[k, 1:] - c0[1:]).max())
        out["held_moved_cuda"] = float(np.abs(b.unwrapped_position_m[k, 1:] - c0[1:]).max())
        ha, hb = a.hold_force_N[k], b.hold_force_N[k]
        out["hold_force_N"] = ha.tolist()
        out["hold_diff_over_hold"] = float(np.abs(ha - hb).max() / np.abs(ha).max())
    # the CUDA run's checkpoint continued on the CPU engine (portable: the body stays free)
    saved = b.checkpoint()
    c, k_, centre = system("cpu", held)
    c.restore(saved)
    x0 = centre.copy()
    c.apply_force([k], lambda t, x, v: 5.0 * (x0 + np.array([0.2 * t, 0, 0]) - x))
    c.apply_force([k], [1e-4, 0.0, -2e-4])
    if held:
        c.hold_axes([k], ["y", "z"])
    b.run(20)
    c.run(20)
    out["continued_driven"] = bool(c.driven_by_id[k])
    out["continued_dx_over_d"] = float(
        np.abs(b.unwrapped_position_m - c.unwrapped_position_m).max() / D
    )
    if held:
        out["continued_held_moved"] = float(
            np.abs(c.unwrapped_position_m[k, 1:] - system("cpu", held)[2][1:]).max()
        )
    out["seconds"] = time.time() - t0
    print(json.dumps(out))


if __name__ == "__main__":
    main()
