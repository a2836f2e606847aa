"""`graindrag study finite-size --scale tiny` end to end (issue 13's CI check): the base bed
and each dimension grown 1.5x, poured and run through a local Dask cluster; the report and
summary.json carry the finite-size table, the standard-bed choice and the zone of
influence; a second invocation skips every finished run."""

import json

import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import plan, registry
from helpers import cache_at, shared_bed_cache


@pytest.mark.slow
def test_finite_size_study_at_tiny_scale_writes_its_table(tmp_path, tmp_path_factory):
    out = tmp_path / "fs"
    runner = CliRunner()
    with cache_at(shared_bed_cache(tmp_path_factory)):  # its beds: the intruders study's
        r = runner.invoke(
            app, ["study", "finite-size", "--scale", "tiny", "--out", str(out), "--workers", "2"]
        )
        assert r.exit_code == 0, r.output
        runs = registry.runs("finite-size", "tiny")
        keys = {x.key for x in runs}
        assert len(keys) == 10  # base + 4 dimensions x 1.5, at Fr 0.3 and 3
        assert all((out / "runs" / f"{k}.nc").exists() for k in keys)
        summary = json.loads((out / "summary.json").read_text())
        fs = summary["finite_size"]
        assert set(fs["standard_95"]) == set(fs["standard_stands_95"]) == set(plan.DIMENSIONS)
        assert set(fs["drift_from_standard"]) == {"0.3", "3.0"}
        for fr in ("0.3", "3.0"):
            for dim in plan.DIMENSIONS:
                (step,) = fs["table"][fr][dim]["steps"]  # one step: 1 -> 1.5
                assert step["from_factor"] == 1.0 and step["to_factor"] == 1.5
                assert step["tolerance"] >= 0.03
                if step["change"] is None:  # a level whose run is not steady (0.3 D)
                    assert not step["passes"]
                    continue
                lv = fs["table"][fr][dim]["levels"]
                assert step["change"] == (lv[1]["mean"] - lv[0]["mean"]) / lv[0]["mean"]
                assert step["passes"] == (abs(step["change"]) < step["tolerance"])
                assert step["passes_95"] == (
                    abs(step["change"]) < 1.96 * step["change_se"] and abs(step["change"]) < 0.03
                )
        # 0.3 D of travel: some runs are not steady (flagged, left out); some steps get a
        # change (at Fr = 3 before the contact-model tier's round-off change, at Fr = 0.3
        # or 3 since: which runs reach steady state in 0.3 D depends on the realisation)
        assert any(
            fs["table"][fr][d]["steps"][0]["change"] is not None
            for fr in fs["table"]
            for d in plan.DIMENSIONS
        )
        assert set(fs["standard"]) == set(plan.DIMENSIONS)
        assert {z["froude"] for z in fs["zone"]} == {0.3, 3.0}
        assert all(z["reach_D"]["mean"] > 0.5 for z in fs["zone"])  # grains move beyond D/2
        html = (out / "report.html").read_text()
        assert "Finite size: the standard bed" in html and "Zone of influence" in html
        assert (out / "figures" / "finite_size.png").exists()
        assert (out / "figures" / "finite_size.pdf").exists()
        again = runner.invoke(
            app, ["study", "finite-size", "--scale", "tiny", "--out", str(out), "--no-report"]
        )
        assert again.exit_code == 0 and "0 runs done, 10 already there" in again.output
