"""`graindrag study depth --scale tiny` end to end (issue 16's CI check for the depth study):
one bed, the intruder grown at two depths, steady runs at a quasi-static and an
inertial Froude number, ramps at two depths; the report and summary.json carry the drag
against depth, its fitted line and hydrostatic coefficient, and the added mass per depth.
And the line fit itself against exact and hand-computed cases."""

import dataclasses
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.errors import ConfigError
from graindrag.studies import added_mass, depth, plan, registry
from graindrag.studies.depth import depth_change, line_fit, local_slopes, point_error, slope_change
from helpers import SYNTHETIC_M_DISP, SYNTHETIC_M_P_G, cache_at, synthetic_beds


def test_the_depth_line_recovers_an_exact_line_and_weights_its_points():
    h = np.array([1.0, 2.0, 4.0, 7.0])
    fit = line_fit(h, 3.0 + 0.5 * h, np.full(4, 0.1))
    assert fit["slope"] == pytest.approx(0.5, rel=1e-12)
    assert fit["intercept"] == pytest.approx(3.0, rel=1e-12)
    # exact points: chi2 = 0, so the errors are those of the error bars alone:
    # var(b) = 1 / (w (n Sxx - Sx^2) / n) with w = 1 / 0.1^2
    sxx = np.sum((h - h.mean()) ** 2)
    assert fit["slope_se"] == pytest.approx(0.1 / math.sqrt(sxx), rel=1e-10)
    # a point with a huge error bar is ignored; an outlier with a small one is not
    y = 3.0 + 0.5 * h
    y[3] += 10.0
    loose = line_fit(h, y, [0.1, 0.1, 0.1, 1e6])
    assert loose["slope"] == pytest.approx(0.5, abs=1e-6)
    tight = line_fit(h, y, [0.1, 0.1, 0.1, 0.1])
    assert tight["slope"] > 1.0 and tight["reduced_chi2"] > 1
    assert tight["slope_se"] > fit["slope_se"] * math.sqrt(tight["reduced_chi2"]) * 0.999
    assert not line_fit([1.0], [2.0], [0.1])["ok"]


def test_local_slopes_of_the_depth_law_show_a_bend_a_line_fit_hides():
    # F* rises at 100 per d_p to h = 10, then at 40 (a floor effect, say): the local
    # slopes recover both exactly; one line through all points has neither
    h = np.array([2.0, 5.0, 10.0, 15.0, 20.0])
    f = np.where(h <= 10, 100 * h, 1000 + 40 * (h - 10))
    err = np.array([3.0, 4.0, 5.0, 6.0, 8.0])
    order = [3, 0, 4, 1, 2]  # the points in any order
    loc = local_slopes(h[order], f[order], err[order])
    assert [(x["from_d"], x["to_d"]) for x in loc] == [(2, 5), (5, 10), (10, 15), (15, 20)]
    assert [x["slope_per_d"] for x in loc] == pytest.approx([100, 100, 40, 40], rel=1e-12)
    # the error of a difference of two independent points over the step
    assert loc[0]["se"] == pytest.approx(5.0 / 3.0, rel=1e-12)
    assert loc[3]["se"] == pytest.approx(10.0 / 5.0, rel=1e-12)
    fit = line_fit(h, f, err)
    assert 40 < fit["slope"] < 100 and fit["reduced_chi2"] > 10


def test_neighbouring_local_slopes_share_a_point_and_their_change_counts_it_once():
    # equal steps dh and equal errors e: s1 - s0 = (f2 - 2 f1 + f0) / dh, variance
    # 6 e^2 / dh^2 (the shared point weighs twice); independent slopes would give 4 e^2 / dh^2
    h, e, dh = np.array([0.0, 2.0, 4.0]), 3.0, 2.0
    f = np.array([0.0, 200.0, 300.0])
    c = slope_change(h, f, np.full(3, e), 0, 1)
    assert c["difference"] == pytest.approx(50.0 - 100.0)
    assert c["difference_se"] == pytest.approx(math.sqrt(6.0) * e / dh, rel=1e-12)
    # the ratio's error by linear propagation, checked against sampling the points
    rng = np.random.default_rng(3)
    fs = f + rng.normal(0.0, e, (200_000, 3))
    r = (fs[:, 2] - fs[:, 1]) / (fs[:, 1] - fs[:, 0])
    assert c["ratio"] == pytest.approx(0.5)
    assert c["ratio_se"] == pytest.approx(np.std(r), rel=0.03)
    # slopes with no point in common: the plain quadrature sum
    h4 = np.array([0.0, 1.0, 3.0, 4.0])
    far = slope_change(h4, [0.0, 10.0, 20.0, 40.0], [1.0, 2.0, 3.0, 4.0], 0, 2)
    assert far["difference_se"] == pytest.approx(math.sqrt(1 + 4 + 9 + 16), rel=1e-12)


def test_a_depth_point_carries_the_larger_of_its_beds_scatter_and_its_runs_errors():
    # two beds that agree by chance to 1 while each run is known to 9: the point's error
    # is 9 / sqrt 2 (the runs' own, as answer.ensemble gives it), not 1
    ens = added_mass.ensemble([700.0, 701.0], [9.0, 9.0])
    assert ens["se"] == pytest.approx(0.5)
    assert point_error(ens) == pytest.approx(9.0 / math.sqrt(2.0))
    # beds that disagree by more than their runs allow: the scatter
    wide = added_mass.ensemble([600.0, 700.0], [9.0, 9.0])
    assert point_error(wide) == pytest.approx(50.0)
    # one run: its own error
    assert point_error(added_mass.ensemble([650.0], [7.0])) == pytest.approx(7.0)


def test_the_depth_plan_puts_every_depth_in_one_bed(monkeypatch):
    runs = registry.runs("depth", "tiny")
    assert len({r.scenario.bed_digest() for r in runs}) == 1  # one pour per replica
    covers = sorted({r.params["cover_d"] for r in runs})
    assert covers == [1, 5]
    d = runs[0].scenario.grains.diameter_m
    D = runs[0].scenario.intruder.diameter_m
    for r in runs:
        assert r.scenario.intruder.depth_m == pytest.approx(r.params["cover_d"] * d + D / 2)
    ramps = [r for r in runs if r.params["kind"] == "accelerating"]
    assert sorted(r.params["cover_d"] for r in ramps) == [1, 5]
    # a depth that leaves no grains under the intruder is refused, naming the field
    monkeypatch.setitem(
        depth.SCALES, "bad", dataclasses.replace(depth.SCALES["tiny"], covers_d=(9,))
    )
    monkeypatch.setitem(plan.BED_RULES, "bad", plan.BED_RULES["tiny"])
    with pytest.raises(ConfigError, match="covers_d"):
        depth.runs("bad")


@pytest.mark.slow
def test_depth_study_at_tiny_scale_writes_its_law(tmp_path):
    out = tmp_path / "depth"
    runner = CliRunner()
    with cache_at(tmp_path / "cache"):
        r = runner.invoke(
            app, ["study", "depth", "--scale", "tiny", "--out", str(out), "--workers", "2"]
        )
        assert r.exit_code == 0, r.output
        keys = {x.key for x in registry.runs("depth", "tiny")}
        assert f"{len(keys)} runs done" in r.output
        summary = json.loads((out / "summary.json").read_text())
        dep = summary["depth"]
        assert {row["cover_d"] for row in dep["rows"]} <= {1, 5}
        fitted = 0
        for fr in ("1.0", "3.0"):
            rs = [x for x in dep["rows"] if x["froude"] == float(fr)]
            fit = dep["laws"][fr]["fit"]
            # a line wherever two depths have a run kept (which runs MSER keeps after 0.6 D
            # depends on the realisation)
            assert fit["ok"] == (len({x["cover_d"] for x in rs}) >= 2)
            if not fit["ok"]:
                continue
            fitted += 1
            assert fit["n"] == len(rs)
            local = dep["laws"][fr]["local"]
            assert len(local) == len(rs) - 1
            if len(rs) == 2:  # one local slope: the line through both points, the same K
                assert local[0]["K"] == pytest.approx(fit["K_slope"], rel=1e-9)
            assert fit["slope"] > 0  # the drag grows with depth
            # the line through the table's own points (recomputed here)
            again = line_fit(
                [x["depth_m"] for x in rs],
                [x["fstar"]["mean"] for x in rs],
                [point_error(x["fstar"]) for x in rs],
            )
            assert fit["slope"] == pytest.approx(again["slope"])
            # K_slope is the slope in hydrostatic units: dF/dh / (phi rho_p g pi R^2)
            sc = registry.runs("depth", "tiny")[0].scenario
            want = (
                fit["slope"]
                * sc.grain_mass_kg
                / (
                    dep["packing_fraction"]
                    * sc.grains.density_kg_per_m3
                    * math.pi
                    * sc.intruder_radius_m**2
                )
            )
            assert fit["K_slope"] == pytest.approx(want)
            # measured depths sit near the nominal ones (the free surface is measured)
            for x in rs:
                assert abs(x["depth_d"] - (x["cover_d"] + 2.5)) < 1.0
        assert fitted >= 1
        # a ramp's added mass wherever both of its steady speeds were kept at its depth
        # (F_steady over the ramp needs two; which runs MSER keeps after 0.6 D depends on
        # the realisation)
        for c in ("1", "5"):
            kept = {x["froude"] for x in dep["rows"] if x["cover_d"] == float(c)}
            assert (c in dep["ramps"]) == (len(kept) >= 2), (c, kept)
        assert dep["ramps"], "no depth kept both steady speeds"
        for ramp in dep["ramps"].values():
            assert ramp["added_mass"]["value"] is not None
            # one replica: one run per acceleration, so no interval and no verdict on depth
            assert ramp["added_mass"]["ci95"] == [None, None]
        if len(dep["ramps"]) == 2:
            assert dep["verdict"]["intervals_apart"] is None
            assert dep["verdict"]["change"] is None  # one bed: no bed-by-bed difference
        else:
            assert dep["verdict"] is None
        # every run is in the table or flagged as not steady (MSER at its limit: left out)
        steady_keys = {
            x.key for x in registry.runs("depth", "tiny") if x.params["kind"] == "steady"
        }
        assert len(dep["rows"]) + sum(not x["mser_inside"] for x in dep["not_steady"]) >= len(
            steady_keys
        )
        html = (out / "report.html").read_text()
        assert "Drag against immersion depth" in html and "K_slope" in html
        assert (out / "figures" / "depth.png").exists()
        assert (out / "figures" / "depth.pdf").exists()
        again = runner.invoke(
            app, ["study", "depth", "--scale", "tiny", "--out", str(out), "--no-report"]
        )
        assert again.exit_code == 0 and f"0 runs done, {len(keys)} already there" in again.output


def _synthetic_beds_added_mass(m_bed, rng):
    """``answer.added_mass`` of the three synthetic beds of ``test_answer_methods`` whose
    added masses are ``m_bed``."""
    steady, runs = synthetic_beds(m_bed, rng)
    return added_mass.added_mass(
        runs,
        steady,
        lambda fr, mean, se: added_mass.interpolated_steady(fr, mean),
        SYNTHETIC_M_P_G,
        SYNTHETIC_M_DISP,
        n_boot=50,
    )


@pytest.mark.parametrize("shift", [1.0, 0.0])
def test_a_change_of_the_added_mass_with_depth_is_measured_bed_by_bed(shift):
    """Beds whose added mass spreads by 1 phi rho_p V (4.6, 5.6, 6.6) from bed to bed,
    each raised by ``shift`` at the deeper position: the two depths' bed-level 95 %
    intervals overlap (each +- t(0.975, 2) x 0.58 ~ 2.5), but the difference taken bed by
    bed cancels the bed's own part and resolves a shift of 1 (noise ~0.06 per bed); with
    no shift its interval holds 0."""
    rng = np.random.default_rng(11)
    shallow = _synthetic_beds_added_mass((4.6, 5.6, 6.6), rng)
    deep = _synthetic_beds_added_mass((4.6 + shift, 5.6 + shift, 6.6 + shift), rng)
    (lo1, hi1), (lo2, hi2) = shallow["ci95"], deep["ci95"]
    assert not (hi1 < lo2 or hi2 < lo1)  # overlapping intervals: no verdict that way
    ch = depth_change(shallow, deep)
    assert ch["n_beds"] == 3
    assert ch["mean"] == pytest.approx(shift, abs=0.15)
    lo, hi = ch["ci95"]
    if shift:
        assert lo > 0 and hi - lo < 1.5
    else:
        assert lo < 0 < hi
    # one bed at either depth: no bed-by-bed difference
    one = dict(shallow, by_bed=dict(per_bed={0: shallow["by_bed"]["per_bed"][0]}))
    assert depth_change(one, deep) is None
    assert depth_change(dict(shallow, by_bed=None), deep) is None
