"""Bad input is refused before any computation, naming the field; blow-ups stop the run."""

import math
import warnings

import numpy as np
import pydantic
import pytest

import graindrag as gd
from helpers import D, R, kinetic_growth, poured_bed, sheared_floor_grain


def two_grains(gap=0.1 * D):
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    pos = np.array([[5 * D, 5 * D, 5 * D], [5 * D + 2 * R + gap, 5 * D, 5 * D]])
    return box, pos


@pytest.mark.parametrize(
    "field,value",
    [
        ("stiffness_normal_N_per_m", -1.0),
        ("restitution", 0.0),
        ("restitution", 1.5),
        ("friction", -0.1),
        ("density_kg_per_m3", float("nan")),
    ],
)
def test_bad_material_value_names_field_and_value(field, value):
    args = dict(
        density_kg_per_m3=2500,
        stiffness_normal_N_per_m=800,
        stiffness_tangential_N_per_m=700,
        restitution=0.7,
        friction=0.2,
    )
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
        gd.State(
            np.zeros((3, 3)),
            np.zeros((2, 3)),
            np.zeros((3, 3)),
            np.full(3, R),
            np.ones(3),
            np.zeros(3, int),
        )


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
    sim.engine.v[sim.engine.index_of()[1], 0] = np.nan  # corrupt particle id 1
    with pytest.raises(gd.SimulationBlowUp, match="particle id 1") as e:
        sim.run(10)
    assert e.value.step == 5


def growth(amp):
    """Largest |xi| over the last 50 steps / over the first 10."""
    return amp[-50:].max() / amp[:10].max()


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_time_step_refusal_is_where_a_real_run_grows(integrator):
    """The dt the pair check refuses is where the real law's tangential mode grows: just
    inside the reported limit the run decays, just beyond it grows (measured, section 1
    of docs/verification.md; AB4's limit is its coded scheme's, omega_t dt = 0.581)."""
    sim, _ = sheared_floor_grain(integrator, 1e-6, steps=1, allow=False)
    rep = sim.contact_report
    assert rep["dt_limit_mode"] == "species 0-floor (tangential)"
    dt_limit = rep["dt_limit_s"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(
            gd.ConfigError,
            match=rf"{integrator} stability limit .*floor "
            r"\(tangential\)",
        ):
            sheared_floor_grain(integrator, 1.03 * dt_limit, allow=False)
    _, inside = sheared_floor_grain(integrator, 0.97 * dt_limit, allow=False)
    _, beyond = sheared_floor_grain(integrator, 1.03 * dt_limit)
    assert growth(inside) < 0.1 and growth(beyond) > 10


def test_ab4_tangential_mode_is_stable_where_the_abandoned_model_said_unstable():
    """An AB4-integrated xi (the model this replaced) is unstable above omega_t dt = 0.405
    at this damping; the coded scheme decays at 0.50 and 0.55 and grows at 0.62."""
    from graindrag.integrators import stability_limit

    zeta = gd.damping_ratio(0.7)
    assert stability_limit("ab4", zeta, "normal") < 0.41
    mass = gd.State.spheres(np.zeros((1, 3)), R, [gd.thesis_grain()]).mass_kg[0]
    w_t = math.sqrt(3.5 * 700 / mass)
    for h, stable in ((0.50, True), (0.55, True), (0.62, False)):
        sim, amp = sheared_floor_grain("ab4", h / w_t, allow=h > 0.581)
        assert (growth(amp) < 0.1) if stable else (growth(amp) > 10), (h, growth(amp))


@pytest.fixture(scope="module")
def settled_bed():
    return poured_bed(steps=40000)  # 0.4 s: at rest (kinetic energy ~1e-12 m g d per grain)


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_poured_bed_stays_at_rest_exactly_inside_the_bed_limit(settled_bed, integrator):
    """The bed check's dt limit (its fastest mode, the grains' co-rotation on their
    tangential springs) is where a poured bed of thesis grains, nudged, stops coming to
    rest: at 0.95 x the limit its kinetic energy does not grow in 0.01 s and what is left
    is in slow modes (rms frequency ~0.005-0.07 omega_max: grains rolling on the floor
    keep their nudge, the contact law having no rolling resistance; measured 1e-3 of the
    start in one pour of this bed, 0.8 in another that differs by round-off); at 1.2 x it
    grows over 10-fold in 0.01 s and fills the top mode (rms frequency > 0.2 omega_max).
    The threshold lies within 20 % above the computed limit (the limit is the linearised
    network's, on the safe side).  Measured with Verlet: at 1.05 x the first pour grew
    over 10-fold, the second stayed level for 0.03 s; at 1.1 x the first grew 16-fold in
    0.01 s (rms frequency > 0.25); a third pour (after the grains' rows went onto one set
    of constants, 2026-12-18: the same bed to round-off) grew 2.2-fold at 1.1 x and then
    stayed level to 0.02 s (rms frequency 0.22: the unstable mode local, its growth
    stopped as its contacts open), and 16.3-fold at 1.2 x (rms frequency 0.29).  AB4 at the
    thesis's dt (1.8 x its limit) does not keep the bed at
    rest; Verlet there (0.5 x its limit) does."""
    from graindrag.stability import check_bed

    limit = check_bed(settled_bed, integrator, 1e-6)["dt_limit_s"]
    ke, w = kinetic_growth(settled_bed, integrator, 0.95 * limit)
    assert ke < 1 and w < 0.1
    ke, w = kinetic_growth(settled_bed, integrator, 1.2 * limit)
    assert ke > 10 and w > 0.2
    ke, w = kinetic_growth(settled_bed, integrator, 1e-5)
    if integrator == "ab4":
        assert 1e-5 > 1.6 * limit
        assert ke > 10 and w > 0.2
    else:
        assert 1e-5 < 0.6 * limit
        assert ke < 1 and w < 0.1
