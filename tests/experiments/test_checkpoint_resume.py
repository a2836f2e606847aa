"""A run killed with SIGKILL part-way and resumed equals an uninterrupted run."""

import os
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

from graindrag import experiment
from graindrag.results import Results
from helpers import cache_at, small

D = 1.2e-3


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_drag_series(tmp_path):
    env = dict(os.environ, GRAINDRAG_CACHE=str(tmp_path / "cache"))
    sc = small(
        motion={"travel_m": 3 * D}, output={"checkpoint_every_s": 0.2, "record_every_steps": 20}
    )
    scen = tmp_path / "s.toml"
    scen.write_text(sc.to_toml())
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "graindrag.cli", "run", str(scen), "--out", str(out)]
    ckpt = out / f"{sc.name}-{sc.digest()}.ckpt.npz"
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert ckpt.exists(), "no checkpoint was written"
    first = np.load(ckpt)["done"]
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
        try:
            if np.load(ckpt)["done"] > first:
                break
        except (OSError, ValueError, KeyError):
            pass
    assert proc.poll() is None, "the run finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = int(np.load(ckpt)["done"])
    assert not (out / f"{sc.name}-{sc.digest()}.nc").exists()

    done = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    resumed = Results.read(out / f"{sc.name}-{sc.digest()}.nc").dataset
    assert not ckpt.exists()

    with cache_at(env["GRAINDRAG_CACHE"]):
        ref = experiment.run(sc).dataset  # uninterrupted, same bed
    n_settle = int(round(sc.motion.settle_time_s / sc.numerics.dt_s))
    assert 0 < killed_at < n_settle + int(sc.motion.duration_s() / sc.numerics.dt_s)
    assert resumed.sizes["time"] == ref.sizes["time"]
    np.testing.assert_array_equal(resumed["drag_N"].values, ref["drag_N"].values)
    np.testing.assert_array_equal(resumed["x_m"].values, ref["x_m"].values)


@pytest.mark.parametrize("integrator", ["verlet", "ab4"])
def test_the_portable_checkpoint_continues_as_the_uninterrupted_run(integrator):
    """A checkpoint's portable state (by id: positions, velocities, spins, springs, last
    forces, AB4's history) rebuilds an engine that continues colliding grains as the run
    that was not interrupted (the same bits here: one device, the same thread count);
    without AB4's history the continued run departs (2e-5 d in 200 steps)."""
    import graindrag as gd

    R = 6e-4
    D = 2 * R
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=8 * D, length_z_m=8 * D)
    rng = np.random.default_rng(3)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 3)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.05, pos.shape))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = gd.Simulation(st, box, [m], 2e-6, integrator=integrator)
        a.run(300)
        saved = a.checkpoint()
        a.run(200)
        b = gd.Simulation(st, box, [m], 2e-6, integrator=integrator)
        b.restore(saved, exact=False)
        b.run(200)
        assert b.step_count == a.step_count
        assert np.array_equal(a.unwrapped_position_m, b.unwrapped_position_m)
        if integrator == "ab4":
            c = gd.Simulation(st, box, [m], 2e-6, integrator=integrator)
            c.restore(
                {k: v for k, v in saved.items() if not k.startswith("portable_integrator")},
                exact=False,
            )
            c.run(200)
            assert np.abs(a.unwrapped_position_m - c.unwrapped_position_m).max() > 1e-7 * D
