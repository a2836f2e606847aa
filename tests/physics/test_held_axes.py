"""Free intruders held along chosen axes (``Simulation.hold_axes``, ``motion.held_axes``;
a laboratory pull at fixed depth, LAMMPS ``fix setforce`` 0 on the held components):
in no bed against m a = F with the weight on the rod, through a checkpoint; in a bed
(the held coordinate constant where it drifts without the hold, the hold's force
recorded, the momentum balance closed with it); on the CUDA engine (simulator) as on the
CPU engine; side by side with LAMMPS; and the bad input each refused in one line naming
the field."""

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


def body(gravity=(0.0, -G, 0.0), floor=False):
    """One driven sphere of 3 d (the thesis grains' material) in an empty box."""
    box = gd.Box(length_x_m=20 * D, length_z_m=20 * D, floor=floor)
    st = gd.State.spheres(np.array([[10 * D, 10 * D, 10 * D]]), BIG, [MAT], driven=np.array([True]))
    return gd.Simulation(st, box, [MAT], 1e-5, gravity_m_per_s2=gravity)


# ----------------------------------------------------------------- no bed: analytic
@pytest.mark.parametrize("hold_first", [False, True])
def test_held_in_y_and_z_a_pushed_sphere_moves_along_x_as_m_a_equals_f_the_rod_taking_its_weight(
    hold_first,
):
    """Gravity on and F = (2, 0, -3) x 1e-4 N, y and z held (the hold set before or after
    the force): over 1000 steps x = x0 + F_x t^2 / (2 m) and v_x = F_x t / m to
    round-off, y and z and their velocities exactly as at the release (0 added to them
    every step), the hold's force (0, m g, -F_z) (the rod carries the weight and the
    force's held component) and the contact force 0."""
    f = np.array([2e-4, 0.0, -3e-4])
    sim = body()
    x0 = sim.particle(0)["position_m"].copy()
    sim.release([0])
    if hold_first:
        sim.hold_axes([0], ["y", "z"])
        sim.apply_force([0], f)
    else:
        sim.apply_force([0], f)
        sim.hold_axes([0], ["z", "y"])
    rod = np.array([0.0, MASS * G, -f[2]])
    worst = 0.0
    for n in range(1, 1001):
        sim.step()
        t = n * sim.dt
        p = sim.particle(0)
        worst = max(worst, abs(p["position_m"][0] - x0[0] - 0.5 * f[0] / MASS * t * t))
        assert p["velocity_m_per_s"][0] == pytest.approx(f[0] / MASS * t, rel=1e-11)
        assert np.all(p["position_m"][1:] == x0[1:]) and np.all(p["velocity_m_per_s"][1:] == 0)
    assert worst < 1e-16  # m, over a travel of 1.6e-4 m
    np.testing.assert_allclose(sim.hold_force_N[0], rod, rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(sim.contact_force_of(0), 0.0, atol=1e-18)
    assert sim.held_axes_by_id[0].tolist() == [False, True, True]


def test_a_held_body_continues_from_a_checkpoint_bit_for_bit_and_is_let_go_by_no_axes():
    """200 steps, a checkpoint, 200 more, against 400 straight: the same bits (the
    holds and their forces are in the checkpoint, on the exact and the portable path);
    hold_axes with no axes lets it go: it falls at g again."""
    f = np.array([2e-4, 0.0, 0.0])

    def start():
        sim = body()
        sim.release([0])
        sim.apply_force([0], f)
        sim.hold_axes([0], ["y"])
        return sim

    ref = start()
    ref.run(400)
    for exact in (True, False):
        a = start()
        a.run(200)
        saved = a.checkpoint()
        b = body()
        b.restore(saved, exact=exact)
        b.apply_force([0], f)
        b.hold_axes([0], ["y"])
        np.testing.assert_array_equal(b.hold_force_N, a.hold_force_N)
        b.run(200)
        assert np.array_equal(b.unwrapped_position_m, ref.unwrapped_position_m), exact
        assert np.array_equal(b.hold_force_N, ref.hold_force_N), exact
    ref.hold_axes([0], [])
    assert not ref.held_axes_by_id.any()
    v0 = ref.particle(0)["velocity_m_per_s"][1]
    ref.run(10)
    assert ref.particle(0)["velocity_m_per_s"][1] == pytest.approx(v0 - G * 10 * ref.dt, rel=1e-9)
    np.testing.assert_array_equal(ref.hold_force_N, 0.0)


def test_hold_axes_refuses_a_driven_body_and_bad_axes_naming_them():
    sim = body()
    with pytest.raises(ConfigError) as e:
        sim.hold_axes([0], ["y"])
    assert e.value.field == "particle_ids" and "release them first" in e.value.reason
    sim.release([0])
    for axes in (["w"], ["y", "y"]):
        with pytest.raises(ConfigError) as e:
            sim.hold_axes([0], axes)
        assert e.value.field == "axes" and e.value.value == axes


# ----------------------------------------------------------------- scenario input
@pytest.mark.parametrize(
    "motion, says",
    [
        (dict(held_axes=["y", "w"]), "unknown axis 'w'"),
        (dict(held_axes=["y", "y"]), "holds 'y' twice"),
        (dict(held_axes=["x", "y"]), "holds 'x', along which applied_force_N drives it"),
        (dict(applied_force_N=(1e-3, 1e-3, 0.0), held_axes=["y"]), "holds 'y', along which"),
        (
            dict(
                kind="spring",
                applied_force_N=None,
                spring_stiffness_N_per_m=10.0,
                puller_velocity_m_per_s=0.1,
                held_axes=["x"],
            ),
            "holds 'x', along which puller_velocity_m_per_s pulls it",
        ),
        (dict(kind="free", applied_force_N=None, held_axes=["y"]), "the intruder falls"),
        (dict(kind="steady", applied_force_N=None, held_axes=["y"]), "only for kind 'free'"),
        (dict(held_axes="y"), "tuple"),
    ],
)
def test_bad_held_axes_are_refused_in_one_line_naming_motion_held_axes(motion, says):
    base = dict(kind="force", applied_force_N=(1e-3, 0.0, 0.0))
    with pytest.raises(ConfigError) as e:
        micro(**{**base, **motion})
    assert len(e.value.lines) == 1, e.value.lines
    line = e.value.lines[0]
    assert line.startswith("motion.held_axes:") and says in line, line
    assert "(got " in line


def test_no_axes_held_is_the_scenario_without_them():
    """held_axes = [] is the default (the same digest: run keys unchanged)."""
    a = micro(kind="force", applied_force_N=(1e-3, 0.0, 0.0))
    b = micro(kind="force", applied_force_N=(1e-3, 0.0, 0.0), held_axes=[])
    assert b.motion.held_axes is None and a.digest() == b.digest()
    c = micro(kind="spring", spring_stiffness_N_per_m=1.0, puller_velocity_m_per_s=0.1)
    c = c.with_changes(motion={"held_axes": ["y", "z"]})
    assert c.motion.held == (False, True, True) and a.digest() != c.digest()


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


PUSH = dict(
    kind="force",
    applied_force_N=(5e-3, 0.0, 0.0),
    max_time_s=0.004,
    travel_m=2 * D,
    stop_at_rest=False,
)


@pytest.mark.slow
def test_in_a_bed_a_held_depth_stays_constant_where_it_drifts_without_the_hold(cache):
    """micro's bed, a constant force of 5 mN along x for 4 ms (400 steps), gravity on:
    held in y the centre's y is the release's to the bit at every sample (without the
    hold it moves, measured 1e-2 d); the hold's force recorded (``hold_force_N``, 0 on x
    and z), its mean in the report; the momentum balance closes with it (the rod's force
    is a load, not a contact)."""
    free = experiment.run(quick(**PUSH)).dataset
    held = experiment.run(quick(**PUSH, held_axes=["y"])).dataset
    y_free, y = free["y_m"].values, held["y_m"].values
    assert np.all(y == y[0])
    assert np.all(held["vy_m_per_s"].values == 0.0)
    assert np.abs(y_free - y_free[0]).max() > 1e-3 * D  # it drifts
    assert held["displacement_m"].values[-1] > 0.1 * D  # and both moved along x
    h = held["hold_force_N"]
    assert h.attrs["units"] == "N" and "hold_force_N" not in free
    assert np.all(h.values[:, [0, 2]] == 0.0)
    assert np.all(np.isfinite(h.values[:, 1]))
    # the rod's force plus the contact force's y carry the weight: F_c,y + H_y = m g
    sc = quick(**PUSH)
    m = sc.intruder.density_kg_per_m3 * 4 / 3 * math.pi * sc.intruder_radius_m**3
    np.testing.assert_allclose(held["fy_N"].values + h.values[:, 1], m * G, rtol=1e-9)
    report = json.loads(held.attrs["run_report"])["free"]
    assert report["held_axes"] == ["y"]
    assert report["mean_hold_force_N"][1] == pytest.approx(float(h.values[:, 1].mean()))
    assert held.attrs["momentum_residual_worst"] < 1e-9


@pytest.mark.slow
def test_a_held_run_resumed_from_its_checkpoint_equals_the_uninterrupted_one(cache, tmp_path):
    """A spring run held in y and z stopped after its 5th sample and resumed: its path,
    its contact force and the hold's force as the uninterrupted run's, bit for bit (the
    holds and their forces in the checkpoint, the recorded hold series too)."""
    sc = quick(
        kind="spring",
        spring_stiffness_N_per_m=10.0,
        puller_velocity_m_per_s=0.2,
        travel_m=0.3 * D,
        held_axes=["y", "z"],
    ).with_changes(output={"checkpoint_every_s": 1e-9})
    ref = experiment.run(sc).dataset

    class Stop(Exception):
        pass

    def stop(sim, rec, moved, n):
        if len(rec.rows) == 5:
            raise Stop

    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(Stop):
        experiment.run(sc, checkpoint_path=path, progress=stop)
    res = experiment.run(sc, checkpoint_path=path, resume=True).dataset
    for name in ("x_m", "y_m", "z_m", "vx_m_per_s", "fx_N", "fy_N", "hold_force_N"):
        np.testing.assert_array_equal(res[name].values, ref[name].values, err_msg=name)
    assert np.all(res["y_m"].values == res["y_m"].values[0])
    assert (
        json.loads(res.attrs["run_report"])["free"] == json.loads(ref.attrs["run_report"])["free"]
    )


# -------------------------------------------------------------- the CUDA engine
@pytest.mark.slow
def test_the_cuda_engine_holds_axes_as_the_cpu_engine_does():
    """Under the CUDA simulator (bench/cuda/free_gpu_check.py --held): the body thrown into
    a few grains pulled and pushed as in the free check, its y and z held: its y and z
    unchanged on both engines, positions, velocities, the hold's and the contact force
    as the CPU engine's to round-off after 100 steps, the momentum balance closed with
    the hold, and the CUDA run's checkpoint continued on the CPU engine still held."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    p = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "cuda" / "free_gpu_check.py"), "100", "--held"],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["contacts"] >= 1 and r["contact_force"] > 1e-4
    assert r["held_moved"] == 0.0 and r["held_moved_cuda"] == 0.0
    assert r["max_dx_over_d"] < 1e-12 and r["max_dv_over_vmax"] < 1e-10
    assert r["max_df_over_f"] < 1e-10 and r["hold_diff_over_hold"] < 1e-10
    assert r["balance_residual_over_driven"] < 1e-12
    assert r["balance_driven_vs_contact"] < 1e-12
    assert r["continued_held_moved"] == 0.0 and r["continued_dx_over_d"] < 1e-12


# ---------------------------------------------------------- LAMMPS side by side
LAMMPS_CASES = {
    "force": dict(
        kind="force",
        applied_force_N=(5e-3, 0.0, 0.0),
        max_time_s=0.012,
        travel_m=2 * D,
        hold_rotation=True,
        held_axes=["y", "z"],
    ),
    "spring": dict(
        kind="spring",
        spring_stiffness_N_per_m=10.0,
        puller_velocity_m_per_s=0.2,
        travel_m=2.5 * D,
        held_axes=["y"],
    ),
}


@pytest.mark.slow
@pytest.mark.lammps
@pytest.mark.parametrize("kind", LAMMPS_CASES)
def test_held_axes_agree_with_lammps_over_the_first_thousand_steps(kind, cache, tmp_path):
    """The same scenario on both backends (one gamma_n, zeroed springs; gravity on the
    intruder): 200 steps of settle, the release, then 1000 steps of a constant force
    held in y and z (``fix setforce NULL 0.0 0.0``, the last post_force fix) or a spring
    held in y. The held coordinates are the release's on both, to the bit; the path
    along x, the speeds, the contact forces and the hold's force agree to round-off as
    a dense granular flow amplifies it (the free motions' bounds:
    tests/physics/test_free_intruders.py)."""
    from graindrag.lammps import backend as lammps_backend

    sc = lammps_backend.as_lammps_runs_it(quick(**LAMMPS_CASES[kind])).with_changes(
        bed={"keep_contact_history": False}
    )
    ours = experiment.run(sc).dataset
    theirs = lammps_backend.run(sc, workdir=tmp_path / "lammps").dataset
    n = 100
    assert ours.sizes["time"] >= n and theirs.sizes["time"] >= n
    held = [a for a in "xyz" if a in LAMMPS_CASES[kind]["held_axes"]]
    for a in held:
        for ds in (ours, theirs):
            c = ds[f"{a}_m"].values
            assert np.all(c == c[0]), a
        assert ours[f"{a}_m"].values[0] == theirs[f"{a}_m"].values[0], a
        assert np.all(ours[f"v{a}_m_per_s"].values == 0) and np.all(
            theirs[f"v{a}_m_per_s"].values == 0
        )
    for name in ("x_m", "displacement_m"):
        a, b = ours[name].values[:n], theirs[name].values[:n]
        assert np.abs(a[:10] - b[:10]).max() < 1e-15, name
        assert np.abs(a - b).max() < 1e-8 * D, name
    assert np.abs(ours["displacement_m"].values[:n]).max() > 0.5 * D
    assert_groups_agree(
        ours,
        theirs,
        n,
        (
            ("vx_m_per_s", "vy_m_per_s", "vz_m_per_s"),
            ("fx_N", "fy_N", "fz_N"),
            ("hold_force_N",),
            ("applied_force_N",),
        ),
    )
    lift = ours["hold_force_N"].values[:n, 1]
    assert np.abs(lift).max() > 0  # the rod carries something
    for name in ("contacts", "grains_comoving_10", "grains_comoving_50"):
        np.testing.assert_array_equal(theirs[name].values[:n], ours[name].values[:n], name)
