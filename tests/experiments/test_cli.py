"""The command line: demo (the README's main job, here on a small scenario file), run,
bed and info."""

import pytest
from typer.testing import CliRunner

from graindrag import demo
from graindrag.cli import app
from helpers import small

D = 1.2e-3


@pytest.fixture
def scenario_file(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path / "cache"))
    p = tmp_path / "small.toml"
    p.write_text(small().to_toml())
    return p


@pytest.mark.slow
def test_bed_then_run_then_demo_from_a_scenario_file(scenario_file, tmp_path):
    r = CliRunner()
    out = r.invoke(app, ["bed", str(scenario_file)])
    assert out.exit_code == 0, out.output
    assert "floor load / weight" in out.output
    out = r.invoke(app, ["bed", str(scenario_file)])
    assert "(cached)" in out.output
    out = r.invoke(app, ["run", str(scenario_file), "--out", str(tmp_path / "runs")])
    assert out.exit_code == 0, out.output
    assert len(list((tmp_path / "runs").glob("test-*.nc"))) == 1
    out = r.invoke(
        app,
        [
            "demo",
            "--scenario",
            str(scenario_file),
            "--travel-d",
            "0.2",
            "--out",
            str(tmp_path / "demo"),
        ],
    )
    assert out.exit_code == 0, out.output
    png = tmp_path / "demo" / "drag_demo.png"
    assert png.exists() and png.stat().st_size > 10000
    # the demo's steady runs and its accelerating run, one file each
    assert len(list((tmp_path / "demo").glob("*.nc"))) == len(demo.STEADY_FROUDE) + 1
    # each run's line says its samples; the accelerating run's its start-up from rest
    assert out.output.count(" samples)") == len(demo.STEADY_FROUDE) + 1
    assert "after the start-up from rest" in out.output
    # the figure again from the run files, no simulation
    png.unlink()
    out = r.invoke(
        app, ["demo", "--replot", "--scenario", str(scenario_file), "--out", str(tmp_path / "demo")]
    )
    assert out.exit_code == 0, out.output
    assert png.exists() and png.stat().st_size > 10000
    out = r.invoke(app, ["demo", "--replot", "--out", str(tmp_path / "nothing")])
    assert out.exit_code == 2 and "no run file" in out.output


def test_info_reports_lammps_and_a_preset_cost():
    out = CliRunner().invoke(app, ["info", "thesis"])
    assert out.exit_code == 0, out.output
    assert "LAMMPS: available" in out.output
    assert "476,700 grains" in out.output and "h for the pour and the run" in out.output
    assert "contact model linear_history (gran_hooke_history), grains mono" in out.output


def test_bad_scenario_file_gives_one_clear_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(small().to_toml().replace("restitution = 0.7", "restitution = -0.7", 1))
    out = CliRunner().invoke(app, ["run", str(p)])
    assert out.exit_code == 2
    assert "restitution" in out.output and "-0.7" in out.output


def test_a_study_s_dry_run_estimates_what_is_left_from_its_finished_runs(tmp_path):
    """`--dry-run` of a study with finished runs: besides the rate measured now, the hours
    left at the rate those runs realised (their planned particle-steps over their wall
    times): twice the wall times give twice the hours; no timings, no such line."""
    import json
    import re

    from graindrag.studies import registry, sweep

    runs = sweep.unique_runs(registry.runs("finite-size", "tiny"))
    folder = tmp_path / "fs"
    (folder / "runs").mkdir(parents=True)

    def hours_left(scale):
        timings = {}
        for r in runs[:4]:
            sweep.result_path(folder, r.key).write_bytes(b"")
            timings[r.key] = {"wall_s": 1e4 * scale, "numba_threads": 1, "backend": "graindrag"}
        (folder / "study.json").write_text(json.dumps({"timings": timings}))
        out = (
            CliRunner()
            .invoke(
                app, ["study", "finite-size", "--scale", "tiny", "--out", str(folder), "--dry-run"]
            )
            .output
        )
        m = re.search(r"the runs left ~([0-9.]+) h", out)
        return float(m.group(1)) if m else None, out

    one, out = hours_left(1.0)
    assert one is not None and one > 1, out
    assert re.search(r"\(4 finished\)", out)
    two, _ = hours_left(2.0)
    assert two == pytest.approx(2 * one, rel=0.02)
    (folder / "study.json").write_text(json.dumps({"timings": {}}))
    out = (
        CliRunner()
        .invoke(app, ["study", "finite-size", "--scale", "tiny", "--out", str(folder), "--dry-run"])
        .output
    )
    assert "finished runs realised" not in out


def test_cost_estimates_measure_the_rate_at_a_representative_size():
    """Issue 15: the rate behind `info` and `--dry-run` is measured on a lattice of the
    scenario's own size, capped where the rate per grain has flattened, not on the
    small bed whose fixed cost per step made the estimates several times too long."""
    from graindrag.cli import RATE_LATTICE_MAX, _measured_rate

    rate, n = _measured_rate(n_grains=8000)
    assert 7000 < n < 9000 and rate > 0
    _, n = _measured_rate(n_grains=10 * RATE_LATTICE_MAX)
    assert 0.9 * RATE_LATTICE_MAX < n <= RATE_LATTICE_MAX
    out = CliRunner().invoke(app, ["info", "thesis"]).output
    assert f"a {n:,}-grain lattice at rest" in out


def _cuda_scenario(tmp_path):
    from graindrag.scenario import preset

    p = tmp_path / "on_cuda.toml"
    p.write_text(preset("tiny").with_changes(numerics={"device": "cuda"}).to_toml())
    return p


def test_info_on_a_cuda_scenario_without_a_gpu_says_so_and_gives_no_cpu_rate(tmp_path, monkeypatch):
    """Issue 37, item 7: `info` names the device the scenario asks for and whether this
    machine has it; without one (this machine, or a CUDA driver that finds none) it says
    it cannot rate it, instead of the CPU's rate as the scenario's, and exits 0."""
    from graindrag.cuda import engine

    if engine.cuda_available():  # a machine with a GPU: make it one without
        monkeypatch.setattr(engine, "cuda_available", lambda: False)
    out = CliRunner().invoke(app, ["info", str(_cuda_scenario(tmp_path))])
    assert out.exit_code == 0, out.output
    assert "device cuda (numerics.device): not available on this machine" in out.output
    assert "its rate cannot be measured here" in out.output
    assert "no time estimate" in out.output
    assert "particle-steps/s" not in out.output and "h for the pour" not in out.output
    # what does not need the device is still reported
    assert "contact time" in out.output and "grains" in out.output


def test_info_rates_a_cuda_scenario_on_the_cuda_device_where_there_is_one(tmp_path, monkeypatch):
    """With a device found, the rate is measured on it (``_measured_rate(...,
    device="cuda")``, here a stand-in: no GPU on the test machine) and said to be its;
    Numba's simulator is named and not rated."""
    import numba
    from numba import cuda

    from graindrag import cli
    from graindrag.cuda import engine

    asked = []

    def rate(sc, n_grains=None, device="cpu"):
        asked.append((device, sc.numerics.device))
        return 3.0e8, 20000

    class Device:
        name = b"Stand-in GPU"

    monkeypatch.setattr(engine, "cuda_available", lambda: True)
    monkeypatch.setattr(cuda, "get_current_device", lambda: Device())
    monkeypatch.setattr(numba.config, "ENABLE_CUDASIM", 0)
    monkeypatch.setattr(cli, "_measured_rate", rate)
    out = CliRunner().invoke(app, ["info", str(_cuda_scenario(tmp_path))])
    assert out.exit_code == 0, out.output
    assert asked == [("cuda", "cuda")]
    assert "device cuda (numerics.device): available (Stand-in GPU), double precision" in out.output
    assert "at 3e+08 particle-steps/s (measured now on this machine's CUDA device" in out.output
    monkeypatch.setattr(numba.config, "ENABLE_CUDASIM", 1)
    out = CliRunner().invoke(app, ["info", str(_cuda_scenario(tmp_path))])
    assert out.exit_code == 0, out.output
    assert "simulated (NUMBA_ENABLE_CUDASIM=1)" in out.output and "no time estimate" in out.output
    assert len(asked) == 1
