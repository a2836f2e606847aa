"""Polydisperse grains: every pair rebounds with its restitution, beds pour with their
size distribution, and polydisperse Hertz-Mindlin and linear beds run as in LAMMPS
``pair granular``."""

import numpy as np
import pytest

import graindrag as gd
from graindrag.contact_models import HertzMindlin, LinearHistory
from graindrag.kernels.contact import P_MEFF
from graindrag.scenario import GrainSpec, preset
from helpers import D, R, hertz_grain


def unequal_collision(material, ratio, model, v0=0.1):
    """Grains of radii R and ratio R head-on; (restitution, contact time, m_eff)."""
    box = gd.Box(length_x_m=40 * D, length_z_m=40 * D, floor=False)
    r2 = ratio * R
    c = 20 * D
    st = gd.State.spheres(
        np.array([[c - R - 0.02 * D, c, c], [c + r2 + 0.02 * D, c, c]]),
        np.array([R, r2]),
        [material],
        velocity_m_per_s=np.array([[v0 / 2, 0, 0], [-v0 / 2, 0, 0]]),
    )
    m1, m2 = st.mass_kg
    meff = m1 * m2 / (m1 + m2)
    if model == "linear_history":
        zeta = gd.damping_ratio(material.restitution)
        tc = gd.contact_time(material.stiffness_normal_N_per_m, meff, zeta)
    else:
        hm = HertzMindlin()
        tc = hm.collision_time(hm.pack([material], None, {})[0, 0], meff, R * r2 / (R + r2), v0)
    sim = gd.Simulation(
        st, box, [material], tc / 50, gravity_m_per_s2=(0, 0, 0), contact_model=model
    )
    assert sim.params[0, 0, P_MEFF] == 0.0  # two masses: m_eff per contact
    touched = False
    for _ in range(100000):
        sim.step()
        x = sim.position_m
        gap = x[1, 0] - x[0, 0] - R - r2
        touched |= gap < 0
        if touched and gap > 0.01 * D:
            break
    v = sim.velocity_m_per_s
    return (v[1, 0] - v[0, 0]) / v0, tc, meff


@pytest.mark.parametrize("model", ["linear_history", "hertz_mindlin"])
def test_unequal_grains_rebound_with_their_restitution(model):
    """Per-pair damping: a pair of radii R and 1.8 R (m_eff 0.85 of the smaller mass)
    rebounds at e = 0.7 as an equal pair does."""
    mat = gd.thesis_grain(friction=0.0) if model == "linear_history" else hertz_grain(friction=0.0)
    e, _, _ = unequal_collision(mat, 1.8, model)
    assert e == pytest.approx(0.7, rel=0.01)


def test_size_distributions_are_drawn_within_their_bounds():
    rng = np.random.default_rng(0)
    u = GrainSpec(
        diameter_m=1.0e-3, size_distribution="uniform", diameter_min_m=0.8e-3, diameter_max_m=1.2e-3
    )
    d = u.diameters(100_000, rng)
    assert d.min() >= 0.8e-3 and d.max() <= 1.2e-3
    assert np.mean(d**3) == pytest.approx(u.mean_cube_m3(), rel=5e-3)
    ln = GrainSpec(
        diameter_m=1.0e-3,
        size_distribution="lognormal",
        diameter_min_m=0.7e-3,
        diameter_max_m=1.4e-3,
        diameter_log_sigma=0.15,
    )
    d = ln.diameters(100_000, rng)
    assert d.min() >= 0.7e-3 and d.max() <= 1.4e-3
    assert np.median(d) == pytest.approx(1.0e-3, rel=0.01)  # truncation ~symmetric in ln d
    assert np.std(np.log(d)) == pytest.approx(0.15, rel=0.1)  # less: truncated at 2.3 sigma


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(size_distribution="uniform", diameter_min_m=0.8e-3), "grains.diameter_max_m"),
        (
            dict(size_distribution="uniform", diameter_min_m=0.5e-3, diameter_max_m=1.2e-3),
            "grains.diameter_max_m",
        ),
        (
            dict(size_distribution="uniform", diameter_min_m=1.3e-3, diameter_max_m=1.5e-3),
            "grains.diameter_m",
        ),
        (
            dict(size_distribution="lognormal", diameter_min_m=1.0e-3, diameter_max_m=1.5e-3),
            "grains.diameter_log_sigma",
        ),
        (dict(diameter_min_m=1.0e-3), "grains.diameter_min_m"),
    ],
)
def test_bad_size_distribution_is_refused_naming_the_field(change, field):
    with pytest.raises(gd.ConfigError, match=field.replace(".", r"\.")):
        preset("tiny").with_changes(grains=change)


def test_polydisperse_bed_pours_settles_and_carries_its_weight(tmp_path, monkeypatch):
    from graindrag import bed

    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path))
    sc = preset("tiny").with_changes(
        grains={"size_distribution": "uniform", "diameter_min_m": 1.0e-3, "diameter_max_m": 1.4e-3},
        bed={
            "length_x_m": 12 * D,
            "length_z_m": 12 * D,
            "height_m": 5 * D,
            "max_settle_time_s": 1.0,
        },
        intruder={"diameter_m": 2 * D, "depth_m": 2 * D},
        numerics={"dt_s": 8e-6},
    )
    assert sc.bed_digest() != sc.with_changes(grains={"diameter_max_m": 1.3e-3}).bed_digest()
    st, rep = bed.bed(sc)
    d = 2 * st.radius_m
    assert d.min() >= 1.0e-3 and d.max() <= 1.4e-3
    assert np.mean(d) == pytest.approx(1.2e-3, rel=0.03) and np.std(d) > 0.08e-3
    assert rep["floor_load_over_weight"] == pytest.approx(1.0, abs=0.01)
    again, _ = bed.bed(sc)  # cached: the same bed, sizes and all
    assert np.array_equal(again.radius_m, st.radius_m)


@pytest.mark.lammps
@pytest.mark.parametrize("law", ["hertz_mindlin", "linear_history"])
def test_polydisperse_bed_agrees_with_lammps_pair_granular(tmp_path, law):
    """800 grains of radii uniform in [0.8 R, 1.2 R], still settling, 1000 steps in both
    codes with ``pair granular`` (R_eff, m_eff and eta_n per particle pair in both):
    Hertz-Mindlin (``hertz/material ... tangential mindlin``), and the linear law with its
    ``pair_granular`` conventions (``hooke ... damping coeff_restitution tangential
    linear_history``)."""
    from graindrag.lammps import bridge as lammps_bridge

    if law == "hertz_mindlin":
        m, model = hertz_grain(), "hertz_mindlin"
    else:
        m, model = gd.thesis_grain(), LinearHistory(style="pair_granular")
    box = gd.Box(length_x_m=10 * D, length_z_m=10 * D)
    rng = np.random.default_rng(9)
    pos = gd.cubic_lattice(box, 1.2 * R, 1.25 * D, 10)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    radius = rng.uniform(0.8 * R, 1.2 * R, pos.shape[0])
    st = gd.State.spheres(
        pos,
        radius,
        [m],
        velocity_m_per_s=rng.normal(0, 0.05, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    pre = gd.Simulation(st, box, [m], 1e-5, contact_model=model)
    pre.run(5000)
    st = pre.state
    st.history = None
    sim = gd.Simulation(st, box, [m], 1e-5, contact_model=model)
    assert sim.diagnostics()["contacts"] > st.n
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 1000)
    sim.run(1000)
    assert np.abs(box.minimum_image(sim.position_m - st.position_m)).max() > 0.01 * D
    assert np.abs(box.minimum_image(sim.position_m - x_l)).max() < 1e-8 * D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-6 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-6 * np.abs(w_l).max()


def test_linear_law_of_unequal_grains_on_lammps_needs_the_pair_granular_style():
    """pair granular's linear law has other conventions than gran/hooke/history: a
    polydisperse linear bed of the default style is refused for the LAMMPS deck, naming
    the option."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=10 * D, length_z_m=10 * D)
    pos = gd.cubic_lattice(box, 1.2 * R, 1.25 * D, 2)
    radius = np.linspace(0.8 * R, 1.2 * R, pos.shape[0])
    sim = gd.Simulation(gd.State.spheres(pos, radius, [m]), box, [m], 1e-5)
    with pytest.raises(ValueError, match="style='pair_granular'"):
        sim.model.lammps_contact(sim)


def test_lever_arm_at_the_middle_of_the_overlap_is_r_minus_half_delta():
    """Two grains pressed together and sheared, no gravity: the torque on each is its
    tangential force times r - delta/2 with style="pair_granular", times r by default
    (gran/hooke/history; the step's own force and torque)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    pos = np.array([[10 * D, 5 * D, 10 * D], [10 * D, 5 * D + 2 * R - 0.02 * D, 10 * D]])
    vel = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.0]])
    lever = {}
    for point in ("gran_hooke_history", "pair_granular"):
        sim = gd.Simulation(
            gd.State.spheres(pos, R, [m], velocity_m_per_s=vel),
            box,
            [m],
            1e-6,
            gravity_m_per_s2=(0, 0, 0),
            contact_model=LinearHistory(style=point),
        )
        sim.run(5)
        d = box.minimum_image((sim.position_m[0] - sim.position_m[1])[None])[0]
        n = d / np.linalg.norm(d)
        f = sim.force_N[0]
        ft = f - np.dot(f, n) * n
        assert np.linalg.norm(ft) > 1e-3 * np.linalg.norm(f)
        lever[point] = (
            np.linalg.norm(sim.torque_N_m[0]) / np.linalg.norm(ft),
            2 * R - np.linalg.norm(d),
        )
    assert lever["gran_hooke_history"][0] == pytest.approx(R, rel=1e-9)
    assert lever["pair_granular"][0] == pytest.approx(R - 0.5 * lever["pair_granular"][1], rel=1e-6)
