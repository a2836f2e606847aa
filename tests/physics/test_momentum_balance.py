"""The free grains' momentum balance (issue 34, item 1): in a box periodic in x and z the
grain-grain forces cancel, so the grains' force on the intruders equals the floor's force
on the grains plus their weight less dP/dt of the grains (``Simulation.momentum_balance``),
step by step to round-off and over a recorded run (``experiment.DragRecorder``)."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag import experiment
from helpers import D, R, cache_at, poured_bed, small


@pytest.fixture(scope="module")
def ploughed():
    """A poured 384-grain bed with a driven 3 d intruder straddling the periodic boundary
    x = L (grains within reach removed), moving at 0.05 m/s along +x into the grains
    across it for 0.8 d (6-8 of them touching it through the boundary then, poured on one
    Numba thread or two; after 0.6 d 3 on one)."""
    bed = poured_bed()
    st = bed.state
    box = bed.box
    big = 1.5 * D
    top = float((st.position_m[:, 1] + R).max())
    centre = np.array([box.length_x_m - 1.0 * D, top - 2.2 * big, 0.5 * box.length_z_m])
    keep = np.linalg.norm(box.minimum_image(st.position_m - centre), axis=1) >= big + R
    n = int(keep.sum())
    m = gd.thesis_grain()
    both = gd.State(
        np.vstack([st.position_m[keep], centre]),
        np.vstack([st.velocity_m_per_s[keep], [0.05, 0.0, 0.0]]),
        np.vstack([st.omega_rad_per_s[keep], np.zeros(3)]),
        np.append(st.radius_m[keep], big),
        np.append(st.mass_kg[keep], 2500.0 * 4 / 3 * math.pi * big**3),
        np.append(np.zeros(n, np.int64), 0),
        np.append(np.zeros(n, bool), True),
    )
    sim = gd.Simulation(both, box, [m], 1e-5)
    sim.prescribe(
        [n], lambda t: (centre[None] + np.array([[0.05 * t, 0, 0]]), np.array([[0.05, 0.0, 0.0]]))
    )
    sim.run(2000)  # the grains meet the intruder's front
    return sim, n


def _scale(b):
    return max(float(np.abs(b[k]).max()) for k in ("floor", "weight", "driven", "force"))


def test_each_step_the_intruders_force_is_the_floor_s_and_weight_less_dp_dt(ploughed):
    """Over 300 steps: |residual| below 1e-12 of the largest force of the balance at
    every step, the intruder pushed by grains seen through the periodic boundary; under
    Verlet P(n+1) - P(n) = dt (F(n) + F(n+1)) / 2 to round-off."""
    sim, k = ploughed
    pos = sim.position_m
    d = pos[:k] - pos[k]
    across = np.abs(d[:, 0]) > 0.5 * sim.box.length_x_m  # touching through the boundary
    touching = np.linalg.norm(sim.box.minimum_image(d), axis=1) < 1.5 * D + R
    assert np.count_nonzero(across & touching) >= 5
    prev = sim.momentum_balance()
    worst = 0.0
    for _ in range(300):
        sim.step()
        b = sim.momentum_balance()
        worst = max(worst, float(np.abs(b["residual"]).max()) / _scale(b))
        dp = b["momentum"] - prev["momentum"]
        np.testing.assert_allclose(
            dp,
            0.5 * sim.dt * (b["force"] + prev["force"]),
            atol=1e-12 * np.abs(prev["weight"]).max() * sim.dt,
        )
        prev = b
    assert worst < 1e-12
    assert abs(prev["driven"][0]) > 1e-3 * abs(prev["weight"][1])  # a real drag


def test_the_balance_sees_a_force_on_one_body_of_a_pair_alone(ploughed):
    """A force 1e-6 of the grains' weight on one grain without its partner's reaction
    (what a pair force that is not equal and opposite, or a contact across the boundary
    computed from one side only, leaves) breaks the identity 1e6-fold above its
    round-off."""
    sim, k = ploughed
    eng = sim.engine
    b0 = sim.momentum_balance()
    f_saved = eng.f.copy()
    try:
        j = int(np.flatnonzero(eng.inv_mass > 0)[7])
        eng.f[j, 0] += 1e-6 * abs(b0["weight"][1])
        bad = sim.momentum_balance()
    finally:
        eng.f[:] = f_saved
    assert np.abs(bad["residual"]).max() / _scale(bad) > 1e-7
    assert np.abs(b0["residual"]).max() / _scale(b0) < 1e-12


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The test bed's drag run, sampled at every step for its first 0.1 d."""
    with cache_at(tmp_path_factory.mktemp("cache")):
        sc = small(motion={"travel_m": 0.1 * D}, output={"record_every_steps": 1})
        return sc, experiment.run(sc).dataset


@pytest.mark.slow
def test_a_recorded_run_carries_its_balance_and_splits_its_drag(recorded):
    """Recorded at every step: the residual below 1e-11 at every sample; dP between
    samples equals dt times the mean of the recorded dP/dt at their ends (Verlet) to
    1e-9 of the weight-time scale; drag = momentum part + floor part to round-off."""
    sc, ds = recorded
    assert ds["grains_momentum_kg_m_per_s"].attrs["units"] == "kg m/s"
    assert ds.attrs["momentum_residual_worst"] < 1e-11
    p = ds["grains_momentum_kg_m_per_s"].values
    f = ds["grains_force_N"].values
    dt = sc.numerics.dt_s
    w = float(np.abs(ds["grains_weight_N"].values).max())
    np.testing.assert_allclose(np.diff(p, axis=0), 0.5 * dt * (f[1:] + f[:-1]), atol=1e-9 * w * dt)
    split = ds["drag_momentum_N"].values + ds["drag_floor_N"].values
    np.testing.assert_allclose(split, ds["drag_N"].values, atol=1e-11 * w)
    # a momentum recorded 1e-3 short (the mass of one grain in a thousand) fails it
    off = p * (1 - 1e-3)
    assert np.abs(np.diff(off, axis=0) - 0.5 * dt * (f[1:] + f[:-1])).max() > 1e-9 * w * dt
