"""A prescribed upward gas flow (graindrag.gas, the thesis's future work: a bed fluidised
by gas): the force on a lone grain against the drag laws written out from their papers
(here, and Di Felice's in tests/helpers.py for the fluidised study's test too), a lone
grain's steady rise against the terminal slip those laws give, a fixed bed's pressure
drop against each law summed over its cells and against Ergun's equation at several
superficial velocities, each law's minimum-fluidisation velocity measured from the
floor's load as the gas is raised in steps, and the refusals."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag.errors import ConfigError
from graindrag.gas import GasFlow
from helpers import MU, RHO_F, RHO_P, D, G, R, cache_at, di_felice, poured_bed


def test_di_felice_s_drag_carries_eps_times_the_weight_at_richardson_zaki_s_expansion():
    """The physics behind dividing Di Felice's drag by eps: at low Re a suspension of
    voidage eps is held by U = U_t eps^n (Richardson-Zaki, n = 4.65), and there his drag
    (chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2) -> 3.65 + ...) is eps times the
    buoyant weight, so the total force (drag / eps) carries the weight; at Re -> 0 the
    viscous limit of the total, 0.96 eps^-4.7 Stokes drags, is within 12 % of Ergun's
    150 (1 - eps) / (18 eps^3) at eps = 0.4."""
    from graindrag.gas import force_on_grain

    eps = 0.4
    ergun = 150 * (1 - eps) / (18 * eps**3)
    w = 1e-6  # Re = 8e-5
    stokes = 3 * math.pi * MU * D * w
    total = force_on_grain("di_felice", eps, w, D) / stokes
    assert total == pytest.approx(0.96 * eps**-4.7, rel=0.01)
    assert total == pytest.approx(ergun, rel=0.12)
    # a lone grain (eps -> 1): the isolated sphere's drag C_d = (0.63 + 4.8/sqrt Re)^2
    w = 2.0
    re = RHO_F * D * w / MU
    iso = 0.5 * (0.63 + 4.8 / math.sqrt(re)) ** 2 * RHO_F * math.pi * D**2 / 4 * w**2
    assert force_on_grain("di_felice", 1.0, w, D) == pytest.approx(iso, rel=1e-12)
    assert force_on_grain("ergun_wen_yu", 1.0, w, D) == pytest.approx(
        0.5 * 24 / re * (1 + 0.15 * re**0.687) * RHO_F * math.pi * D**2 / 4 * w**2, rel=1e-12
    )
    # above Re = 1000 Wen-Yu's C_d is 0.44
    w = 20.0
    assert force_on_grain("ergun_wen_yu", 1.0, w, D) == pytest.approx(
        0.5 * 0.44 * RHO_F * math.pi * D**2 / 4 * w**2, rel=1e-12
    )


def gidaspow(eps, w):
    """Ergun's pressure drop per grain (eps < 0.8), Wen & Yu's drag over eps (above)."""
    vp = math.pi / 6 * D**3
    if eps < 0.8:
        dpdl = 150 * (1 - eps) ** 2 * MU * w / (eps**3 * D**2) + 1.75 * RHO_F * (1 - eps) * w**2 / (
            eps**3 * D
        )
        return dpdl * vp / (1 - eps)
    re = RHO_F * D * w / MU
    cd = 24 / re * (1 + 0.15 * re**0.687)
    # Wen-Yu's beta = 3/4 C_d eps (1 - eps) rho_f |u - v| / d eps^-2.65, force beta V_p
    # (u - v) / (1 - eps), over eps for the pressure gradient's share
    slip = w / eps
    beta = 0.75 * cd * eps * (1 - eps) * RHO_F * slip / D * eps**-2.65
    return beta * vp * slip / (1 - eps) / eps


def lone_grain(width_d=12, y_d=6, v=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0), dt=1e-5):
    """One grain in a 12 d_p periodic box with a floor, away from it (a time step longer
    than the floor contact's is allowed: it never touches the floor)."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * D, length_z_m=width_d * D)
    st = gd.State.spheres(
        np.array([[width_d * D / 2, y_d * D, width_d * D / 2]]),
        R,
        [m],
        velocity_m_per_s=np.array([v]),
    )
    return gd.Simulation(st, box, [m], dt, gravity_m_per_s2=gravity, allow_unstable_dt=True)


@pytest.mark.parametrize("law, formula", [("di_felice", di_felice), ("ergun_wen_yu", gidaspow)])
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
    eps = 1 - (math.pi / 6 * D**3) / ((12 * D / n) ** 2 * cell_d * D)
    f = sim.gas_force_N[0]
    assert f[1] == pytest.approx(formula(eps, u), rel=1e-9)
    assert f[0] == 0 and f[2] == 0
    # a grain moving across the flow: the slip is eps (u - v), its direction the force's
    sim = lone_grain(v=(0.3, 0.0, 0.0))
    sim.flow_gas(GasFlow(u, cell_d * D, drag_law=law))
    sim.run(1)
    w = np.array([-eps * 0.3, u, 0.0])
    f = sim.gas_force_N[0]
    assert f == pytest.approx(formula(eps, np.linalg.norm(w)) * w / np.linalg.norm(w), rel=1e-9)


def test_a_lone_grain_rises_at_the_speed_that_leaves_it_its_terminal_slip():
    """With gravity, U = U_t + 0.5 m/s (U_t: the superficial slip at which Di Felice's
    force, written out here, carries the grain's buoyant weight): the grain rises and
    settles at v = (U - U_t) / eps; and with U = 0 the buoyancy is rho_f V_p g."""
    eps = 1 - (math.pi / 6 * D**3) / ((4 * D) ** 2 * 3.9 * D)  # 3 cells of 4 d_p, 3.9 high
    weight = (RHO_P - RHO_F) * G * math.pi / 6 * D**3
    lo, hi = 0.1, 50.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if di_felice(eps, mid) < weight else (lo, mid)
    u_t = 0.5 * (lo + hi)
    assert 5 < u_t < 10  # a 1.2 mm glass grain in air
    still = lone_grain(gravity=(0.0, -G, 0.0), dt=1e-8)  # it has no time to move
    still.flow_gas(GasFlow(0.0, 3.9 * D))
    still.run(1)
    assert still.gas_force_N[0] == pytest.approx(
        [0, RHO_F * math.pi / 6 * D**3 * G, 0], rel=1e-4, abs=1e-15
    )
    sim = lone_grain(y_d=3, gravity=(0.0, -G, 0.0), dt=4e-4)  # 1e-3 of the relaxation time
    sim.flow_gas(GasFlow(u_t + 0.5, 3.9 * D))
    sim.run(10000)  # 4 s, ~9 relaxation times (m / dF/dw ~ U_t / 1.6 g)
    assert sim.velocity_m_per_s[0, 1] == pytest.approx(0.5 / eps, rel=1e-3)


@pytest.fixture(scope="module")
def packed_bed():
    """A 14-layer bed (1,694 grains, 12 x 12 d_p, 10.6 d_p deep) poured and settled; the
    tests copy its state and never step it."""
    return poured_bed(n_layers=14, width_d=12, seed=3, steps=30000)


VP = math.pi / 6 * D**3


def _copy(bed, dt=1e-5, at_rest=False):
    """A Simulation from the bed's state (with its contact springs); ``at_rest``: every
    grain's velocity and spin zeroed."""
    st = bed.state
    if at_rest:
        st = gd.State(
            st.position_m,
            np.zeros_like(st.velocity_m_per_s),
            np.zeros_like(st.omega_rad_per_s),
            st.radius_m,
            st.mass_kg,
            st.species,
            st.driven,
            st.history,
        )
    return gd.Simulation(st, bed.box, [gd.thesis_grain()], dt)


def _bed_size(bed):
    """The bed's grain count N, floor area A, height L and mean voidage 1 - N V_p / (A L),
    with L twice the grains' mean centre height (a uniform bed's; 10.63 d_p here, its
    highest centre at 10.57 d_p)."""
    n, area = len(bed.radius_m), bed.box.length_x_m * bed.box.length_z_m
    height = 2 * bed.position_m[:, 1].mean()
    return n, area, height, 1 - n * VP / (area * height)


def ergun_dp_per_length(eps, u):
    """Ergun (1952): the frictional pressure drop per length of a packed bed of voidage eps
    at the superficial velocity u."""
    return 150 * MU * u * (1 - eps) ** 2 / (eps**3 * D**2) + 1.75 * RHO_F * u**2 * (1 - eps) / (
        eps**3 * D
    )


def _cells(x):
    """The particle-centroid voidage of the cells holding grains, written out here: the
    12 d_p period split into 4 cells of 3 d_p, rows of 3 d_p from the floor; returns each
    cell's voidage and grain count."""
    c = 3 * D
    key = np.floor(x / c).astype(int)
    key[:, [0, 2]] %= 4
    _, counts = np.unique(key, axis=0, return_counts=True)
    return 1 - counts * VP / c**3, counts


LAW_FORMULA = {"ergun_wen_yu": gidaspow, "di_felice": di_felice}


def _in_cells(law, x, u):
    """The law, written out here, summed over the grains at x at their cells' voidages."""
    eps_c, count = _cells(x)
    return sum(k * LAW_FORMULA[law](e, u) for e, k in zip(eps_c, count))


@pytest.mark.slow
@pytest.mark.parametrize(
    "law, at_mean_band, ergun_band",
    [("ergun_wen_yu", (1.0, 1.05), (0.99, 1.05)), ("di_felice", (1.0, 1.12), (0.92, 1.04))],
)
def test_a_fixed_bed_s_pressure_drop_is_its_drag_law_s_and_near_ergun_s(
    packed_bed, law, at_mean_band, ergun_band
):
    """One-way coupling: the gas's momentum balance across the bed gives its frictional
    pressure drop dP = (sum of the gas's forces on the grains - their buoyancy
    N rho_f V_p g) / A (the forces are each law's total force, its drag over eps, with the
    buoyancy added apart; the hydrostatic rho_f g L, 0.15 Pa, is left out of dP).  The
    settled bed held at rest (velocities zeroed, one step of 1e-9 s: no grain moves) at
    U = 0.05, 0.2, 0.8 and 3 m/s (Re = 4 to 238; Ergun's inertial term 11 % to 87 % of
    his whole):

    * dP is the law, written out here, summed over the grains at their cells' voidages
      (binned here), to 1e-9 (measured: 2e-12);
    * dP is 1.016 - 1.033 (Ergun) and 1.068 - 1.080 (Di Felice, steeper in eps) times
      the law at the bed's mean voidage (0.421, L = 10.63 d_p): the 3 d_p cells' spread
      of voidage (sd 0.03) raises the sum more than the half-empty top row lowers it
      (bands 1 - 1.05 and 1 - 1.12);
    * against Ergun's equation at that voidage and height, L dP/L(eps, U): the Ergun law
      gives 1.016 - 1.033 of it (band 0.99 - 1.05), Di Felice's 0.948 - 1.007 (band
      0.92 - 1.04; his formula at the bed's voidage is 0.88 - 0.93 of Ergun's).
    A law with a coefficient 20 % off fails the first at every U, and the others where
    that coefficient's term carries the pressure drop (the kernel perturbed by hand)."""
    n, area, height, eps = _bed_size(packed_bed)
    assert 0.40 < eps < 0.44
    assert _cells(packed_bed.position_m)[0].max() < 0.8  # all on Gidaspow's Ergun branch
    rows = []
    for u in (0.05, 0.2, 0.8, 3.0):
        sim = _copy(packed_bed, dt=1e-9, at_rest=True)
        sim.flow_gas(GasFlow(u, 3 * D, drag_law=law))
        sim.run(1)
        dp = (sim.gas_force_N[:, 1].sum() - n * RHO_F * VP * G) / area
        at_mean = n * LAW_FORMULA[law](eps, u) / area
        ergun = height * ergun_dp_per_length(eps, u)
        rows.append((u, dp / (_in_cells(law, sim.position_m, u) / area), dp / at_mean, dp / ergun))
        if law == "ergun_wen_yu":
            assert at_mean == pytest.approx(ergun, rel=1e-12)
    table = "\n".join(
        "U = %g: dP / in cells %.6f, / law at mean eps %.4f, / Ergun %.4f" % r for r in rows
    )
    for u, in_cells, at_mean, ergun in rows:
        assert in_cells == pytest.approx(1.0, abs=1e-9), table
        assert at_mean_band[0] < at_mean < at_mean_band[1], table
        assert ergun_band[0] < ergun < ergun_band[1], table


def _root(f, lo=1e-3, hi=10.0):
    """The U in (lo, hi) where the increasing f(U) crosses 0 (bisection)."""
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.slow
@pytest.mark.parametrize("law", ["ergun_wen_yu", "di_felice"])
def test_the_floor_unloads_at_the_law_s_minimum_fluidisation_velocity(packed_bed, law):
    """The gas raised in steps through the settled bed, 0.35 (1,000 steps) then 0.7, 0.8,
    ..., 1.2 times the law's U_mf at the bed's mean voidage (the law, written out here,
    carrying a grain's buoyant weight at 0.421: 0.754 m/s for Ergun's, his equation's
    pressure drop balancing (1 - eps)(rho_p - rho_f) g L; 0.790 for Di Felice's), 2,000
    steps each: the floor's load (its contact force on the grains over their weight, the
    mean of 20 samples over each stage's last 1,000 steps) falls on the fixed-bed
    branch, 0.39 / 0.27 / 0.12 (Ergun) and 0.38 / 0.22 / 0.09 (Di Felice) at 0.7 / 0.8 /
    0.9, and 1 - load fitted there by a f + b f^2 reaches zero at 0.976 (Ergun) and 0.956
    (Di Felice) of the law's U_mf at the mean voidage (band +- 7 %), 0.990 and 0.996 of
    the U at which the law summed over the settled bed's cells (as in the fixed-bed
    test: 2 % and 7 % more than at the mean voidage) carries its buoyant weight (band
    +- 3 %).  From the first stage past it the floor carries under 6 % (2 - 4 %: the
    grains of the bottom row of cells, looser at the floor, feel less and rest there)
    and the bed rises (its mean height by 0.55 and 0.47 d_p at 1.2 U_mf).  The kernel's
    law perturbed by hand (20 % on a coefficient) puts the zero outside one band or
    both."""
    n, _, _, eps = _bed_size(packed_bed)
    formula = LAW_FORMULA[law]
    buoyant = (RHO_P - RHO_F) * G * VP
    u_mf = _root(lambda u: formula(eps, u) - buoyant)
    u_cells = _root(lambda u: _in_cells(law, packed_bed.position_m, u) - n * buoyant)
    assert 0.6 < u_mf < 0.9  # 1.2 mm glass beads in air
    sim = _copy(packed_bed)
    weight = sim.mass_kg.sum() * G
    y0 = sim.position_m[:, 1].mean()
    sim.flow_gas(GasFlow(0.35 * u_mf, 3 * D, drag_law=law))
    sim.run(1000)
    fracs, loads = np.array([0.7, 0.8, 0.9, 1.0, 1.1, 1.2]), []
    for f in fracs:
        sim.flow_gas(GasFlow(f * u_mf, 3 * D, drag_law=law))
        sim.run(1000)
        samples = []
        for _ in range(20):
            sim.run(50)
            samples.append(sim.floor_force_N[:, 1].sum() / weight)
        loads.append(float(np.mean(samples)))
    loads = np.array(loads)
    loaded = loads > 0.06
    assert loaded[:2].all() and np.all(np.diff(loads[loaded]) < 0), loads
    # the fixed-bed branch, 1 - load = a f + b f^2 (Ergun's form), to where it reaches 0
    a, b = np.linalg.lstsq(np.c_[fracs[loaded], fracs[loaded] ** 2], 1 - loads[loaded], rcond=None)[
        0
    ]
    measured = (-a + math.sqrt(a * a + 4 * b)) / (2 * b)
    note = (
        f"loads {np.round(loads, 4)}: U_mf {measured:.4f} x {u_mf:.4f} m/s "
        f"(in cells: {u_cells / u_mf:.4f} x)"
    )
    assert measured == pytest.approx(1.0, abs=0.07), note
    assert measured * u_mf == pytest.approx(u_cells, rel=0.03), note
    # fluidised: the floor unloaded from the first stage past it, and the bed expanded
    assert (fracs > measured).sum() >= 2 and np.all(loads[fracs > measured] < 0.06), note
    assert sim.position_m[:, 1].mean() > y0 + 0.3 * D, note


def test_a_gas_flow_is_refused_clearly_where_it_cannot_run():
    with pytest.raises(ConfigError, match="gas.superficial_velocity_m_per_s"):
        GasFlow(-1.0, 3 * D)
    with pytest.raises(ConfigError, match="gas.drag_law"):
        GasFlow(1.0, 3 * D, drag_law="stokes")
    with pytest.raises(ConfigError, match="gas.cell_size_m"):
        GasFlow(1.0, 0.0)


def test_a_vertical_run_in_a_gas_flow_is_refused_naming_the_field():
    """The intruder feels no gas force: the gas's pressure force on it, about
    V_I (1 - eps)(rho_p - rho_f) g near U_mf, would be missing from a vertical run's
    recorded resistance (a horizontal run's drag, along x, has no share of it), so a
    scenario with [gas] and a vertical motion is refused in one line naming
    gas.superficial_velocity_m_per_s; without the gas it is accepted."""
    from graindrag.scenario import preset

    vertical = preset("tiny").with_changes(motion={"kind": "vertical", "velocity_m_per_s": 0.1})
    assert not vertical.gas.on
    with pytest.raises(
        ConfigError,
        match=r"^gas\.superficial_velocity_m_per_s: the "
        r"intruder feels no gas force.*horizontal motion \(got 0\.3\)$",
    ):
        vertical.with_changes(gas={"superficial_velocity_m_per_s": 0.3})
    assert preset("tiny").with_changes(gas={"superficial_velocity_m_per_s": 0.3}).gas.on


@pytest.mark.slow
def test_a_scenario_with_a_gas_flow_runs_and_reports_its_u_over_u_mf(tmp_path):
    """[gas] in a scenario: the run's report carries U, the law's and Ergun's U_mf at the
    bed's bulk packing and U / U_mf; the LAMMPS backend refuses it in one line, naming the
    field; the CUDA engine takes it (tests/engine/test_gpu_backend.py runs it)."""
    import json

    from graindrag import experiment
    from graindrag.lammps import backend as lammps_backend
    from graindrag.scenario import Scenario, preset

    sc = preset("tiny").with_changes(
        bed={"length_x_m": 12 * D, "length_z_m": 12 * D, "height_m": 10 * D},
        intruder={"diameter_m": 2.0 * D, "depth_m": 4 * D, "insertion": "delete"},
        motion={"velocity_m_per_s": 0.1, "travel_m": 0.5 * D, "settle_time_s": 0.001},
        gas={"superficial_velocity_m_per_s": 0.3, "flow_time_s": 0.002},
    )
    with cache_at(tmp_path):
        res = experiment.run(sc)
    rep = json.loads(res.dataset.attrs["run_report"])["gas"]
    assert rep["superficial_velocity_m_per_s"] == 0.3 and rep["drag_law"] == "di_felice"
    assert 0.35 < rep["bulk_voidage"] < 0.45
    # the law's U_mf is where the test's own Di Felice force carries a grain's weight
    weight = (RHO_P - RHO_F) * G * math.pi / 6 * D**3
    assert di_felice(rep["bulk_voidage"], rep["u_mf_law_m_per_s"]) == pytest.approx(
        weight, rel=1e-6
    )
    assert 0.3 < rep["u_mf_ergun_m_per_s"] < 1.5
    # the gas acted: at U = 0.3 m/s it carried part of the bed's weight at the start
    assert 0.1 < rep["weight_carried_fraction"] < 0.9
    with pytest.raises(ConfigError, match="gas.superficial_velocity_m_per_s"):
        lammps_backend.prepare(sc, tmp_path / "lmp")
    on_cuda = Scenario.model_validate(
        {**sc.model_dump(), "numerics": {**sc.model_dump()["numerics"], "device": "cuda"}}
    )
    assert on_cuda.gas.on and on_cuda.numerics.device == "cuda"
