"""Binary normal collisions against the damped linear oscillator (thesis Eqn 3.2)."""

import math

import pytest

import graindrag as gd
from helpers import R, collide, two_body_dt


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
