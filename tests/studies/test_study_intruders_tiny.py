"""`graindrag study intruders --scale tiny` end to end (issue 16's CI check for the
intruders study): the single intruder, a side-by-side pair at 2.5 D and a tandem pair at
2.6 D, each pair in the single intruder's bed grown by its offset (the finite-size study's
beds grown 1.5x, poured once for both), steady runs at Fr 3 (Fr 1 left out for CI time);
the report and summary.json carry each intruder's drag against the single intruder's."""

import json

import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import registry
from helpers import cache_at, shared_bed_cache


def test_the_intruders_plan_widens_and_lengthens_each_pair_s_bed():
    runs = registry.runs("intruders", "tiny")
    single = [r for r in runs if r.params["arrangement"] == "single"][0].scenario
    D = single.intruder.diameter_m
    for r in runs:
        sc, p = r.scenario, r.params
        if p["arrangement"] == "single":
            assert not sc.companions
            continue
        (c,) = sc.companions
        assert [c.along_m, c.across_m] == pytest.approx([p["along_D"] * D, p["across_D"] * D])
        assert sc.bed.length_x_m == pytest.approx(single.bed.length_x_m + abs(c.along_m))
        assert sc.bed.length_z_m == pytest.approx(single.bed.length_z_m + abs(c.across_m))
        # the companion's far-side image is as far as the single intruder's own image
        assert sc.bed.length_z_m - abs(c.across_m) == pytest.approx(single.bed.length_z_m)
    assert {r.params["arrangement"] for r in runs} == {"single", "side by side", "tandem"}


@pytest.mark.slow
def test_intruders_study_at_tiny_scale_writes_its_section(tmp_path, tmp_path_factory):
    out = tmp_path / "intruders"
    runner = CliRunner()
    with cache_at(shared_bed_cache(tmp_path_factory)):  # the finite-size study's beds
        r = runner.invoke(
            app, ["study", "intruders", "--scale", "tiny", "--out", str(out), "--workers", "2"]
        )
        assert r.exit_code == 0, r.output
        keys = {x.key for x in registry.runs("intruders", "tiny")}
        assert f"{len(keys)} runs done" in r.output
        ir = json.loads((out / "summary.json").read_text())["intruders"]
        arrs = {row["arrangement"] for row in ir["rows"]}
        assert "single" in arrs and len(arrs) >= 2
        singles = {
            row["froude"]: row["fstar"]["first"]
            for row in ir["rows"]
            if row["arrangement"] == "single"
        }
        for row in ir["rows"]:
            if row["arrangement"] == "single":
                assert row["ratio"] == {"first": {"mean": 1.0, "se": 0.0}}
                continue
            assert set(row["fstar"]) <= {"first", "companion"}
            for who, q in row["ratio"].items():
                if q is not None:  # each intruder's F* over the single intruder's
                    want = row["fstar"][who]["mean"] / singles[row["froude"]]["mean"]
                    assert q["mean"] == pytest.approx(want)
        html = (out / "report.html").read_text()
        assert "Two intruders" in html
        assert (out / "figures" / "intruders.png").exists()
        again = runner.invoke(
            app, ["study", "intruders", "--scale", "tiny", "--out", str(out), "--no-report"]
        )
        assert again.exit_code == 0 and f"0 runs done, {len(keys)} already there" in again.output
