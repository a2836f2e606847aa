"""`graindrag study fluidised --scale tiny` end to end (issue 16's CI check for the
fluidised study): one bed as poured, on a vibrated floor (Gamma = 2) and blown through by
a gas (0.8 U_mf); steady runs and a ramp under each; the report and summary.json carry
the drag under each condition against the bed as poured and the added mass per
condition."""

import json
import math

import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import registry
from helpers import RHO_F, RHO_P, G, cache_at, di_felice, shared_bed_cache


def test_the_fluidised_plan_shares_one_bed_and_sets_gamma_and_u_over_u_mf():
    runs = registry.runs("fluidised", "tiny")
    assert len({r.scenario.bed_digest() for r in runs}) == 1  # the conditions share it
    kinds = {r.params["condition"] for r in runs}
    assert kinds == {"none", "vibrated", "gas"}
    for r in runs:
        sc = r.scenario
        if r.params["condition"] == "vibrated":
            fl = sc.floor
            gamma = fl.vibration_amplitude_m * (2 * math.pi * fl.vibration_frequency_hz) ** 2 / G
            assert gamma == pytest.approx(2.0) and fl.vibration_axis == "y"
            assert not sc.gas.on
        elif r.params["condition"] == "gas":
            u = sc.gas.superficial_velocity_m_per_s
            # U / 0.8 carries a grain's buoyant weight by Di Felice's law at eps = 0.4
            weight = (RHO_P - RHO_F) * G * math.pi / 6 * sc.grains.diameter_m**3
            assert di_felice(0.4, u / 0.8) == pytest.approx(weight, rel=1e-6)
            assert not sc.floor.vibrated
        else:
            assert not sc.gas.on and not sc.floor.vibrated
    # a steady run per speed and a ramp under every condition
    for k in kinds:
        mine = [r for r in runs if r.params["condition"] == k]
        assert sorted(r.params["froude"] for r in mine if r.params["kind"] == "steady") == [
            1.0,
            3.0,
        ]
        assert [r.params["acceleration"] for r in mine if r.params["kind"] != "steady"] == [10.0]


@pytest.mark.slow
def test_fluidised_study_at_tiny_scale_writes_its_section(tmp_path, tmp_path_factory):
    out = tmp_path / "fluidised"
    runner = CliRunner()
    with cache_at(shared_bed_cache(tmp_path_factory)):  # the finite-size study's base bed
        r = runner.invoke(
            app, ["study", "fluidised", "--scale", "tiny", "--out", str(out), "--workers", "2"]
        )
        assert r.exit_code == 0, r.output
        keys = {x.key for x in registry.runs("fluidised", "tiny")}
        assert f"{len(keys)} runs done" in r.output
        fl = json.loads((out / "summary.json").read_text())["fluidised"]
        conds = {c["kind"]: c for c in fl["conditions"]}
        assert set(conds) == {"none", "vibrated", "gas"}
        gas = conds["gas"]
        # U / U_mf at the bed's measured packing: U over the law's U_mf there
        u = registry.runs("fluidised", "tiny")[-1].scenario.gas.superficial_velocity_m_per_s
        assert gas["u_over_umf"] == pytest.approx(u / gas["u_mf_law_m_per_s"], rel=1e-9)
        assert abs(gas["u_over_umf"] - 0.8) < 0.1
        assert gas["u_mf_law_m_per_s"] > gas["u_mf_ergun_m_per_s"]
        assert 0.55 < conds["none"]["packing_fraction"] < 0.65
        assert conds["vibrated"]["gamma"] == 2.0
        # the share of the weight the gas carries at the start, over the gas runs: below
        # U_mf the floor still carries part of it (the tiny bed's gas carried 55 %)
        lo, hi = gas["weight_carried_fraction"]
        assert 0.3 < lo <= hi < 1.0
        assert conds["none"]["weight_carried_fraction"] is None
        # the layer profiles just before the motion: one snapshot of the settled bed per
        # run, ten of the gas-blown bed over its last 1000 steps; the bed's middle layers
        # near its bulk packing, the temperature measured in each
        assert conds["none"]["profile"]["snapshots"] == conds["none"]["runs"]
        assert conds["gas"]["profile"]["snapshots"] == 10 * conds["gas"]["runs"]
        for c in conds.values():
            p = c["profile"]
            assert 0.5 < max(p["packing_fraction"]) < 0.7
            assert all(t is not None and t >= 0 for t in p["granular_temperature_m2_per_s2"][:6])
        for c in fl["conditions"]:
            for fr, q in c["ratio"].items():
                want = c["steady"][fr]["mean"] / conds["none"]["steady"][fr]["mean"]
                assert q["mean"] == pytest.approx(want)
                assert q["within_se"] > 0  # from the runs' own errors (one replica each)
        # every steady run is in a table or flagged as not steady
        n_steady = sum(
            1 for x in registry.runs("fluidised", "tiny") if x.params["kind"] == "steady"
        )
        assert (
            sum(len(c["steady"]) for c in fl["conditions"])
            + sum(not x["mser_inside"] for x in fl["not_steady"])
            >= n_steady
        )
        html = (out / "report.html").read_text()
        assert "Drag in a fluidised bed" in html and "one-way coupled" in html
        assert f"the gas carries {lo:.3f}" in html
        assert (out / "figures" / "fluidised.png").exists()
        assert (out / "figures" / "fluidised.pdf").exists()
        assert (out / "figures" / "fluidised_profiles.png").exists()
        again = runner.invoke(
            app, ["study", "fluidised", "--scale", "tiny", "--out", str(out), "--no-report"]
        )
        assert again.exit_code == 0 and f"0 runs done, {len(keys)} already there" in again.output
