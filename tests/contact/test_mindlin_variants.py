"""Hertz-Mindlin's four tangential histories (``HertzMindlin(tangential=...)``,
``[grains] hertz_tangential``), LAMMPS ``pair granular ... tangential mindlin``,
``mindlin/force``, ``mindlin_rescale`` and ``mindlin_rescale/force``: a contact sheared,
then unloaded and reloaded at rest against each kind's formula, and each side by side
with LAMMPS (the 22 Jul 2025 wheel)."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag.contact_models import HertzMindlin
from graindrag.kernels import hertz_mindlin as KH
from graindrag.state import ContactHistory
from helpers import D, R, hertz_grain, intruder_force_in_both

KINDS = ("mindlin", "mindlin/force", "mindlin_rescale", "mindlin_rescale/force")
VARIANTS = KINDS[1:]


# ------------------------------------------------------------- one contact, by hand


def sheared_unloaded_reloaded(tangential, dt=1e-6, n_shear=200, n_move=100, n_hold=5):
    """Two driven grains (no gravity, no floor), the upper one pressed to the overlap
    delta0, moved sideways at u (the spring built up, no slip: mu = 10), held, lifted
    along the normal to delta0 / 4, held, pressed back to delta0, held.  Returns the
    tangential force on it and the overlap at the end of each hold ((3,), (3,)),
    xi0 = u * shear time and the material."""
    m = hertz_grain(friction=10.0)
    delta0 = 2e-3 * R
    u = 1e-4  # m/s; xi0 = u n_shear dt = 2e-8 m, 0.03 delta0
    c0 = np.array([5 * D, 5 * D, 5 * D])
    t_shear = n_shear * dt
    t1 = t_shear + n_hold * dt  # shear, hold
    t2 = t1 + n_move * dt  # lift
    t3 = t2 + n_hold * dt  # hold
    t4 = t3 + n_move * dt  # press back
    top0 = c0 + np.array([0.0, 2 * R - delta0, 0.0])
    top1 = top0 + np.array([u * t_shear, 0.0, 0.0])
    e = (top1 - c0) / np.linalg.norm(top1 - c0)  # the normal after the shear
    w = 0.75 * delta0 / (n_move * dt)  # lift speed: delta0 -> delta0 / 4

    def motion(t):
        t = float(t)
        if t <= t_shear:
            p, v = top0 + np.array([u * t, 0.0, 0.0]), np.array([u, 0.0, 0.0])
        elif t <= t1:
            p, v = top1, np.zeros(3)
        elif t <= t2:
            p, v = top1 + w * (t - t1) * e, w * e
        elif t <= t3:
            p, v = top1 + w * (t2 - t1) * e, np.zeros(3)
        elif t <= t4:
            p, v = top1 + w * (t2 - t1 - (t - t3)) * e, -w * e
        else:
            p, v = top1, np.zeros(3)
        return np.array([c0, p]), np.array([np.zeros(3), v])

    far = c0 - 3 * D  # a free grain at rest far away (an engine needs one)
    st = gd.State.spheres(np.array([c0, top0, far]), R, [m], driven=np.array([True, True, False]))
    box = gd.Box(length_x_m=10 * D, length_z_m=10 * D, floor=False)
    sim = gd.Simulation(
        st,
        box,
        [m],
        dt,
        gravity_m_per_s2=(0.0, 0.0, 0.0),
        contact_model=HertzMindlin(tangential=tangential),
    )
    sim.prescribe([0, 1], motion)
    out, overlap = [], []
    for t_end in (t1, t3, t4 + n_hold * dt):
        sim.run(int(round((t_end - sim.time_s) / dt)) - 1)
        sim.step()
        f = sim.force_N[1]
        d = sim.position_m[1] - sim.position_m[0]
        n = d / np.linalg.norm(d)
        out.append(float(np.linalg.norm(f - (f @ n) * n)))
        overlap.append(2 * R - float(np.linalg.norm(d)))
    return np.array(out), np.array(overlap), u * t_shear, m


@pytest.mark.parametrize("tangential", KINDS)
def test_unloading_and_reloading_at_rest_follow_each_kinds_formula(tangential):
    """Sheared at delta0 (contact radius a0), unloaded to delta0 / 4 (a1 = a0 / 2), reloaded
    to delta0, all at rest.  Each kind's history, by LAMMPS's definitions
    (``GranSubModTangentialMindlin::calculate_forces``):

    * ``mindlin`` stores xi: F = k_t a xi follows a, F = k_t a0 xi0 (a1/a0, 1);
    * ``mindlin/force`` stores F, advanced by -k_t a v dt: (1, 1) of k_t a0 xi0;
    * ``mindlin_rescale`` scales xi by a / a_old when a falls: F = k_t a1 (a1/a0) xi0
      unloaded, xi stays at (a1/a0) xi0 on reloading: ((a1/a0)^2, a1/a0);
    * ``mindlin_rescale/force`` scales F by a / a_old when a falls: (a1/a0, a1/a0).

    The first hold is k_t a0 xi0 with k_t = 8 G_eff and xi0 = u t_shear in every kind
    (within a step of the shear, 0.5 %)."""
    f, delta, xi0, m = sheared_unloaded_reloaded(tangential)
    assert delta[1] / delta[0] == pytest.approx(0.25, rel=1e-6)
    g_eff = 1.0 / (4.0 * (2.0 - m.poisson_ratio) * (1.0 + m.poisson_ratio) / m.youngs_modulus_Pa)
    reff = R / 2
    a0 = math.sqrt(delta[0] * reff)
    assert f[0] == pytest.approx(8.0 * g_eff * a0 * xi0, rel=6e-3)
    q = math.sqrt(delta[1] / delta[0])  # a1 / a0, 1/2
    back = math.sqrt(delta[2] / delta[0])  # 1: pressed back to delta0
    expected = {
        "mindlin": (q, back),
        "mindlin/force": (1.0, 1.0),
        "mindlin_rescale": (q * q, q * back),
        "mindlin_rescale/force": (q, q),
    }[tangential]
    np.testing.assert_allclose(f[1:] / f[0], expected, rtol=1e-6)


# ------------------------------------------------------------- LAMMPS side by side


@pytest.mark.lammps
@pytest.mark.parametrize("tangential", VARIANTS)
def test_each_variant_settling_bed_after_1000_steps_agrees_with_lammps(
    tmp_path, hertz_settling_state, tangential
):
    """The Hertz bed of tests/contact/test_hertz_mindlin.py settling 1000 steps with each kind (the
    LAMMPS deck writes ``tangential <kind>``), against LAMMPS to round-off; the kind's
    own run differs from plain ``mindlin``'s by far more than that bound (the test would
    fail if the kind were silently ``mindlin``)."""
    from graindrag.lammps import bridge as lammps_bridge

    st, box, m = hertz_settling_state
    sims = {
        k: gd.Simulation(
            st, box, [m], 1e-5, contact_model=HertzMindlin(tangential=k), no_attraction=True
        )
        for k in ("mindlin", tangential)
    }
    sim = sims[tangential]
    assert f"tangential {tangential} " in "\n".join(sim.model.lammps_contact(sim)[0])
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 1000)
    for s in sims.values():
        s.run(1000)
    dx = np.abs(box.minimum_image(sim.position_m - x_l)).max()
    assert dx < 1e-8 * D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-6 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-6 * np.abs(w_l).max()
    plain = np.abs(box.minimum_image(sims["mindlin"].position_m - x_l)).max()
    assert plain > 100 * max(dx, 1e-10 * D)
    print(f"{tangential}: {dx / D:.2e} d from LAMMPS, plain mindlin {plain / D:.2e} d")


@pytest.mark.lammps
@pytest.mark.parametrize("tangential", VARIANTS)
def test_each_variant_drag_on_a_moving_intruder_agrees_with_lammps(
    tmp_path, hertz_settling_state, tangential
):
    """The 4 d intruder of another material ploughing at 0.05 m/s through the Hertz bed
    (tests/contact/test_hertz_mindlin.py), 1000 steps with each kind in both codes: the force
    series to round-off; plain ``mindlin``'s series differs by far more."""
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
    sim = gd.Simulation(
        both, box, [m, steel], 1e-5, contact_model=HertzMindlin(tangential=tangential)
    )
    ours, theirs, x_l = intruder_force_in_both(sim, tmp_path)
    scale = np.abs(theirs).max()
    assert scale > 1e-4 and sim.contacts_of(n) > 5
    err = np.abs(ours - theirs).max()
    assert err < 1e-7 * scale
    assert np.abs(box.minimum_image(sim.position_m - x_l)).max() < 1e-8 * D
    plain = gd.Simulation(both, box, [m, steel], 1e-5, contact_model="hertz_mindlin")
    f_plain = []
    for _ in range(1000):
        plain.step()
        f_plain.append(plain.force_N[-1])
    gap = np.abs(np.array(f_plain) - theirs).max()
    assert gap > 100 * max(err, 1e-12 * scale)
    print(f"{tangential}: force {err / scale:.2e} of the largest, plain {gap / scale:.2e}")


# ------------------------------------------------------------- plumbing


def test_rescale_history_keeps_the_contact_radius_through_a_state_and_a_checkpoint():
    """The rescale kinds keep a 4th float per contact, a_old (m, not negated for the
    reversed pair): it is in ``state.history`` (which seeds a new run with it) and in a
    checkpoint (the restored run equals the uninterrupted one bit for bit); a 3-column
    history pads to 4 with a_old = 0 (a contact that starts)."""
    m = hertz_grain(friction=0.5)
    box = gd.Box(length_x_m=6 * D, length_z_m=6 * D)
    rng = np.random.default_rng(2)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 4)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.05, pos.shape))
    model = HertzMindlin(tangential="mindlin_rescale")
    sim = gd.Simulation(st, box, [m], 1e-5, contact_model=model)
    sim.run(1500)
    h = sim.contact_history()
    assert h.width == 4 and h.pair_xi_m.shape[0] > 20 and h.floor_xi_m.shape[0] > 5
    a_pairs = h.pair_xi_m[:, 3]
    assert np.all((a_pairs > 0) & (a_pairs < 0.1 * R))  # contact radii, all positive
    saved = sim.checkpoint()
    seeded = gd.Simulation(sim.state, box, [m], 1e-5, contact_model=model).contact_history()
    assert seeded.width == 4

    def a_old(c):
        return {tuple(ids): x[3] for ids, x in zip(c.pair_ids.tolist(), c.pair_xi_m)}

    # a state's springs seed a new run with their a_old (the springs themselves as
    # before, capped where a contact slides by the set-up evaluation, as LAMMPS's)
    assert a_old(seeded) == a_old(h)
    resumed = gd.Simulation(st, box, [m], 1e-5, contact_model=model)
    resumed.restore(saved)
    for s in (sim, resumed):
        s.run(300)
    np.testing.assert_array_equal(resumed.position_m, sim.position_m)
    three = ContactHistory(h.pair_ids, h.pair_xi_m[:, :3], h.floor_ids, h.floor_xi_m[:, :3])
    padded = three.with_width(4)
    assert padded.width == 4 and np.all(padded.pair_xi_m[:, 3] == 0.0)
    np.testing.assert_array_equal(padded.pair_xi_m[:, :3], h.pair_xi_m[:, :3])
    springs = h.pair_springs(h.pair_ids[:, 1], h.pair_ids[:, 0], st.n)
    np.testing.assert_array_equal(springs[:, :3], -h.pair_xi_m[:, :3])
    np.testing.assert_array_equal(springs[:, 3], h.pair_xi_m[:, 3])


def test_scenario_field_builds_the_kind_and_refuses_a_wrong_one_naming_it():
    from graindrag.scenario import preset

    sc = preset("tiny")
    elastic = {"youngs_modulus_Pa": 5e6, "poisson_ratio": 0.3}
    hz = sc.with_changes(grains={"contact_model": "hertz_mindlin", **elastic}, intruder=elastic)
    assert hz.contact_model().tangential == "mindlin"  # the default
    for k in VARIANTS:
        sk = hz.with_changes(grains={"hertz_tangential": k})
        model = sk.contact_model()
        assert model.tangential == k and sk.digest() != hz.digest()
        assert model.history_width == (4 if "rescale" in k else 3)
        p = model.pack([sk.grains.material()], None, {})
        assert p[0, 0, KH.P_TANGENTIAL] == KINDS.index(k)
        assert f"tangential {k} " in model._lammps_args(p[0, 0], 0.7, "")
    with pytest.raises(gd.ConfigError, match="grains.hertz_tangential"):
        sc.with_changes(grains={"hertz_tangential": "mindlin/force"})  # linear_history
    with pytest.raises(gd.ConfigError, match="grains.hertz_tangential"):
        HertzMindlin(tangential="mindlin_classic")
    with pytest.raises(Exception, match="hertz_tangential"):
        hz.with_changes(grains={"hertz_tangential": "mindlin-force"})
