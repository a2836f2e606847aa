"""The command line runs: demo (at tiny scale) and info."""

from typer.testing import CliRunner

from graindrag.cli import app


def test_demo_pours_a_bed_that_rests_on_the_floor():
    out = CliRunner().invoke(app, ["demo", "--layers", "3", "--width-d", "6"])
    assert out.exit_code == 0, out.output
    assert "floor load / weight = 0.99" in out.output or "floor load / weight = 1.00" in out.output


def test_info_reports_lammps():
    out = CliRunner().invoke(app, ["info"])
    assert out.exit_code == 0 and "LAMMPS: available" in out.output
