"""Invariants: a bed at rest weighs on the floor; internal forces cancel; no damping keeps
energy; the linear law's drag series as recorded before the contact-model tier."""

import numpy as np
import pytest

import graindrag as gd
from helpers import DATA, D, R, poured_bed, two_body_dt


def test_settled_bed_presses_on_floor_with_its_weight():
    sim = poured_bed(n_layers=6, width_d=8, steps=40000)
    d = sim.diagnostics()
    m = sim.state.mass_kg
    weight = m.sum() * 9.81
    ke_per_grain = d["kinetic_translational_J"] / sim.n
    assert ke_per_grain < 1e-6 * m[0] * 9.81 * D  # settled
    floor = sim.floor_force_N
    assert floor[:, 1].sum() == pytest.approx(weight, rel=1e-3)
    # contact forces between grains sum to zero: total = floor + gravity
    internal = sim.force_N - floor - m[:, None] * np.array([0, -9.81, 0])
    assert np.abs(internal.sum(axis=0)).max() < 1e-12 * weight


def elastic_energy(sim, kn):
    """Spring energy of all touching contacts (pairs and floor), J."""
    x, r = sim.position_m, sim.state.radius_m
    e = 0.0
    for i in range(sim.n):
        d = sim.box.minimum_image(x[i] - x[i + 1 :])
        ov = r[i] + r[i + 1 :] - np.linalg.norm(d, axis=1)
        e += 0.5 * kn * np.sum(ov[ov > 0] ** 2)
    fl = r - x[:, 1]
    return e + 0.5 * kn * np.sum(fl[fl > 0] ** 2)


def total_energy(sim, kn):
    d = sim.diagnostics()
    m = sim.state.mass_kg
    return (
        d["kinetic_translational_J"]
        + d["kinetic_rotational_J"]
        + np.sum(m * 9.81 * sim.position_m[:, 1])
        + elastic_energy(sim, kn)
    )


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_undamped_frictionless_collisions_keep_energy(integrator):
    """e = 1, mu = 0: total energy (kinetic + potential + springs) kept within 5e-4.

    Measured: 1.3e-4 (Verlet) and 7e-5 (AB4) largest deviation over 0.2 s with
    about a hundred grain-grain and grain-floor impacts, dt = t_c / 50.
    """
    bound = 5e-4
    mat = gd.Material(
        density_kg_per_m3=2500,
        stiffness_normal_N_per_m=800,
        stiffness_tangential_N_per_m=700,
        restitution=1.0,
        friction=0.0,
    )
    box = gd.Box(length_x_m=6 * D, length_z_m=6 * D)
    rng = np.random.default_rng(4)
    pos = gd.cubic_lattice(box, R, 1.5 * D, 4)
    st = gd.State.spheres(pos, R, [mat], velocity_m_per_s=rng.normal(0, 0.1, pos.shape))
    m = st.mass_kg[0]
    sim = gd.Simulation(st, box, [mat], two_body_dt(mat, m / 2), integrator=integrator)
    e0 = total_energy(sim, 800)
    seen = {"impacts": 0, "last": 0}

    def count(s):
        c = s.diagnostics()["contacts"] + s.diagnostics()["floor_contacts"]
        seen["impacts"] += max(0, c - seen["last"])
        seen["last"] = c

    for _ in range(20):
        sim.run(1000, callback=count, every=1)
        assert abs(total_energy(sim, 800) / e0 - 1) < bound
    assert seen["impacts"] > 50


def test_large_freed_arrays_are_reused_not_unmapped_after_a_simulation_is_made():
    """graindrag._malloc: once a Simulation exists, glibc serves a 48 MB array (a
    505k-grain neighbour list's size) from its heap rather than a fresh mmap, so list
    rebuilds do not fault in new pages; mallinfo2's hblkhd counts mmapped bytes."""
    import ctypes
    import sys

    from graindrag import _malloc

    if not sys.platform.startswith("linux"):
        pytest.skip("glibc only")
    libc = ctypes.CDLL("libc.so.6")
    if not hasattr(libc, "mallinfo2"):
        pytest.skip("glibc without mallinfo2")

    class Info(ctypes.Structure):
        _fields_ = [
            (f, ctypes.c_size_t)
            for f in (
                "arena",
                "ordblks",
                "smblks",
                "hblks",
                "hblkhd",
                "usmblks",
                "fsmblks",
                "uordblks",
                "fordblks",
                "keepcost",
            )
        ]

    libc.mallinfo2.restype = Info
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    pos = gd.cubic_lattice(box, R, 1.1 * D, 2)
    gd.Simulation(gd.State.spheres(pos, R, [gd.thesis_grain()]), box, [gd.thesis_grain()], 1e-5)
    assert _malloc.keep_freed_memory()
    before = libc.mallinfo2().hblkhd
    a = np.ones(6_000_000)  # 48 MB
    assert libc.mallinfo2().hblkhd - before < a.nbytes  # not an mmapped block
    del a


def test_contact_forces_sum_to_each_grains_contact_force_and_leave_the_state_alone():
    """Simulation.contact_forces (the force-chain measurement) against the step's own
    forces: a moving, touching lattice, evaluated where the step evaluated it (a fresh
    simulation: set-up forces from zero histories, velocities unchanged since)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(3)
    pos = gd.cubic_lattice(box, R, 0.98 * D, 4) + rng.uniform(-0.01 * D, 0.01 * D, (256, 3))
    st = gd.State.spheres(
        pos,
        R,
        [m],
        velocity_m_per_s=rng.normal(0, 0.05, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    sim = gd.Simulation(st, box, [m], 1e-5)
    before = sim.state
    c = sim.contact_forces()
    assert len(c["id_i"]) > 300  # an overlapping lattice: most neighbours touch
    total = np.zeros((sim.n, 3))
    np.add.at(total, c["id_i"], c["force_N"])
    np.add.at(total, c["id_j"], -c["force_N"])
    contact = sim.force_N - sim.floor_force_N - st.mass_kg[:, None] * np.array([0, -9.81, 0])
    assert np.abs(total - contact).max() < 1e-12 * np.abs(contact).max()
    # unit normals from j to i, branch vectors of length < r_i + r_j
    assert np.allclose(np.linalg.norm(c["normal"], axis=1), 1.0)
    assert np.all(np.linalg.norm(c["branch_m"], axis=1) < 2 * R)
    after = sim.state
    for name in ("position_m", "velocity_m_per_s", "omega_rad_per_s"):
        assert np.array_equal(getattr(before, name), getattr(after, name))


def test_linear_drag_series_unchanged_by_the_contact_tier_and_the_engine_redesign():
    """Issue 14: the drag on an intruder ploughing at 0.05 m/s for 600 steps through a
    4-layer poured bed, against the series the engine recorded before the contact-model
    tier (commit a8e5818, tests/data). Measured on the 2-core VM: the same bits through
    the engine redesign (commit f39043c against this one), 2.2e-7 of the largest force
    against the pre-tier engine (the dispatch changed a frictional force's last bit,
    which the contacts amplify over the run); a physics change (a lost history, another
    lever arm) is 1e-2 or more."""
    recorded = np.load(DATA / "drag_series_before_the_contact_tier.npy")
    sim = poured_bed(n_layers=4, width_d=8, seed=11, steps=2000)
    s = sim.state
    mat = gd.thesis_grain()
    centre = np.array(
        [0.25 * sim.box.length_x_m, 0.6 * float(s.position_m[:, 1].max()), 0.5 * sim.box.length_z_m]
    )
    d = s.position_m - centre
    d[:, 0] -= sim.box.length_x_m * np.round(d[:, 0] / sim.box.length_x_m)
    d[:, 2] -= sim.box.length_z_m * np.round(d[:, 2] / sim.box.length_z_m)
    keep = np.linalg.norm(d, axis=1) >= 1.5 * D + R
    n = int(keep.sum())
    st = gd.State.spheres(
        np.vstack([s.position_m[keep], centre]),
        np.append(s.radius_m[keep], 1.5 * D),
        [mat],
        velocity_m_per_s=np.vstack([s.velocity_m_per_s[keep], [0.05, 0, 0]]),
        omega_rad_per_s=np.vstack([s.omega_rad_per_s[keep], [0, 0, 0]]),
        driven=np.append(np.zeros(n, bool), True),
    )
    run = gd.Simulation(st, sim.box, [mat], 1e-5)
    run.prescribe(
        [n], lambda t: ((centre + np.array([0.05 * t, 0, 0]))[None], np.array([[0.05, 0, 0]]))
    )
    series = []
    for _ in range(len(recorded)):
        run.step()
        series.append(run.particle(n)["force_N"])
    scale = np.abs(recorded).max()
    assert scale > 1e-3  # the grains push on it
    assert np.abs(np.array(series) - recorded).max() < 1e-5 * scale
