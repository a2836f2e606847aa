"""The contact point of the force-chain output, and the blow-up check between checks."""

import math

import numpy as np
import pytest

import graindrag as gd
from helpers import D, R


def test_contact_point_is_the_middle_of_the_overlap_across_the_periodic_boundary():
    """Grains of radii R and 1.5 R overlapping by delta across x = L: the contact point
    lies r_j - delta/2 from j's centre towards i (by hand), i.e. midway through the lens."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    r_i, r_j, delta = R, 1.5 * R, 0.1 * R
    xj = np.array([0.3 * R, 5 * D, 10 * D])  # near x = 0
    n = np.array([-0.8, 0.6, 0.0])  # from j to i, through x = 0
    xi = xj + (r_i + r_j - delta) * n
    xi[0] += box.length_x_m  # i sits near x = L
    st = gd.State.spheres(np.array([xi, xj]), np.array([r_i, r_j]), [m])
    sim = gd.Simulation(st, box, [m], 1e-6, gravity_m_per_s2=(0, 0, 0))
    c = sim.contact_forces()
    assert len(c["id_i"]) == 1
    i_is_0 = c["id_i"][0] == 0
    centre_j = xj if i_is_0 else xi - [box.length_x_m, 0, 0]
    sign = 1.0 if i_is_0 else -1.0
    expect = centre_j + sign * n * ((r_j if i_is_0 else r_i) - 0.5 * delta)
    point = c["position_m"][0]
    point = point - box.length_x_m * np.floor(point / box.length_x_m) * [1, 0, 0]
    expect = expect - box.length_x_m * np.floor(expect / box.length_x_m) * [1, 0, 0]
    np.testing.assert_allclose(point, expect, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c["normal"][0], sign * n, atol=1e-12)
    # the force of j on i is the spring of the overlap along the normal
    np.testing.assert_allclose(
        c["force_N"][0], sign * n * m.stiffness_normal_N_per_m * delta, rtol=1e-9
    )


@pytest.mark.parametrize("with_floor", [False, True], ids=["grain-grain", "grain-floor"])
def test_overlap_beyond_the_limit_between_two_checks_stops_the_run(with_floor):
    """A hard collision whose overlap exceeds max_overlap_fraction for a few steps and is
    over long before the next check: the check still stops the run, naming the step of
    the largest overlap and the particle (the last step's overlap alone would be zero)."""
    m = gd.thesis_grain(friction=0.0)
    box = gd.Box(length_x_m=40 * D, length_z_m=40 * D, floor=with_floor)
    v0 = 2.0  # m/s: a peak overlap of ~0.1 R against the 0.05 allowed
    c = [20 * D, 10 * D, 20 * D]
    if with_floor:
        pos, vel = [[c[0], R + 0.05 * D, c[2]]], [[0.0, -v0, 0.0]]
    else:
        pos = [[c[0] - R - 0.05 * D, c[1], c[2]], [c[0] + R + 0.05 * D, c[1], c[2]]]
        vel = [[v0 / 2, 0.0, 0.0], [-v0 / 2, 0.0, 0.0]]
    st = gd.State.spheres(np.array(pos), R, [m], velocity_m_per_s=np.array(vel))
    meff = st.mass_kg[0] if with_floor else 0.5 * st.mass_kg[0]
    tc = gd.contact_time(m.stiffness_normal_N_per_m, meff, gd.damping_ratio(m.restitution))
    dt = tc / 40
    sim = gd.Simulation(
        st, box, [m], dt, gravity_m_per_s2=(0, 0, 0), check_every=2000, max_overlap_fraction=0.05
    )
    steps_to_contact = 0.05 * D / v0 / dt
    assert steps_to_contact + 60 < 2000  # the contact is over well before the check
    with pytest.raises(gd.SimulationBlowUp) as e:
        sim.run(2000)
    assert e.value.particle in (0, 1)
    assert steps_to_contact < e.value.step < steps_to_contact + 45
    assert "exceeds max_overlap_fraction 0.05" in str(e.value)
    assert sim.diagnostics()["max_overlap_fraction"] == 0.0 or with_floor
    expected_peak = v0 / math.sqrt(m.stiffness_normal_N_per_m / meff) / R
    assert expected_peak > 0.08
