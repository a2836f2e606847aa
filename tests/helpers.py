"""What the tests share: the thesis grain's size, small beds, contact pairs and scenarios,
and the bed caches.  Test files import these (``from helpers import ...``: pyproject.toml's
``pythonpath`` puts tests/ on the path); conftest.py holds only pytest's hooks and fixtures.
A test file never imports another test file."""

import contextlib
import math
import os
import warnings
from pathlib import Path

import numpy as np

import graindrag as gd
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]  # the repository
DATA = ROOT / "tests" / "data"  # the stored reference data (its provenance in each file)

D = 1.2e-3  # thesis grain diameter, m
R = 0.5 * D


def assert_groups_agree(ours, theirs, n, groups, rel=1e-6):
    """Two runs' series (xarray datasets) agree over their first ``n`` samples: every
    variable of each group within ``rel`` of the group's largest magnitude in ``ours``."""
    for group in groups:
        scale = max(np.abs(ours[c].values[:n]).max() for c in group)
        for c in group:
            np.testing.assert_allclose(
                theirs[c].values[:n],
                ours[c].values[:n],
                rtol=0,
                atol=rel * scale + 1e-300,
                err_msg=c,
            )


# ------------------------------------------------------------- contact pairs


def two_body_dt(material, meff, fraction=50):
    """dt = t_c / fraction for a contact of this effective mass."""
    zeta = gd.damping_ratio(material.restitution)
    return gd.contact_time(material.stiffness_normal_N_per_m, meff, zeta) / fraction


def collide(
    material,
    integrator,
    dt,
    with_floor,
    v0=0.1,
    engine=gd.Simulation,
    at_m=None,
    box_d=(40, 40),
    gap_d=0.05,
    **sim_kw,
):
    """Run one head-on collision; returns (restitution, contact time) measured.

    The contact start and end are found by linear interpolation of the overlap
    between steps.  ``engine`` builds the simulation (the CUDA engine's check passes
    its own); the collision is at ``at_m`` (default: mid-box, 10 D up; the floor
    collision at the floor below it) in a box of ``box_d`` diameters, starting
    ``gap_d`` diameters apart.
    """
    box = gd.Box(length_x_m=box_d[0] * D, length_z_m=box_d[1] * D, floor=with_floor)
    cx, cy, cz = at_m if at_m is not None else (box_d[0] / 2 * D, 10 * D, box_d[1] / 2 * D)
    if with_floor:
        pos = [[cx, R + gap_d * D, cz]]
        vel = [[0.0, -v0, 0.0]]
    else:
        pos = [[cx - R - gap_d / 2 * D, cy, cz], [cx + R + gap_d / 2 * D, cy, cz]]
        vel = [[v0 / 2, 0.0, 0.0], [-v0 / 2, 0.0, 0.0]]
    st = gd.State.spheres(np.array(pos), R, [material], velocity_m_per_s=np.array(vel))
    sim = engine(
        st, box, [material], dt, gravity_m_per_s2=(0, 0, 0), integrator=integrator, **sim_kw
    )

    def gap():
        p = sim.position_m
        return p[0, 1] - R if with_floor else (p[1, 0] - p[0, 0]) - 2 * R

    def normal_speed():
        v = sim.velocity_m_per_s
        return v[0, 1] if with_floor else v[1, 0] - v[0, 0]

    t_in = t_out = None
    g_prev, t_prev = gap(), sim.time_s
    for _ in range(100000):
        sim.step()
        g = gap()
        if t_in is None and g < 0 <= g_prev:
            t_in = t_prev + (sim.time_s - t_prev) * g_prev / (g_prev - g)
        if t_in is not None and g >= 0 > g_prev:
            t_out = t_prev + (sim.time_s - t_prev) * g_prev / (g_prev - g)
            break
        g_prev, t_prev = g, sim.time_s
    sim.run(5)
    return normal_speed() / v0, t_out - t_in


def impact(
    material, v_n, v_t, no_attraction, integrator, dt_s=None, contact_model="linear_history"
):
    """A grain hitting the floor at (v_t, -v_n) without gravity: its velocity and spin
    once it has left the floor (``dt_s``: two_body_dt of the linear law by default)."""
    box = gd.Box(length_x_m=40 * D, length_z_m=40 * D)
    st = gd.State.spheres(
        np.array([[20 * D, R + 0.01 * D, 20 * D]]),
        R,
        [material],
        velocity_m_per_s=np.array([[v_t, -v_n, 0.0]]),
    )
    m = st.mass_kg[0]
    sim = gd.Simulation(
        st,
        box,
        [material],
        dt_s or two_body_dt(material, m),
        gravity_m_per_s2=(0, 0, 0),
        no_attraction=no_attraction,
        integrator=integrator,
        contact_model=contact_model,
    )
    touched = False
    for _ in range(100000):
        sim.step()
        touched |= sim.floor_force_N[0, 1] != 0
        if touched and sim.position_m[0, 1] > R + 0.001 * D:
            break
    return sim.velocity_m_per_s[0], sim.omega_rad_per_s[0]


# a soft glass-like grain: E = 5 MPa keeps a 1.2 mm grain's Hertz contact at ~1e-5 s
HERTZ = dict(
    density_kg_per_m3=2500.0,
    youngs_modulus_Pa=5e6,
    poisson_ratio=0.3,
    restitution=0.7,
    friction=0.2,
)


def hertz_grain(**kw):
    return gd.Material(**{**HERTZ, **kw})


# ------------------------------------------------------------- beds


def poured_bed(n_layers=6, width_d=8, seed=0, steps=20000, material=None, dt=1e-5):
    """A small bed poured from a jittered cubic lattice and left to settle."""
    m = material or gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * D, length_z_m=width_d * D)
    rng = np.random.default_rng(seed)
    pos = gd.cubic_lattice(box, R, 1.05 * D, n_layers)
    pos += rng.uniform(-0.02 * D, 0.02 * D, pos.shape)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.02, pos.shape))
    sim = gd.Simulation(st, box, [m], dt)
    sim.run(steps)
    return sim


def sheared_floor_grain(integrator, dt, steps=300, allow=True):
    """A grain resting on the floor (friction 1000: it sticks), started at 1e-4 m/s
    along x: its tangential spring-and-spin mode, omega_t = sqrt(3.5 k_t / m), run with
    the real law.  Returns (simulation, |xi| at each step)."""
    m = gd.thesis_grain(friction=1e3)
    mass = gd.State.spheres(np.zeros((1, 3)), R, [m]).mass_kg[0]
    st = gd.State.spheres(
        np.array([[10 * D, R - mass * 9.81 / 800, 10 * D]]),
        R,
        [m],
        velocity_m_per_s=np.array([[1e-4, 0.0, 0.0]]),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fewer than 10 steps per contact
        sim = gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D),
            [m],
            dt,
            integrator=integrator,
            allow_unstable_dt=allow,
            max_overlap_fraction=1.0,
        )
    amp = []
    for _ in range(steps):
        sim.step()
        amp.append(float(np.linalg.norm(sim.engine.neighbours.floor_hist[0])))
    return sim, np.array(amp)


def resumed(sim, integrator, dt, seed=1, perturb_m_per_s=1e-6):
    """The bed of ``sim`` continued with another integrator and dt, its tangential
    histories kept (a checkpoint), every grain nudged by ~1e-6 m/s and ~1e-6/r rad/s;
    its materials and contact model are the bed's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        new = gd.Simulation(
            sim.state,
            sim.box,
            list(sim.materials),
            dt,
            integrator=integrator,
            contact_model=sim.model,
            allow_unstable_dt=True,
            max_overlap_fraction=1.0,
        )
    saved = dict(sim.checkpoint())
    if integrator == "ab4":  # AB4 starts again from order 1
        zeros = np.zeros((3, sim.n, 3))
        saved.update(
            integrator_hist_v=zeros,
            integrator_hist_a=zeros,
            integrator_hist_alpha=zeros,
            integrator_counters=np.array([0, 0]),
        )
    new.restore(saved)
    rng = np.random.default_rng(seed)
    new.engine.v += rng.normal(0, perturb_m_per_s, new.engine.v.shape)
    new.engine.omega += rng.normal(0, perturb_m_per_s / R, new.engine.omega.shape)
    return new


def kinetic_growth(sim, integrator, dt, t_s=0.01):
    """(kinetic energy after t_s / at the start, rms frequency of the velocity field at
    the end / the bed's omega_max) of the nudged bed continued at dt."""
    from graindrag.stability import largest_frequency, network_of, rms_frequency

    new = resumed(sim, integrator, dt)

    def ke():
        d = new.diagnostics()
        return d["kinetic_translational_J"] + d["kinetic_rotational_J"]

    k0 = ke()
    new.run(int(round(t_s / dt)))
    w_max = largest_frequency(network_of(sim))["omega_max_rad_per_s"]
    return ke() / k0, rms_frequency(new) / w_max


# ------------------------------------------------------------- scenarios


def small(**changes) -> Scenario:
    base = dict(
        name="test",
        intruder={"diameter_m": 3 * D, "depth_m": 3 * D},
        bed={
            "length_x_m": 16 * D,
            "length_z_m": 16 * D,
            "height_m": 6 * D,
            "settle_kinetic_fraction": 1e-5,
            "settle_speed_m_per_s": 5e-3,
        },
        motion={
            "kind": "steady",
            "velocity_m_per_s": 0.05,
            "travel_m": 0.5 * D,
            "settle_time_s": 0.005,
        },
        output={"record_every_steps": 20},
    )
    for k, v in changes.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return Scenario.model_validate(base)


def micro(**motion) -> Scenario:
    return Scenario.model_validate(
        dict(
            name="micro",
            intruder={"diameter_m": 3 * D, "depth_m": 3 * D},
            bed={
                "length_x_m": 16 * D,
                "length_z_m": 16 * D,
                "height_m": 6 * D,
                "settle_kinetic_fraction": 1e-5,
                "settle_speed_m_per_s": 5e-3,
            },
            motion={
                "kind": "steady",
                "velocity_m_per_s": 0.2,
                "travel_m": 0.3 * D,
                "settle_time_s": 0.002,
                **motion,
            },
            output={"record_every_steps": 10},
        )
    )


def shrink(sc: Scenario) -> Scenario:
    """The scenario at a size the tests run in seconds, its physics and kind of experiment
    kept (its grains and contact law, its motion's kind and speeds, its floor, gas and
    companions): a 12 x 12 x 5 d_p bed (~800 grains), an intruder of 2 d_p, a short
    insertion, settle and travel (tests/project/test_examples.py, test_readme_example.py,
    test_docs_site.py)."""
    d = sc.grains.diameter_m
    big = 2 * d
    ratio = big / sc.intruder.diameter_m
    m = sc.motion
    motion = {"settle_time_s": 0.005, "settle_speed_fraction": 0.0}
    if m.kind == "accelerating":  # the lead-in, then part of the ramp
        motion.update(lead_in_m=0.1 * big, travel_m=0.35 * big)
    elif m.kind == "table":
        motion.update(travel_m=0.12 * big)
    else:
        motion.update(travel_m=0.25 * big)
    if m.is_free:  # moved by its forces: a few milliseconds
        motion.update(max_time_s=0.005)
    changes = dict(
        bed={
            "length_x_m": 12 * d,
            "length_z_m": 12 * d,
            "height_m": 5 * d,
            "settle_kinetic_fraction": 1e-5,
            "settle_speed_m_per_s": 5e-3,
            "max_settle_time_s": 1.0,
        },
        intruder={"diameter_m": big, "depth_m": 2 * d, "grow_time_s": 0.005},
        motion=motion,
        output={"record_every_steps": 20, "ramp_record_every_steps": None, "end_frame": "slice"},
    )
    if sc.floor.vibrated:
        changes["floor"] = {"vibration_time_s": 0.01}
    if sc.gas.on:
        changes["gas"] = {"flow_time_s": 0.01}
    if sc.companions:
        changes["companions"] = [
            {
                **c.model_dump(),
                "along_m": c.along_m * ratio,
                "across_m": c.across_m * ratio,
                "below_m": c.below_m * ratio,
            }
            for c in sc.companions
        ]
    return sc.with_changes(**changes)


# ------------------------------------------------------------- bed caches


# the bed cache the tiny studies' tests share (the controller's folder, named in the
# workers' environment): see shared_bed_cache
SHARED_BEDS_ENV = "GRAINDRAG_TEST_SHARED_BEDS"


@contextlib.contextmanager
def cache_at(path):
    """Beds cached under ``path`` (``$GRAINDRAG_CACHE``) for the duration; restored after."""
    old = os.environ.get("GRAINDRAG_CACHE")
    os.environ["GRAINDRAG_CACHE"] = str(path)
    try:
        yield path
    finally:
        if old is None:
            del os.environ["GRAINDRAG_CACHE"]
        else:
            os.environ["GRAINDRAG_CACHE"] = old


def shared_bed_cache(tmp_path_factory):
    """The bed cache of the tiny studies' tests, one for the session (every worker): the
    finite-size, fluidised and intruders studies at tiny scale share their beds
    (``plan.BED_RULES["tiny"]``), and the thesis study's baseline bed is the LAMMPS
    steady study's (tests/lammps/test_lammps_backend.py), so whichever test comes first
    pours them (the files are ordered so that the finite-size and thesis studies do:
    conftest.py's ``LONGEST_FIRST``).  Two workers pouring one bed at once is safe:
    ``bed._poured`` writes the .npz and its .json atomically (each replaced whole), and
    the sharers pour on one Numba thread count on any machine (the three run
    ``--workers 2``; the thesis and the LAMMPS steady study a worker per core, one thread
    each): the same bits."""
    path = os.environ.get(SHARED_BEDS_ENV)
    if path:
        return Path(path)
    path = tmp_path_factory.getbasetemp() / "shared-beds"  # one process: its own
    path.mkdir(exist_ok=True)
    return path


# ------------------------------------------------------------- LAMMPS side by side


def intruder_force_in_both(sim, tmp_path, steps=1000):
    """The force on the last particle (a driven intruder moving on at its velocity) at
    every step of ``steps`` in graindrag and in LAMMPS (``fix move linear``, ``compute
    reduce``) from the same state: (ours (steps, 3), LAMMPS's (steps, 3), LAMMPS's
    final positions by id)."""
    from graindrag.lammps import bridge as lammps_bridge

    out = tmp_path / "force.txt"
    x_l, _, _ = lammps_bridge.run_inprocess(sim, tmp_path, steps, force_file=str(out))
    ours = []
    for _ in range(steps):
        sim.step()
        ours.append(sim.force_N[-1])
    theirs = np.loadtxt(out)[:, 1:4][-steps:]  # LAMMPS also writes the set-up step 0
    return np.array(ours), theirs, x_l


# ------------------------------------------------------------- a gas through the bed


# glass grains in air (tests/physics/test_gas_flow.py writes the drag laws out)
RHO_P = 2500.0
RHO_F, MU = 1.204, 1.825e-5  # air at 20 C
G = STANDARD_GRAVITY_M_PER_S2  # graindrag's g (the thesis's 9.81)


def di_felice(eps, w):
    """Di Felice (1994): the drag F_d = 1/2 C_d rho_f (pi d^2/4) w^2 eps^-chi (w the
    superficial slip), which in a uniform suspension balances eps times the buoyant
    weight (chi from Richardson-Zaki's n - 1); graindrag applies the total force,
    drag and the pressure gradient's share, F_d / eps."""
    re = RHO_F * D * w / MU
    cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
    chi = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2)
    return 0.5 * cd * RHO_F * math.pi * D**2 / 4 * w**2 * eps**-chi / eps


# ------------------------------------------------------------- synthetic beds
# the added mass's answers (tests/studies/test_answer_methods.py, test_study_depth_tiny.py)
SYNTHETIC_M_P_G, SYNTHETIC_M_DISP, SYNTHETIC_R = 2.2e-5, 1.7e-4, 3e-3
SYNTHETIC_OFFSETS = (-0.06, 0.0, 0.06)


def synthetic_fsteady(fr):
    return 2000 + 100 * np.maximum(np.asarray(fr) - 1, 0)


def synthetic_beds(m_bed, rng):
    """Steady groups and ramps of three synthetic beds (F* ~ 2000 and m_a a ~ 20 % of the
    drag at 10 m/s^2, as measured) whose steady drag differs by -6, 0 and +6 % (their
    ramps carrying the same offset) and whose added masses are ``m_bed``, each with two
    accelerating ramps and one decelerating: (steady_groups, ramp_runs)."""
    m_p_g, m_disp = SYNTHETIC_M_P_G, SYNTHETIC_M_DISP
    steady = [
        [
            dict(
                froude=fr, mean=synthetic_fsteady(fr) * (1 + SYNTHETIC_OFFSETS[b]), se=20, replica=b
            )
            for b in range(3)
        ]
        for fr in (0.1, 0.3, 1, 2, 3)
    ]
    runs = []
    for b in range(3):
        for a in (10.0, 10.0, -10.0):
            v = np.linspace(0.02, 0.13, 300)
            fr = 2 * v / math.sqrt(9.81 * SYNTHETIC_R)
            f = m_p_g * synthetic_fsteady(fr) * (1 + SYNTHETIC_OFFSETS[b]) + m_bed[b] * m_disp * a
            runs.append(
                dict(
                    froude=fr,
                    a=np.full(300, a),
                    acceleration=a,
                    replica=b,
                    drag_N=f + 0.05 * m_p_g * 2000 * rng.standard_normal(300),
                )
            )
    return steady, runs
