"""The command line: demo (the README's main job, here on a small scenario file), run,
bed and info."""


import pytest
from typer.testing import CliRunner

from graindrag import demo
from graindrag.cli import app
from test_experiments import small

D = 1.2e-3


@pytest.fixture
def scenario_file(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path / "cache"))
    p = tmp_path / "small.toml"
    p.write_text(small().to_toml())
    return p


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
    out = r.invoke(app, ["demo", "--scenario", str(scenario_file), "--travel-d", "0.2",
                         "--out", str(tmp_path / "demo")])
    assert out.exit_code == 0, out.output
    png = tmp_path / "demo" / "drag_demo.png"
    assert png.exists() and png.stat().st_size > 10000
    # the demo's steady runs and its accelerating run, one file each
    assert len(list((tmp_path / "demo").glob("*.nc"))) == len(demo.STEADY_FROUDE) + 1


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

    from graindrag.studies import plan, sweep

    runs = sweep.unique_runs(plan.plan("finite-size", "tiny"))
    folder = tmp_path / "fs"
    (folder / "runs").mkdir(parents=True)

    def hours_left(scale):
        timings = {}
        for r in runs[:4]:
            sweep.result_path(folder, r.key).write_bytes(b"")
            timings[r.key] = {"wall_s": 1e4 * scale, "numba_threads": 1,
                              "backend": "graindrag"}
        (folder / "study.json").write_text(json.dumps({"timings": timings}))
        out = CliRunner().invoke(app, ["study", "finite-size", "--scale", "tiny", "--out",
                                       str(folder), "--dry-run"]).output
        m = re.search(r"the runs left ~([0-9.]+) h", out)
        return float(m.group(1)) if m else None, out

    one, out = hours_left(1.0)
    assert one is not None and one > 1, out
    assert re.search(r"\(4 finished\)", out)
    two, _ = hours_left(2.0)
    assert two == pytest.approx(2 * one, rel=0.02)
    (folder / "study.json").write_text(json.dumps({"timings": {}}))
    out = CliRunner().invoke(app, ["study", "finite-size", "--scale", "tiny", "--out",
                                   str(folder), "--dry-run"]).output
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
