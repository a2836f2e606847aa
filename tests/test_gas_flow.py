"""A prescribed upward gas flow (graindrag.gas, the thesis's future work: a bed fluidised
by gas): the force on a lone grain against the drag laws written out here from their
papers, a lone grain's steady rise against the terminal slip those laws give, and a
packed bed's minimum-fluidisation velocity, measured from the load left on the floor,
against Ergun's equation."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError
from graindrag.gas import GasFlow, ergun_minimum_fluidisation
from conftest import D, R, poured_bed

RHO_P = 2500.0
RHO_F, MU = 1.204, 1.825e-5   # air at 20 C
G = STANDARD_GRAVITY_M_PER_S2  # graindrag's g (the thesis's 9.81)


def di_felice(eps, w):
    """Di Felice (1994): the drag F_d = 1/2 C_d rho_f (pi d^2/4) w^2 eps^-chi (w the
    superficial slip), which in a uniform suspension balances eps times the buoyant
    weight (chi from Richardson-Zaki's n - 1); graindrag applies the total force,
    drag and the pressure gradient's share, F_d / eps."""
    re = RHO_F * D * w / MU
    cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
    chi = 3.7 - 0.65 * math.exp(-(1.5 - math.log10(re)) ** 2 / 2)
    return 0.5 * cd * RHO_F * math.pi * D ** 2 / 4 * w ** 2 * eps ** -chi / eps


def test_di_felice_s_drag_carries_eps_times_the_weight_at_richardson_zaki_s_expansion():
    """The physics behind dividing Di Felice's drag by eps: at low Re a suspension of
    voidage eps is held by U = U_t eps^n (Richardson-Zaki, n = 4.65), and there his drag
    (chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2) -> 3.65 + ...) is eps times the
    buoyant weight, so the total force (drag / eps) carries the weight; at Re -> 0 the
    viscous limit of the total, 0.96 eps^-4.7 Stokes drags, is within 12 % of Ergun's
    150 (1 - eps) / (18 eps^3) at eps = 0.4."""
    from graindrag.gas import force_on_grain

    eps = 0.4
    ergun = 150 * (1 - eps) / (18 * eps ** 3)
    w = 1e-6   # Re = 8e-5
    stokes = 3 * math.pi * MU * D * w
    total = force_on_grain("di_felice", eps, w, D) / stokes
    assert total == pytest.approx(0.96 * eps ** -4.7, rel=0.01)
    assert total == pytest.approx(ergun, rel=0.12)
    # a lone grain (eps -> 1): the isolated sphere's drag C_d = (0.63 + 4.8/sqrt Re)^2
    w = 2.0
    re = RHO_F * D * w / MU
    iso = 0.5 * (0.63 + 4.8 / math.sqrt(re)) ** 2 * RHO_F * math.pi * D ** 2 / 4 * w ** 2
    assert force_on_grain("di_felice", 1.0, w, D) == pytest.approx(iso, rel=1e-12)
    assert force_on_grain("ergun_wen_yu", 1.0, w, D) == pytest.approx(
        0.5 * 24 / re * (1 + 0.15 * re ** 0.687) * RHO_F * math.pi * D ** 2 / 4 * w ** 2,
        rel=1e-12)
    # above Re = 1000 Wen-Yu's C_d is 0.44
    w = 20.0
    assert force_on_grain("ergun_wen_yu", 1.0, w, D) == pytest.approx(
        0.5 * 0.44 * RHO_F * math.pi * D ** 2 / 4 * w ** 2, rel=1e-12)


def gidaspow(eps, w):
    """Ergun's pressure drop per grain (eps < 0.8), Wen & Yu's drag over eps (above)."""
    vp = math.pi / 6 * D ** 3
    if eps < 0.8:
        dpdl = 150 * (1 - eps) ** 2 * MU * w / (eps ** 3 * D ** 2) \
            + 1.75 * RHO_F * (1 - eps) * w ** 2 / (eps ** 3 * D)
        return dpdl * vp / (1 - eps)
    re = RHO_F * D * w / MU
    cd = 24 / re * (1 + 0.15 * re ** 0.687)
    # Wen-Yu's beta = 3/4 C_d eps (1 - eps) rho_f |u - v| / d eps^-2.65, force beta V_p
    # (u - v) / (1 - eps), over eps for the pressure gradient's share
    slip = w / eps
    beta = 0.75 * cd * eps * (1 - eps) * RHO_F * slip / D * eps ** -2.65
    return beta * vp * slip / (1 - eps) / eps


def lone_grain(width_d=12, y_d=6, v=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0), dt=1e-5):
    """One grain in a 12 d_p periodic box with a floor, away from it (a time step longer
    than the floor contact's is allowed: it never touches the floor)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * D, length_z_m=width_d * D)
    st = gd.State.spheres(np.array([[width_d * D / 2, y_d * D, width_d * D / 2]]), R, [m],
                          velocity_m_per_s=np.array([v]))
    return gd.Simulation(st, box, [m], dt, gravity_m_per_s2=gravity, allow_unstable_dt=True)


@pytest.mark.parametrize("law, formula", [("di_felice", di_felice),
                                          ("ergun_wen_yu", gidaspow)])
@pytest.mark.parametrize("cell_d", [1.25, 2.9])
def test_the_gas_force_on_a_lone_grain_is_its_drag_law(law, formula, cell_d):
    """No gravity, the grain at rest: the force after one step is the law at the
    superficial slip U and the voidage of its cell, 1 - V_p / V_cell (the 12 d_p period
    split into whole cells, cell_d high: 9 of 1.33 d_p give eps = 0.76, Ergun's branch;
    4 of 3 d_p 0.98, Wen-Yu's)."""
    sim = lone_grain()
    u = 0.7
    sim.flow_gas(GasFlow(u, cell_d * D, drag_law=law))
    sim.run(1)
    n = {1.25: 9, 2.9: 4}[cell_d]
    eps = 1 - (math.pi / 6 * D ** 3) / ((12 * D / n) ** 2 * cell_d * D)
    f = sim.gas_force_N[0]
    assert f[1] == pytest.approx(formula(eps, u), rel=1e-9)
    assert f[0] == 0 and f[2] == 0
    # a grain moving across the flow: the slip is eps (u - v), its direction the force's
    sim = lone_grain(v=(0.3, 0.0, 0.0))
    sim.flow_gas(GasFlow(u, cell_d * D, drag_law=law))
    sim.run(1)
    w = np.array([-eps * 0.3, u, 0.0])
    f = sim.gas_force_N[0]
    assert f == pytest.approx(formula(eps, np.linalg.norm(w)) * w / np.linalg.norm(w),
                              rel=1e-9)


def test_a_lone_grain_rises_at_the_speed_that_leaves_it_its_terminal_slip():
    """With gravity, U = U_t + 0.5 m/s (U_t: the superficial slip at which Di Felice's
    force, written out here, carries the grain's buoyant weight): the grain rises and
    settles at v = (U - U_t) / eps; and with U = 0 the buoyancy is rho_f V_p g."""
    eps = 1 - (math.pi / 6 * D ** 3) / ((4 * D) ** 2 * 3.9 * D)  # 3 cells of 4 d_p, 3.9 high
    weight = (RHO_P - RHO_F) * G * math.pi / 6 * D ** 3
    lo, hi = 0.1, 50.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if di_felice(eps, mid) < weight else (lo, mid)
    u_t = 0.5 * (lo + hi)
    assert 5 < u_t < 10   # a 1.2 mm glass grain in air
    still = lone_grain(gravity=(0.0, -G, 0.0), dt=1e-8)  # it has no time to move
    still.flow_gas(GasFlow(0.0, 3.9 * D))
    still.run(1)
    assert still.gas_force_N[0] == pytest.approx([0, RHO_F * math.pi / 6 * D ** 3 * G, 0],
                                                 rel=1e-4, abs=1e-15)
    sim = lone_grain(y_d=3, gravity=(0.0, -G, 0.0), dt=4e-4)  # 1e-3 of the relaxation time
    sim.flow_gas(GasFlow(u_t + 0.5, 3.9 * D))
    sim.run(10000)  # 4 s, ~9 relaxation times (m / dF/dw ~ U_t / 1.6 g)
    assert sim.velocity_m_per_s[0, 1] == pytest.approx(0.5 / eps, rel=1e-3)


@pytest.fixture(scope="module")
def packed_bed():
    return poured_bed(n_layers=14, width_d=12, seed=3, steps=30000)


def _carried(sim, u, law, steps=3000):
    """Fraction of the bed's weight the gas carries at U: 1 - floor load / weight (the
    mean over the last third of the run), and (floor + gas) / weight."""
    weight = sim.mass_kg.sum() * G
    sim.flow_gas(GasFlow(u, 3 * D, drag_law=law))
    floor, gas = [], []
    sim.run(2 * steps // 3)
    for _ in range(10):
        sim.run(steps // 30)
        floor.append(sim.floor_force_N[:, 1].sum())
        gas.append(sim.gas_force_N[:, 1].sum())
    return 1 - np.mean(floor) / weight, (np.mean(floor) + np.mean(gas)) / weight


def test_a_packed_bed_is_carried_at_ergun_s_velocity_and_fluidises_above_it(packed_bed):
    """A 14-layer bed (10.6 d_p deep, 1,694 grains) held by its floor: the floor's load
    and the gas's force together carry the weight (momentum balance); the fraction the
    gas carries at U = 0.4 and 0.8 U_mf(Ergun), fitted by a U + b U^2 (Ergun's form) and
    extrapolated, reaches 1 within 10 % of Ergun's U_mf at the bed's bulk voidage with
    the Ergun law, and within 10 % of Di Felice's own U_mf with his (both laws within
    15 % of each other); at 1.3 U_mf (Ergun law) the bed leaves its floor and expands."""
    sim = packed_bed
    y = sim.position_m[:, 1]
    top = y.max()
    inner = (y > 3 * D) & (y < top - 3 * D)
    phi = inner.sum() * math.pi / 6 * D ** 3 / (sim.box.length_x_m * sim.box.length_z_m
                                                 * (top - 6 * D))
    assert 0.57 < phi < 0.63
    u_e = ergun_minimum_fluidisation(1 - phi, D, RHO_P)
    assert 0.3 < u_e < 1.5   # ~0.7 m/s for 1.2 mm glass beads in air
    measured = {}
    for law in ("ergun_wen_yu", "di_felice"):
        pts = []
        for frac in (0.4, 0.8):
            c, balance = _carried(sim, frac * u_e, law)
            assert balance == pytest.approx(1.0, abs=0.03), (law, frac)
            pts.append((frac * u_e, c))
        (u1, c1), (u2, c2) = pts
        a, b = np.linalg.solve([[u1, u1 * u1], [u2, u2 * u2]], [c1, c2])
        measured[law] = (-a + math.sqrt(a * a + 4 * b)) / (2 * b)
        sim.flow_gas(None)
        sim.run(1000)
    assert measured["ergun_wen_yu"] == pytest.approx(u_e, rel=0.10)
    from graindrag.gas import minimum_fluidisation

    assert measured["di_felice"] == pytest.approx(
        minimum_fluidisation("di_felice", 1 - phi, D, RHO_P), rel=0.10)
    assert measured["di_felice"] == pytest.approx(measured["ergun_wen_yu"], rel=0.15)
    # above U_mf: the floor carries (almost) nothing and the bed rises
    y0 = sim.position_m[:, 1].mean()
    c, _ = _carried(sim, 1.3 * u_e, "ergun_wen_yu", steps=3000)
    assert c > 0.9
    assert sim.position_m[:, 1].mean() > y0 + 0.05 * D


def test_a_gas_flow_is_refused_clearly_where_it_cannot_run():
    with pytest.raises(ConfigError, match="gas.superficial_velocity_m_per_s"):
        GasFlow(-1.0, 3 * D)
    with pytest.raises(ConfigError, match="gas.drag_law"):
        GasFlow(1.0, 3 * D, drag_law="stokes")
    with pytest.raises(ConfigError, match="gas.cell_size_m"):
        GasFlow(1.0, 0.0)


def test_a_scenario_with_a_gas_flow_runs_and_reports_its_u_over_u_mf(tmp_path):
    """[gas] in a scenario: the run's report carries U, the law's and Ergun's U_mf at the
    bed's bulk packing and U / U_mf; the LAMMPS backend refuses it in one line, naming the
    field; the CUDA engine takes it (tests/test_gpu_backend.py runs it)."""
    import json

    from conftest import cache_at
    from graindrag import experiment, lammps_backend
    from graindrag.scenario import Scenario, preset

    sc = preset("tiny").with_changes(
        bed={"length_x_m": 12 * D, "length_z_m": 12 * D, "height_m": 10 * D},
        intruder={"diameter_m": 2.0 * D, "depth_m": 4 * D, "insertion": "delete"},
        motion={"velocity_m_per_s": 0.1, "travel_m": 0.5 * D, "settle_time_s": 0.001},
        gas={"superficial_velocity_m_per_s": 0.3, "flow_time_s": 0.002})
    with cache_at(tmp_path):
        res = experiment.run(sc)
    rep = json.loads(res.dataset.attrs["run_report"])["gas"]
    assert rep["superficial_velocity_m_per_s"] == 0.3 and rep["drag_law"] == "di_felice"
    assert 0.35 < rep["bulk_voidage"] < 0.45
    # the law's U_mf is where the test's own Di Felice force carries a grain's weight
    weight = (RHO_P - RHO_F) * G * math.pi / 6 * D ** 3
    assert di_felice(rep["bulk_voidage"], rep["u_mf_law_m_per_s"]) == pytest.approx(
        weight, rel=1e-6)
    assert 0.3 < rep["u_mf_ergun_m_per_s"] < 1.5
    # the gas acted: at U = 0.3 m/s it carried part of the bed's weight at the start
    assert 0.1 < rep["weight_carried_fraction"] < 0.9
    with pytest.raises(ConfigError, match="gas.superficial_velocity_m_per_s"):
        lammps_backend.prepare(sc, tmp_path / "lmp")
    on_cuda = Scenario.model_validate({**sc.model_dump(), "numerics": {
        **sc.model_dump()["numerics"], "device": "cuda"}})
    assert on_cuda.gas.on and on_cuda.numerics.device == "cuda"
