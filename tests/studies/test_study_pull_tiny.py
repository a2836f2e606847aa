"""The pull study (issue 35 item 4): its analysis on cases with known answers, and
`graindrag study pull --scale tiny` end to end (two constant forces and one spring in the
tiny studies' shared bed); the summary carries the terminal speed, the response law's
prediction and the stick-slip, each with what can fail."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import pull, registry, response_report
from helpers import cache_at, shared_bed_cache


# ------------------------------------------------------------------ analysis
def test_the_slip_detector_finds_the_drops_of_a_saw_tooth():
    """A force loading at a constant rate with 6 sudden drops of known sizes (spread over
    3 samples each) and Gaussian noise of 1e-3: the noise estimate is the noise's sigma
    (its increments' robust spread over sqrt 2, within 15 %), and the slips beyond the
    threshold (5 sqrt 2 sigma) are exactly the 6 drops, each measured within 4 sigma
    and the loading over its samples of its size; at 1 sigma the noise alone makes slips."""
    rng = np.random.default_rng(1)
    n, sigma = 3000, 1e-3
    f = 0.2 + 2e-4 * np.arange(n)
    sizes = [0.05, 0.12, 0.03, 0.2, 0.08, 0.15]
    at = [400, 800, 1300, 1700, 2200, 2700]
    for i, dF in zip(at, sizes):
        for j in range(3):
            f[i + j :] -= dF / 3
    f += rng.normal(0, sigma, n)
    noise = pull.increment_noise(f)
    assert noise == pytest.approx(sigma, rel=0.15)
    slips = pull.detect_slips(f, pull.slip_threshold(noise))
    assert len(slips) == len(sizes)
    assert len(pull.detect_slips(f, noise)) > 2 * len(sizes)
    for (p, q), i, dF in zip(slips, at, sizes):
        # the peak and the trough a few samples out where the noise tops them
        assert i - 8 <= p <= i - 1 and i + 2 <= q <= i + 10
        assert f[p] - f[q] == pytest.approx(dF, abs=4 * sigma + (q - p) * 2e-4)
    ss = pull.stick_slip_of(np.arange(n) * 1e-3, f, 1e-3 * np.arange(n), 1e-3)
    assert ss["slips"] == 6 and ss["drops_N"] == pytest.approx([f[p] - f[q] for p, q in slips])


def test_a_smooth_ramp_has_no_slips():
    f = np.linspace(0, 1, 500) + np.random.default_rng(2).normal(0, 1e-4, 500)
    assert pull.detect_slips(f, pull.slip_threshold(pull.increment_noise(f))) == []


def test_the_terminal_speed_inverts_the_steady_law_on_its_rising_branch():
    """A law linear in log Fr between its points (as the answer study's is read): the
    root of F*(Fr) = F is exact on a segment, the crossing on the rising branch is taken
    where the law first dips (the stable one), and a force below the law's minimum or
    above its last point has none."""
    fr = [0.03, 0.1, 0.3, 1.0, 3.0]
    f = [1980.0, 1967.0, 1958.0, 2073.0, 2500.0]
    want = math.exp(math.log(1.0) + (2300 - 2073) / (2500 - 2073) * math.log(3.0))
    assert pull.invert_law(fr, f, 2300.0) == pytest.approx(want, rel=1e-12)
    # 1970 is crossed twice going down (0.03 -> 0.1) and once going up (0.3 -> 1)
    up = math.exp(math.log(0.3) + (1970 - 1958) / (2073 - 1958) * math.log(1 / 0.3))
    assert pull.invert_law(fr, f, 1970.0) == pytest.approx(up, rel=1e-12)
    assert math.isnan(pull.invert_law(fr, f, 1950.0))  # below the minimum
    assert math.isnan(pull.invert_law(fr, f, 2600.0))  # beyond the table
    law = dict(froude=fr, fstar=f, se_at=lambda x: 10.0 + 0 * np.asarray(x))
    r = pull.law_terminal_froude(law, 2300.0)
    assert r["ci95"][0] < r["froude"] < r["ci95"][1]
    assert r["ci95"][1] == pytest.approx(pull.invert_law(fr, f, 2300 + 19.6))


def test_the_terminal_speed_is_the_steady_part_and_a_run_still_accelerating_is_flagged():
    """An exponential approach to Fr 1.5 (time constant a tenth of the run) with 1 %
    noise: steady, its terminal Fr within 1 % and the noise its spread; a run still
    accelerating (a straight ramp) is not steady (MSER at its limit)."""
    rng = np.random.default_rng(3)
    t = np.linspace(0, 0.5, 1000)
    fr = 1.5 * (1 - np.exp(-t / 0.05)) + rng.normal(0, 0.015, t.size)
    ts = pull.terminal_speed(t, 0.1 * fr, fr)
    assert ts["steady"] and ts["froude"] == pytest.approx(1.5, rel=0.01)
    assert ts["v_noise"] == pytest.approx(0.1 * 0.015, rel=0.15)
    ramp = pull.terminal_speed(t, t, 3 * t + rng.normal(0, 0.01, t.size))
    assert not ramp["steady"] and not ramp["mser_inside"]


def test_the_comparison_with_albert_says_what_agrees():
    def row(k, slips, cv, ratio, lo, hi):
        return dict(
            stiffness_N_per_m=k,
            slips=[slips],
            character="irregular (stepped)",
            drops=dict(mean=0.02 * k, cv=cv),
            mean_over_law=dict(mean=ratio, ci95=[lo, hi]),
        )

    ok = pull.albert_comparison(
        [row(20, 30, 0.8, 1.01, 0.97, 1.05), row(80, 12, 0.6, 0.99, 0.9, 1.1)]
    )
    assert [x["agrees"] for x in ok] == [True, None, True, True]
    assert "the mean drop rises with the stiffness" in ok[3]["ours"]
    off = pull.albert_comparison([row(20, 30, 0.1, 1.2, 1.1, 1.3)])
    assert [x["agrees"] for x in off] == [True, None, False, False]


def test_the_transient_with_an_added_mass_and_a_linear_drag_is_the_exponential():
    """Delta F = m_a a (the constant model, m_a = 0.7 phi rho_p V) and F_steady = c v: from
    rest v(t) = (F / c) (1 - exp(-t / tau)), tau = (m_i + m_a) / c, to 1e-4 of F / c with
    400 steps over 5 tau; without the response the time constant is m_i / c."""
    m_i, m_disp, c, F = 2.0, 1.5, 4.0, 3.0
    m_a = 0.7 * m_disp
    tau = (m_i + m_a) / c
    p = pull.predict_transient(
        F, lambda v: c * v, m_i, 5 * tau, "constant", {"m_a": 0.7}, m_disp, 1.0, steps=400
    )
    exact = F / c * (1 - np.exp(-p["t"] / tau))
    assert np.max(np.abs(p["v"] - exact)) < 1e-4 * F / c
    xs = F / c * (p["t"] - tau * (1 - np.exp(-p["t"] / tau)))
    assert np.max(np.abs(p["s"] - xs)) < 1e-4 * F / c * tau
    q = pull.predict_transient(F, lambda v: c * v, m_i, 5 * tau, steps=400)
    assert np.max(np.abs(q["v"] - F / c * (1 - np.exp(-q["t"] * c / m_i)))) < 1e-4 * F / c


def test_the_memory_law_reduces_to_an_added_mass_in_its_limits():
    """The memory kernel in travel, integrated over the velocity history: with m_1 = 0 it
    is the constant added mass m_0 exactly; with a memory length far below a step's
    travel the kernel relaxes at once and it is the added mass m_0 + m_1 (to 1e-3)."""
    m_i, m_disp, c, F = 2.0, 1.5, 4.0, 3.0
    law = lambda v: c * v  # noqa: E731
    T, n = 2.0, 120
    ref = pull.predict_transient(F, law, m_i, T, "constant", {"m_a": 0.3}, m_disp, 1.0, n)
    m0 = pull.predict_transient(
        F, law, m_i, T, "memory_travel", {"m_0": 0.3, "m_1": 0.0, "l_D": 0.1}, m_disp, 1.0, n
    )
    np.testing.assert_allclose(m0["v"], ref["v"], rtol=1e-12, atol=1e-15)
    both = pull.predict_transient(F, law, m_i, T, "constant", {"m_a": 0.7}, m_disp, 1.0, n)
    fast = pull.predict_transient(
        F, law, m_i, T, "memory_travel", {"m_0": 0.3, "m_1": 0.4, "l_D": 1e-7}, m_disp, 1.0, n
    )
    assert np.max(np.abs(fast["v"] - both["v"])) < 1e-3 * F / c
    slow = pull.predict_transient(
        F, law, m_i, T, "memory_travel", {"m_0": 0.3, "m_1": 0.4, "l_D": 10.0}, m_disp, 1.0, n
    )
    # a long memory: the m_1 part has not built up, the intruder ahead of m_0 + m_1's
    assert np.all(slow["v"][1:] > both["v"][1:]) and np.all(slow["v"] <= ref["v"] + 1e-12)


def test_the_history_as_segments_reproduces_the_response_models_on_a_ramp():
    """A constant acceleration on (t0, t1] cut into 50 segments gives, segment by
    segment through ``response_report.basis``, the memory-in-travel, memory-in-time and
    mobilised laws' Delta F of the one ramp run (to round-off): the pull study's
    prediction evaluates the response study's models, not a copy of them."""
    a, t0, t1, D, md = 2.0, 0.01, 0.05, 0.006, 0.3
    tt = np.linspace(0, 0.08, 161)
    v0 = 0.1
    v = v0 + a * np.clip(tt - t0, 0, t1 - t0)
    s = np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(tt))])
    ramp = SimpleNamespace(
        t=tt,
        s=s,
        v=v,
        sigma=s - np.interp(t0, tt, s),
        t0=t0,
        t1=t1,
        s0=float(np.interp(t0, tt, s)),
        s1=float(np.interp(t1, tt, s)),
        v0=v0,
        acceleration=a,
        D=D,
        m_disp=md,
    )
    edges = np.linspace(t0, t1, 51)
    for model, params in (
        ("memory_travel", {"m_0": 0.4, "m_1": 0.9, "l_D": 0.3}),
        ("memory_time", {"m_0": 0.4, "m_1": 0.9, "tau_s": 0.01}),
        ("quadratic", {"m_a": 0.5, "c": 0.2}),
    ):
        coef, theta = pull._amplitudes(model, params)
        want = response_report.basis(ramp, model, theta) @ coef
        for i in (40, 60, 100, 160):  # on the ramp and after it
            pieces = [
                pull._piece(
                    model,
                    e0,
                    e1,
                    float(np.interp(e0, tt, s)),
                    float(np.interp(e1, tt, s)),
                    a,
                    tt[i],
                    s[i],
                    v[i],
                    D,
                    md,
                )
                for e0, e1 in zip(edges[:-1], edges[1:])
            ]
            got = sum(float(response_report.basis(p, model, theta)[0] @ coef) for p in pieces)
            assert got == pytest.approx(want[i], rel=1e-9, abs=1e-12), (model, i)


def test_the_plan_holds_the_depth_and_the_rotation_and_shares_one_settle():
    runs = registry.runs("pull", "standard")
    kinds = {r.scenario.motion.kind for r in runs}
    assert kinds == {"force", "spring"}
    assert len(runs) == 3 * (5 + 3)
    for r in runs:
        m = r.scenario.motion
        # held in y and z (a rod), its weight on the rod (gravity on: held in y it
        # does not change the motion)
        assert m.held_axes == ("y", "z") and m.held == (False, True, True)
        assert m.hold_rotation is True and m.gravity_on_intruder
        assert r.scenario.bed.length_x_m == pytest.approx(45 * r.scenario.grains.diameter_m)
        assert r.scenario.intruder.depth_m == pytest.approx(
            11.25 * r.scenario.grains.diameter_m + 0.5 * r.scenario.intruder.diameter_m
        )
        assert m.settle_reference_speed_m_per_s == pytest.approx(
            r.scenario.velocity_for_froude(0.05)
        )
    assert len({r.scenario.bed_digest() for r in runs}) == 3


def test_the_response_law_is_reported_absent_without_its_summary(tmp_path):
    r = pull.response_law(tmp_path / "none.json")
    assert r["available"] is False and "not there" in r["reason"]
    (tmp_path / "s.json").write_text(json.dumps({"response_models": {"selection": {}}}))
    assert pull.response_law(tmp_path / "s.json")["available"] is False


# ------------------------------------------------------------------ end to end
@pytest.mark.slow
def test_pull_study_at_tiny_scale_writes_its_summary_and_figures(
    tmp_path, tmp_path_factory, monkeypatch
):
    out = tmp_path / "pull"
    runner = CliRunner()
    with cache_at(shared_bed_cache(tmp_path_factory)):
        r = runner.invoke(
            app, ["study", "pull", "--scale", "tiny", "--out", str(out), "--workers", "2"]
        )
    assert r.exit_code == 0, r.output
    keys = {x.key for x in registry.runs("pull", "tiny")}
    assert f"{len(keys)} runs done" in r.output
    s = json.loads((out / "summary.json").read_text())
    assert {"terminal_speed", "response_prediction", "stick_slip"} <= set(s)
    term = s["terminal_speed"]
    assert [row["force_mpg"] for row in term["rows"]] == [250.0, 500.0]
    for row in term["rows"]:
        assert row["beds"] == 1 and row["steady_beds"] in (0, 1)
        # not steady: flagged, not averaged; steady: the mean of its own Fr(t)
        flagged = [x for x in term["not_steady"] if x["force_mpg"] == row["force_mpg"]]
        assert (row["steady_beds"] == 0) == bool(flagged)
        assert (row["measured_froude"]["mean"] is None) == bool(flagged)
        # held in y and z, the rotation held: pushed along +x it moves forwards at its
        # depth (no drift), the bed's lift on it reported over its weight
        assert row["final_froude"][0] > 0.1
        assert row["drift_max_d"] == [0.0]
        lift = row["lift_over_weight"]
        assert len(lift["each"]) == 1 and math.isfinite(lift["each"][0])
    assert term["not_held"] == [] and s["stick_slip"]["not_held"] == []
    # twice the force, faster (0.012 s from rest in the shallow bed, held at its depth:
    # Fr 0.87 and 2.0; free in y it rose and reached 1.2 and 2.5)
    assert term["rows"][1]["final_froude"][0] > 1.3 * term["rows"][0]["final_froude"][0]
    rp = s["response_prediction"]
    assert rp["available"] == pull.RESPONSE_SUMMARY.exists()
    for row in rp["rows"]:
        assert row["window_s"] > 0 and row["noise_v_m_per_s"] > 0
        assert set(row["models"]) == (
            {"no_response", "chosen"} if rp["available"] else {"no_response"}
        )
        assert row["models"]["no_response"]["v_error"] > 0
    ss = s["stick_slip"]["rows"]
    assert [row["stiffness_N_per_m"] for row in ss] == [100.0]
    assert ss[0]["beds"] == 1 and ss[0]["slips"][0] >= 1
    assert ss[0]["drops"]["n"] == ss[0]["slips"][0]
    assert math.isfinite(ss[0]["lift_over_weight"]["each"][0])
    html = (out / "report.html").read_text()
    assert "Terminal speed under a constant force" in html
    assert "stick-slip" in html and "is not the laws' standard" in html
    assert "mean lift / weight" in html and "Depth not held" not in html
    for name in ("terminal_speed", "transients", "stick_slip"):
        assert (out / "figures" / f"{name}.png").exists()
    # a response study's chosen law (a made-up one): predicted beside no response
    fake = tmp_path / "response.json"
    fake.write_text(
        json.dumps(
            {
                "response_models": {
                    "selection": {"chosen": "memory_travel"},
                    "models": {"memory_travel": {"params": {"m_0": 0.5, "m_1": 1.0, "l_D": 0.1}}},
                    "validity": {"froude": [0.2, 1.5], "a_over_g": [0.1, 1.0]},
                }
            }
        )
    )
    monkeypatch.setattr(pull, "RESPONSE_SUMMARY", fake)
    registry.write_report(out)
    rp = json.loads((out / "summary.json").read_text())["response_prediction"]
    assert rp["available"] and rp["law"]["model"] == "memory_travel"
    for row in rp["rows"]:
        assert row["models"]["chosen"]["v_error"] > 0
        assert 0 <= row["outside_validity"]["fraction"] <= 1
