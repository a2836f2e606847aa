"""A driven body follows its prescribed motion exactly, whatever the grains do to it."""

import numpy as np
import pytest

import graindrag as gd
from helpers import D, R


def _intruder_in_grains(material, box_d=12, seed=1):
    box = gd.Box(length_x_m=box_d * D, length_z_m=box_d * D)
    rng = np.random.default_rng(seed)
    pos = gd.cubic_lattice(box, R, 1.05 * D, 6)
    pos = pos[np.linalg.norm(pos - [3 * D, 3.5 * D, 6 * D], axis=1) > 2.95 * D]
    pos = np.vstack([pos, [3 * D, 3.5 * D, 6 * D]])
    radius = np.append(np.full(len(pos) - 1, R), 2.5 * D)
    driven = np.append(np.zeros(len(pos) - 1, bool), True)
    st = gd.State.spheres(
        pos,
        radius,
        [material],
        driven=driven,
        velocity_m_per_s=np.vstack([rng.normal(0, 0.01, (len(pos) - 1, 3)), [[0.0, 0.0, 0.0]]]),
    )
    return st, box


def spring_force_on(k, pos, radius, box, kn):
    """Sum of kn * overlap * n over the grains touching body k: by hand, from positions
    alone (frictionless, undamped grains)."""
    d = pos[k] - pos
    d[:, 0] -= box.length_x_m * np.round(d[:, 0] / box.length_x_m)
    d[:, 2] -= box.length_z_m * np.round(d[:, 2] / box.length_z_m)
    dist = np.linalg.norm(d, axis=1)
    dist[k] = np.inf
    ov = radius[k] + radius - dist
    touch = ov > 0
    return (kn * ov[touch, None] * d[touch] / dist[touch, None]).sum(axis=0), int(touch.sum())


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_driven_intruder_force_is_the_grains_springs_at_the_prescribed_time(integrator):
    """The force read on a driven body moving at constant acceleration equals the sum of
    the grains' spring forces computed by hand from the positions at which the step
    evaluated its forces: x(t + dt) under Verlet (kick-drift, then forces), x(t) under
    AB4 (forces, then the update).  Elastic, frictionless grains, so the force is a
    function of positions alone; the body's position is the prescribed x(t_f)."""
    m = gd.thesis_grain(restitution=1.0, friction=0.0)
    st, box = _intruder_in_grains(m)
    dt = 1e-5 if integrator == "verlet" else 4e-6
    sim = gd.Simulation(st, box, [m], dt, integrator=integrator)
    k = st.n - 1
    x0, v_i, a = np.array(st.position_m[k]), 0.05, 5.0

    def motion(t):
        return (x0 + [v_i * t + 0.5 * a * t * t, 0.0, 0.0])[None], np.array([[v_i + a * t, 0, 0]])

    sim.prescribe([k], motion)
    kn = m.stiffness_normal_N_per_m
    checked = 0
    for n in range(400):
        before = sim.position_m
        t_before = sim.time_s
        sim.step()
        after = sim.position_m
        at, t_f = (after, sim.time_s) if integrator == "verlet" else (before, t_before)
        f_hand, touching = spring_force_on(k, at, st.radius_m, box, kn)
        f_other, _ = spring_force_on(
            k, before if integrator == "verlet" else after, st.radius_m, box, kn
        )
        if n < 2 or touching == 0:  # AB4's first force is the set-up evaluation at t = 0
            continue
        scale = np.abs(f_hand).max()
        np.testing.assert_allclose(sim.force_N[k], f_hand, rtol=0, atol=1e-9 * scale)
        # the force is not that of the other end of the step (the test can tell them apart)
        assert np.abs(f_other - f_hand).max() > 1e-5 * scale
        # the body sat at its prescribed position and velocity at that time
        np.testing.assert_allclose(
            sim.unwrapped_position_m[k] if integrator == "verlet" else at[k],
            motion(t_f)[0][0],
            rtol=0,
            atol=1e-15,
        )
        checked += 1
    assert checked > 150


def test_driven_body_crossing_the_periodic_boundary_rebuilds_as_its_skin_implies():
    """A driven body moving through x = L twice, above a layer of grains at rest: the
    neighbour list is rebuilt once per skin/2 of its travel (not every step after the
    first crossing, as when its position was written unwrapped), and the unwrapped
    position stays the prescribed one."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=12 * D, length_z_m=12 * D)
    pos = np.vstack([gd.cubic_lattice(box, R, 1.05 * D, 2), [[3 * D, 8 * D, 6 * D]]])
    radius = np.append(np.full(len(pos) - 1, R), 2.5 * D)
    st = gd.State.spheres(pos, radius, [m], driven=np.arange(len(pos)) == len(pos) - 1)
    sim = gd.Simulation(st, box, [m], 1e-5, gravity_m_per_s2=(0, 0, 0))
    k = st.n - 1
    x0, v = np.array(st.position_m[k]), 1.5  # m/s: 2.1 box lengths in 2000 steps

    def motion(t):
        return (x0 + [v * t, 0.0, 0.0])[None], np.array([[v, 0.0, 0.0]])

    sim.prescribe([k], motion)
    builds0 = sim.n_builds
    steps = 2000
    for _ in range(steps):
        sim.step()
        np.testing.assert_allclose(
            sim.unwrapped_position_m[k], motion(sim.time_s)[0][0], rtol=0, atol=1e-12
        )
    travel = v * steps * sim.dt
    assert travel > 2 * box.length_x_m
    implied = travel / (0.5 * sim.skin)
    assert sim.n_builds - builds0 <= implied + 3
    # and it does rebuild: at least once per skin/2 + v dt of travel
    assert sim.n_builds - builds0 >= int(travel / (0.5 * sim.skin + v * sim.dt))
    assert 0 <= sim.position_m[k, 0] < box.length_x_m + sim.skin


def test_accelerating_motion_with_a_steady_lead_in():
    """v = v_i over the lead-in, then v_i + a (t - t_lead); x is the integral of v; the
    prescribed acceleration is zero during the lead-in."""
    from graindrag.scenario import MotionSpec

    m = MotionSpec(
        kind="accelerating",
        initial_velocity_m_per_s=0.05,
        acceleration_m_per_s2=2.0,
        lead_in_m=1e-3,
        travel_m=5e-3,
    )
    tl = m.lead_in_s()
    assert tl == pytest.approx(0.02)
    for t in (0.0, 0.5 * tl, tl, 1.5 * tl, 3 * tl):
        h = 1e-7
        assert (m.displacement(t + h) - m.displacement(t - h)) / (2 * h) == pytest.approx(
            m.velocity(t), rel=1e-6, abs=1e-9
        )
    assert m.velocity(0.5 * tl) == 0.05 and m.acceleration(0.5 * tl) == 0.0
    assert m.acceleration(2 * tl) == 2.0
    assert m.displacement(tl) == pytest.approx(1e-3)
    assert m.displacement(m.duration_s()) == pytest.approx(5e-3, rel=1e-9)
    with pytest.raises(ValueError, match="lead_in_m"):
        MotionSpec(kind="steady", lead_in_m=1e-3)
    with pytest.raises(ValueError, match="lead_in_m"):
        MotionSpec(kind="accelerating", acceleration_m_per_s2=1.0, lead_in_m=1e-3)
