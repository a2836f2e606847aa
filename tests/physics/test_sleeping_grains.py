"""Sleeping grains (``graindrag.sleep``, issue 38): zero thresholds change nothing; a bed at
rest falls asleep and still weighs its weight on the floor; a grain dropped onto a
sleeping bed wakes it and bounces as on the bed awake, with every sleeping grain's frozen
sum equal to its sleeping contacts' forces and no woken grain keeping one; a checkpoint
resumes bit for bit; bad thresholds are refused in one line."""

import numpy as np
import pytest

import graindrag as gd
from graindrag.errors import ConfigError
from graindrag.sleep import SleepThresholds
from helpers import D, R, poured_bed

G = 9.81
# thresholds of the tests: the calm of a quenched small bed (speed in sqrt(g d) = 0.11
# m/s, spin in sqrt(g / d) = 90 rad/s, force in m g)
CALM = SleepThresholds.scaled(D, G, 1e-3, 1e-3, 0.05, steps=100, every_steps=10)


@pytest.fixture(scope="module")
def bed():
    """A quenched bed of ~300 thesis grains (8 x 8 d, 6 layers): its state and box."""
    sim = poured_bed(n_layers=6, width_d=8, steps=20000)
    sim.stop_grains()
    sim.run(3000)
    sim.stop_grains()
    return sim.state, sim.box


def with_dropped_grain(state, height_d=3.0, v_down=0.3):
    """The bed and one more grain above its middle, ``height_d`` d over the top grain,
    falling at ``v_down``."""
    x = state.position_m
    top = x[:, 1].max()
    centre = np.array([x[:, 0].mean(), top + height_d * D, x[:, 2].mean()])
    n = state.n
    return gd.State(
        np.vstack([x, centre]),
        np.vstack([state.velocity_m_per_s, [0.0, -v_down, 0.0]]),
        np.vstack([state.omega_rad_per_s, np.zeros(3)]),
        np.append(state.radius_m, R),
        np.append(state.mass_kg, state.mass_kg[0]),
        np.append(state.species, 0),
        np.zeros(n + 1, bool),
        state.history,
    )


def frozen_by_id(sim):
    h = sim.engine.host()
    out = np.empty_like(h.f_frozen)
    out[h.ids] = h.f_frozen
    return out


def frozen_sum_error(sim) -> float:
    """Largest |f_frozen - the sum of the sleeping grain's contact forces with sleeping
    partners| (by the law re-evaluated now), over every grain, / m g; an awake grain's
    frozen sum must be exactly 0."""
    asleep = sim.asleep_by_id
    want = np.zeros((sim.n, 3))
    c = sim.contact_forces()
    both = asleep[c["id_i"]] & asleep[c["id_j"]]
    np.add.at(want, c["id_i"][both], c["force_N"][both])
    np.add.at(want, c["id_j"][both], -c["force_N"][both])
    got = frozen_by_id(sim)
    assert np.all(got[~asleep] == 0.0), "a woken grain keeps a frozen force"
    return float(np.abs(got - want).max() / (sim.mass_kg[0] * G))


def internal_force_sum(sim) -> float:
    """|sum of the grain-grain contact forces| / the bed's weight: 0 to round-off where
    every pair force (frozen or live) is equal and opposite."""
    m = sim.mass_kg
    internal = sim.force_N - sim.floor_force_N - m[:, None] * np.array(sim.gravity)
    return float(np.abs(internal.sum(axis=0)).max() / (m.sum() * G))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["linear_history", "hertz_mindlin"])
def test_zero_thresholds_let_nothing_sleep_and_the_run_equals_one_without_sleep(bed, model):
    state, box = bed
    m = (
        gd.thesis_grain()
        if model == "linear_history"
        else gd.Material(
            density_kg_per_m3=2500.0,
            youngs_modulus_Pa=5e6,
            poisson_ratio=0.3,
            restitution=0.7,
            friction=0.5,
        )
    )
    st = with_dropped_grain(state, height_d=0.5, v_down=0.5)
    rng = np.random.default_rng(1)
    st.velocity_m_per_s = st.velocity_m_per_s + rng.normal(0, 0.01, (st.n, 3))
    ref = gd.Simulation(st, box, [m], 1e-5, contact_model=model)
    zero = gd.Simulation(
        st,
        box,
        [m],
        1e-5,
        contact_model=model,
        sleep=SleepThresholds(0.0, 0.0, 0.0, steps=1, every_steps=1),
    )
    for _ in range(8):
        ref.run(100)
        zero.run(100)
        assert zero.asleep_count == 0
    moved = np.abs(ref.position_m - st.position_m).max()
    assert moved > 0.01 * D  # something happened
    assert np.abs(zero.position_m - ref.position_m).max() < 1e-10 * D
    assert (
        np.abs(zero.velocity_m_per_s - ref.velocity_m_per_s).max()
        < 1e-8 * np.abs(ref.velocity_m_per_s).max()
    )


@pytest.mark.slow
def test_a_bed_at_rest_falls_asleep_and_still_weighs_its_weight_on_the_floor(bed):
    state, box = bed
    m = gd.thesis_grain()
    sim = gd.Simulation(state, box, [m], 1e-5, sleep=CALM)
    sim.run(400)
    share = sim.asleep_count / sim.n
    assert share > 0.9
    x0 = sim.position_m
    still = sim.asleep_by_id  # asleep at every step of the next 300
    for _ in range(300):
        sim.step()
        still &= sim.asleep_by_id
    assert still.sum() > 0.8 * sim.n
    d = sim.diagnostics()
    assert d["grains_asleep"] == sim.asleep_count
    assert d["contacts"] > sim.n  # the frozen contacts are counted
    assert np.all(sim.position_m[still] == x0[still])  # not integrated
    assert np.all(sim.velocity_m_per_s[sim.asleep_by_id] == 0.0)
    # the floor carries the weight less the sum of the grains' net forces, each sleeping
    # grain's below the threshold (0.05 m g; random signs: about 0.05 / sqrt(n) of the
    # weight in all, 3e-3 here)
    weight = sim.mass_kg.sum() * G
    floor = sim.floor_force_N[:, 1].sum()
    assert floor == pytest.approx(weight, rel=5e-3)
    assert floor - weight == pytest.approx(sim.force_N[:, 1].sum(), abs=1e-12 * weight)
    assert internal_force_sum(sim) < 1e-12
    assert frozen_sum_error(sim) < 1e-9


def test_a_grain_dropped_on_a_sleeping_bed_wakes_it_and_bounces_as_on_the_bed_awake(bed):
    """Fails where a sleeping grain's neighbour is missed (the dropped grain would pass
    through or bounce off a frozen wall) or a woken grain keeps a stale frozen force
    (the frozen-sum and the equal-and-opposite checks)."""
    state, box = bed
    m = gd.thesis_grain()
    st = with_dropped_grain(state)
    k = st.n - 1
    awake = gd.Simulation(st, box, [m], 1e-5)
    sleepy = gd.Simulation(st, box, [m], 1e-5, sleep=CALM)
    ya, yb, asleep = [], [], []
    partly = 0  # checks with some grains asleep and some woken
    for step in range(60):
        awake.run(50)
        sleepy.run(50)
        asleep.append(sleepy.asleep_count)
        ya.append(awake.particle(k)["position_m"][1])
        yb.append(sleepy.particle(k)["position_m"][1])
        assert internal_force_sum(sleepy) < 1e-12
        assert frozen_sum_error(sleepy) < 1e-9
        partly += 0 < asleep[-1] < 0.9 * sleepy.n
    assert max(asleep[:16]) > 0.9 * sleepy.n  # the bed sleeps when the grain arrives
    assert min(asleep[16:]) < 5  # the impact wakes it (all of this small bed)
    assert partly >= 1
    ya, yb = np.array(ya), np.array(yb)
    fall = st.position_m[k, 1] - ya.min()
    assert fall > 1.5 * D  # it fell onto the bed
    assert np.abs(ya - yb).max() < 0.02 * D
    va = awake.particle(k)["velocity_m_per_s"]
    vb = sleepy.particle(k)["velocity_m_per_s"]
    assert np.abs(va - vb).max() < 0.05 * 0.3  # 5 % of the impact speed
    assert np.abs(awake.position_m - sleepy.position_m).max() < 0.01 * D  # the whole bed


def test_a_checkpoint_with_sleeping_grains_resumes_bit_for_bit(bed):
    state, box = bed
    m = gd.thesis_grain()
    st = with_dropped_grain(state, height_d=1.0)
    sim = gd.Simulation(st, box, [m], 1e-5, sleep=CALM)
    for _ in range(60):  # to the first grains asleep (when depends on the build's rounding)
        sim.run(50)
        if sim.asleep_count > 0:
            break
    assert sim.asleep_count > 0
    saved = sim.checkpoint()
    sim.run(1500)
    assert not np.array_equal(
        sim.asleep_by_id[saved["portable_asleep_ids"]],
        np.ones(len(saved["portable_asleep_ids"]), bool),
    ) or sim.asleep_count != len(saved["portable_asleep_ids"])  # the drop woke some
    again = gd.Simulation(st, box, [m], 1e-5)
    again.restore(saved)
    assert again.sleep == CALM
    again.run(1500)
    np.testing.assert_array_equal(again.position_m, sim.position_m)
    np.testing.assert_array_equal(again.velocity_m_per_s, sim.velocity_m_per_s)
    np.testing.assert_array_equal(again.force_N, sim.force_N)
    np.testing.assert_array_equal(again.asleep_by_id, sim.asleep_by_id)
    # from the portable state (another engine's order): the same grains asleep, the same
    # run to round-off
    port = gd.Simulation(st, box, [m], 1e-5)
    port.restore(saved, exact=False)
    want = np.zeros(st.n, bool)
    want[saved["portable_asleep_ids"]] = True
    np.testing.assert_array_equal(port.asleep_by_id, want)
    exact = gd.Simulation(st, box, [m], 1e-5)
    exact.restore(saved)
    port.run(300)  # (each grain's count of calm steps kept: without it, 13 grains fall
    exact.run(300)  # asleep otherwise 9 steps on)
    assert np.abs(port.position_m - exact.position_m).max() < 1e-9 * D


@pytest.mark.parametrize(
    "field,value",
    [
        ("speed_m_per_s", -1.0),
        ("spin_rad_per_s", np.inf),
        ("force_weight_fraction", "0.1"),
        ("steps", 0),
        ("every_steps", 2.5),
    ],
)
def test_bad_sleep_thresholds_are_refused_in_one_line(field, value):
    kw = dict(
        speed_m_per_s=1e-4, spin_rad_per_s=0.1, force_weight_fraction=0.05, steps=10, every_steps=5
    )
    kw[field] = value
    with pytest.raises(ConfigError) as e:
        SleepThresholds(**kw)
    assert e.value.field == f"sleep.{field}" and "\n" not in str(e.value)


def test_a_wake_threshold_below_the_sleep_threshold_is_refused():
    with pytest.raises(ConfigError) as e:
        SleepThresholds(1e-4, 0.1, 0.5, wake_force_weight_fraction=0.2)
    assert e.value.field == "sleep.wake_force_weight_fraction"
    from graindrag.scenario import preset

    with pytest.raises(ConfigError) as e:
        preset("tiny").with_changes(
            numerics=dict(sleep=True, sleep_force_fraction=0.5, sleep_wake_force_fraction=0.2)
        )
    assert "numerics.sleep_wake_force_fraction" in {p[0] for p in e.value.problems}


def test_sleep_is_refused_where_it_cannot_run(bed):
    from graindrag.lammps import backend as lammps_backend
    from graindrag.scenario import preset

    sc = preset("tiny")
    on = dict(sleep=True)
    for numerics, field in (
        (dict(on, integrator="ab4", dt_s=4e-6), "numerics.sleep"),
        (dict(on, device="cuda"), "numerics.sleep"),
        (dict(on, sleep_force_fraction=-0.1), "numerics.sleep_force_fraction"),
    ):
        with pytest.raises(ConfigError) as e:
            sc.with_changes(numerics=numerics)
        assert field in {p[0] for p in e.value.problems}
    with pytest.raises(ConfigError) as e:
        sc.with_changes(
            numerics=on, floor={"vibration_amplitude_m": 1e-4, "vibration_frequency_hz": 50.0}
        )
    assert "numerics.sleep" in {p[0] for p in e.value.problems}
    with pytest.raises(ConfigError) as e:
        lammps_backend.prepare(sc.with_changes(numerics=on), "/nonexistent-never-made")
    assert e.value.field == "numerics.sleep"
    state, box = bed
    ab4 = gd.Simulation(state, box, [gd.thesis_grain()], 4e-6, integrator="ab4")
    with pytest.raises(ConfigError) as e:
        ab4.set_sleep(CALM)
    assert e.value.field == "numerics.sleep"
    # the thresholds in SI from the scenario's fractions
    th = sc.with_changes(numerics=on).sleep_thresholds()
    assert th.speed_m_per_s == pytest.approx(0.01 * (G * sc.grains.diameter_m) ** 0.5, rel=1e-3)
    assert th.wake_force_weight_fraction == 3.0
    assert sc.sleep_thresholds() is None
    # sleep acts in the motion only: the bed and the settled immersion are shared
    assert sc.with_changes(numerics=on).bed_digest() == sc.bed_digest()
    from graindrag.experiment import immersion_digest

    assert immersion_digest(sc.with_changes(numerics=on), None, "x") == immersion_digest(
        sc, None, "x"
    )


def test_a_woken_grain_that_keeps_a_frozen_force_is_refused_by_the_blow_up_check(bed):
    """A woken grain whose pairs were not thawed would carry a stale force for ever: the
    blow-up check (every ``check_every`` steps) refuses the run, as it does a wake flag
    left set after the step's wakes; a healthy run with grains asleep and awake passes."""
    state, box = bed
    m = gd.thesis_grain()
    sim = gd.Simulation(with_dropped_grain(state, height_d=1.0), box, [m], 1e-5, sleep=CALM)
    for _ in range(60):
        sim.run(50)  # (the check runs every 100 steps of it)
        if 0.1 * sim.n < sim.asleep_count < 0.9 * sim.n:
            break
    assert 0.1 * sim.n < sim.asleep_count < 0.9 * sim.n
    eng = sim.engine
    sim.check()
    awake = np.flatnonzero((eng.asleep == 0) & ~eng.large)
    asleep = np.flatnonzero(eng.asleep != 0)
    eng.f_frozen[awake[0], 1] = 1e-12  # a woken grain's stale frozen force
    with pytest.raises(RuntimeError, match="frozen force"):
        sim.check()
    eng.f_frozen[awake[0], 1] = 0.0
    eng.tau_frozen[awake[-1], 0] = -1e-15
    with pytest.raises(RuntimeError, match="frozen force"):
        sim.check()
    eng.tau_frozen[awake[-1], 0] = 0.0
    eng.wake[asleep[0]] = 1
    with pytest.raises(RuntimeError, match="wake flag"):
        sim.check()
    eng.wake[:] = 0
    sim.check()
    sim.run(500)  # and the run goes on, checked
