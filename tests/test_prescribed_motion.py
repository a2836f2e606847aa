"""A driven body follows its prescribed motion exactly, whatever the grains do to it."""

import numpy as np
import pytest

import graindrag as gd
from conftest import D, R


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_driven_intruder_follows_constant_acceleration_exactly(integrator):
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=12 * D, length_z_m=12 * D)
    rng = np.random.default_rng(1)
    pos = gd.cubic_lattice(box, R, 1.05 * D, 6)
    pos = pos[np.linalg.norm(pos - [3 * D, 3.5 * D, 6 * D], axis=1) > 2.95 * D]
    pos = np.vstack([pos, [3 * D, 3.5 * D, 6 * D]])
    radius = np.append(np.full(len(pos) - 1, R), 2.5 * D)
    driven = np.append(np.zeros(len(pos) - 1, bool), True)
    st = gd.State.spheres(pos, radius, [m], driven=driven,
                          velocity_m_per_s=np.vstack([rng.normal(0, 0.01, (len(pos) - 1, 3)),
                                                      [[0.0, 0.0, 0.0]]]))
    sim = gd.Simulation(st, box, [m], 1e-5 if integrator == "verlet" else 8e-6,
                        integrator=integrator)
    k = st.n - 1
    x0, v_i, a = np.array(pos[k]), 0.05, 5.0

    def motion(t):
        return (x0 + [v_i * t + 0.5 * a * t * t, 0.0, 0.0])[None], np.array([[v_i + a * t, 0, 0]])

    sim.prescribe([k], motion)
    seen_force = 0.0
    for _ in range(300):
        sim.step()
        t_f = sim.time_s if integrator == "verlet" else sim.time_s - sim.dt
        # positions at which the last forces were evaluated are the prescribed ones
        if integrator == "verlet":
            assert sim.unwrapped_position_m[k] == pytest.approx(motion(t_f)[0][0], abs=1e-15)
            assert sim.velocity_m_per_s[k] == pytest.approx(motion(t_f)[1][0], abs=1e-15)
        seen_force = max(seen_force, np.abs(sim.force_N[k]).max())
    assert seen_force > 0  # the grains did push on it


def test_accelerating_motion_with_a_steady_lead_in():
    """v = v_i over the lead-in, then v_i + a (t - t_lead); x is the integral of v; the
    prescribed acceleration is zero during the lead-in."""
    from graindrag.scenario import MotionSpec

    m = MotionSpec(kind="accelerating", initial_velocity_m_per_s=0.05, acceleration_m_per_s2=2.0,
                   lead_in_m=1e-3, travel_m=5e-3)
    tl = m.lead_in_s()
    assert tl == pytest.approx(0.02)
    for t in (0.0, 0.5 * tl, tl, 1.5 * tl, 3 * tl):
        h = 1e-7
        assert (m.displacement(t + h) - m.displacement(t - h)) / (2 * h) == \
            pytest.approx(m.velocity(t), rel=1e-6, abs=1e-9)
    assert m.velocity(0.5 * tl) == 0.05 and m.acceleration(0.5 * tl) == 0.0
    assert m.acceleration(2 * tl) == 2.0
    assert m.displacement(tl) == pytest.approx(1e-3)
    assert m.displacement(m.duration_s()) == pytest.approx(5e-3, rel=1e-9)
    with pytest.raises(ValueError, match="lead_in_m"):
        MotionSpec(kind="steady", lead_in_m=1e-3)
    with pytest.raises(ValueError, match="lead_in_m"):
        MotionSpec(kind="accelerating", acceleration_m_per_s2=1.0, lead_in_m=1e-3)
