"""Beds carry their contact histories; damaged beds and checkpoints are caught in one line."""

import os
import subprocess
import sys

import numpy as np
import pytest

import graindrag as gd
from graindrag import bed, experiment
from graindrag.errors import CorruptFile
from helpers import D, cache_at, poured_bed, small


def test_a_bed_rebuilt_from_its_state_continues_with_its_tangential_springs():
    """A settled bed continued in place and the same bed rebuilt from ``sim.state`` (which
    carries the springs) agree to round-off after 2000 steps; rebuilt without the
    springs, the bed sags as friction is remobilised (1e-4 d against 1e-12 d)."""
    sim = poured_bed(n_layers=6, width_d=8, steps=30000)
    st = sim.state
    # settled (the premise: a grain still moving makes the continuation chaotic; after
    # 20000 steps one of this pour's grains still moved at 1 cm/s, and the two copies
    # then parted by 4e-6 d from round-off)
    assert np.abs(st.velocity_m_per_s).max() < 1e-3
    assert st.history is not None and len(st.history.pair_ids) > 2 * sim.n
    bare = st.copy()
    bare.history = None
    m = gd.thesis_grain()
    with_h = gd.Simulation(st, sim.box, [m], sim.dt)
    without = gd.Simulation(bare, sim.box, [m], sim.dt)
    for s in (sim, with_h, without):
        s.run(2000)
    err_with = np.abs(with_h.position_m - sim.position_m).max() / D
    err_without = np.abs(without.position_m - sim.position_m).max() / D
    assert err_with < 1e-9
    assert err_without > 1e-6


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("cache")) as path:
        yield path


@pytest.mark.slow
def test_run_from_the_cached_bed_equals_the_run_from_the_bed_in_memory(cache):
    sc = small()
    res_poured = experiment.run(sc)  # pours: the bed in memory
    assert res_poured.bed_report["cached"] is False
    res_cached = experiment.run(sc)  # the same bed read back from the cache
    assert res_cached.bed_report["cached"] is True
    st, _ = bed.bed(sc)
    assert len(st.history.pair_ids) > st.n and len(st.history.floor_ids) > 0
    for name in ("drag_N", "x_m", "contacts"):
        np.testing.assert_array_equal(
            res_cached.dataset[name].values, res_poured.dataset[name].values
        )


def _cached_files(sc):
    key = sc.bed_digest()
    root = bed.cache_dir() / "beds"
    return root / f"{key}.npz", root / f"{key}.json"


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncated", "one byte changed", "json cut"])
def test_a_damaged_cached_bed_is_reported_in_one_line_and_poured_again(cache, capfd, damage):
    sc = small()
    bed.bed(sc)
    npz, meta = _cached_files(sc)
    good = npz.read_bytes()
    if damage == "truncated":
        npz.write_bytes(good[: len(good) // 2])
    elif damage == "one byte changed":
        bad = bytearray(good)
        bad[len(bad) // 2] ^= 0xFF
        npz.write_bytes(bytes(bad))
    else:
        meta.write_text(meta.read_text()[:40])
    capfd.readouterr()
    st, rep = bed.bed(sc)
    err = capfd.readouterr().err.strip().splitlines()
    assert rep["cached"] is False
    assert len(err) == 1 and "pouring the bed again" in err[0], err
    assert str(npz if damage != "json cut" else meta) in err[0]
    assert "Traceback" not in "\n".join(err)
    st2, rep2 = bed.bed(sc)  # the re-poured bed is cached again, and good
    assert rep2["cached"] is True
    np.testing.assert_array_equal(st2.position_m, st.position_m)


@pytest.mark.slow
def test_the_cli_re_pours_a_damaged_bed_without_a_traceback(cache, tmp_path):
    sc = small()
    bed.bed(sc)
    npz, _ = _cached_files(sc)
    npz.write_bytes(npz.read_bytes()[:1000])  # a partial copy, as a new user might make
    scen = tmp_path / "s.toml"
    scen.write_text(sc.to_toml())
    env = dict(os.environ, GRAINDRAG_CACHE=str(cache))
    out = subprocess.run(
        [sys.executable, "-m", "graindrag.cli", "bed", str(scen)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr + out.stdout
    assert "pouring the bed again" in out.stderr
    assert "grains" in out.stdout


@pytest.mark.slow
def test_a_damaged_checkpoint_is_refused_with_what_to_do(cache, tmp_path):
    sc = small(output={"checkpoint_every_s": 1e-9, "record_every_steps": 20})
    ckpt = tmp_path / "run.ckpt.npz"
    experiment.run(sc, checkpoint_path=ckpt)
    assert ckpt.exists()
    saved = experiment.load_checkpoint(ckpt)  # a good one loads
    assert int(saved["done"]) > 0
    good = ckpt.read_bytes()
    for bad in (good[: len(good) // 3], good[:-200] + bytes(200)):
        ckpt.write_bytes(bad)
        with pytest.raises(CorruptFile) as e:
            experiment.run(sc, checkpoint_path=ckpt, resume=True)
        msg = str(e.value)
        assert "\n" not in msg and str(ckpt) in msg and "delete it" in msg


def test_the_bed_digest_changes_with_the_physics_version(monkeypatch):
    import graindrag.kernels as kernels

    sc = small()
    before = sc.bed_digest()
    monkeypatch.setattr(kernels, "PHYSICS_VERSION", kernels.PHYSICS_VERSION + "-other")
    assert sc.bed_digest() != before


def test_the_cli_refuses_a_damaged_checkpoint_in_one_line(cache, tmp_path):
    from typer.testing import CliRunner

    from graindrag.cli import app

    sc = small()
    scen = tmp_path / "s.toml"
    scen.write_text(sc.to_toml())
    out = tmp_path / "runs"
    out.mkdir()
    ckpt = out / f"{sc.name}-{sc.digest()}.ckpt.npz"
    ckpt.write_bytes(b"PK\x03\x04 a partial copy")
    r = CliRunner().invoke(app, ["run", str(scen), "--out", str(out), "--resume"])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and str(ckpt) in lines[0] and "delete it" in lines[0]
    assert "Traceback" not in r.output


@pytest.mark.slow
def test_an_experiment_refuses_a_time_step_its_bed_cannot_take(cache):
    """AB4 at 7e-6 s passes every pair's check (the fastest, the grain-grain tangential
    mode, allows 1.25e-5 s) but not the bed's: the rotation-dominated 'gear' mode of the
    packed contact network (omega ~ 8.6e4 rad/s) allows ~5.4e-6 s.  The bed is poured at
    4e-6 s (``bed.pour_dt_s``), and the experiment stops before its first step, naming
    the mode and the largest stable dt; the poured bed's report carries its check."""
    sc = small(numerics={"integrator": "ab4", "dt_s": 7e-6}, bed={"pour_dt_s": 4e-6})
    with pytest.raises(gd.ConfigError) as e:
        experiment.run(sc)
    msg = str(e.value)
    assert msg.startswith("numerics.dt_s") and "gear" in msg and "largest stable dt" in msg
    dt_max = float(msg.split("largest stable dt ")[1].split(" s")[0])
    assert 4.5e-6 < dt_max < 6.5e-6
    _, rep = bed.bed(sc)
    assert rep["stability"]["integrator"] == "ab4" and rep["stability"]["dt_s"] == 4e-6
    assert rep["stability"]["omega_dt"] < rep["stability"]["limit"]


class _Stop(Exception):
    pass


@pytest.mark.slow
def test_a_pour_stopped_part_way_resumes_to_the_same_bed_bit_for_bit(tmp_path, capfd):
    """A long pour checkpoints beside the cache entry it makes: stopped after its third
    settle check (as a killed session stops it) and poured again, it goes on from its
    last checkpoint to the bed the pour never stopped makes, bit for bit, springs
    included; the checkpoint is gone once the bed is cached. A damaged pour checkpoint is
    reported in one line and the pour starts afresh."""
    sc = small(
        output={"checkpoint_every_s": 1e-6},  # a checkpoint at every check
        bed={"length_x_m": 10 * D, "length_z_m": 10 * D, "height_m": 5 * D},
        intruder={"diameter_m": 2 * D, "depth_m": 2 * D},
    )
    with cache_at(tmp_path / "whole"):  # the reference saves none (output is not in the
        whole, rep_whole = bed.bed(sc.with_changes(output={"checkpoint_every_s": 1e9}))
        assert not list((tmp_path / "whole" / "beds").glob("*.ckpt.npz"))  # bed digest)
    calls = []

    def stop_third(sim, ke, vmax):
        calls.append(sim.time_s)
        if len(calls) == 3:
            raise _Stop

    with cache_at(tmp_path / "stopped"):
        with pytest.raises(_Stop):
            bed.bed(sc, progress=stop_third)
        ckpt = tmp_path / "stopped" / "beds" / f"{sc.bed_digest()}.pour.ckpt.npz"
        assert ckpt.exists()
        resumed, rep = bed.bed(sc)
        assert "resuming the bed at t = " in capfd.readouterr().err
        assert not ckpt.exists()
    for a, b in (
        (whole.position_m, resumed.position_m),
        (whole.velocity_m_per_s, resumed.velocity_m_per_s),
        (whole.omega_rad_per_s, resumed.omega_rad_per_s),
        (whole.history.pair_xi_m, resumed.history.pair_xi_m),
        (whole.history.pair_ids, resumed.history.pair_ids),
    ):
        np.testing.assert_array_equal(a, b)
    assert rep["settle_time_s"] == rep_whole["settle_time_s"] > calls[-1]
    with cache_at(tmp_path / "damaged"):
        with pytest.raises(_Stop):
            bed.bed(sc, progress=lambda *a: (_ for _ in ()).throw(_Stop()))
        ckpt = tmp_path / "damaged" / "beds" / f"{sc.bed_digest()}.pour.ckpt.npz"
        ckpt.write_bytes(ckpt.read_bytes()[:1000])
        again, _ = bed.bed(sc)
        err = capfd.readouterr().err
        assert "settling the bed afresh" in err and "Traceback" not in err
    np.testing.assert_array_equal(again.position_m, whole.position_m)
