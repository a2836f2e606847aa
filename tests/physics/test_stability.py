"""The stability model of the coded schemes, the bed-level frequency estimate, and the
order of convergence of the tangential rebound (docs/verification.md, issue 12.1).

The real-run checks of the dt refusal and of a bed kept at rest are in
test_input_errors_and_blowups.py; bench/stability_bed.py and bench/convergence.py
make the full measurements.
"""

import math
import warnings

import numpy as np
import pytest

import graindrag as gd
from graindrag import stability
from graindrag.integrators import growth_per_step, spectral_radius, stability_limit
from graindrag.kernels.contact import P_MU
from helpers import D, R, kinetic_growth, poured_bed, sheared_floor_grain

ZETA = gd.damping_ratio(0.7)  # the thesis's damping ratio, 0.1128
MASS = 2500 * math.pi / 6 * D**3


@pytest.fixture(scope="module")
def bed():
    return poured_bed()


# ------------------------------------------------------------------ pair limits
def test_pair_limits_of_the_coded_schemes():
    """Verlet accumulates xi as it drifts x: one limit.  AB4 accumulates xi by an Euler
    step: its tangential limit is 0.581 at the thesis's damping, not the 0.405 of an
    AB4-integrated spring."""
    assert stability_limit("verlet", 0.0) == pytest.approx(2.0, abs=1e-6)
    for mode in ("normal", "tangential"):
        assert stability_limit("verlet", ZETA, mode) == pytest.approx(1.7871, abs=1e-3)
    assert stability_limit("ab4", 0.0) == pytest.approx(0.4300, abs=1e-3)
    assert stability_limit("ab4", ZETA, "normal") == pytest.approx(0.4051, abs=1e-3)
    assert stability_limit("ab4", ZETA, "tangential") == pytest.approx(0.5812, abs=1e-3)
    assert stability_limit("ab4", 0.0, "tangential") == pytest.approx(math.sqrt(0.6), abs=1e-3)
    # damping narrows both schemes' intervals: the undamped limit is not conservative
    assert stability_limit("ab4", 0.2, "tangential") < stability_limit("ab4", ZETA, "tangential")
    assert stability_limit("verlet", 0.2) < stability_limit("verlet", ZETA)


def test_thesis_pair_is_inside_both_pair_limits_at_1e_5_s():
    modes = gd.integrators.contact_modes("grain-grain", 800, 700, ZETA, 0.5, 1 / MASS, 1 / MASS)
    (_, kn, zn, mn, _), (_, kt, zt, mt, spring) = modes
    assert spring == "tangential" and zt == pytest.approx(ZETA, rel=1e-9)  # xt = 0.5
    w_t = math.sqrt(kt / mt)
    assert w_t * 1e-5 == pytest.approx(0.465, abs=2e-3)
    assert w_t * 1e-5 < stability_limit("ab4", zt, "tangential")
    assert w_t * 1e-5 > stability_limit("ab4", zt, "normal")  # what the old model said


# --------------------------------------------------------------- network operator
def _network(sim, unit_mass=False):
    net = stability.network_of(sim)
    if unit_mass:
        net.sqrt_inv_mass = np.where(net.sqrt_inv_mass > 0, 1.0, 0.0)
        net.sqrt_inv_inertia = np.where(net.sqrt_inv_inertia > 0, 1.0, 0.0)
    return net


def _floor_grain(material=None, **kw):
    m = material or gd.thesis_grain(friction=1e3)
    y0 = R - MASS * 9.81 / m.stiffness_normal_N_per_m
    st = gd.State.spheres(np.array([[10 * D, y0, 10 * D]]), R, [m], **kw)
    return gd.Simulation(st, gd.Box(length_x_m=20 * D, length_z_m=20 * D), [m], 1e-6)


def test_one_grain_on_the_floor_has_the_analytic_frequencies():
    """sqrt(kn/m) (normal), sqrt(3.5 kt/m) twice (slip + spin), three zero modes."""
    net = _network(_floor_grain())
    w2 = np.sort(np.linalg.eigvalsh(net.dense()))
    want = np.sort([800 / MASS, 3.5 * 700 / MASS, 3.5 * 700 / MASS, 0, 0, 0])
    np.testing.assert_allclose(w2, want, atol=1e-9 * want.max())
    top = stability.largest_frequency(net)
    assert top["omega_max_rad_per_s"] == pytest.approx(math.sqrt(3.5 * 700 / MASS), rel=1e-9)
    assert top["normal_share"] < 1e-9 and top["rotation_share"] == pytest.approx(2.5 / 3.5)
    # modal damping of the tangential mode: xt eta_n / (2 sqrt(kt m_t)) = zeta here
    assert top["zeta"] == pytest.approx(ZETA, rel=1e-6)


def test_two_grains_and_a_chain_have_the_analytic_frequencies():
    m = gd.thesis_grain()
    pitch = 2 * R - 1e-3 * R
    for n in (2, 3):
        pos = np.array([[5 * D + k * pitch, 5 * D, 5 * D] for k in range(n)])
        st = gd.State.spheres(pos, R, [m])
        sim = gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D, floor=False),
            [m],
            1e-6,
            gravity_m_per_s2=(0, 0, 0),
        )
        w2 = np.linalg.eigvalsh(_network(sim).dense())
        if n == 2:  # normal 2 kn / m; slip + both spins 7 kt / m, twice
            want = [2 * 800 / MASS, 7 * 700 / MASS, 7 * 700 / MASS]
            np.testing.assert_allclose(np.sort(w2)[-3:], np.sort(want), rtol=1e-9)
        else:  # the chain's normal modes kn/m x (1, 3) are among them
            for lam in (800 / MASS, 3 * 800 / MASS):
                assert np.min(np.abs(w2 - lam)) < 1e-9 * lam
        top = stability.largest_frequency(_network(sim))["omega_max_rad_per_s"]
        assert top == pytest.approx(math.sqrt(w2.max()), rel=1e-9)


def test_operator_signs_match_the_contact_law(bed):
    """K of the network equals the law's linear response on the poured bed: positions
    displaced (normal springs) and the tangential history advanced by dt v_tr
    (tangential springs, through translation and spin), forces and torques, to the
    geometric stiffness left out (~1e-4); friction raised so that no contact slides."""
    sim = bed
    eng, nl = sim.engine, sim.engine.neighbours  # the CPU engine's own arrays
    net = _network(sim, unit_mass=True)
    rng = np.random.default_rng(3)
    free = (eng.inv_mass > 0)[:, None]
    f0, t0 = eng.f.copy(), eng.tau.copy()
    x0, h0, fh0 = eng.x.copy(), nl.hist.copy(), nl.floor_hist.copy()
    v0, w0, dt0, mu0 = eng.v.copy(), eng.omega.copy(), sim.dt, sim.params[..., P_MU].copy()
    sim.params[..., P_MU] = 1e3  # every contact sticks (the network's assumption)
    try:
        # normal springs: a small displacement, no velocity, no history update
        dx = rng.normal(0, 1e-10, eng.x.shape) * free
        eng.v[:] = 0
        eng.omega[:] = 0
        eng.compute_forces(update=False, step=0)
        fa, ta = eng.f.copy(), eng.tau.copy()
        eng.x += dx
        eng.compute_forces(update=False, step=0)
        df, dtau = eng.f - fa, eng.tau - ta
        k_dx = net.apply(np.hstack([dx, np.zeros_like(dx)]), tangential=np.zeros_like(net.kt))
        # to the geometric stiffness left out (~1e-4)
        np.testing.assert_allclose(-df, k_dx[:, :3], atol=1e-3 * np.abs(k_dx).max())
        eng.x[:] = x0
        # tangential springs: the history advanced by dt * v_tr with two dt; the dashpots
        # (the same v in both) cancel in the difference
        v = rng.normal(0, 1e-6, eng.v.shape) * free
        w = rng.normal(0, 1e-6 / R, eng.omega.shape) * free
        out = []
        for dt in (1e-4, 2e-4):
            sim.dt = dt
            nl.hist[:], nl.floor_hist[:] = h0, fh0
            eng.v[:], eng.omega[:] = v, w
            eng.compute_forces(update=True, step=0)
            out.append((eng.f.copy(), eng.tau.copy()))
        df = out[1][0] - out[0][0]
        dtau = out[1][1] - out[0][1]
        k_q = net.apply(np.hstack([v, w]) * 1e-4, normal=np.zeros_like(net.kn))
        scale = np.abs(k_q).max()
        np.testing.assert_allclose(-df, k_q[:, :3], atol=1e-3 * scale)
        np.testing.assert_allclose(-dtau, k_q[:, 3:], atol=1e-3 * scale)
    finally:
        eng.x[:], nl.hist[:], nl.floor_hist[:] = x0, h0, fh0
        eng.v[:], eng.omega[:], sim.dt, sim.params[..., P_MU] = v0, w0, dt0, mu0
        eng.f[:], eng.tau[:] = f0, t0


def _dense_bed_limit(net, integrator):
    """min over the modes of the dense matrix of limit(zeta, s) / omega.  Only modes
    that can bind are judged: with L_min the smallest limit at the largest modal
    damping (the limits fall with damping), a mode below omega_max L_min / L_top
    cannot have a smaller dt limit than the top mode."""
    w2, vecs = np.linalg.eigh(net.dense())
    info = []
    for k in np.flatnonzero(w2 > 1e-8 * w2.max()):
        en, et, ec = net.energies(vecs[:, k])
        om = math.sqrt(w2[k])
        info.append((om, ec / (2 * om), en / (en + et)))
    info = np.array(info)
    z_max = info[:, 1].max()
    assert z_max < 0.5
    l_min = min(stability_limit(integrator, z_max, s) for s in np.linspace(0, 1, 11))
    om_top, z_top, s_top = info[np.argmax(info[:, 0])]
    l_top = stability_limit(integrator, round(z_top, 3), round(s_top, 2))
    best = l_top / om_top
    for om, z, s in info[info[:, 0] > om_top * l_min / l_top]:
        best = min(best, stability_limit(integrator, round(z, 3), round(s, 2)) / om)
    return best, om_top


def test_lanczos_matches_the_dense_spectrum_of_a_poured_bed(bed):
    net = stability.network_of(bed)
    w2 = np.linalg.eigvalsh(net.dense())
    # converged within the default 60 iterations (56-58 in the pours seen: the top of
    # this spectrum is a cluster, its upper two 0.2 % apart; 40 iterations stopped at a
    # 2.4 % residual, 0.14 % low)
    top = stability.largest_frequency(net)
    assert top["iterations"] <= 60 and top["residual"] < 1e-4
    assert top["omega_ritz_rad_per_s"] == pytest.approx(math.sqrt(w2.max()), rel=1e-6)
    # the Ritz value is below the top eigenvalue; the reported bound, Ritz value plus its
    # residual norm, is above it, by no more than that residual
    assert top["omega_ritz_rad_per_s"] <= math.sqrt(w2.max()) * (1 + 1e-12)
    lam_bound = top["omega_max_rad_per_s"] ** 2
    assert w2.max() <= lam_bound <= w2.max() * (1 + 2 * top["residual"])
    # thesis grains: the top mode is the grains' co-rotation on their tangential springs,
    # ~3.2 x the pair's normal frequency
    assert top["normal_share"] < 0.05 and top["rotation_share"] > 0.8
    assert 2.8 < top["omega_max_rad_per_s"] / math.sqrt(1600 / MASS) < 3.6
    # the plain recurrence (as for large beds) gives the same top value
    theta, _, _, _ = stability.lanczos_top(net.apply, 6 * net.n_bodies, 60, 1e-6, max_basis_bytes=0)
    assert math.sqrt(theta[0]) == pytest.approx(math.sqrt(w2.max()), rel=1e-3)


def test_a_bed_check_whose_top_mode_has_not_converged_says_so(bed):
    """Ritz values approach omega_max from below, so an unconverged top value would put
    the dt limit too high: cut to 10 iterations the check warns, naming the residual, and
    reports the Ritz value plus its residual norm, above the converged omega_max; at the
    default 60 it converges and stays silent."""
    import warnings

    with pytest.warns(UserWarning, match="did not converge in 10 Lanczos iterations"):
        few = stability.check_bed(bed, "verlet", 1e-7, iterations=10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        full = stability.check_bed(bed, "verlet", 1e-7)
    assert few["residual"] > stability.UNCONVERGED_RESIDUAL > full["residual"]
    # its Ritz value alone would be low; the bound it reports (Ritz value + residual
    # norm) is on the safe side of the converged one (found 84465 against 84051 rad/s)
    assert few["omega_max_rad_per_s"] > full["omega_max_rad_per_s"]


@pytest.mark.parametrize("kt_factor", [1.0, 0.1], ids=["thesis kt", "kt / 10"])
@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_bed_limit_equals_the_dense_all_mode_limit(bed, integrator, kt_factor):
    """The binding mode from a few Ritz pairs (and the normal springs alone) gives the
    dt limit that judging every mode of the dense matrix gives, within 1 %; with a soft
    tangential spring a normal mode binds."""
    net = stability.network_of(bed)
    net.kt = net.kt * kt_factor
    net.ct = net.ct * kt_factor
    want, _ = _dense_bed_limit(net, integrator)
    got = stability.bed_limit(net, integrator)
    assert got["dt_limit_s"] == pytest.approx(want, rel=1e-2)
    assert got["dt_limit_s"] <= want * 1.001  # not beyond the dense answer
    if kt_factor < 1:
        assert got["mode"].startswith("normal")


def test_bed_limit_is_remembered_for_an_equal_network_only(bed, monkeypatch):
    """The runs of one cached immersion start from one state: the check is computed once
    for a network equal array by array (the same result, a copy the caller may change),
    again for a network with one spring changed, and again for another integrator."""
    calls = []
    real = stability._bed_limit

    def counting(net, integrator, iterations=60):
        calls.append(integrator)
        return real(net, integrator, iterations)

    monkeypatch.setattr(stability, "_bed_limit", counting)
    monkeypatch.setattr(stability, "_LIMITS", {})
    net = stability.network_of(bed)
    first = stability.bed_limit(net, "verlet")
    first["dt_limit_s"] = -1.0  # the caller's copy
    again = stability.bed_limit(stability.network_of(bed), "verlet")
    assert calls == ["verlet"] and again["dt_limit_s"] > 0
    assert again == real(net, "verlet")
    stiffer = stability.network_of(bed)
    stiffer.kn = stiffer.kn.copy()
    stiffer.kn[0] *= 4.0
    assert stability.network_digest(stiffer) != stability.network_digest(net)
    stability.bed_limit(stiffer, "verlet")
    stability.bed_limit(net, "ab4")
    assert calls == ["verlet", "verlet", "ab4"]


def test_check_bed_refuses_ab4_at_the_thesis_dt_and_names_the_mode(bed):
    with pytest.raises(
        gd.ConfigError,
        match=r"numerics.dt_s = 1e-05: beyond the ab4 stability "
        r"limit: the tangential-spring, rotation-dominated \('gear'\) mode of "
        r"the bed .* largest stable dt 5\.\d+e-06 s",
    ):
        stability.check_bed(bed, "ab4", 1e-5)
    eng = bed.engine
    state = eng.x.copy(), eng.v.copy(), eng.neighbours.hist.copy(), bed.step_count
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = stability.check_bed(bed, "verlet", 1e-5)
    assert rep["omega_dt"] == pytest.approx(rep["omega_max_rad_per_s"] * 1e-5)
    assert 0.75 < rep["omega_dt"] < 0.95 and rep["limit"] > 1.5
    with pytest.warns(UserWarning, match="within 10 % of the verlet stability limit"):
        stability.check_bed(bed, "verlet", 0.95 * rep["dt_limit_s"])
    after = eng.x, eng.v, eng.neighbours.hist, bed.step_count
    assert all(np.array_equal(a, b) for a, b in zip(state, after))


# -------------------------------------------------------- tangential model, real runs
def sheared_grain(integrator, omega_t_dt, steps=400):
    """conftest's sheared floor grain at omega_t dt (omega_t = sqrt(3.5 kt / m)):
    its tangential history |xi| per step."""
    return sheared_floor_grain(integrator, omega_t_dt / math.sqrt(3.5 * 700 / MASS), steps)[1]


def measured_growth(amp, omega_dt):
    """Amplitude factor per step: a fit of log(envelope) (the maximum over each period)
    while it stays between 1e-8 and 1e4 of its start."""
    p = int(math.ceil(2 * math.pi / omega_dt)) + 1
    env = np.array([amp[k : k + p].max() for k in range(0, len(amp) - p, p)])
    ok = np.flatnonzero((env < 1e4 * env[1]) & (env > 1e-8 * env[1]))
    ok = ok[ok >= 1]
    ok = ok[: np.argmax(np.diff(np.r_[ok, 10**9]) > 1) + 1]
    return math.exp(np.polyfit(ok * p, np.log(env[ok]), 1)[0])


@pytest.mark.parametrize(
    "integrator,h",
    [("ab4", 0.50), ("ab4", 0.59), ("ab4", 0.62), ("verlet", 1.75), ("verlet", 1.78)],
)
def test_tangential_growth_rate_of_a_real_run_is_the_models(integrator, h):
    """The measured amplitude factor per step of the real law's tangential mode equals
    the coded scheme's model within 1 %; the old model (xi integrated by AB4) said
    1.15 per step at omega dt = 0.5, where the run decays."""
    got = measured_growth(sheared_grain(integrator, h), h)
    assert got == pytest.approx(growth_per_step(integrator, h, ZETA, "tangential"), rel=1e-2)
    if integrator == "ab4" and h == 0.5:
        assert got < 0.9 and spectral_radius("ab4", 0.5, ZETA, "normal") > 1.15


# ----------------------------------------------------------- order of convergence
def oblique_impact(integrator, n_per_contact, material, v=(0.05, -0.1), offset=0.0):
    """A grain arriving at the floor (touching at t = 0) with v = (tangential, normal),
    no spin, no gravity, dt = t_c / (n + offset).  Returns the error of the contact
    point's tangential rebound velocity v_x + r w_z against the exact sticking solution
    (the tangential damped oscillator on m_t = m / 3.5 over the contact time t_c)."""
    zeta = gd.damping_ratio(material.restitution)
    kn, kt = material.stiffness_normal_N_per_m, material.stiffness_tangential_N_per_m
    tc = gd.contact_time(kn, MASS, zeta)
    eta_n = 2 * zeta * math.sqrt(kn * MASS)
    m_t = MASS / 3.5
    w_t = math.sqrt(kt / m_t)
    z_t = material.tangential_damping_ratio * eta_n / (2 * math.sqrt(kt * m_t))
    wd = w_t * math.sqrt(1 - z_t**2)
    exact = (
        v[0]
        * math.exp(-z_t * w_t * tc)
        * (math.cos(wd * tc) - z_t / math.sqrt(1 - z_t**2) * math.sin(wd * tc))
    )
    dt = tc / (n_per_contact + offset)
    st = gd.State.spheres(
        np.array([[10 * D, R, 10 * D]]),
        R,
        [material],
        velocity_m_per_s=np.array([[v[0], v[1], 0.0]]),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D),
            [material],
            dt,
            gravity_m_per_s2=(0, 0, 0),
            integrator=integrator,
            allow_unstable_dt=True,
        )
    sim.run(int(1.3 * tc / dt) + 5)
    assert sim.position_m[0, 1] > R  # left the floor
    vel, w = sim.velocity_m_per_s[0], sim.omega_rad_per_s[0]
    return vel[0] + R * w[2] - exact


def orders(errors):
    e = np.abs(np.asarray(errors))
    return np.log2(e[:-1] / e[1:])


NS = (40, 80, 160, 320)


def test_ab4_tangential_rebound_converges_at_first_order():
    """The history is accumulated by an Euler step (local error O(dt^2)): order 1,
    at the thesis's damping and without damping alike."""
    for mat in (
        gd.thesis_grain(friction=1e3),
        gd.thesis_grain(friction=1e3, restitution=1.0, tangential_damping_ratio=0.0),
    ):
        p = orders([oblique_impact("ab4", n, mat) for n in NS])
        assert np.all((p > 0.85) & (p < 1.15)), p


def test_verlet_tangential_rebound_order():
    """Second order where the law is smooth (no dashpots, the separation mid-step);
    first order with the thesis's dashpots (evaluated with the half-step velocity, and
    switched on with the contact), with an error 3x and more below AB4's."""
    elastic = gd.thesis_grain(friction=1e3, restitution=1.0, tangential_damping_ratio=0.0)
    p = orders([oblique_impact("verlet", n, elastic, offset=0.5) for n in NS])
    assert np.all((p > 1.85) & (p < 2.15)), p
    thesis = gd.thesis_grain(friction=1e3)
    ev = np.array([oblique_impact("verlet", n, thesis, offset=0.5) for n in NS])
    ea = np.array([oblique_impact("ab4", n, thesis, offset=0.5) for n in NS])
    p = orders(ev)
    assert np.all((p > 0.85) & (p < 1.25)), p
    assert np.all(np.abs(ev) < np.abs(ea) / 3)


# ------------------------------------------------ a displaced floor (review, issue 37)
def test_floor_contacts_are_taken_at_the_floor_s_height():
    """The network reads the floor where it is (``sim.floor_state``), not at y = 0: a grain
    resting on a floor raised to the top of a vibration (2A = 0.4 d) has the floor contact,
    overlap and frequencies of the same grain on a fixed floor."""
    from graindrag.floor import FloorVibration

    m = gd.thesis_grain(friction=1e3)
    delta = MASS * 9.81 / m.stiffness_normal_N_per_m
    amp, freq = 0.2 * D, 50.0
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    fixed = _floor_grain(m)
    st = gd.State.spheres(np.array([[10 * D, 2 * amp + R - delta, 10 * D]]), R, [m])
    raised = gd.Simulation(st, box, [m], 1e-6)
    raised.vibrate_floor(FloorVibration(amp, freq, start_time_s=-0.5 / freq))  # at its top
    assert raised.floor_state[0] == pytest.approx(2 * amp, rel=1e-12)
    net, ref = stability.network_of(raised), stability.network_of(fixed)
    assert net.n_contacts == ref.n_contacts == 1
    np.testing.assert_allclose(
        np.linalg.eigvalsh(net.dense()),
        np.linalg.eigvalsh(ref.dense()),
        atol=1e-9 * 3.5 * 700 / MASS,
    )
    assert stability.check_bed(raised, "verlet", 1e-6)["dt_limit_s"] == pytest.approx(
        stability.check_bed(fixed, "verlet", 1e-6)["dt_limit_s"], rel=1e-9
    )


# ------------------------------------------- Hertz-Mindlin beds (review, issue 37)
HERTZ_BED = dict(
    density_kg_per_m3=2500.0,
    youngs_modulus_Pa=5e6,
    poisson_ratio=0.3,
    restitution=0.7,
    friction=0.2,
)


@pytest.fixture(scope="module")
def hertz_bed():
    """384 soft Hertz-Mindlin grains (E = 5 MPa, friction 0.2) poured and left at rest
    (0.4 s; kinetic energy ~1e-13 J): its contacts carry tangential springs, some at the
    Coulomb limit (kc up to 0.066 k_n, mu / 3 = 0.067)."""
    m = gd.Material(**HERTZ_BED)
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(0)
    pos = gd.cubic_lattice(box, R, 1.05 * D, 6)
    pos += rng.uniform(-0.02 * D, 0.02 * D, pos.shape)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.02, pos.shape))
    sim = gd.Simulation(st, box, [m], 1e-5, contact_model="hertz_mindlin")
    sim.run(40000)
    return sim


def test_hertz_operator_is_the_law_s_response_with_the_overlap_coupling(hertz_bed):
    """At a fixed history a displacement changes Hertz-Mindlin's tangential force through
    k_t ~ a (dF_t/d delta = -k_t xi / (2 delta)): the network's operator with that term
    (its true, non-symmetric block) is the law's response to 6e-4 of the largest force
    change (the geometric stiffness left out); without it 2.5e-2.  Every contact sticks
    (friction raised), as the network assumes."""
    sim = hertz_bed
    eng = sim.engine
    net = _network(sim, unit_mass=True)
    assert net.kc.max() > 0.05 * net.kn[net.kc.argmax()]
    free = (eng.inv_mass > 0)[:, None]
    x0, v0, w0 = eng.x.copy(), eng.v.copy(), eng.omega.copy()
    f0, t0, mu0 = eng.f.copy(), eng.tau.copy(), sim.params[..., P_MU].copy()
    sim.params[..., P_MU] = 1e3
    try:
        dx = np.random.default_rng(3).normal(0, 1e-10, eng.x.shape) * free
        eng.v[:] = 0
        eng.omega[:] = 0
        eng.compute_forces(update=False, step=0)
        fa, ta = eng.f.copy(), eng.tau.copy()
        eng.x += dx
        eng.compute_forces(update=False, step=0)
        df, dtau = eng.f - fa, eng.tau - ta
    finally:
        eng.x[:], eng.v[:], eng.omega[:] = x0, v0, w0
        eng.f[:], eng.tau[:], sim.params[..., P_MU] = f0, t0, mu0
    X = np.hstack([dx, np.zeros_like(dx)])
    no_t = np.zeros_like(net.kt)
    k = net.apply(X, tangential=no_t, coupling=net.kc, symmetric=False)
    scale = np.abs(k).max()
    assert np.abs(-df - k[:, :3]).max() < 1e-3 * scale
    assert np.abs(-dtau - k[:, 3:]).max() < 1e-6 * scale
    without = net.apply(X, tangential=no_t, coupling=np.zeros_like(net.kc), symmetric=False)
    assert np.abs(-df - without[:, :3]).max() > 1e-2 * scale


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_hertz_bed_limit_equals_the_dense_all_mode_limit(hertz_bed, integrator):
    """Under Hertz-Mindlin (tangent stiffnesses at each overlap, the overlap coupling in
    its symmetric part) the Lanczos limit equals the dense all-mode one within 1e-5
    (found 5.7358e-05 s Verlet, 1.7218e-05 s AB4: a gear mode at 29,010 rad/s)."""
    net = stability.network_of(hertz_bed)
    want, _ = _dense_bed_limit(net, integrator)
    got = stability.bed_limit(net, integrator)
    assert got["dt_limit_s"] == pytest.approx(want, rel=1e-4)
    assert got["dt_limit_s"] <= want * (1 + 1e-9)


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_hertz_bed_stays_at_rest_at_0_95_and_grows_at_1_05_of_its_limit(hertz_bed, integrator):
    """The bed check's limit is where the nudged Hertz-Mindlin bed stops coming to rest:
    at 0.95 x its kinetic energy falls in 0.01 s (0.987 of the start, what is left in
    slow modes, rms frequency 0.003 omega_max); at 1.05 x it grows 77-fold (Verlet) and
    2,700-fold (AB4), filling the top modes (rms frequency 0.28 and 0.70)."""
    limit = stability.check_bed(hertz_bed, integrator, 1e-7)["dt_limit_s"]
    ke, w = kinetic_growth(hertz_bed, integrator, 0.95 * limit)
    assert ke < 1 and w < 0.05
    ke, w = kinetic_growth(hertz_bed, integrator, 1.05 * limit)
    assert ke > 10 and w > 0.2
