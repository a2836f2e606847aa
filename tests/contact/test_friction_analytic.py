"""Coulomb friction and rolling against closed-form results (thesis Eqns 3.3-3.5)."""

import math

import numpy as np
import pytest

import graindrag as gd
from helpers import D, R, impact


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_oblique_elastic_impact_in_gross_sliding(integrator):
    """e = 1: normal impulse 2 m v_n; sliding throughout since v_t > 7 mu v_n."""
    mat = gd.Material(
        density_kg_per_m3=2500,
        stiffness_normal_N_per_m=800,
        stiffness_tangential_N_per_m=700,
        restitution=1.0,
        friction=0.2,
    )
    v_n, v_t, mu = 0.1, 0.5, 0.2
    v, w = impact(mat, v_n, v_t, False, integrator)
    assert v[0] == pytest.approx(v_t - 2 * mu * v_n, rel=0.02)
    assert w[2] == pytest.approx(-2.5 * 2 * mu * v_n / R, rel=0.02)
    assert abs(v[2]) < 1e-12 and abs(w[0]) < 1e-9 and abs(w[1]) < 1e-9


def test_oblique_damped_impact_in_gross_sliding(grain):
    """e = 0.7, no attraction: the tangential impulse is mu times the normal impulse."""
    v_n, v_t, mu = 0.1, 0.5, grain.friction
    v, w = impact(grain, v_n, v_t, True, "verlet")
    j_n = v[1] + v_n  # normal impulse per unit mass, measured
    assert v[0] == pytest.approx(v_t - mu * j_n, rel=0.02)
    assert w[2] == pytest.approx(-2.5 * mu * j_n / R, rel=0.02)


def slope_acceleration(theta_deg, friction, integrator, t_end=0.06):
    mat = gd.thesis_grain(friction=friction)
    g = 9.81
    th = math.radians(theta_deg)
    box = gd.Box(length_x_m=40 * D, length_z_m=40 * D)
    m = mat.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    y_eq = R - m * g * math.cos(th) / mat.stiffness_normal_N_per_m
    st = gd.State.spheres(np.array([[20 * D, y_eq, 20 * D]]), R, [mat])
    sim = gd.Simulation(
        st,
        box,
        [mat],
        1e-5,
        integrator=integrator,
        gravity_m_per_s2=(g * math.sin(th), -g * math.cos(th), 0.0),
    )
    ts, vs = [], []
    for _ in range(int(t_end / 1e-5)):
        sim.step()
        ts.append(sim.time_s)
        vs.append(sim.velocity_m_per_s[0, 0])
    ts, vs = np.array(ts), np.array(vs)
    late = ts > 0.3 * t_end
    slope = np.polyfit(ts[late], vs[late], 1)[0]
    spin = sim.omega_rad_per_s[0, 2]
    return slope, spin, sim.velocity_m_per_s[0, 0]


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_sphere_rolls_without_slipping_below_critical_angle(integrator):
    theta, mu = 15.0, 0.2  # tan 15 deg = 0.27 < 3.5 mu = 0.7
    a, spin, v = slope_acceleration(theta, mu, integrator)
    assert a == pytest.approx(5 / 7 * 9.81 * math.sin(math.radians(theta)), rel=0.01)
    assert spin * R == pytest.approx(-v, rel=0.01)  # rolling: omega R = -v


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_sphere_slides_above_critical_angle(integrator):
    theta, mu = 40.0, 0.2  # tan 40 deg = 0.84 > 0.7
    a, spin, v = slope_acceleration(theta, mu, integrator)
    th = math.radians(theta)
    assert a == pytest.approx(9.81 * (math.sin(th) - mu * math.cos(th)), rel=0.01)
    assert abs(spin * R) < 0.9 * abs(v)  # slipping
