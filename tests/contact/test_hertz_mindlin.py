"""Hertz-Mindlin with history (``contact_model="hertz_mindlin"``) against Hertz's theory,
the gross-sliding impact, and LAMMPS ``pair granular hertz/material ... damping
coeff_restitution tangential mindlin`` side by side."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag.contact_models import HertzMindlin
from graindrag.kernels import hertz_mindlin as KH
from helpers import HERTZ, D, R, collide, hertz_grain, impact, intruder_force_in_both


def hertz_params(m):
    return HertzMindlin().pack([m], None, {})[0, 0]


def grain_mass():
    return HERTZ["density_kg_per_m3"] * 4 / 3 * math.pi * R**3


@pytest.mark.parametrize("with_floor", [False, True], ids=["grain-grain", "grain-floor"])
def test_head_on_contact_time_matches_hertz_theory(with_floor):
    """t_c = 2.868 (m_eff^2 / (R_eff E_eff^2 v))^(1/5) for an elastic impact (e = 1: no
    damping), 50 steps a contact."""
    mat = hertz_grain(restitution=1.0, friction=0.0)
    m = grain_mass()
    meff, reff = (m, R) if with_floor else (m / 2, R / 2)
    v0 = 0.1
    p = hertz_params(mat)
    tc = HertzMindlin().collision_time(p, meff, reff, v0)
    # E_eff of one material: E / (2 (1 - nu^2)), by hand
    assert p[KH.P_E] == pytest.approx(5e6 / (2 * (1 - 0.09)), rel=1e-14)
    assert tc == pytest.approx(2.868 * (meff**2 / (reff * p[KH.P_E] ** 2 * v0)) ** 0.2, rel=1e-4)
    e, t = collide(mat, "verlet", tc / 50, with_floor, v0=v0, contact_model="hertz_mindlin")
    assert t == pytest.approx(tc, rel=0.01)
    assert e == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("restitution", [0.5, 0.7, 0.9])
def test_restitution_damping_gives_the_restitution_at_any_speed(restitution):
    """The default damping (LAMMPS ``coeff_restitution``) makes the rebound speed e v
    whatever v (a dashpot eta ~ a^(1/2) on a Hertz spring); two impact speeds a decade
    apart, 50 steps a contact."""
    mat = hertz_grain(restitution=restitution, friction=0.0)
    m = grain_mass()
    for v0 in (0.05, 0.5):
        tc = HertzMindlin().collision_time(hertz_params(mat), m / 2, R / 2, v0)
        e, _ = collide(mat, "verlet", tc / 50, False, v0=v0, contact_model="hertz_mindlin")
        assert e == pytest.approx(restitution, rel=0.01), v0


def _rebound_of_hertz_dashpot(alpha):
    """Restitution of m x'' = -K x^(3/2) - alpha sqrt(m K) x^(1/4) x' (scaled to m = K =
    v0 = 1, the form of every speed), integrated by SciPy's adaptive RK45 to 1e-11."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        d = max(y[0], 0.0)
        return [y[1], -(d**1.5) - alpha * d**0.25 * y[1]]

    def out(t, y):
        return y[0]

    out.terminal, out.direction = True, -1
    s = solve_ivp(rhs, [0, 1000], [0.0, 1.0], events=out, rtol=1e-11, atol=1e-13, max_step=0.01)
    return -s.y_events[0][0][1]


@pytest.mark.parametrize("restitution", [0.5, 0.7, 0.9])
def test_tsuji_damping_rebounds_at_the_restitution(restitution):
    """Tsuji's alpha(e) is defined with the particle mass (2 m_eff for equal spheres), so
    the law's eta_n = sqrt(2) alpha sqrt(m_eff k_n a): the Hertz-dashpot equation with it
    rebounds at e (0.4999, 0.6999, 0.9002), and so does the engine, grain on grain and
    grain on floor, within 1 % (without the sqrt(2): 0.616, 0.778, 0.928)."""
    assert _rebound_of_hertz_dashpot(KH.tsuji_alpha(restitution)) == pytest.approx(
        restitution, abs=5e-4
    )
    mat = hertz_grain(restitution=restitution, friction=0.0)
    m = grain_mass()
    model = HertzMindlin(damping="tsuji")
    p = model.pack([mat], None, {})[0, 0]
    for with_floor, meff, reff in ((False, m / 2, R / 2), (True, m, R)):
        tc = model.collision_time(p, meff, reff, 0.1)
        e, _ = collide(mat, "verlet", tc / 50, with_floor, v0=0.1, contact_model=model)
        assert e == pytest.approx(restitution, rel=0.01), with_floor


def test_lammps_2025_tsuji_compatibility_rebounds_faster_than_e():
    """``damping="tsuji_lammps_2025"`` keeps LAMMPS's ``damping tsuji`` before PR #5113
    (the polynomial on m_eff): its dashpot rebounds at 0.778 for e = 0.7, and so does the
    engine; the LAMMPS deck writes it as ``damping tsuji``, the corrected ``tsuji`` as
    ``coeff_restitution`` with the restitution of the same factor."""
    e_old = _rebound_of_hertz_dashpot(KH.tsuji_alpha_lammps_2025(0.7))
    assert e_old == pytest.approx(0.7777, abs=2e-3)
    mat = hertz_grain(friction=0.0)
    m = grain_mass()
    model = HertzMindlin(damping="tsuji_lammps_2025")
    p = model.pack([mat], None, {})[0, 0]
    tc = model.collision_time(p, m / 2, R / 2, 0.1)
    e, _ = collide(mat, "verlet", tc / 50, False, v0=0.1, contact_model=model)
    assert e == pytest.approx(e_old, rel=0.01)
    assert "damping tsuji " in model._lammps_args(p, 0.7, "")
    fixed = HertzMindlin(damping="tsuji")
    pf = fixed.pack([mat], None, {})[0, 0]
    e_equiv = KH.restitution_of_alpha(pf[KH.P_DAMP])
    assert KH.restitution_alpha(e_equiv) == pytest.approx(pf[KH.P_DAMP], rel=1e-13)
    assert f"{e_equiv!r} 0.0 damping coeff_restitution" in fixed._lammps_args(pf, 0.7, "")


def test_oblique_impact_in_gross_sliding_rebounds_as_coulomb_says():
    """v_t > 7 mu (1 + e) v_n / 2: the contact slides throughout, the tangential impulse
    is mu times the normal one: v_t' = v_t - mu j_n, omega' = -(5/2) mu j_n / R (the
    floor's lever arm is R, as LAMMPS's wall).  The normal force is clamped at zero
    (``no_attraction``): unclamped, the dashpot pulls at the end of the contact and the
    Coulomb limit mu |F_n| then adds friction without normal impulse (2 % more here)."""
    mat = hertz_grain()
    v_n, v_t, mu = 0.1, 0.5, mat.friction
    tc = HertzMindlin().collision_time(hertz_params(mat), grain_mass(), R, v_n)
    v, w = impact(mat, v_n, v_t, True, "verlet", dt_s=tc / 50, contact_model="hertz_mindlin")
    j_n = v[1] + v_n  # normal impulse per unit mass, measured
    assert v[0] == pytest.approx(v_t - mu * j_n, rel=0.02)
    assert w[2] == pytest.approx(-2.5 * mu * j_n / R, rel=0.02)


def test_mixed_pairs_follow_lammps_mixing():
    """Two materials: E_eff = 1 / ((1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2), G_eff likewise
    with 2 (2 - nu)(1 + nu) / E; friction, xt and e geometric means."""
    a = hertz_grain()
    b = hertz_grain(youngs_modulus_Pa=7e7, poisson_ratio=0.22, friction=0.5, restitution=0.9)
    p = HertzMindlin().pack([a, b], None, {})
    assert p[0, 1, KH.P_E] == pytest.approx(1 / ((1 - 0.09) / 5e6 + (1 - 0.0484) / 7e7))
    assert p[0, 1, KH.P_G] == pytest.approx(1 / (2 * 1.7 * 1.3 / 5e6 + 2 * 1.78 * 1.22 / 7e7))
    assert p[0, 1, 0] == pytest.approx(math.sqrt(0.2 * 0.5))  # P_MU
    assert p[0, 1, KH.P_DAMP] == pytest.approx(KH.restitution_alpha(math.sqrt(0.63)))
    assert p[0, 2, KH.P_E] == pytest.approx(p[0, 0, KH.P_E])  # the floor: the grains'


def test_material_without_a_modulus_is_refused_naming_the_field():
    with pytest.raises(gd.ConfigError, match="youngs_modulus_Pa"):
        gd.Simulation(
            gd.State.spheres(np.array([[5 * D, R, 5 * D]]), R, [gd.thesis_grain()]),
            gd.Box(length_x_m=10 * D, length_z_m=10 * D),
            [gd.thesis_grain()],
            1e-6,
            contact_model="hertz_mindlin",
        )
    with pytest.raises(gd.ConfigError, match="stiffness_normal_N_per_m"):
        m = hertz_grain()
        gd.Simulation(
            gd.State.spheres(np.array([[5 * D, R, 5 * D]]), R, [m]),
            gd.Box(length_x_m=10 * D, length_z_m=10 * D),
            [m],
            1e-6,
        )


@pytest.mark.lammps
@pytest.mark.parametrize(
    "no_attraction,damping",
    [
        (False, "coeff_restitution"),
        (True, "coeff_restitution"),
        (True, "tsuji"),
        (True, "tsuji_lammps_2025"),
    ],
)
def test_hertz_positions_after_1000_steps_agree_with_lammps(
    tmp_path, hertz_settling_state, no_attraction, damping
):
    """Also Tsuji's damping, corrected (written to LAMMPS as ``coeff_restitution`` of the
    same factor) and as LAMMPS 2025's ``damping tsuji`` (the compatibility option)."""
    from graindrag.lammps import bridge as lammps_bridge

    st, box, m = hertz_settling_state
    sim = gd.Simulation(
        st, box, [m], 1e-5, contact_model=HertzMindlin(damping=damping), no_attraction=no_attraction
    )
    d0 = sim.diagnostics()
    assert d0["contacts"] > st.n and d0["floor_contacts"] > 50  # a dense, touching state
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 1000)
    sim.run(1000)
    moved = np.abs(box.minimum_image(sim.position_m - st.position_m)).max()
    assert moved > 0.01 * D
    assert np.abs(box.minimum_image(sim.position_m - x_l)).max() < 1e-8 * D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-6 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-6 * np.abs(w_l).max()


@pytest.mark.lammps
def test_hertz_drag_on_a_moving_intruder_agrees_with_lammps(tmp_path, hertz_settling_state):
    """A 4 d intruder of another material (E = 70 MPa, nu = 0.22, friction 0.5: every
    mixing rule at work) ploughing at 0.05 m/s through the Hertz bed, 1000 steps in both
    codes (LAMMPS: ``fix move linear``, the force on it from ``compute reduce``)."""
    from graindrag.state import State

    st, box, m = hertz_settling_state
    steel = hertz_grain(
        youngs_modulus_Pa=7e7,
        poisson_ratio=0.22,
        friction=0.5,
        restitution=0.9,
        density_kg_per_m3=7800.0,
    )
    big = 2 * D
    top = float((st.position_m[:, 1] + R).max())
    centre = np.array([0.3 * box.length_x_m, top - 1.5 * big, 0.5 * box.length_z_m])
    d = box.minimum_image(st.position_m - centre)
    keep = np.linalg.norm(d, axis=1) >= big + R
    n = int(keep.sum())
    both = State(
        np.vstack([st.position_m[keep], centre]),
        np.vstack([st.velocity_m_per_s[keep], [0.05, 0.0, 0.0]]),
        np.vstack([st.omega_rad_per_s[keep], np.zeros(3)]),
        np.append(st.radius_m[keep], big),
        np.append(st.mass_kg[keep], 7800.0 * 4 / 3 * math.pi * big**3),
        np.append(np.zeros(n, np.int64), 1),
        np.append(np.zeros(n, bool), True),
    )
    sim = gd.Simulation(both, box, [m, steel], 1e-5, contact_model="hertz_mindlin")
    ours, theirs, x_l = intruder_force_in_both(sim, tmp_path)
    scale = np.abs(theirs).max()
    assert scale > 1e-4 and sim.contacts_of(n) > 5  # the grains push on it
    assert np.abs(ours - theirs).max() < 1e-7 * scale
    assert np.abs(box.minimum_image(sim.position_m - x_l)).max() < 1e-8 * D


def test_scenario_with_hertz_mindlin_builds_that_engine_and_names_missing_fields():
    from graindrag import bed
    from graindrag.scenario import preset

    sc = preset("tiny")
    with pytest.raises(gd.ConfigError, match="grains.youngs_modulus_Pa"):
        sc.with_changes(grains={"contact_model": "hertz_mindlin"})
    elastic = {"youngs_modulus_Pa": 5e6, "poisson_ratio": 0.3}
    hz = sc.with_changes(grains={"contact_model": "hertz_mindlin", **elastic}, intruder=elastic)
    assert hz.digest() != sc.digest() and hz.bed_digest() != sc.bed_digest()
    with pytest.raises(gd.ConfigError, match="numerics.damping"):
        hz.with_changes(numerics={"damping": "lammps_gran"})
    st = gd.State.spheres(np.array([[5 * D, R, 5 * D]]), R, [hz.grains.material()])
    sim = bed.make_simulation(hz, st, [hz.grains.material(), hz.intruder.material()])
    assert sim.model.name == "hertz_mindlin" and sim.params.shape == (3, 3, KH.HERTZ_MINDLIN_PARAMS)
    assert sim.params[0, 0, KH.P_DAMP] == pytest.approx(KH.restitution_alpha(0.7))
