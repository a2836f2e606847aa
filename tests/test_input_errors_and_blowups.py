"""Bad input is refused before any computation, naming the field; blow-ups stop the run."""

import math
import warnings

import numpy as np
import pydantic
import pytest

import graindrag as gd
from conftest import D, R


def two_grains(gap=0.1 * D):
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    pos = np.array([[5 * D, 5 * D, 5 * D], [5 * D + 2 * R + gap, 5 * D, 5 * D]])
    return box, pos


@pytest.mark.parametrize("field,value", [("stiffness_normal_N_per_m", -1.0),
                                         ("restitution", 0.0), ("restitution", 1.5),
                                         ("friction", -0.1), ("density_kg_per_m3", float("nan"))])
def test_bad_material_value_names_field_and_value(field, value):
    args = dict(density_kg_per_m3=2500, stiffness_normal_N_per_m=800,
                stiffness_tangential_N_per_m=700, restitution=0.7, friction=0.2)
    args[field] = value
    with pytest.raises(pydantic.ValidationError) as e:
        gd.Material(**args)
    assert field in str(e.value) and str(value) in str(e.value)


def test_unknown_material_key_is_an_error():
    with pytest.raises(pydantic.ValidationError, match="frictoin"):
        gd.thesis_grain(frictoin=0.3)


def test_material_is_frozen():
    m = gd.thesis_grain()
    with pytest.raises(pydantic.ValidationError):
        m.friction = 0.5


def test_state_shape_mismatch_names_field():
    with pytest.raises(gd.ConfigError, match="velocity_m_per_s"):
        gd.State(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 3)), np.full(3, R),
                 np.ones(3), np.zeros(3, int))


def test_time_step_beyond_stability_limit_is_refused():
    box, pos = two_grains()
    m = gd.thesis_grain()
    st = gd.State.spheres(pos, R, [m])
    mass = st.mass_kg[0]
    omega0 = math.sqrt(800 / (mass / 2))
    with pytest.raises(gd.ConfigError, match=r"dt_s = 7\.89.*verlet stability limit"):
        gd.Simulation(st, box, [m], 2.1 / omega0)
    with pytest.raises(gd.ConfigError, match="ab4 stability limit"):
        gd.Simulation(st, box, [m], 0.5 / omega0, integrator="ab4")


def test_coarse_time_step_warns_about_contact_resolution():
    box, pos = two_grains()
    m = gd.thesis_grain()
    st = gd.State.spheres(pos, R, [m])
    with pytest.warns(UserWarning, match=r"steps \(< 10\)"):
        gd.Simulation(st, box, [m], 1.5e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gd.Simulation(st, box, [m], 1e-5)  # thesis dt: ~11.9 steps per contact


def test_box_too_narrow_for_contact_reach_is_refused():
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=1.5 * D, length_z_m=20 * D)
    st = gd.State.spheres(np.array([[0.5 * D, 5 * D, 5 * D]]), R, [m])
    with pytest.raises(gd.ConfigError, match="box.length_x_m"):
        gd.Simulation(st, box, [m], 1e-5)


def test_runaway_overlap_stops_with_step_and_particle():
    box, pos = two_grains(gap=-0.3 * D)  # 60 % of a radius overlapping
    m = gd.thesis_grain()
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=np.array([[1.0, 0, 0], [-1.0, 0, 0]]))
    sim = gd.Simulation(st, box, [m], 1e-5, check_every=1)
    with pytest.raises(gd.SimulationBlowUp) as e:
        sim.run(10)
    assert e.value.step == 1 and e.value.particle in (0, 1)
    assert "overlap" in str(e.value)


def test_non_finite_velocity_stops_with_step_and_particle():
    box, pos = two_grains()
    m = gd.thesis_grain()
    sim = gd.Simulation(gd.State.spheres(pos, R, [m]), box, [m], 1e-5, check_every=5)
    sim.run(3)
    sim.v[sim._index_of()[1], 0] = np.nan  # corrupt particle id 1
    with pytest.raises(gd.SimulationBlowUp, match="particle id 1") as e:
        sim.run(10)
    assert e.value.step == 5


def sheared_pair(integrator, dt, allow=False):
    """A compressed periodic row of 4 grains (no gravity), its grains nudged sideways.

    Every grain keeps two contacts, so the tangential spring-and-spin mode of the
    grain pairs is excited and stays excited.
    """
    m = gd.thesis_grain()
    pitch = 2 * R - 0.02 * R
    box = gd.Box(length_x_m=4 * pitch, length_z_m=20 * D, floor=False)
    pos = np.array([[(k + 0.5) * pitch, 5 * D, 5 * D] for k in range(4)])
    rng = np.random.default_rng(0)
    vel = np.column_stack([np.zeros(4), rng.normal(0, 1e-4, (4, 2))])
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=vel,
                          omega_rad_per_s=rng.normal(0, 0.1, (4, 3)))
    return gd.Simulation(st, box, [m], dt, gravity_m_per_s2=(0, 0, 0), integrator=integrator,
                         allow_unstable_dt=allow, max_overlap_fraction=1.0)


def test_ab4_at_thesis_time_step_is_refused_for_the_tangential_mode():
    """omega_t / omega_n = sqrt(3.5 kt / kn) = 1.75: AB4 at 1e-5 s is unstable (0.47 > 0.41)."""
    with pytest.raises(gd.ConfigError, match=r"ab4 stability limit .* \(tangential\)"):
        sheared_pair("ab4", 1e-5)
    sheared_pair("ab4", 8e-6)        # inside the limit
    sheared_pair("verlet", 1e-5)     # Verlet's limit is 4x wider


def test_bed_settles_with_verlet_but_not_with_ab4_at_the_thesis_time_step():
    """Measured, and the reason the presets use velocity Verlet (docs/verification.md)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=6 * D, length_z_m=6 * D)
    rng = np.random.default_rng(0)
    pos = gd.cubic_lattice(box, R, 1.05 * D, 6)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.02, pos.shape))

    def ke_after(integrator, dt, t_end=0.6):
        sim = gd.Simulation(st, box, [m], dt, integrator=integrator, allow_unstable_dt=True,
                            max_overlap_fraction=1.0)
        sim.run(int(t_end / dt))
        return sim.diagnostics()["kinetic_translational_J"] / sim.n / (st.mass_kg[0] * 9.81 * D)

    assert ke_after("verlet", 1e-5) < 1e-6
    assert ke_after("ab4", 1e-5) > 1e-5
