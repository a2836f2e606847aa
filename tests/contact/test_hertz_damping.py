"""Hertz-Mindlin's ``viscoelastic`` damping (``HertzMindlin(damping="viscoelastic")``,
eta_n = eta_0 m_eff a, a = sqrt(delta R_eff): LAMMPS ``damping viscoelastic``): its
restitution depends on the impact speed, as the Hertz equation with that dashpot says,
integrated here on its own; and a bed under it side by side with LAMMPS."""

import math

import numpy as np
import pytest
from scipy.special import beta

import graindrag as gd
from graindrag.contact_models import HertzMindlin
from helpers import D, R, collide

# a soft glass-like grain (tests/helpers.py's HERTZ, frictionless): E = 5 MPa keeps a 1.2 mm
# grain's Hertz contact at ~1e-5 s
HERTZ = dict(
    density_kg_per_m3=2500.0,
    youngs_modulus_Pa=5e6,
    poisson_ratio=0.3,
    restitution=0.7,
    friction=0.0,
)
# 1/(m s): e from 0.85 (0.02 m/s) to 0.74 (0.5 m/s) grain on grain, 0.76 to 0.59 on the floor
ETA0 = 5e7


def viscoelastic():
    return HertzMindlin(damping="viscoelastic", viscoelastic_eta0_per_m_s=ETA0)


def _rebound(b):
    """Restitution of X'' = -X^(3/2) - b X^(1/2) X' from X = 0, X' = 1, integrated by
    SciPy's adaptive RK45 to 1e-11 until X returns to 0 (the force is not clamped, as
    the engine's by default)."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        d = max(y[0], 0.0)
        return [y[1], -(d**1.5) - b * math.sqrt(d) * y[1]]

    def out(t, y):
        return y[0]

    out.terminal, out.direction = True, -1
    s = solve_ivp(rhs, [0, 1000], [0.0, 1.0], events=out, rtol=1e-11, atol=1e-13, max_step=0.01)
    return -s.y_events[0][0][1]


def viscoelastic_restitution(eta0, e_eff, m_eff, r_eff, v0):
    """e of m x'' = -(4/3) E_eff sqrt(R_eff) x^(3/2) - eta_0 m_eff sqrt(R_eff x) x' at
    impact speed v0: with x = L X, t = (L / v0) T and L = (m_eff v0^2 / K)^(2/5),
    K = (4/3) E_eff sqrt(R_eff), it is the one-parameter equation of ``_rebound`` with
    b = eta_0 sqrt(R_eff) L^(3/2) / v0 (which grows as v0^(1/5): faster impacts lose
    more)."""
    k = 4.0 / 3.0 * e_eff * math.sqrt(r_eff)
    length = (m_eff * v0**2 / k) ** 0.4
    return _rebound(eta0 * math.sqrt(r_eff) * length**1.5 / v0)


def test_the_reference_equation_has_the_analytic_small_damping_limit():
    """For small b the energy lost on the undamped path gives 1 - e = C1 b - C2 b^2 with
    C1 = 2 int_0^x_m sqrt(x (1 - 4/5 x^(5/2))) dx = (4/5) (5/4)^(3/5) B(3/5, 3/2) = 1.15345
    (Schwager and Poeschel's C1, Phys. Rev. E 57, 650 (1998); their C2 = 0.79826): the
    integrator above is right where it can be checked by hand."""
    c1 = 0.8 * 1.25**0.6 * beta(0.6, 1.5)
    assert c1 == pytest.approx(1.15345, abs=1e-5)
    for b in (1e-3, 1e-2):
        assert 1 - _rebound(b) == pytest.approx(c1 * b - 0.79826 * b**2, rel=1e-3)
    assert _rebound(0.0) == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize("with_floor", [False, True], ids=["grain-grain", "grain-floor"])
def test_viscoelastic_restitution_depends_on_speed_as_the_hertz_equation_says(with_floor):
    """Head-on impacts at 0.02 and 0.5 m/s (50 steps a contact): the engine's restitution
    is the integrated equation's at each speed, within 0.5 %; the two differ by 13-22 %
    (the default ``coeff_restitution`` damping gives one e at every speed).  Measured
    (2026-12-25): grain-grain 0.8520 / 0.7398 against 0.8522 / 0.7398 integrated;
    grain-floor 0.7580 / 0.5943 against 0.7587 / 0.5952 (0.09 %, 0.15 %)."""
    mat = gd.Material(**HERTZ)
    m = HERTZ["density_kg_per_m3"] * 4 / 3 * math.pi * R**3
    meff, reff = (m, R) if with_floor else (m / 2, R / 2)
    model = viscoelastic()
    p = model.pack([mat], None, {})[0, 0]
    e_eff = HERTZ["youngs_modulus_Pa"] / (2 * (1 - HERTZ["poisson_ratio"] ** 2))
    got, want = [], []
    for v0 in (0.02, 0.5):
        tc = model.collision_time(p, meff, reff, v0)
        e, _ = collide(mat, "verlet", tc / 50, with_floor, v0=v0, contact_model=model)
        got.append(e)
        want.append(viscoelastic_restitution(ETA0, e_eff, meff, reff, v0))
    assert 0.55 < want[1] < want[0] < 0.9
    assert want[1] / want[0] < 0.9  # a speed dependence well beyond the 1 % tolerance
    assert got == pytest.approx(want, rel=0.005), (got, want)
    assert got[1] / got[0] == pytest.approx(want[1] / want[0], rel=0.005)


@pytest.mark.lammps
@pytest.mark.parametrize("no_attraction", [False, True])
def test_a_viscoelastic_hertz_bed_agrees_with_lammps(tmp_path, no_attraction):
    """196 Hertz-Mindlin grains (friction 0.2) with viscoelastic damping, settled from a
    jittered lattice for 4000 steps and then run 500 more steps in both codes (LAMMPS
    ``pair granular hertz/material ... damping viscoelastic``, the floor ``fix wall/gran
    granular`` with the same law): positions to round-off."""
    from graindrag.lammps import bridge as lammps_bridge

    m = gd.Material(**{**HERTZ, "friction": 0.2})
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(6)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 4)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    st = gd.State.spheres(
        pos,
        R,
        [m],
        velocity_m_per_s=rng.normal(0, 0.05, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    pre = gd.Simulation(
        st, box, [m], 1e-5, contact_model=viscoelastic(), no_attraction=no_attraction
    )
    pre.run(4000)
    st = pre.state
    st.history = None  # a LAMMPS data file carries no pair history: both start without
    sim = gd.Simulation(
        st, box, [m], 1e-5, contact_model=viscoelastic(), no_attraction=no_attraction
    )
    d0 = sim.diagnostics()
    assert d0["contacts"] > 100 and d0["floor_contacts"] > 20  # touching, on the floor
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 500)
    sim.run(500)
    assert np.abs(box.minimum_image(sim.position_m - st.position_m)).max() > 0.01 * D
    dx = np.abs(box.minimum_image(sim.position_m - x_l)).max()
    assert dx < 1e-8 * D, dx / D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-6 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-6 * np.abs(w_l).max()
