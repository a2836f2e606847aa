"""CPU engine against the CUDA engine on the same system (run under the CUDA simulator by
tests/test_gpu_backend.py, or on a real GPU by bench/gpu_check.sh).

    python tests/gpu_check.py N_GRAINS STEPS   -> prints one JSON line of differences
"""

import json
import sys
import time

import numpy as np

import graindrag as gd
from graindrag.gpu.simulation import CudaSimulation


def system(n_target, seed=0):
    d = 1.2e-3
    grain = gd.thesis_grain()
    side = max(6, int(round((n_target / 4) ** 0.5)))
    box = gd.Box(length_x_m=side * d * 1.1, length_z_m=side * d * 1.1)
    layers = max(1, n_target // (side * side))
    pos = gd.cubic_lattice(box, d / 2, 1.02 * d, layers)
    rng = np.random.default_rng(seed)
    pos += rng.uniform(-0.02 * d, 0.02 * d, pos.shape)
    n = len(pos)
    # an intruder of 3 d_p (a "large" body, driven through the grains)
    big = 1.5 * d
    centre = np.array([0.2 * box.length_x_m, 0.5 * layers * 1.02 * d + 0.5 * d,
                       0.5 * box.length_z_m])
    keep = np.linalg.norm(pos - centre, axis=1) > big + d / 2
    pos = pos[keep]
    n = len(pos)
    vel = rng.normal(0, 0.1, (n, 3))
    m = grain.density_kg_per_m3 * 4 / 3 * np.pi * big**3
    st = gd.State(np.vstack([pos, centre]), np.vstack([vel, [0.3, 0, 0]]), np.zeros((n + 1, 3)),
                  np.append(np.full(n, d / 2), big),
                  np.append(np.full(n, grain.density_kg_per_m3 * np.pi / 6 * d**3), m),
                  np.append(np.zeros(n, np.int64), 1), np.append(np.zeros(n, bool), True))
    return st, box, [grain, grain]


def main(n_target, steps):
    st, box, mats = system(n_target)
    out = {}
    sims = {}
    for name, cls in (("cpu", gd.Simulation), ("cuda", CudaSimulation)):
        sim = cls(st, box, mats, 1e-5, skin_m=0.1 * 1.2e-3)
        k = st.n - 1
        x0 = st.position_m[k].copy()
        sim.prescribe([k], lambda t, x0=x0: ((x0 + np.array([0.3 * t, 0, 0]))[None],
                                              np.array([[0.3, 0.0, 0.0]])))
        t0 = time.perf_counter()
        sim.run(steps)
        out[f"{name}_s"] = time.perf_counter() - t0
        sims[name] = sim
    a, b = sims["cpu"], sims["cuda"]
    d = a.unwrapped_position_m - b.unwrapped_position_m
    fscale = np.abs(a.force_N).max()
    out.update(
        n=st.n, steps=steps, builds_cpu=a.n_builds, builds_cuda=b.n_builds,
        max_dx_over_d=float(np.abs(d).max() / 1.2e-3),
        max_dv=float(np.abs(a.velocity_m_per_s - b.velocity_m_per_s).max()),
        max_df_over_fmax=float(np.abs(a.force_N - b.force_N).max() / fscale),
        intruder_force_cpu=a.particle(st.n - 1)["force_N"].tolist(),
        intruder_force_cuda=b.particle(st.n - 1)["force_N"].tolist(),
        contacts_cpu=a.diagnostics()["contacts"], contacts_cuda=b.diagnostics()["contacts"],
        intruder_contacts=[a.contacts_of(st.n - 1), b.contacts_of(st.n - 1)],
        floor_load_diff=float(np.abs(a.floor_force_N - b.floor_force_N).max()),
        moved_over_d=float(np.abs(a.unwrapped_position_m - st.position_m)[:-1].max() / 1.2e-3))
    ca, cb = a.contact_forces(), b.contact_forces()

    def table(c):
        key = np.minimum(c["id_i"], c["id_j"]) * 10**6 + np.maximum(c["id_i"], c["id_j"])
        sign = np.where(c["id_i"] < c["id_j"], 1.0, -1.0)[:, None]
        o = np.argsort(key)
        return key[o], (c["force_N"] * sign)[o]

    ka, fa = table(ca)
    kb, fb = table(cb)
    out.update(pairs_equal=bool(np.array_equal(ka, kb)), n_pairs=int(len(ka)),
               max_pair_force_diff=float(np.abs(fa - fb).max() / fscale) if len(ka) == len(kb)
               and len(ka) else -1.0)
    # a checkpoint taken, the run continued, restored and continued again: the same state
    saved = b.checkpoint()
    b.run(20)
    x1 = b.unwrapped_position_m
    b.restore(saved)
    b.run(20)
    out["restore_dx"] = float(np.abs(b.unwrapped_position_m - x1).max())
    print(json.dumps(out))


def blowup():
    """Two grains placed almost on top of each other: the run stops naming one of them."""
    from graindrag.errors import SimulationBlowUp

    d = 1.2e-3
    g = gd.thesis_grain()
    box = gd.Box(length_x_m=10 * d, length_z_m=10 * d)
    pos = np.array([[5 * d, 3 * d, 5 * d], [5 * d + 0.05 * d, 3 * d, 5 * d]])
    st = gd.State.spheres(pos, d / 2, [g])
    sim = CudaSimulation(st, box, [g], 1e-5, check_every=1)
    try:
        sim.run(5)
    except SimulationBlowUp as exc:
        print(json.dumps({"blowup": str(exc)}))
        return
    print(json.dumps({"blowup": None}))


if __name__ == "__main__":
    if sys.argv[1] == "blowup":
        blowup()
    else:
        main(int(sys.argv[1]), int(sys.argv[2]))
