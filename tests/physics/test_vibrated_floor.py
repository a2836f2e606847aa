"""A vibrated floor (issue 16's fluidised bed by vibration): the floor moves as LAMMPS
``fix wall/gran ... wiggle`` moves it, s(t) = A (1 - cos w t), and the contact law takes
its velocity.  Checked against the analytic take-off of a grain resting on the floor
(it leaves when the floor decelerates faster than gravity, cos w t = -1/Gamma, and never
for Gamma < 1), a bed's contact and take-off the same way, and against LAMMPS side by side
on the same bed."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError
from graindrag.floor import FloorVibration
from graindrag.lammps import bridge as lammps_bridge
from helpers import D, R

G = STANDARD_GRAVITY_M_PER_S2  # the thesis's 9.81


KN = 2000.0


def resting_grain(kn=KN, dt=2e-6):
    """One grain at rest on the floor (its static compression mg/kn, 1e-5 d; contact
    time 0.1 ms)."""
    m = gd.thesis_grain(
        stiffness_normal_N_per_m=kn,
        stiffness_tangential_N_per_m=0.875 * kn,
        restitution=0.5,
        friction=0.2,
    )
    mass = gd.State.spheres(np.zeros((1, 3)), R, [m]).mass_kg[0]
    st = gd.State.spheres(np.array([[5 * D, R - mass * G / kn, 5 * D]]), R, [m])
    return gd.Simulation(st, gd.Box(length_x_m=10 * D, length_z_m=10 * D), [m], dt)


def gap_series(sim, vib, periods=1.0, every=5):
    """(w t, gap between the grain's bottom and the floor) over ``periods`` periods."""
    sim.vibrate_floor(vib)
    n = int(round(periods / vib.frequency_hz / sim.dt))
    out = []
    for _ in range(n // every):
        sim.run(every)
        y = sim.position_m[0, 1] - R - sim.floor_state[0]
        out.append((vib.omega_rad_per_s * (sim.time_s - vib.start_time_s), y))
    return np.array(out)


def test_the_floor_moves_as_lammps_wiggle_moves_a_wall():
    vib = FloorVibration(1e-3, 50.0)
    w = 2 * math.pi * 50
    for t in (0.0013, 0.007, 0.0151):
        y, vx, vy, vz = vib.state(t)
        assert y == pytest.approx(1e-3 * (1 - math.cos(w * t)), rel=1e-14)
        assert vy == pytest.approx(1e-3 * w * math.sin(w * t), rel=1e-14)
        assert vx == vz == 0.0
    # the velocity is the derivative of the displacement
    h = 1e-7
    assert (vib.state(0.004 + h)[0] - vib.state(0.004 - h)[0]) / (2 * h) == pytest.approx(
        vib.state(0.004)[2], rel=1e-6
    )
    assert vib.gamma() == pytest.approx(1e-3 * w**2 / G)
    assert vib.top_m == 2e-3 and FloorVibration(1e-3, 50.0, axis="x").top_m == 0.0
    assert "wiggle y 0.001 0.02" in vib.lammps_keyword()
    with pytest.raises(ConfigError, match="floor.axis"):
        FloorVibration(1e-3, 50.0, axis="w")
    with pytest.raises(ConfigError, match="floor.amplitude_m"):
        FloorVibration(-1e-3, 50.0)


@pytest.mark.parametrize("gamma", [0.5, 0.9])
def test_below_gamma_one_a_resting_grain_never_leaves_the_floor(gamma):
    f = 40.0
    amp = gamma * G / (2 * math.pi * f) ** 2
    sim = resting_grain()
    series = gap_series(sim, FloorVibration(amp, f), periods=2.0)
    # in contact throughout: the gap stays at the static compression (negative), within
    # the spring's response to the floor's acceleration, m a / kn
    assert series[:, 1].max() < 0.0
    assert np.abs(series[:, 1]).max() < 3.5 * sim.mass_kg[0] * G / KN


@pytest.mark.parametrize("gamma", [1.5, 2.5])
def test_above_gamma_one_the_grain_takes_off_where_the_floor_decelerates_at_g(gamma):
    f = 40.0
    amp = gamma * G / (2 * math.pi * f) ** 2
    vib = FloorVibration(amp, f)
    sim = resting_grain()
    series = gap_series(sim, vib, periods=0.75, every=1)
    lifted = np.flatnonzero(series[:, 1] > 0)
    assert lifted.size, "the grain never left the floor"
    phase = series[lifted[0], 0]
    want = math.acos(-1.0 / gamma)  # cos w t = -1 / Gamma
    # the spring releases its static compression over a fraction of a contact time (0.1 ms,
    # 0.025 rad at 40 Hz) before the gap opens: the take-off lags the rigid-body phase by
    # about that, no more
    assert want <= phase < want + 0.03, (phase, want)
    # and it flies: the grain's height rises above the floor's by more than its compression
    assert series[:, 1].max() > 10 * sim.mass_kg[0] * G / KN


# a soft glass-like Hertz grain (tests/helpers.py's HERTZ): E = 5 MPa keeps its
# Hertz contact near 1e-5 s
HERTZ = dict(
    density_kg_per_m3=2500.0,
    youngs_modulus_Pa=5e6,
    poisson_ratio=0.3,
    restitution=0.7,
    friction=0.2,
)


def lattice_bed(settle_steps, contact_model="linear_history"):
    """Four layers of thesis grains (7 x 7 per layer, 196) placed as a jittered lattice and
    left to settle for ``settle_steps`` of 1e-5 s on the fixed floor: (state, box, grain).
    With ``contact_model="hertz_mindlin"`` the grains are the Hertz grain ``HERTZ``."""
    m = gd.thesis_grain() if contact_model == "linear_history" else gd.Material(**HERTZ)
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(4)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 4)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    pre = gd.Simulation(gd.State.spheres(pos, R, [m]), box, [m], 1e-5, contact_model=contact_model)
    pre.run(settle_steps)
    return pre.state, box, m


@pytest.fixture(scope="module")
def resting_bed():
    """The lattice bed settled for 0.08 s."""
    return lattice_bed(8000)


def floor_series(bed, gamma, f=60.0, periods=2.0, every=2):
    """(w t, the floor's total upward force over the bed's weight, floor contacts) while
    the floor vibrates at Gamma from rest, over ``periods`` periods."""
    st, box, m = bed
    sim = gd.Simulation(st, box, [m], 1e-5)
    vib = FloorVibration(gamma * G / (2 * math.pi * f) ** 2, f)
    sim.vibrate_floor(vib)
    weight = sim.mass_kg.sum() * G
    out = []
    for _ in range(int(round(periods / f / sim.dt)) // every):
        sim.run(every)
        out.append(
            (
                vib.omega_rad_per_s * sim.time_s,
                sim.floor_force_N[:, 1].sum() / weight,
                sim.diagnostics()["floor_contacts"],
            )
        )
    return np.array(out)


@pytest.mark.parametrize("gamma", [0.5, 0.9])
def test_below_gamma_one_a_resting_bed_stays_on_the_floor_and_it_carries_its_weight(
    resting_bed, gamma
):
    """A rigid bed is pressed on the floor with W (1 + Gamma cos w t) > 0 for Gamma < 1:
    grains stay in contact with the floor throughout, and over whole periods the floor's
    mean force is the weight (the bed's momentum returns). The bed is not rigid: the floor's
    start rings its layers (the force reaches 1.9 W at Gamma 0.5, against 1.5 rigid)."""
    series = floor_series(resting_bed, gamma)
    assert series[:, 2].min() > 0, "the bed left the floor"
    assert series[:, 1].mean() == pytest.approx(1.0, abs=0.02)  # 1.0100, 1.0095
    if gamma == 0.5:
        assert series[:, 1].min() > 0.2  # 0.35; rigid 0.5


@pytest.mark.parametrize("gamma", [2.0, 3.0])
def test_above_gamma_one_the_bed_takes_off_after_the_floor_decelerates_at_g(resting_bed, gamma):
    """For Gamma > 1 the whole bed leaves the floor (no floor contact), not before the
    phase where a rigid bed's floor force W (1 + Gamma cos w t) reaches zero, cos w t =
    -1/Gamma, and later by the time the bed takes to release its compression (measured:
    0.30 rad at Gamma 2, 0.12 at Gamma 3, at 60 Hz)."""
    series = floor_series(resting_bed, gamma, periods=1.0, every=1)
    off = np.flatnonzero(series[:, 2] == 0)
    assert off.size, "the bed never left the floor"
    phase = series[off[0], 0]
    want = math.acos(-1.0 / gamma)
    assert want <= phase < want + 0.4, (phase, want)


def test_a_shaken_floor_rolls_a_resting_grain_at_two_sevenths_of_its_speed():
    """Horizontal vibration: the plane stays at y = 0 and only its velocity acts, through
    the tangential law.  A sphere that rolls without slipping on a plate accelerating at
    a_p has a_c + alpha R = a_p and f R = I alpha with f = m a_c, so a_c = a_p / (1 + m R^2
    / I) = 2/7 a_p: it moves at 2/7 of the plate's speed (the friction needed, 2/7 m a_p
    with a_p at most A w^2 = 1.6 m/s^2, stays below mu m g = 2.0 m/s^2 m: it sticks)."""
    sim = resting_grain()
    vib = FloorVibration(1e-4, 20.0, axis="x")
    sim.vibrate_floor(vib)
    sim.run(int(round(0.25 / 20.0 / sim.dt)))  # a quarter period: the floor at full speed
    assert sim.floor_state[0] == 0.0
    assert sim.velocity_m_per_s[0, 0] / vib.state(sim.time_s)[1] == pytest.approx(2 / 7, rel=0.03)
    assert abs(sim.position_m[0, 1] - R) < 1e-4 * D


@pytest.mark.lammps
@pytest.mark.parametrize("axis", ["y", "x"], ids=["vertical", "in-plane"])
@pytest.mark.parametrize("contact_model", ["linear_history", "hertz_mindlin"])
def test_a_bed_on_a_vibrated_floor_agrees_with_lammps_wiggle(tmp_path, contact_model, axis):
    """Gamma = 2 at 60 Hz, 1500 steps (0.9 period) from a bed settled 3000 steps: up and
    down (``wiggle y``: the bed is thrown up) or shaken in the floor's plane (``wiggle x``:
    only the floor's velocity acts, through the tangential law), linear or Hertz-Mindlin
    grains (``HERTZ``).  Measured (2026-12-25): positions agree to 2.1e-10 d (linear, y),
    3.3e-9 d (linear, x), 1.8e-11 d (Hertz, y), 3.0e-12 d (Hertz, x); velocities to
    1.0e-8, 2.4e-7, 1.1e-10, 2.4e-11 of the largest."""
    st, box, m = lattice_bed(3000, contact_model)
    st.history = None  # a data file carries no springs: both start without
    sim = gd.Simulation(st, box, [m], 1e-5, contact_model=contact_model)
    f = 60.0
    vib = FloorVibration(2.0 * G / (2 * math.pi * f) ** 2, f, axis=axis)  # Gamma = 2
    sim.vibrate_floor(vib)
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 1500)
    sim.run(1500)
    moved = np.abs(box.minimum_image(sim.position_m - st.position_m))
    if axis == "y":
        assert moved.max() > 0.05 * D  # the bed was thrown up
    else:  # the plane stays at y = 0 and drags the bed: at the end the floor moves at
        # -0.031 m/s and the bed's mean vx is -0.0052 m/s (+0.0008 vibrated along y)
        assert sim.floor_state[0] == 0.0 and sim.floor_state[1] < -0.02
        assert sim.velocity_m_per_s[:, 0].mean() < -0.003
    dx = np.abs(box.minimum_image(sim.position_m - x_l)).max()
    assert dx < 1e-7 * D, dx / D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-5 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-5 * np.abs(w_l).max()
    # a vibration started at another time than the deck's is refused, not shifted
    late = gd.Simulation(st, box, [m], 1e-5, contact_model=contact_model)
    late.vibrate_floor(FloorVibration(1e-4, f, start_time_s=0.01))
    with pytest.raises(ConfigError, match="floor.start_time_s"):
        lammps_bridge.physics_commands(late, "bed.data")


def test_a_scenario_vibration_needs_both_amplitude_and_frequency_and_enough_steps():
    from graindrag.errors import ScenarioError
    from graindrag.scenario import preset

    with pytest.raises(ScenarioError, match="floor.vibration_frequency_hz"):
        preset("tiny").with_changes(floor={"vibration_amplitude_m": 1e-4})
    with pytest.raises(ScenarioError, match="fewer than 100 steps a period"):
        preset("tiny").with_changes(
            floor={"vibration_amplitude_m": 1e-4, "vibration_frequency_hz": 2000.0}
        )
    sc = preset("tiny").with_changes(
        floor={"vibration_amplitude_m": 1e-4, "vibration_frequency_hz": 50.0}
    )
    vib = sc.floor.vibration()
    assert vib.amplitude_m == 1e-4 and vib.frequency_hz == 50.0 and vib.start_time_s == 0.0
    # a fixed floor leaves the scenario's digest (and its cached results) as they were
    assert preset("tiny").with_changes(floor={}).digest() == preset("tiny").digest()
    assert sc.digest() != preset("tiny").digest()
    assert sc.bed_digest() == preset("tiny").bed_digest()  # poured on the fixed floor


def test_importing_graindrag_makes_idle_openmp_threads_sleep_unless_the_user_chose():
    """OMP_WAIT_POLICY=PASSIVE by default (spinning threads starve each other when
    processes share the cores); a policy the user set is kept."""
    import os
    import subprocess
    import sys

    code = "import os, graindrag; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "PASSIVE"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(env, OMP_WAIT_POLICY="ACTIVE"),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert out == "ACTIVE"


def test_lammps_runs_under_its_own_openmp_wait_policy_unless_the_user_chose_one():
    """The PASSIVE policy graindrag sets for itself at import is not passed to an
    mpirun of LAMMPS (its OpenMP threads keep their own default); a policy the user
    set is; OMP_NUM_THREADS is the OpenMP thread count, else 1 unless set."""
    import os
    import subprocess
    import sys

    code = (
        "import os, graindrag; from graindrag.lammps.bridge import lammps_environment as e; "
        "a = e(os.environ, 2, '/mpi/lib'); b = e(os.environ, 0); "
        "print(a.get('OMP_WAIT_POLICY'), a['OMP_NUM_THREADS'], b['OMP_NUM_THREADS'], "
        "a['LD_LIBRARY_PATH'].split(':')[0], os.environ['OMP_WAIT_POLICY'])"
    )
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", "GRAINDRAG_SET_OMP_WAIT_POLICY")
    }
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["None", "2", "1", "/mpi/lib", "PASSIVE"]  # graindrag's own, not LAMMPS's
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(env, OMP_WAIT_POLICY="ACTIVE"),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert out == ["ACTIVE", "2", "1", "/mpi/lib", "ACTIVE"]


def test_the_layer_profile_reads_packing_and_granular_temperature_without_changing_the_bed():
    """experiment.LayerProfile on a hand-made state: two layers of known grains, one
    moving in a known way: its packing fraction is the grains' volume over the layer's,
    its granular temperature <|v - <v>|^2> / 3; the driven body is left out; and the
    simulation continues exactly as one never measured."""
    import graindrag as gd
    from graindrag.experiment import LayerProfile

    m = gd.thesis_grain()
    d = 1.2e-3
    box = gd.Box(length_x_m=10 * d, length_z_m=10 * d)
    pos = (
        np.array([[1, 0.6, 1], [4, 0.6, 4], [7, 0.6, 7], [2, 1.5, 2], [6, 1.5, 6], [5, 1.5, 2]]) * d
    )
    vel = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.1, 0, 0], [-0.1, 0.2, 0], [9.0, 9.0, 9.0]])
    st = gd.State.spheres(pos, d / 2, [m], velocity_m_per_s=vel)
    st.driven[5] = True
    sim = gd.Simulation(st, box, [m], 1e-6, gravity_m_per_s2=(0, 0, 0))
    twin = gd.Simulation(st, box, [m], 1e-6, gravity_m_per_s2=(0, 0, 0))
    prof = LayerProfile(box.length_x_m * box.length_z_m, d, 3)
    prof.add(sim, skip_id=5)
    rep = prof.report()
    vp = np.pi / 6 * d**3
    assert rep["packing_fraction"] == pytest.approx(
        [3 * vp / (100 * d**3), 2 * vp / (100 * d**3), 0.0]
    )
    # layer 1: v = (0.1, 0, 0) and (-0.1, 0.2, 0), mean (0, 0.1, 0): deviations 0.02 each
    t = rep["granular_temperature_m2_per_s2"]
    assert t[0] == pytest.approx(0.0) and t[1] == pytest.approx(0.02 / 3) and t[2] is None
    sim.run(50)
    twin.run(50)
    assert np.array_equal(sim.position_m, twin.position_m)
