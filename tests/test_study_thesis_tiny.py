"""`graindrag study thesis --scale tiny` end to end (issue 4's CI check): every study of the
thesis runs through a local Dask cluster, the report renders with every figure and the
comparison with the thesis, and a second invocation skips every finished run."""

import json
import re

from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import plan

FIGURES = ("fig3_2_contact_law", "fig3_6_setup", "fig3_9_velocity_slice",
           "fig3_10_velocity_profiles", "fig3_11_steady_drag", "fig3_12_vertical_setup",
           "fig3_13_vertical", "fig4_1_unsteady",
           "fig4_2_density", "fig4_3_stiffness", "fig4_4_restitution", "fig4_5_friction",
           "fig4_6_comoving", "fig4_7_fit", "extra_f_prime_vs_displacement", "extra_force_chains")


def test_study_thesis_tiny_runs_and_its_report_renders(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "thesis-tiny"
    r = CliRunner().invoke(app, ["study", "thesis", "--scale", "tiny", "--out", str(out)])
    assert r.exit_code == 0, r.output
    n = len({x.key for x in plan.plan("thesis", "tiny")})
    assert f"{n} runs done, 0 already there, 0 failed" in r.output
    assert len(list((out / "runs").glob("*.nc"))) == n
    assert not list((out / "runs").glob("*.ckpt.npz"))
    html = (out / "report.html").read_text()
    assert "Our numbers beside the thesis" in html
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").exists(), name
        assert (out / "figures" / f"{name}.pdf").exists(), name
        assert f"<b>{name}</b>" in html, name
    assert len(re.findall(r"data:image/png;base64,", html)) == len(FIGURES)
    # every thesis number appears beside one of ours, with a verdict
    for thesis_value in ("1.3", "0.850", "0.820", "17.6", "4.4"):
        assert f">{thesis_value}<" in html, thesis_value
    man = json.loads((out / "study.json").read_text())
    assert len(man["timings"]) == n and all("wall_s" in t for t in man["timings"].values())
    again = CliRunner().invoke(app, ["study", "thesis", "--scale", "tiny", "--out", str(out),
                                     "--no-report"])
    assert again.exit_code == 0, again.output
    assert f"0 runs done, {n} already there" in again.output
