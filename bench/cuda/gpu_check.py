"""CPU engine against the CUDA engine on the same system (run under the CUDA simulator by
tests/engine/test_gpu_backend.py, or on a real GPU by bench/gpu_check.sh).

    python bench/cuda/gpu_check.py N_GRAINS STEPS          -> one JSON line of differences
    python bench/cuda/gpu_check.py single N_GRAINS STEPS   -> the same for precision="single",
                                                         and head-on collisions
    python bench/cuda/gpu_check.py units                   -> device scans and reductions
    python bench/cuda/gpu_check.py slow STEPS              -> a free grain at 1e-4 m/s at
                                                         x = 0.19 m, both precisions
    python bench/cuda/gpu_check.py crossing STEPS          -> a driven body across x = L:
                                                         list builds, unwrapped position
    python bench/cuda/gpu_check.py vibrated                -> a floor vibrated at Gamma = 3 (up
                                                         and down, and in its plane)
    python bench/cuda/gpu_check.py ci N_GRAINS STEPS STEPS_SINGLE
                                                      -> all of these and the blow-up,
                                                         one JSON object (the tests' form)
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

import graindrag as gd

# the head-on collision harness is the tests' own (tests/helpers.py's ``collide``, which
# tests/contact/test_binary_collision.py checks): the CUDA engine's collisions are measured
# exactly as the CPU engine's are
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))


def cuda_simulation(*args, **kw):
    """A Simulation holding the CUDA engine."""
    return gd.Simulation(*args, device="cuda", **kw)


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
    centre = np.array(
        [0.2 * box.length_x_m, 0.5 * layers * 1.02 * d + 0.5 * d, 0.5 * box.length_z_m]
    )
    keep = np.linalg.norm(pos - centre, axis=1) > big + d / 2
    pos = pos[keep]
    n = len(pos)
    vel = rng.normal(0, 0.1, (n, 3))
    m = grain.density_kg_per_m3 * 4 / 3 * np.pi * big**3
    st = gd.State(
        np.vstack([pos, centre]),
        np.vstack([vel, [0.3, 0, 0]]),
        np.zeros((n + 1, 3)),
        np.append(np.full(n, d / 2), big),
        np.append(np.full(n, grain.density_kg_per_m3 * np.pi / 6 * d**3), m),
        np.append(np.zeros(n, np.int64), 1),
        np.append(np.zeros(n, bool), True),
    )
    return st, box, [grain, grain]


# the engine's arrays by what they scale with (tests/engine/test_gpu_backend.py checks the bytes
# per grain against the layout); everything else is the cells' counts and a few scalars
PER_GRAIN = (
    "x",
    "x_ref",
    "v",
    "omega",
    "f",
    "tau",
    "floor_hist",
    "floor_force",
    "image",
    "radius",
    "mass",
    "inv_mass",
    "inv_inertia",
    "worst",
    "partner",
    "species",
    "ncontact",
    "large",
    "row_ptr",
    "spare_row_ptr",
    "row_len",
    "cell",
    "cell_atoms",
    "ylo",
    "yhi",
)
LISTS = ("nbr", "hist", "spare_nbr", "spare_hist")


def memory(sim):
    from graindrag.kernels import cuda as kernels

    eng = sim.engine
    per_grain = sum(eng.dev[k].nbytes for k in PER_GRAIN)
    lists = sum(eng.dev[k].nbytes for k in LISTS)
    return dict(
        per_grain=per_grain / sim.n,
        lists=lists,
        list_entries=eng.pairs_listed,
        other=eng.device_bytes() - per_grain - lists,
        scan_chunk=kernels.SCAN_CHUNK,
        itemsize=np.dtype(eng.real).itemsize,
        n=sim.n,
    )


def main(n_target, steps, precision="double", scalar_bodies=None, checkpoints=True):
    """CPU engine against CUDA engine; ``scalar_bodies=0`` sends the intruder's prescribed
    motion through the many-bodies path (one host-to-device copy) instead; without
    ``checkpoints`` the run alone (no checkpoint restored, no continuation on the other
    device: under the simulator they are most of a short comparison's launches), with
    ``checkpoints="restore"`` the CUDA run's own checkpoint restored, not the other
    device's continuation."""
    st, box, mats = system(n_target)
    out = {}
    sims = {}
    for name, cls in (
        ("cpu", gd.Simulation),
        ("cuda", lambda *a, **k: cuda_simulation(*a, precision=precision, **k)),
    ):
        sim = cls(st, box, mats, 1e-5, skin_m=0.1 * 1.2e-3)
        if name == "cuda" and scalar_bodies is not None:
            sim.engine.SCALAR_BODIES = scalar_bodies
        k = st.n - 1
        x0 = st.position_m[k].copy()
        sim.prescribe(
            [k],
            lambda t, x0=x0: ((x0 + np.array([0.3 * t, 0, 0]))[None], np.array([[0.3, 0.0, 0.0]])),
        )
        t0 = time.perf_counter()
        sim.run(steps)
        out[f"{name}_s"] = time.perf_counter() - t0
        sims[name] = sim
    a, b = sims["cpu"], sims["cuda"]
    d = a.unwrapped_position_m - b.unwrapped_position_m
    fscale = np.abs(a.force_N).max()
    out.update(
        n=st.n,
        steps=steps,
        builds_cpu=a.n_builds,
        builds_cuda=b.n_builds,
        max_dx_over_d=float(np.abs(d).max() / 1.2e-3),
        max_dv=float(np.abs(a.velocity_m_per_s - b.velocity_m_per_s).max()),
        max_df_over_fmax=float(np.abs(a.force_N - b.force_N).max() / fscale),
        intruder_force_cpu=a.particle(st.n - 1)["force_N"].tolist(),
        intruder_force_cuda=b.particle(st.n - 1)["force_N"].tolist(),
        contacts_cpu=a.diagnostics()["contacts"],
        contacts_cuda=b.diagnostics()["contacts"],
        intruder_contacts=[a.contacts_of(st.n - 1), b.contacts_of(st.n - 1)],
        floor_load_diff=float(np.abs(a.floor_force_N - b.floor_force_N).max()),
        moved_over_d=float(np.abs(a.unwrapped_position_m - st.position_m)[:-1].max() / 1.2e-3),
        device_bytes_per_particle=b.engine.device_bytes() / st.n,
        memory=memory(b),
        # scales for the round-off estimates of tests/engine/test_gpu_backend.py
        dt=a.dt,
        skin=a.skin,
        fscale=float(fscale),
        intruder_speed=0.3,
        v0_max=float(np.abs(st.velocity_m_per_s[:-1]).max()),
        kn=float(a.table.kn.max()),
        kt=float(a.table.kt.max()),
        # eta_n = 2 zeta sqrt(k_n m_eff), m_eff at most a grain's mass (one large body)
        eta_max=float(2 * a.table.zeta.max() * np.sqrt(a.table.kn.max() * st.mass_kg[:-1].max())),
    )
    # the recorder's per-sample readers: one body's rows and the co-moving counts
    k = st.n - 1
    pa, pb = a.particle(k), b.particle(k)
    out["particle_rows_diff"] = max(
        float(np.abs(pa[q] - pb[q]).max() / max(np.abs(pa[q]).max(), 1e-300)) for q in pa
    )
    speeds = np.array([0.0, 0.01, 0.05, 0.1])
    out["comoving_cpu"] = a.count_moving_along([1.0, 0, 0], speeds, exclude_id=k).tolist()
    out["comoving_cuda"] = b.count_moving_along([1.0, 0, 0], speeds, exclude_id=k).tolist()
    ca, cb = a.contact_forces(), b.contact_forces()

    def table(c):
        key = np.minimum(c["id_i"], c["id_j"]) * 10**6 + np.maximum(c["id_i"], c["id_j"])
        sign = np.where(c["id_i"] < c["id_j"], 1.0, -1.0)[:, None]
        o = np.argsort(key)
        return key[o], (c["force_N"] * sign)[o]

    ka, fa = table(ca)
    kb, fb = table(cb)
    out.update(
        pairs_equal=bool(np.array_equal(ka, kb)),
        n_pairs=int(len(ka)),
        max_pair_force_diff=float(np.abs(fa - fb).max() / fscale)
        if len(ka) == len(kb) and len(ka)
        else -1.0,
    )
    if not checkpoints:
        return out
    # a checkpoint taken, the run continued, restored and continued again: the same state
    saved = b.checkpoint()
    b.run(20)
    x1 = b.unwrapped_position_m
    b.restore(saved)
    b.run(20)
    out["restore_dx"] = float(np.abs(b.unwrapped_position_m - x1).max())
    out["diagnostics_keys_equal"] = sorted(a.diagnostics()) == sorted(b.diagnostics())
    out["checkpoint_keys"] = sorted(k for k in saved if not k.startswith("cuda_"))
    out["checkpoint_keys_cpu"] = sorted(
        k for k in a.checkpoint() if not k.startswith(("sim_", "integrator_"))
    )
    if checkpoints == "restore":
        return out

    def motion_of(sim):
        x0 = st.position_m[st.n - 1].copy()
        sim.prescribe(
            [st.n - 1],
            lambda t, x0=x0: ((x0 + np.array([0.3 * t, 0, 0]))[None], np.array([[0.3, 0.0, 0.0]])),
        )
        return sim

    # one format across devices: the CUDA checkpoint continued by the CPU engine, and the
    # CPU engine's by the CUDA engine, follow the same trajectory to round-off
    cpu = motion_of(gd.Simulation(st, box, mats, 1e-5, skin_m=0.1 * 1.2e-3))
    cpu.restore(saved)
    cpu.run(20)
    out["cuda_to_cpu_dx_over_d"] = float(np.abs(cpu.unwrapped_position_m - x1).max() / 1.2e-3)
    saved_a = a.checkpoint()
    gpu = motion_of(cuda_simulation(st, box, mats, 1e-5, skin_m=0.1 * 1.2e-3, precision=precision))
    gpu.restore(saved_a)
    gpu.run(10)
    a.run(10)
    out["cpu_to_cuda_dx_over_d"] = float(
        np.abs(gpu.unwrapped_position_m - a.unwrapped_position_m).max() / 1.2e-3
    )
    out["cpu_to_cuda_clock"] = [gpu.step_count, a.step_count]
    return out


def blowup():
    """Two grains placed almost on top of each other: the run stops naming one of them."""
    from graindrag.errors import SimulationBlowUp

    d = 1.2e-3
    g = gd.thesis_grain()
    box = gd.Box(length_x_m=10 * d, length_z_m=10 * d)
    pos = np.array([[5 * d, 3 * d, 5 * d], [5 * d + 0.05 * d, 3 * d, 5 * d]])
    st = gd.State.spheres(pos, d / 2, [g])
    sim = cuda_simulation(st, box, [g], 1e-5, check_every=1)
    try:
        sim.run(5)
    except SimulationBlowUp as exc:
        return {"blowup": str(exc)}
    return {"blowup": None}


def blowup_between_checks(check_every=200):
    """A head-on collision at 2 m/s whose overlap passes 0.05 of the radius for a few steps
    and is over long before the check at step ``check_every``: the check still stops it
    (the largest overlap since the last check is kept on the device)."""
    from graindrag.errors import SimulationBlowUp

    d = 1.2e-3
    g = gd.thesis_grain(friction=0.0)
    box = gd.Box(length_x_m=40 * d, length_z_m=40 * d)
    c = [20 * d, 10 * d, 20 * d]
    pos = np.array([[c[0] - 0.55 * d, c[1], c[2]], [c[0] + 0.55 * d, c[1], c[2]]])
    st = gd.State.spheres(pos, d / 2, [g], velocity_m_per_s=np.array([[1.0, 0, 0], [-1.0, 0, 0]]))
    tc = gd.contact_time(
        g.stiffness_normal_N_per_m, 0.5 * st.mass_kg[0], gd.damping_ratio(g.restitution)
    )
    sim = cuda_simulation(
        st,
        box,
        [g],
        tc / 40,
        gravity_m_per_s2=(0, 0, 0),
        check_every=check_every,
        max_overlap_fraction=0.05,
    )
    contact_over_at = int((0.1 * d / 2.0) / (tc / 40)) + 45
    try:
        sim.run(check_every)
    except SimulationBlowUp as exc:
        return {
            "message": str(exc),
            "step": exc.step,
            "contact_over_at": contact_over_at,
            "check_every": check_every,
        }
    return {"message": None, "contact_over_at": contact_over_at, "check_every": check_every}


def collision(engine, with_floor):
    """test_binary_collision's head-on collision (friction 0, v = 0.1 m/s, dt = 4e-6 s) at
    the coordinates of a thesis-size bed's far end (x = 0.18 m, y = 0.07 m), in a box of a
    thesis bed's length in x and narrow in z (fewer cells for the simulator to scan):
    (restitution, contact time)."""
    from helpers import collide

    return collide(
        gd.thesis_grain(friction=0.0),
        "verlet",
        4e-6,
        with_floor,
        engine=engine,
        at_m=(0.18, 0.07, 0.004),
        box_d=(160, 5),
        gap_d=0.01,
    )


def single(n_target, steps, portable=True):
    """precision="single" against the CPU engine (double): the intruder system, then
    head-on collisions (grain-grain, grain-floor) at the coordinates of a thesis bed;
    without ``portable`` no continuation of the checkpoints on the other device (the
    double comparison's check)."""
    out = main(n_target, steps, precision="single", checkpoints=True if portable else "restore")
    for wall in (False, True):
        name = "floor" if wall else "pair"
        e64, t64 = collision(gd.Simulation, wall)
        e32, t32 = collision(lambda *a, **k: cuda_simulation(*a, precision="single", **k), wall)
        out[f"{name}_restitution"] = [e64, e32]
        out[f"{name}_contact_time"] = [t64, t32]
    return out


def slow_grain(steps, dt=1e-5, speed=1e-4, at_x=0.19):
    """One free grain (no contact, no gravity) at x = 0.19 m, near a thesis bed's far end,
    drifting at 1e-4 m/s along x for ``steps`` steps: its displacement in each precision
    and v t.  dt v = 1e-9 m is below float32's resolution there (1.5e-8 m): a float32
    position would not move."""
    d = 1.2e-3
    g = gd.thesis_grain()
    box = gd.Box(length_x_m=0.2, length_z_m=5 * d)
    st = gd.State.spheres(
        np.array([[at_x, 0.07, 2.5 * d]]),
        d / 2,
        [g],
        velocity_m_per_s=np.array([[speed, 0.0, 0.0]]),
    )
    out = {"steps": steps, "dt": dt, "speed": speed, "x": at_x, "vt": speed * steps * dt}
    for precision in ("double", "single"):
        sim = cuda_simulation(
            st, box, [g], dt, gravity_m_per_s2=(0.0, 0.0, 0.0), precision=precision
        )
        sim.run(steps)
        out[f"moved_{precision}"] = float(sim.unwrapped_position_m[0, 0] - at_x)
    return out


def crossing(steps, precision="double", speed=1.0, dt=1e-5):
    """A driven intruder of 3 d_p moving at ``speed`` along x across the periodic
    boundary x = L (starting 0.3 mm before it), four grains at rest out of its reach, no
    gravity: only the intruder's motion calls for list builds.  The builds counted (the
    constructor's included), its unwrapped position against the prescribed one, and the
    same for the CPU engine."""
    d = 1.2e-3
    g = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * d, length_z_m=8 * d)
    big = 1.5 * d
    x0 = np.array([8 * d - 0.3e-3, 5 * d, 2 * d])
    grains = np.array([[1 * d, d, 6 * d], [3 * d, d, 6 * d], [5 * d, d, 6 * d], [7 * d, d, 6 * d]])
    m = g.density_kg_per_m3 * 4 / 3 * np.pi * big**3
    n = len(grains)
    st = gd.State(
        np.vstack([grains, x0]),
        np.vstack([np.zeros((n, 3)), [speed, 0, 0]]),
        np.zeros((n + 1, 3)),
        np.append(np.full(n, d / 2), big),
        np.append(np.full(n, g.density_kg_per_m3 * np.pi / 6 * d**3), m),
        np.zeros(n + 1, np.int64),
        np.append(np.zeros(n, bool), True),
    )
    out = {"steps": steps, "dt": dt, "speed": speed, "length_x_m": box.length_x_m}
    for name, cls in (
        ("cpu", gd.Simulation),
        ("cuda", lambda *a, **k: cuda_simulation(*a, precision=precision, **k)),
    ):
        sim = cls(st, box, [g], dt, skin_m=0.1 * d, gravity_m_per_s2=(0.0, 0.0, 0.0))
        last = {}

        def motion(t, last=last):
            last["x"] = x0 + np.array([speed * t, 0.0, 0.0])
            return last["x"][None], np.array([[speed, 0.0, 0.0]])

        sim.prescribe([n], motion)
        sim.run(steps)
        out[f"builds_{name}"] = sim.n_builds
        out[f"skin_{name}"] = sim.skin
        out[f"unwrapped_diff_{name}"] = float(np.abs(sim.unwrapped_position_m[n] - last["x"]).max())
        out[f"particle_diff_{name}"] = float(
            np.abs(sim.particle(n)["position_m"] - last["x"]).max()
        )
        out[f"wrapped_x_{name}"] = float(sim.position_m[n, 0])
        out[f"prescribed_x_{name}"] = float(last["x"][0])
        out[f"grains_moved_{name}"] = float(np.abs(sim.unwrapped_position_m[:n] - grains).max())
    return out


def history(steps=100, precision="double"):
    """A bed settled on the CPU, rebuilt from its ``state`` (with its contact springs) by
    the CUDA engine and by the CPU engine: the springs the CUDA engine reads back equal
    the CPU engine's, and the two engines continue alike; without the springs the CUDA
    run departs from the CPU one by the remobilised friction."""
    d = 1.2e-3
    grain = gd.thesis_grain()
    box = gd.Box(length_x_m=6 * d, length_z_m=6 * d)
    rng = np.random.default_rng(3)
    pos = gd.cubic_lattice(box, d / 2, 1.01 * d, 4)
    pos += rng.uniform(-0.03 * d, 0.03 * d, pos.shape)
    cpu = gd.Simulation(gd.State.spheres(pos, d / 2, [grain]), box, [grain], 1e-5)
    cpu.run(15000)
    st = cpu.state
    # the set-up force evaluation rescales the springs of sliding contacts to the
    # Coulomb limit (as LAMMPS's setup does): compare with the CPU engine built alike
    ref = gd.Simulation(st, box, [grain], 1e-5)
    h = ref.contact_history()
    gpu = cuda_simulation(st, box, [grain], 1e-5, precision=precision)
    back = gpu.contact_history()

    def springs(hh):
        return {tuple(p): x for p, x in zip(hh.pair_ids.tolist(), hh.pair_xi_m)}

    want, got = springs(h), springs(back)
    # the CUDA list holds each pair as (i, j) with i < j: orient the CPU's the same way
    want = {(min(a, b), max(a, b)): (x if a < b else -x) for (a, b), x in want.items()}
    common = set(want) & set(got)
    pair_err = max(float(np.abs(want[k] - got[k]).max()) for k in common) if common else 0.0
    floor_err = (
        float(np.abs(np.sort(back.floor_ids) - np.sort(h.floor_ids)).max())
        if back.floor_ids.size == h.floor_ids.size
        else float("inf")
    )
    bare = st.copy()
    bare.history = None
    gpu_bare = cuda_simulation(bare, box, [grain], 1e-5, precision=precision)
    for s in (gpu, ref, gpu_bare):
        s.run(steps)
    scale = float(np.abs(h.pair_xi_m).max())
    return dict(
        pairs=len(want),
        pairs_back=len(got),
        pairs_common=len(common),
        pair_err_over_max=pair_err / scale,
        floor_ids_err=floor_err,
        floors=int(h.floor_ids.size),
        dx_with=float(np.abs(gpu.position_m - ref.position_m).max() / d),
        dx_without=float(np.abs(gpu_bare.position_m - ref.position_m).max() / d),
    )


def growing(steps=60, stages=6):
    """A driven body among grains, grown in stages by ``set_radius`` on both engines (the
    default insertion): the same trajectories to round-off."""
    d = 1.2e-3
    grain = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * d, length_z_m=8 * d)
    rng = np.random.default_rng(5)
    pos = gd.cubic_lattice(box, d / 2, 1.05 * d, 4)
    pos += rng.uniform(-0.02 * d, 0.02 * d, pos.shape)
    centre = np.array([4 * d, 2.2 * d, 4 * d])
    R = 1.5 * d
    far = np.linalg.norm(pos - centre, axis=1) > 0.45 * R + 0.5 * d
    pos = pos[far]
    n = len(pos)
    st = gd.State(
        np.vstack([pos, centre]),
        np.zeros((n + 1, 3)),
        np.zeros((n + 1, 3)),
        np.append(np.full(n, d / 2), R),
        np.append(np.full(n, 2.26e-6), 1.0),
        np.append(np.zeros(n, np.int64), 1),
        np.append(np.zeros(n, bool), True),
    )
    sims = [
        gd.Simulation(st, box, [grain, grain], 1e-5),
        cuda_simulation(st, box, [grain, grain], 1e-5),
    ]
    for s in sims:
        for r in np.linspace(0.4 * R, R, stages):
            s.set_radius(n, r)
            s.run(steps // stages)
    cpu, gpu = sims
    f = np.abs(cpu.force_N).max()
    return dict(
        n=n,
        dx_over_d=float(np.abs(gpu.position_m - cpu.position_m).max() / d),
        df_over_fmax=float(np.abs(gpu.force_N - cpu.force_N).max() / f),
        contacts_cpu=int(cpu.contacts_of(n)),
        contacts_cuda=int(gpu.contacts_of(n)),
        radius_cuda=float(gpu.radius_m[n]),
        radius=R,
    )


def hertz(steps=60):
    """Polydisperse Hertz-Mindlin grains (radii in [0.9, 1.1] r) pressed against each
    other and the floor: both engines compile the same law (``contact_model="hertz_mindlin"``)."""
    d = 1.2e-3
    grain = gd.Material(
        density_kg_per_m3=2500.0,
        youngs_modulus_Pa=5e6,
        poisson_ratio=0.3,
        restitution=0.7,
        friction=0.3,
    )
    box = gd.Box(length_x_m=6 * d, length_z_m=6 * d)
    rng = np.random.default_rng(7)
    pos = gd.cubic_lattice(box, 0.5 * d, 1.0 * d, 3, y0_m=0.5 * d)  # touching, pressed
    pos += rng.uniform(-0.02 * d, 0.02 * d, pos.shape)
    st = gd.State.spheres(
        pos,
        rng.uniform(0.45 * d, 0.55 * d, len(pos)),
        [grain],
        velocity_m_per_s=rng.normal(0, 0.1, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    sims = [
        gd.Simulation(st, box, [grain], 1e-5, contact_model="hertz_mindlin"),
        cuda_simulation(st, box, [grain], 1e-5, contact_model="hertz_mindlin"),
    ]
    for s in sims:
        s.run(steps)
    cpu, gpu = sims
    return dict(
        n=st.n,
        contacts=int(cpu.diagnostics()["contacts"]),
        floor_contacts=int(cpu.diagnostics()["floor_contacts"]),
        dx_over_d=float(np.abs(gpu.position_m - cpu.position_m).max() / d),
        dw_over_wmax=float(
            np.abs(gpu.omega_rad_per_s - cpu.omega_rad_per_s).max()
            / np.abs(cpu.omega_rad_per_s).max()
        ),
    )


def gas(steps=30, laws=("di_felice", "ergun_wen_yu"), n_target=400):
    """A bed of grains (and a driven intruder) blown through by a gas at 1.5 m/s, each
    law in turn: both engines compile kernels.gas's functions; the CUDA engine sums the
    cells' volumes with atomics (no fixed order), so the two agree to round-off."""
    from graindrag.gas import GasFlow

    out = {}
    for law in laws:
        st, box, mats = system(n_target, seed=3)
        sims = [gd.Simulation(st, box, mats, 1e-5), cuda_simulation(st, box, mats, 1e-5)]
        k = st.n - 1
        for s in sims:
            s.flow_gas(GasFlow(1.5, 3.6e-3, drag_law=law))
            s.prescribe(
                [k],
                lambda t, x0=st.position_m[k].copy(): (
                    (x0 + [0.3 * t, 0, 0])[None],
                    np.array([[0.3, 0, 0]]),
                ),
            )
            s.run(steps)
        cpu, gpu = sims
        g_cpu, g_gpu = cpu.gas_force_N, gpu.gas_force_N
        out[law] = dict(
            n=st.n,
            gas_force_max=float(np.abs(g_cpu).max()),
            intruder_gas_force=float(np.abs(g_gpu[k]).max()),
            dgas_over_max=float(np.abs(g_gpu - g_cpu).max() / np.abs(g_cpu).max()),
            dx_over_d=float(np.abs(gpu.position_m - cpu.position_m).max() / 1.2e-3),
            dv_over_vmax=float(
                np.abs(gpu.velocity_m_per_s - cpu.velocity_m_per_s).max()
                / np.abs(cpu.velocity_m_per_s).max()
            ),
        )
    return out


def vibrated(steps=30, gamma=3.0, f_hz=50.0):
    """Two layers of grains on a floor vibrated at Gamma = 3, up and down and then shaken
    in its plane, caught at its fastest (a quarter period in): the contact law takes the
    floor's velocity on both engines, so the same floor forces (6 steps in, while the
    bottom layer is on the floor) and trajectories (after ``steps``, the bottom layer
    thrown off along the floor's motion)."""
    from graindrag.floor import FloorVibration

    d = 1.2e-3
    grain = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * d, length_z_m=8 * d)
    a_m = gamma * 9.81 / (2 * np.pi * f_hz) ** 2
    out = {}
    for axis in ("y", "x"):
        rng = np.random.default_rng(7)
        floor = FloorVibration(a_m, f_hz, axis=axis, start_time_s=-0.25 / f_hz)
        # the bottom layer presses 0.015-0.025 d into the floor where it is at the start
        # (a_m up for "y")
        pos = gd.cubic_lattice(box, d / 2, 1.05 * d, 2, y0_m=floor.state(0.0)[0] + 0.48 * d)
        pos += rng.uniform(-0.005 * d, 0.005 * d, pos.shape)
        n = len(pos)
        st = gd.State(
            pos,
            np.zeros((n, 3)),
            np.zeros((n, 3)),
            np.full(n, d / 2),
            np.full(n, 2.26e-6),
            np.zeros(n, np.int64),
            np.zeros(n, bool),
        )
        sims = [gd.Simulation(st, box, [grain], 1e-5), cuda_simulation(st, box, [grain], 1e-5)]
        on_floor = []
        for s in sims:
            s.vibrate_floor(floor)
            s.run(6)  # within the contact's duration: the floor forces then
            on_floor.append((s.floor_force_N, s.diagnostics()["floor_contacts"]))
            s.run(steps - 6)
        cpu, gpu = sims
        (f_cpu, c_cpu), (f_gpu, c_gpu) = on_floor
        ff = np.abs(f_cpu).max()
        bottom = st.position_m[:, 1] < floor.state(0.0)[0] + d
        k = "xy".index(axis)
        out[axis] = dict(
            n=n,
            floor_speed=float(a_m * 2 * np.pi * f_hz),
            bottom_speed_along_axis=float(cpu.velocity_m_per_s[bottom, k].mean()),
            floor_force_max=float(ff),
            floor_contacts_cpu=int(c_cpu),
            floor_contacts_cuda=int(c_gpu),
            dfloor_over_max=float(np.abs(f_gpu - f_cpu).max() / ff),
            dx_over_d=float(np.abs(gpu.position_m - cpu.position_m).max() / d),
            dv_over_vmax=float(
                np.abs(gpu.velocity_m_per_s - cpu.velocity_m_per_s).max()
                / np.abs(cpu.velocity_m_per_s).max()
            ),
        )
    return out


def units():
    """The device scan against numpy's cumsum (sizes over one, two and three levels of
    chunks, over one block of threads and more, and none), the y-range reduction."""
    from numba import cuda

    from graindrag.kernels import cuda as kernels

    rng = np.random.default_rng(1)
    out = {"scan_ok": [], "sizes": []}
    c = kernels.SCAN_CHUNK
    threads = kernels.THREADS
    for n in (0, 1, c, c + 1, c * threads + 3, c**2 + 5, 2 * c**2 + 7, 3 * c * threads):
        vals = rng.integers(0, 40, n).astype(np.int64)
        res = cuda.to_device(np.full(n + 1, -99, np.int64))
        kernels.exclusive_scan(cuda.to_device(vals if n else np.zeros(1, np.int64)), n, res)
        want = np.concatenate([[0], np.cumsum(vals)])
        out["sizes"].append(n)
        out["scan_ok"].append(bool(np.array_equal(res.copy_to_host(), want)))
    x = rng.normal(0.0, 1.0, (c * kernels.THREADS + 5, 3))
    m = kernels.chunks(len(x))
    lo, hi = cuda.device_array(m), cuda.device_array(m)
    kernels.k_yrange_chunks[kernels.blocks(m), kernels.THREADS](cuda.to_device(x), c, lo, hi)
    out["yrange_ok"] = bool(
        lo.copy_to_host().min() == x[:, 1].min() and hi.copy_to_host().max() == x[:, 1].max()
    )
    return out


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "blowup":
        res = blowup()
    elif mode == "single":
        res = single(int(sys.argv[2]), int(sys.argv[3]))
    elif mode == "units":
        res = units()
    elif mode == "slow":
        res = slow_grain(int(sys.argv[2]))
    elif mode == "crossing":
        res = crossing(int(sys.argv[2]), *sys.argv[3:4])
    elif mode == "history":
        res = history(int(sys.argv[2]))
    elif mode == "growing":
        res = growing()
    elif mode == "hertz":
        res = hertz()
    elif mode == "gas":
        res = gas()
    elif mode == "vibrated":
        res = vibrated()
    elif mode == "ci":
        n, steps, steps_single = map(int, sys.argv[2:5])
        # under the simulator each step costs every launch's threads in Python: the
        # shortest runs that still cross what each test checks (rebuilds, the boundary x = L,
        # the springs' effect, contacts of the grown body), and the many-bodies path
        # without the checkpoint round trips the double comparison already makes
        res = dict(
            units=units(),
            double=main(n, steps),
            single=single(n, steps_single, portable=False),
            blowup=blowup(),
            blowup_between=blowup_between_checks(150),
            copied_motion=main(n, 30, scalar_bodies=0, checkpoints=False),
            slow_grain=slow_grain(50),
            crossing=crossing(60),
            crossing_single=crossing(60, "single"),
            history=history(30),
            growing=growing(30),
            hertz=hertz(30),
            # the two laws share all but the factor
            gas=gas(laws=("ergun_wen_yu",), n_target=n),
            vibrated=vibrated(),
        )
    else:
        res = main(int(mode), int(sys.argv[2]))
    print(json.dumps(res))
