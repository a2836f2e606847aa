"""Binary normal collisions against the damped linear oscillator (thesis Eqn 3.2)."""

import math

import numpy as np
import pytest

import graindrag as gd
from conftest import D, R, two_body_dt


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


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
@pytest.mark.parametrize("with_floor", [False, True], ids=["grain-grain", "grain-floor"])
def test_restitution_and_contact_time_match_damped_oscillator(grain, integrator, with_floor):
    m = grain.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    meff = m if with_floor else m / 2
    zeta = gd.damping_ratio(grain.restitution)
    tc = gd.contact_time(grain.stiffness_normal_N_per_m, meff, zeta)
    e, t = collide(grain, integrator, two_body_dt(grain, meff), with_floor)
    assert e == pytest.approx(grain.restitution, rel=0.01)
    assert t == pytest.approx(tc, rel=0.01)


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_thesis_time_step_drift_is_recorded_and_small(grain, integrator):
    """At the thesis's dt = 1e-5 s (about 12 steps per contact): record the drift.

    The figures are printed (pytest -s) and written up in docs/verification.md; the
    bound asserted here is the one stated there.
    """
    m = grain.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    zeta = gd.damping_ratio(grain.restitution)
    tc = gd.contact_time(grain.stiffness_normal_N_per_m, m / 2, zeta)
    # head-on: friction 0 so that the check looks at the normal mode only
    e, t = collide(grain.model_copy(update={"friction": 0.0}), integrator, 1e-5, with_floor=False)
    de, dtc = e / grain.restitution - 1, t / tc - 1
    print(f"{integrator} at dt = 1e-5 s: restitution {de:+.2%}, contact time {dtc:+.2%}")
    assert abs(de) < 0.03 and abs(dtc) < 0.03


@pytest.mark.parametrize("restitution, clamped_e", [(0.7, 0.718), (0.2, 0.325)])
def test_force_clamp_raises_restitution_as_the_clamped_oscillator_says(
    grain, restitution, clamped_e
):
    """With F_n >= 0 the bodies leave when the force vanishes, before the overlap closes:
    e = exp(-zeta/sqrt(1-zeta^2) atan2(2 zeta sqrt(1-zeta^2), 2 zeta^2 - 1)) (0.718 for
    0.7, 0.325 for 0.2); ``clamp_damping='restitution'`` re-solves zeta for the target e."""
    mat = grain.model_copy(update={"restitution": restitution, "friction": 0.0})
    m = mat.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    dt = two_body_dt(mat, m / 2, fraction=200)
    zeta = gd.damping_ratio(restitution)
    assert gd.clamped_restitution(zeta) == pytest.approx(clamped_e, abs=5e-4)
    e_clamp, _ = collide(mat, "verlet", dt, with_floor=False, no_attraction=True)
    assert e_clamp == pytest.approx(gd.clamped_restitution(zeta), rel=0.005)
    e_free, _ = collide(mat, "verlet", dt, with_floor=False)
    assert e_free == pytest.approx(restitution, rel=0.005)
    e_fixed, _ = collide(
        mat, "verlet", dt, with_floor=False, no_attraction=True, clamp_damping="restitution"
    )
    assert e_fixed == pytest.approx(restitution, rel=0.005)
    with pytest.raises(gd.ConfigError, match="below exp"):  # no zeta reaches e < e^-2
        gd.damping_ratio(0.1, clamped=True)
