"""Motions the intruder's dynamics decide (issue 35, item 1): a driven body released
(``Simulation.release``) and pushed or pulled (``Simulation.apply_force``), against
analytic motions in no bed (free fall, a bounce on the floor, rest on it, m a = F, the
spring's harmonic motion, a held rotation, sliding against rolling), through checkpoints,
on the CUDA engine (simulator), in a bed (``motion.kind = free | force | spring``: the
recorded contact force, penetration, stopping time and crater, the momentum balance) and
side by side with LAMMPS; and the bad input each refused in one line naming the field."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import graindrag as gd
from graindrag import experiment
from graindrag.errors import ConfigError
from helpers import ROOT, D, assert_groups_agree, cache_at, micro

G = 9.81
BIG = 1.5 * D  # the body's radius (a 3 d sphere)
MASS = 2500.0 * 4 / 3 * math.pi * BIG**3
MAT = gd.thesis_grain()


def body(y=10 * D, dt=1e-5, gravity=(0.0, -G, 0.0), floor=True, driven=True):
    """One sphere of 3 d (the thesis grains' material) in an empty box, driven."""
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D, floor=floor)
    st = gd.State.spheres(np.array([[10 * D, y, 10 * D]]), BIG, [MAT], driven=np.array([driven]))
    return gd.Simulation(st, box, [MAT], dt, gravity_m_per_s2=gravity)


# ----------------------------------------------------------------- no bed: analytic
def test_a_released_sphere_falls_as_g_t2_over_2_to_round_off():
    """Velocity Verlet is exact for a constant force: released at rest and with a drop's
    speed, y(t) = y0 + v0 t - g t^2 / 2 and v = v0 - g t at every one of 1000 steps to
    round-off (1e-15 m). (A release that kept the held body's last forces, without its
    weight, for the first half kick would be g dt^2 / 4 = 2.5e-10 m off.)"""
    for v0 in (0.0, -0.3):
        sim = body()
        y0 = sim.particle(0)["position_m"][1]
        sim.release([0], velocity_m_per_s=[0.0, v0, 0.0])
        assert not sim.driven_by_id[0] and sim.bodies_by_id[0]
        worst = 0.0
        for n in range(1, 1001):
            sim.step()
            t = n * sim.dt
            p = sim.particle(0)
            exact = y0 + v0 * t - 0.5 * G * t * t
            worst = max(worst, abs(p["position_m"][1] - exact))
            assert p["velocity_m_per_s"][1] == pytest.approx(v0 - G * t, rel=1e-12, abs=1e-15)
        assert worst < 1e-15  # m, in a fall of 4.9e-4 m (y ~ 0.012 m: ulp 1.7e-18)
        assert np.all(sim.particle(0)["position_m"][[0, 2]] == 10 * D)
        np.testing.assert_allclose(sim.contact_force_of(0), 0.0, atol=1e-15)


def test_a_bounce_on_the_floor_has_the_contact_laws_restitution():
    """No gravity, the sphere thrown at the floor at 0.5 m/s: it leaves at e = 0.7 (the
    linear spring-dashpot's restitution) within 1e-3 at dt = 5e-7 s (the contact is 1740
    steps; measured 2.3e-5; the clamped law's 0.718 and an undamped 1 are far off)."""
    sim = body(y=BIG + 0.1 * D, dt=5e-7, gravity=(0.0, 0.0, 0.0))
    sim.release([0], velocity_m_per_s=[0.0, -0.5, 0.0])
    sim.run(4000)  # 0.2 ms to the floor, 0.87 ms in contact, then away
    p = sim.particle(0)
    assert p["position_m"][1] > BIG + 0.1 * D  # gone off the floor again
    assert p["velocity_m_per_s"][1] / 0.5 == pytest.approx(0.7, abs=1e-3)


def test_released_on_the_floor_it_comes_to_rest_at_the_static_overlap():
    """Released at rest touching the floor: at once in the floor's list (the release
    rebuilds it: without, the body falls skin / 2 = 6e-5 m into the floor before the next
    rebuild), its overlap never beyond the undamped overshoot 2 m g / k_n, and at rest at
    m g / k_n (7.5e-7 m) after 0.06 s of the contact's damping, to 1e-6."""
    sim = body(y=BIG)
    sim.release([0])
    static = MASS * G / MAT.stiffness_normal_N_per_m
    deepest = 0.0
    for _ in range(60):
        sim.run(100)
        deepest = max(deepest, BIG - sim.particle(0)["position_m"][1])
    assert 0.5 * static < deepest <= 2 * static * (1 + 1e-9)
    assert BIG - sim.particle(0)["position_m"][1] == pytest.approx(static, rel=1e-6)
    assert abs(sim.particle(0)["velocity_m_per_s"][1]) < 1e-9
    # at rest its contact force carries its weight
    np.testing.assert_allclose(sim.contact_force_of(0), [0.0, MASS * G, 0.0], rtol=1e-6, atol=1e-15)


def test_a_constant_force_without_gravity_gives_m_a_equal_to_f_exactly():
    """No gravity and F = (2, 1, -3) x 1e-4 N: v = F t / m and x = x0 + F t^2 / (2 m) at
    every step to round-off (applied at once: the first half kick has it); with gravity
    on and the weight cancelled by the applied force (``intruder_gravity = false``), the
    same to round-off of m g."""
    f = np.array([2e-4, 1e-4, -3e-4])
    for gravity, load in (
        ((0.0, 0.0, 0.0), f),
        ((0.0, -G, 0.0), f - MASS * np.array([0.0, -G, 0.0])),
    ):
        sim = body(gravity=gravity, floor=False)
        x0 = sim.particle(0)["position_m"]
        sim.release([0])
        sim.apply_force([0], load)
        for n in range(1, 501):
            sim.step()
            t = n * sim.dt
            p = sim.particle(0)
            np.testing.assert_allclose(p["velocity_m_per_s"], f / MASS * t, rtol=1e-11, atol=1e-15)
            np.testing.assert_allclose(
                p["position_m"] - x0, 0.5 * f / MASS * t * t, rtol=1e-10, atol=1e-17
            )
        np.testing.assert_allclose(sim.applied_force_N[0], load)
        np.testing.assert_allclose(sim.contact_force_of(0), 0.0, atol=1e-15)


def test_a_sphere_on_a_spring_pulled_at_constant_speed_moves_as_the_harmonic_solution():
    """No bed, no gravity: a spring of k = 10 N/m from the sphere (m = 6.1e-5 kg) to a
    puller starting at its centre at v = 0.2 m/s: x(t) = v t - (v / w) sin(w t) with
    w = sqrt(k / m); over three periods the trajectory within 1e-4 of v / w, and the
    extension v t - x = (v / w) sin(w t) crosses zero at multiples of half the period
    2 pi sqrt(m / k) (15.5 ms) within 1e-3, and within 1e-8 of the period of Verlet's
    discrete oscillator, shorter by (w dt)^2 / 24 = 6.8e-7."""
    k, v = 10.0, 0.2
    sim = body(gravity=(0.0, 0.0, 0.0), floor=False)
    x0 = sim.particle(0)["position_m"].copy()
    sim.release([0])
    sim.apply_force([0], lambda t, x, vel: k * (x0 + np.array([v * t, 0, 0]) - x))
    w = math.sqrt(k / MASS)
    period = 2 * math.pi / w
    n = int(3 * period / sim.dt) + 1
    t = np.arange(1, n + 1) * sim.dt
    xs = np.empty(n)
    for i in range(n):
        sim.step()
        xs[i] = sim.particle(0)["position_m"][0] - x0[0]
    exact = v * t - v / w * np.sin(w * t)
    assert np.abs(xs - exact).max() < 1e-4 * v / w
    ext = v * t - xs
    crossing = np.flatnonzero(np.sign(ext[:-1]) * np.sign(ext[1:]) < 0)
    tc = t[crossing] + sim.dt * ext[crossing] / (ext[crossing] - ext[crossing + 1])
    assert len(tc) == 6
    np.testing.assert_allclose(tc, 0.5 * period * np.arange(1, 7), rtol=1e-3)
    # and the period is Verlet's: shorter by (w dt)^2 / 24 (measured -6.82e-7)
    np.testing.assert_allclose(
        tc / (0.5 * period * np.arange(1, 7)) - 1, -((w * sim.dt) ** 2) / 24, rtol=0, atol=1e-8
    )
    assert sim.applied_force_N[0, 0] == pytest.approx(k * ext[-1], rel=1e-9)


def test_hold_rotation_keeps_the_spin_zero_and_the_sphere_slides_instead_of_rolling():
    """Thrown along the floor at 0.1 m/s (friction 0.2): free, friction spins it up to
    rolling, v = w r = 5/7 v0 (no rolling resistance); with its rotation held its spin
    stays exactly 0 and it slides, decelerating at mu g (0.02 s: 0.1 - 0.0392 m/s)."""
    v0 = 0.1
    rest = BIG - MASS * G / MAT.stiffness_normal_N_per_m
    out = {}
    for hold in (False, True):
        sim = body(y=rest)
        sim.release([0], hold_rotation=hold, velocity_m_per_s=[v0, 0.0, 0.0])
        sim.run(2000)
        out[hold] = sim.particle(0)
    free, held = out[False], out[True]
    assert free["velocity_m_per_s"][0] == pytest.approx(5 / 7 * v0, rel=2e-3)
    assert -free["omega_rad_per_s"][2] * BIG == pytest.approx(5 / 7 * v0, rel=2e-3)
    assert np.all(held["omega_rad_per_s"] == 0.0)
    assert np.abs(held["torque_N_m"]).max() > 0  # the torque is there, and held off
    assert held["velocity_m_per_s"][0] == pytest.approx(v0 - 0.2 * G * 0.02, rel=1e-2)


def test_a_released_body_continues_from_a_checkpoint_bit_for_bit():
    """A spring-pulled sphere falling to the floor, saved after 300 steps and restored
    into a fresh Simulation built from the state with the body driven: it is free there
    (driven, bodies, held rotation and the applied force come with the checkpoint), the
    spring applied again leaves the saved forces as they are, and 300 more steps equal
    the uninterrupted run bit for bit (exact) and to round-off (portable)."""

    def make():
        return body(y=BIG + 0.3 * D)

    def pull(sim, x0):
        sim.apply_force([0], lambda t, x, v: 10.0 * (x0 + np.array([0.2 * t, 0, 0]) - x))

    ref = make()
    x0 = ref.particle(0)["position_m"].copy()
    ref.release([0], hold_rotation=True)
    pull(ref, x0)
    ref.run(300)
    saved = ref.checkpoint()
    ref.run(300)
    for exact in (True, False):
        sim = make()
        assert sim.driven_by_id[0]
        sim.restore(saved, exact=exact)
        assert not sim.driven_by_id[0] and sim.bodies_by_id[0]
        f_saved = sim.force_N.copy()
        pull(sim, x0)
        np.testing.assert_array_equal(sim.force_N, f_saved)
        sim.run(300)
        a, b = sim.particle(0), ref.particle(0)
        if exact:
            np.testing.assert_array_equal(a["position_m"], b["position_m"])
            np.testing.assert_array_equal(a["velocity_m_per_s"], b["velocity_m_per_s"])
        else:
            np.testing.assert_allclose(a["position_m"], b["position_m"], rtol=1e-12)
        assert np.all(a["omega_rad_per_s"] == 0.0)  # still held


def test_release_and_apply_force_refuse_bad_input_naming_it():
    """Releasing a body that is not driven, or one overlapping a grain by more than 5 %
    of the smaller radius (or the floor), a force on a driven body, and a non-finite force
    or velocity are refused (ConfigError naming the field) before any step."""
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D)
    pos = np.array(
        [[10 * D, 5 * D, 10 * D], [10 * D, 5 * D + BIG + 0.5 * D - 0.2 * 0.5 * D, 10 * D]]
    )
    st = gd.State.spheres(pos, [0.5 * D, BIG], [MAT], driven=np.array([False, True]))
    sim = gd.Simulation(st, box, [MAT], 1e-5)
    with pytest.raises(ConfigError, match=r"overlaps particle 0 by 0\.2 of the smaller") as e:
        sim.release([1])
    assert e.value.field == "particle_ids"
    with pytest.raises(ConfigError, match="only driven bodies can be released"):
        sim.release([0])
    with pytest.raises(ConfigError, match="released bodies only"):
        sim.apply_force([1], [1.0, 0.0, 0.0])
    sim = body(y=BIG * 0.9)
    with pytest.raises(ConfigError, match="overlaps the floor"):
        sim.release([0])
    sim = body()
    with pytest.raises(ConfigError, match="velocity_m_per_s"):
        sim.release([0], velocity_m_per_s=[0.0, math.nan, 0.0])
    assert sim.driven_by_id[0]  # nothing done
    sim.release([0])
    for bad in ([math.nan, 0.0, 0.0], lambda t, x, v: np.full((1, 3), math.inf)):
        with pytest.raises(ConfigError, match="must be finite") as e:
            sim.apply_force([0], bad)
        assert e.value.field == "force"
    assert sim.loads == []


# -------------------------------------------------------------- the CUDA engine
@pytest.mark.slow
def test_the_cuda_engine_releases_and_pushes_a_body_as_the_cpu_engine_does():
    """Under the CUDA simulator (bench/cuda/free_gpu_check.py): a body thrown into a few grains
    with a spring and a constant force; positions, velocities, spins, its contact force
    and the applied forces as the CPU engine's to round-off after 150 steps, the momentum
    balance's residual at round-off with the body's weight and loads kept out of its
    contact force, and the CUDA run's checkpoint continued on the CPU engine with the
    body free."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    p = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "cuda" / "free_gpu_check.py"), "150"],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["contacts"] >= 1 and r["contact_force"] > 1e-3 and r["spin"] > 1.0
    assert r["max_dx_over_d"] < 1e-12
    assert r["max_dv_over_vmax"] < 1e-10 and r["max_dw_over_wmax"] < 1e-10
    assert r["max_df_over_f"] < 1e-10 and r["applied_diff"] < 1e-15
    assert r["balance_residual_over_driven"] < 1e-12
    assert r["balance_driven_vs_contact"] < 1e-12
    assert r["continued_driven"] is False and r["continued_dx_over_d"] < 1e-12


# ------------------------------------------------------------ in a bed: experiments
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("cache")) as path:
        yield path


def quick(**motion):
    """micro's bed, the intruder inserted by deletion and settled 200 steps."""
    return micro(**motion).with_changes(
        intruder={"insertion": "delete"},
        motion={"settle_time_s": 0.002, "settle_speed_fraction": 0.0},
    )


@pytest.fixture(scope="module")
def impact(cache):
    """A 3 d sphere dropped from 4.6 mm (0.3 m/s at the surface) into micro's bed until
    it comes to rest."""
    sc = quick(kind="free", drop_height_m=0.3**2 / (2 * G), max_time_s=0.1, travel_m=4 * D)
    return sc, experiment.run(sc).dataset


@pytest.mark.slow
def test_an_impact_records_its_penetration_stopping_time_and_crater(impact):
    """Released resting on the surface at 0.3 m/s: the first sample's speed is the drop's
    and 10 steps of g at most (less where the grains have braked it); it stops (slower
    than 1 mm/s for 5 ms: measured 37 ms after the release, 0.98 d deep), which ends the
    run; the report's penetration is the lowest point's depth below the surface at the
    end, the stopping time when the speed fell below 1 mm/s for good; the crater's
    column under the impact point is lower at the end than at the release (0.74 d)."""
    sc, ds = impact
    rep = json.loads(ds.attrs["run_report"])["free"]
    assert rep["ended"] == "rest" and rep["drop_height_m"] == pytest.approx(0.3**2 / (2 * G))
    assert rep["impact_speed_m_per_s"] == pytest.approx(0.3, rel=1e-12)
    v = ds["vy_m_per_s"].values
    assert -0.3 - 10 * G * sc.numerics.dt_s * (1 + 1e-9) < v[0] < -0.2
    speed = np.sqrt(ds["vx_m_per_s"] ** 2 + ds["vy_m_per_s"] ** 2 + ds["vz_m_per_s"] ** 2).values
    t = ds["time"].values
    ts = rep["stopping_time_s"]
    assert 0 < ts < t[-1] - sc.motion.rest_time * (1 - 1e-9)
    assert np.all(speed[t >= ts] < 1e-3) and speed[t < ts][-1] >= 1e-3
    pen = ds["penetration_m"].values
    assert rep["penetration_m"] == pytest.approx(pen[-1]) and rep["max_penetration_m"] >= pen[-1]
    assert pen[-1] == pytest.approx(pen[0] + (ds["y_m"].values[0] - ds["y_m"].values[-1]), rel=1e-9)
    assert 0.1 * D < pen[-1] < 3 * D
    h0, h1 = ds["crater_initial_height_m"].values, ds["crater_height_m"].values
    mid = tuple(s // 2 for s in h1.shape)
    assert ds["crater_x_m"].size == h1.shape[0] and np.isfinite(h1).mean() > 0.9
    assert h1[mid] < h0[mid] - 0.1 * D  # the grains under the impact pushed down


def test_an_impact_records_its_largest_overlaps_and_any_pair_bounds_the_intruders(impact):
    """Per sample the intruder's largest overlap with a grain (from the positions) and
    the largest of any pair (the engine's last force evaluation, at the same positions,
    as a fraction of the smaller radius): any pair's is at least the intruder's at every
    sample (the intruder's pairs are among them), the intruder touches grains once it
    has hit the bed, and neither comes near the blow-up limit (half the radius)."""
    sc, ds = impact
    r = 0.5 * sc.grains.diameter_m
    own = ds["intruder_overlap_m"].values / r
    anyp = ds["max_pair_overlap_fraction"].values
    assert np.all(np.isfinite(own)) and np.all(np.isfinite(anyp))
    assert np.all(anyp >= own * (1 - 1e-9))
    assert np.all(own[ds["contacts"].values > 0] > 0) and own.max() > 1e-3
    assert anyp.max() < 0.5


def test_the_contact_force_of_a_free_intruder_leaves_out_its_weight(impact):
    """At rest on the bed the recorded contact force carries the intruder's weight
    (its mean over the 5 ms at rest within 3 %: slower than 1 mm/s, it still rocks a
    little), and the momentum balance
    sees the released intruder as a body: its 'driven' force is the grains' contact
    force on it (the recorded one) with the residual at round-off."""
    sc, ds = impact
    weight = MASS * G
    at_rest = ds["time"].values >= ds["time"].values[-1] - sc.motion.rest_time
    assert ds["fy_N"].values[at_rest].mean() == pytest.approx(weight, rel=3e-2)
    driven = ds["driven_force_N"].values
    f = np.stack([ds[c].values for c in ("fx_N", "fy_N", "fz_N")], axis=1)
    np.testing.assert_allclose(driven, f, rtol=0, atol=1e-12 * np.abs(f).max())
    assert ds.attrs["momentum_residual_worst"] < 1e-12
    assert np.all(ds["spin_rad_per_s"].values[-1] != 0.0)


def test_force_and_spring_runs_record_their_applied_force_and_extension(cache):
    """At the bed's depth: a constant 5 mN along x without gravity on the intruder, and a
    spring of 10 N/m pulled at 0.2 m/s; each records its applied force (the constant, or
    k times the extension) apart from the contact force; the spring run lasts the
    puller's travel."""
    sc = quick(
        kind="force",
        applied_force_N=(5e-3, 0.0, 0.0),
        intruder_gravity=False,
        max_time_s=0.004,
        travel_m=4 * D,
    )
    ds = experiment.run(sc).dataset
    np.testing.assert_array_equal(ds["applied_force_N"].values[-1], [5e-3, 0.0, 0.0])
    assert ds["vx_m_per_s"].values[-1] > 0.05
    rep = json.loads(ds.attrs["run_report"])["free"]
    assert rep["ended"] == "time" and rep["gravity"] is False
    assert ds.sizes["time"] == 40
    sc = quick(
        kind="spring", spring_stiffness_N_per_m=10.0, puller_velocity_m_per_s=0.2, travel_m=0.5 * D
    )
    ds = experiment.run(sc).dataset
    ext = ds["spring_extension_m"].values
    t = ds["time"].values
    np.testing.assert_allclose(ext, 0.2 * t - ds["displacement_m"].values, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ds["spring_force_N"].values, 10.0 * ext, rtol=1e-12)
    np.testing.assert_allclose(
        ds["applied_force_N"].values[:, 0], 10.0 * ext, rtol=1e-9, atol=1e-12
    )
    assert t[-1] == pytest.approx(0.5 * D / 0.2, abs=sc.numerics.dt_s)


@pytest.mark.parametrize(
    "motion",
    [
        dict(
            kind="spring",
            spring_stiffness_N_per_m=10.0,
            puller_velocity_m_per_s=0.2,
            travel_m=0.3 * D,
        ),
        dict(kind="free", drop_height_m=0.01, max_time_s=0.002),
    ],
    ids=["spring", "free"],
)
def test_a_free_run_resumed_from_its_checkpoint_equals_the_uninterrupted_one(
    motion, cache, tmp_path
):
    """A spring run and an impact stopped after their 5th sample (the checkpoint written
    after every chunk) and resumed: the series (the spring's extension, the spin, the
    penetration) and the crater (its profile at the release kept in the checkpoint) as
    the uninterrupted run's, bit for bit."""
    sc = quick(**motion).with_changes(output={"checkpoint_every_s": 1e-9})
    ref = experiment.run(sc).dataset

    class Stop(Exception):
        pass

    def stop(sim, rec, moved, n):
        if len(rec.rows) == 5:
            raise Stop

    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(Stop):
        experiment.run(sc, checkpoint_path=path, progress=stop)
    assert path.exists()
    res = experiment.run(sc, checkpoint_path=path, resume=True).dataset
    names = [
        n
        for n in (
            "x_m",
            "y_m",
            "vx_m_per_s",
            "fx_N",
            "fy_N",
            "spring_extension_m",
            "spin_rad_per_s",
            "penetration_m",
            "crater_initial_height_m",
            "crater_height_m",
            "driven_force_N",
            "max_pair_overlap_fraction",
            "intruder_overlap_m",
        )
        if n in ref
    ]
    assert len(names) == (10 if motion["kind"] == "spring" else 12)
    for name in names:
        np.testing.assert_array_equal(res[name].values, ref[name].values, err_msg=name)
    assert (
        json.loads(res.attrs["run_report"])["free"] == json.loads(ref.attrs["run_report"])["free"]
    )


# ------------------------------------------------------------------ the scenario
@pytest.mark.parametrize(
    "motion, field, says",
    [
        (
            dict(kind="spring", spring_stiffness_N_per_m=0.0, puller_velocity_m_per_s=0.1),
            "motion.spring_stiffness_N_per_m",
            "greater than 0",
        ),
        (
            dict(kind="spring", spring_stiffness_N_per_m=-5.0, puller_velocity_m_per_s=0.1),
            "motion.spring_stiffness_N_per_m",
            "greater than 0",
        ),
        (
            dict(kind="spring", puller_velocity_m_per_s=0.1),
            "motion.spring_stiffness_N_per_m",
            "needs",
        ),
        (
            dict(kind="spring", spring_stiffness_N_per_m=5.0),
            "motion.puller_velocity_m_per_s",
            "needs",
        ),
        (
            dict(kind="spring", spring_stiffness_N_per_m=5.0, puller_velocity_m_per_s=0.0),
            "motion.puller_velocity_m_per_s",
            "zero",
        ),
        (
            dict(kind="force", applied_force_N=(math.nan, 0.0, 0.0)),
            "motion.applied_force_N",
            "finite",
        ),
        (
            dict(kind="force", applied_force_N=(0.0, math.inf, 0.0)),
            "motion.applied_force_N",
            "finite",
        ),
        (dict(kind="force", applied_force_N=(0.0, 0.0, 0.0)), "motion.applied_force_N", "zero"),
        (dict(kind="force"), "motion.applied_force_N", "needs"),
        (dict(kind="free", drop_height_m=-0.01), "motion.drop_height_m", "greater than or equal"),
        (dict(kind="steady", drop_height_m=0.01), "motion.drop_height_m", "only for kind 'free'"),
        (dict(kind="vertical", hold_rotation=True), "motion.hold_rotation", "only for kind"),
        (
            dict(kind="free", applied_force_N=(1e-3, 0, 0)),
            "motion.applied_force_N",
            "only for kind 'force'",
        ),
        (
            dict(kind="force", applied_force_N=(1e-3, 0, 0), spring_stiffness_N_per_m=2.0),
            "motion.spring_stiffness_N_per_m",
            "only for kind 'spring'",
        ),
        (dict(kind="free", intruder_gravity=False), "motion.intruder_gravity", "only for kind"),
        (
            dict(
                kind="spring",
                spring_stiffness_N_per_m=5.0,
                puller_velocity_m_per_s=0.1,
                stop_at_rest=True,
            ),
            "motion.stop_at_rest",
            "only for kind",
        ),
        (
            dict(kind="table", times_s=(0, 1), velocities_m_per_s=(0, 1), max_time_s=1.0),
            "motion.max_time_s",
            "only for kind",
        ),
    ],
)
def test_bad_free_motions_are_refused_in_one_line_naming_the_field(motion, field, says):
    with pytest.raises(ConfigError) as e:
        micro(**motion)
    assert len(e.value.lines) == 1, e.value.lines
    assert e.value.lines[0].startswith(field + ":") and says in e.value.lines[0], e.value.lines


def test_free_motions_refuse_a_gas_companions_a_profile_and_lammps_features(tmp_path):
    """A gas flow (its grains' drag law would push the intruder), companions (one
    intruder), a profile (it prescribes the motion), and on the LAMMPS backend a stop at
    rest (the deck runs max_time_s) and a vibrated floor (the intruder's floor fix would
    start its wiggle at the release): each refused in one line naming the field."""
    from graindrag.lammps import backend as lammps_backend

    free = dict(kind="free", drop_height_m=0.01)
    with pytest.raises(ConfigError, match=r"^gas.superficial_velocity_m_per_s"):
        micro(**free).with_changes(gas={"superficial_velocity_m_per_s": 0.1})
    with pytest.raises(ConfigError) as e:
        micro(**free).with_changes(companions=[{"across_m": 8 * D}])
    assert e.value.lines == ["companions: a free run has one intruder (got 1)"]
    with pytest.raises(ConfigError, match="profile prescribes"):
        experiment.run(micro(**free), profile=lambda t: (0.1 * t, 0.1))
    with pytest.raises(ConfigError, match="motion.stop_at_rest"):
        lammps_backend.prepare(
            micro(**free).with_changes(
                intruder={"insertion": "delete"}, motion={"settle_speed_fraction": 0.0}
            ),
            tmp_path / "rest",
        )
    sc = lammps_backend.as_lammps_runs_it(micro(**free)).with_changes(
        floor={"vibration_amplitude_m": 1e-5, "vibration_frequency_hz": 100.0}
    )
    with pytest.raises(ConfigError, match="floor.vibration_amplitude_m"):
        lammps_backend.prepare(sc, tmp_path / "wiggle")


def test_a_free_intruder_that_starts_in_grains_is_refused_at_the_release(monkeypatch, cache):
    """An immersion that leaves grains in the intruder (here: only those within 0.95 of
    its radius deleted, up to 0.15 of a grain radius of overlap) released at once (no
    settle to push them out) is refused at the release, naming motion.kind and the
    overlap."""
    sc = quick(
        kind="spring", spring_stiffness_N_per_m=10.0, puller_velocity_m_per_s=0.2
    ).with_changes(motion={"settle_time_s": 0.0})
    real = experiment.immersed_state

    def keep_every_grain(sc_, grains, surface, frac=None):
        return real(sc_, grains, surface, 0.95)

    monkeypatch.setattr(experiment, "immersed_state", keep_every_grain)
    with pytest.raises(ConfigError) as e:
        experiment.run(sc)
    assert e.value.field == "motion.kind" and "overlaps particle" in e.value.reason


# ---------------------------------------------------------- LAMMPS side by side
LAMMPS_CASES = {
    "free": dict(kind="free", drop_height_m=0.5**2 / (2 * G), max_time_s=0.012, travel_m=2 * D),
    "force": dict(
        kind="force",
        applied_force_N=(5e-3, 0.0, 0.0),
        intruder_gravity=False,
        max_time_s=0.012,
        travel_m=2 * D,
        hold_rotation=True,
    ),
    "spring": dict(
        kind="spring", spring_stiffness_N_per_m=10.0, puller_velocity_m_per_s=0.2, travel_m=2.5 * D
    ),
}


@pytest.mark.slow
@pytest.mark.lammps
@pytest.mark.parametrize("kind", LAMMPS_CASES)
def test_free_motions_agree_with_lammps_over_the_first_thousand_steps(kind, cache, tmp_path):
    """The same scenario on both backends (one gamma_n, zeroed springs): 200 steps of
    settle with the intruder held, the release (LAMMPS: a second run whose set-up
    evaluates the forces again, as Simulation.release does), then 1000 steps of a drop at
    0.5 m/s, a constant force without gravity with the rotation held (fix nve), or a
    spring (fix addforce of the puller's variables). Over the first 100 steps the
    intruder's path agrees to 1e-15 m (measured 2e-18; a release that kept the held
    body's forces for its first half kick is 1.3e-9 m off); over 1000 the differences
    grow from round-off as a dense granular flow amplifies it (measured 5e-14 m,
    2.5e-10 m/s): positions within 1e-8 d, speeds and contact forces within 1e-6 of their
    scale; contacts and co-moving counts equal."""
    from graindrag.lammps import backend as lammps_backend

    sc = lammps_backend.as_lammps_runs_it(quick(**LAMMPS_CASES[kind])).with_changes(
        bed={"keep_contact_history": False}
    )
    ours = experiment.run(sc).dataset
    theirs = lammps_backend.run(sc, workdir=tmp_path / "lammps").dataset
    n = 100
    assert ours.sizes["time"] >= n and theirs.sizes["time"] >= n
    np.testing.assert_allclose(theirs["time"].values[:n], ours["time"].values[:n], rtol=1e-12)
    for name in ("x_m", "y_m", "z_m", "displacement_m"):
        a, b = ours[name].values[:n], theirs[name].values[:n]
        assert np.abs(a[:10] - b[:10]).max() < 1e-15, name
        assert np.abs(a - b).max() < 1e-8 * D, name
    moved = np.abs(ours["displacement_m"].values[:n]).max()
    assert moved > 0.5 * D  # it moved through the grains
    assert_groups_agree(
        ours,
        theirs,
        n,
        (
            ("vx_m_per_s", "vy_m_per_s", "vz_m_per_s"),
            ("fx_N", "fy_N", "fz_N"),
            ("spin_rad_per_s",),
            ("applied_force_N",),
        ),
    )
    assert np.abs(ours["fx_N"].values[:n]).max() + np.abs(ours["fy_N"].values[:n]).max() > 1e-3
    for name in ("contacts", "grains_comoving_10", "grains_comoving_50"):
        np.testing.assert_array_equal(theirs[name].values[:n], ours[name].values[:n], name)
    if kind == "force":
        assert np.all(ours["spin_rad_per_s"].values == 0) and np.all(
            theirs["spin_rad_per_s"].values == 0
        )
    if kind == "spring":
        np.testing.assert_allclose(
            theirs["spring_extension_m"].values[:n],
            ours["spring_extension_m"].values[:n],
            rtol=0,
            atol=1e-8 * D,
        )
    if kind == "free":
        np.testing.assert_allclose(
            theirs["penetration_m"].values[:n],
            ours["penetration_m"].values[:n],
            rtol=0,
            atol=1e-8 * D,
        )
        h0a, h0b = ours["crater_initial_height_m"].values, theirs["crater_initial_height_m"].values
        np.testing.assert_allclose(h0b, h0a, rtol=0, atol=1e-15)
