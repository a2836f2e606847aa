"""The response study (issue 34): its analyses on synthetic ramps whose answer is known
(the model-free number's sign, the folds, a memory kernel recovered and chosen over a
constant added mass, a constant one kept when it is the truth, the momentum split), and
`graindrag study response --scale tiny` end to end (13 runs, two beds: the folds are
1-vs-1 and leave-one-|a|-out)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.studies import response, response_report
from helpers import cache_at

# ------------------------------------------------------------------ synthetic

D = 6e-3
M_P_G = 2500 * math.pi / 6 * 1.2e-3**3 * G
PHI = 0.6
M_DISP = PHI * 2500 * math.pi / 6 * D**3
FR = (0.2, 1.0)
F_LO, F_HI = 0.043, 0.046  # N: the steady references' drag at the two ends
DT = 5e-5  # s between samples


def _v(fr):
    return fr * math.sqrt(G * D / 2) / 2


def _g():
    return response_report.steady_shape(*FR, path=Path("/nonexistent"))[0]  # linear in log Fr


def _f_steady(fr):
    return F_LO + (F_HI - F_LO) * _g()(fr)


def _run(key, replica, kind, t, s, v, F, a=0.0, **ramp):
    fr = 2 * v / math.sqrt(G * D / 2)
    P = np.cumsum(np.r_[0.0, 0.5 * (F[1:] + F[:-1]) * np.diff(t)]) * 0.3  # some momentum
    F_mom = np.gradient(P, t)
    r = response_report.Run(
        key,
        key,
        "ramps",
        replica,
        kind,
        a,
        ramp.pop("fr0", 0.0),
        ramp.pop("fr1", 0.0),
        11.25,
        D,
        M_P_G,
        M_DISP,
        PHI,
        t,
        s,
        v,
        fr,
        F,
        F_mom,
        F - F_mom,
        np.full_like(t, 10.0),
        {k: np.full_like(t, 5.0) for k in (10, 25, 50)},
        1e-15,
        P=P,
        **ramp,
    )
    return r


def _reference(replica, fr, rng, noise, travel_D=1.2):
    v = _v(fr)
    t = np.arange(1, int(travel_D * D / v / DT)) * DT
    F = np.full_like(t, F_LO if fr == FR[0] else F_HI) + rng.normal(0, noise, len(t))
    r = _run(
        f"ref{replica}-{fr}",
        replica,
        "steady",
        t,
        v * t,
        np.full_like(t, v),
        F,
        fr0=fr,
        fr1=fr,
        v0=v,
        v1=v,
    )
    r.steady = dict(
        mean=F.mean() / M_P_G,
        se=0.0,
        mean_N=float(F.mean()),
        start_index=0,
        flag_inside=True,
        relative_error=0.001,
        start_displacement_m=0.0,
    )
    return r


def _ramp(replica, a, truth, rng, noise, lead_D=0.2, hold_D=0.35):
    """A ramp Fr 0.2 <-> 1 at |a| after a lead-in and with a hold; drag F_steady(Fr) +
    truth(run) (the run's Delta F) + white noise."""
    fr0, fr1 = FR if a > 0 else FR[::-1]
    v0, v1 = _v(fr0), _v(fr1)
    t0 = lead_D * D / v0
    tr = (v1 - v0) / a
    s0 = lead_D * D
    s1 = s0 + (v1**2 - v0**2) / (2 * a)
    t_end = t0 + tr + hold_D * D / v1
    t = np.arange(1, int(t_end / DT)) * DT
    v = np.clip(v0 + a * np.clip(t - t0, 0, tr), min(v0, v1), max(v0, v1))
    s = np.where(
        t < t0,
        v0 * t,
        s0
        + v0 * (t - t0)
        + 0.5 * a * np.clip(t - t0, 0, tr) ** 2
        + (v1 - v0) * np.clip(t - t0 - tr, 0, None),
    )
    r = _run(
        f"r{replica}a{a:g}",
        replica,
        "accelerating" if a > 0 else "decelerating",
        t,
        s,
        v,
        np.zeros_like(t),
        a=a,
        fr0=fr0,
        fr1=fr1,
        t0=t0,
        t1=t0 + tr,
        s0=s0,
        s1=s1,
        v0=v0,
        v1=v1,
    )
    r.F = _f_steady(r.fr) + truth(r) + rng.normal(0, noise, len(t))
    r.F_floor = r.F - r.F_mom
    return r


def synthetic_beds(truth, n_beds=4, mags=(5.0, 20.0), noise=2e-3, seed=0):
    rng = np.random.default_rng(seed)
    beds = []
    for b in range(n_beds):
        refs = {fr: _reference(b, fr, rng, noise) for fr in FR}
        ramps = [_ramp(b, sgn * m, truth, rng, noise) for m in mags for sgn in (1, -1)]
        beds.append(response_report.Bed(b, refs, ramps, *FR))
    refs = {b.replica: response_report.Reference(b, _g()) for b in beds}
    return beds, refs


def _model(name, **p):
    """Delta F of a model with these parameters (amplitudes in phi rho_p V)."""
    theta = p.pop("l_D", p.pop("tau_s", None))

    def truth(r):
        return response_report.basis(r, name, theta) @ np.array(
            [p[k] for k in response_report.MODELS[name]["params"]]
        )

    return truth


def test_the_folds_hold_out_every_set_of_beds_and_every_magnitude():
    folds = response_report.bed_folds(range(6))
    assert len(folds) == 15  # every pair of 6 beds
    for train, test in folds:
        assert len(test) == 2 and len(train) == 4 and not set(train) & set(test)
    assert all(sum(b in test for _, test in folds) == 5 for b in range(6))
    assert response_report.bed_folds([0, 1]) == [([1], [0]), ([0], [1])]  # tiny: 1-vs-1
    assert len(response_report.bed_folds([0, 1, 2])) == 3 and response_report.bed_folds([3]) == []
    assert response_report.magnitude_folds([20.0, 10.0]) == [([20.0], 10.0), ([10.0], 20.0)]
    assert response_report.magnitude_folds([10.0]) == []


@pytest.mark.parametrize("m_a", [2.0, -1.0])
def test_the_model_free_added_mass_has_the_sign_of_the_drag_raised_while_accelerating(m_a):
    """Ramps with Delta F = m_a a exactly (no noise): (F_acc - F_dec) / (2|a|) at matched Fr
    is m_a phi rho_p V at every |a| (positive: the drag higher while accelerating), and
    (F'_acc - F'_dec) / 2 is m_a phi rho_p V |a| / F_steady."""
    beds, refs = synthetic_beds(_model("constant", m_a=m_a), n_beds=3, noise=0.0)
    mf = response_report.model_free(beds, refs)
    assert sorted(mf) == [5.0, 20.0]
    for mag, v in mf.items():
        assert v["mass"]["mean"] == pytest.approx(m_a, rel=2e-3)
        assert v["mass"]["n"] == 3 and v["mass"]["ci95"][0] == pytest.approx(m_a, rel=2e-3)
        want = m_a * M_DISP * mag / np.mean([_f_steady(x) for x in np.linspace(0.25, 0.95, 8)])
        assert v["f_prime_half_difference"]["mean"] == pytest.approx(want, rel=0.02)
        assert math.copysign(1, v["f_prime_half_difference"]["mean"]) == math.copysign(1, m_a)


def test_a_memory_kernel_is_recovered_and_chosen_over_a_constant_added_mass():
    """Ramps whose extra drag relaxes over l = 0.1 D of travel after the velocity changes
    (m_0 = 0.5, m_1 = 3 phi rho_p V), with noise: the travel kernel's fit recovers them,
    predicts held-out beds and a held-out |a| to about the noise, and is chosen; a constant
    added mass, which cannot relax in the hold, predicts worse."""
    truth = _model("memory_travel", m_0=0.5, m_1=3.0, l_D=0.1)
    beds, refs = synthetic_beds(truth)
    fitter = response_report.Fitter(beds, refs, response_report.noise_of(beds)["at"])
    out = response_report.compare_models(fitter)
    models = out["models"]
    sel = out["selection"]
    assert sel["chosen"] in ("memory_travel", "asymmetric_memory")
    assert sum(m["chosen"] for m in models.values()) == 1
    p = models["memory_travel"]["parameters"]
    assert p["l_D"]["value"] == pytest.approx(0.1, rel=0.25)
    assert p["m_1"]["value"] == pytest.approx(3.0, rel=0.15)
    assert p["m_0"]["value"] == pytest.approx(0.5, abs=0.5)
    lo, hi = p["m_1"]["ci95"]
    assert lo < 3.0 < hi
    mem, const = models["memory_travel"], models["constant"]
    assert mem["bed_folds"]["error"] < 1.3 and mem["magnitude_folds"]["error"] < 1.5
    assert const["bed_folds"]["error"] > mem["bed_folds"]["error"] + 3 * mem["bed_folds"]["se"]
    assert out["no_response"]["bed_folds"]["error"] > const["bed_folds"]["error"]
    assert out["n_beds"] == 4 and len(out["folds"]["beds"]) == 4  # round(4/3) = 1 held out
    v = out["validity"]
    assert v["froude"][0] == pytest.approx(0.2, rel=0.05) and v["froude"][1] <= 1.0
    assert v["a_over_g"] == sorted(x / G for x in (-20.0, -5.0, 5.0, 20.0))


def test_a_constant_added_mass_is_kept_when_it_is_the_truth():
    beds, refs = synthetic_beds(_model("constant", m_a=2.0), seed=3)
    out = response_report.compare_models(
        response_report.Fitter(beds, refs, response_report.noise_of(beds)["at"]),
        models=["constant", "memory_travel", "mobilised"],
    )
    assert out["selection"]["chosen"] == "constant"
    assert out["models"]["constant"]["parameters"]["m_a"]["value"] == pytest.approx(2.0, rel=0.1)


def test_the_momentum_split_adds_up_and_its_impulse_is_the_added_mass():
    """Delta F = m_a a with m_a = 2: the impulse of the extra drag over the ramp per
    (v1 - v0) is m_a phi rho_p V, ~0 over the hold; momentum + floor = extra in every bin."""
    beds, refs = synthetic_beds(_model("constant", m_a=2.0), n_beds=3, noise=0.0)
    sp = response_report.momentum_split(beds, refs)
    for a, v in sp.items():
        imp = v["impulse_mass"]
        assert imp["ramp"]["extra"]["mean"] == pytest.approx(2.0, rel=0.05)
        assert abs(imp["hold"]["extra"]["mean"]) < 0.1
        for b in v["bins"]:
            assert b["momentum"]["mean"] + b["floor"]["mean"] == pytest.approx(
                b["extra"]["mean"], rel=1e-9, abs=1e-12
            )


def test_the_steady_shape_runs_through_its_two_references():
    g, info = response_report.steady_shape(0.2, 1.0)
    assert g(0.2) == pytest.approx(0.0, abs=1e-12) and g(1.0) == pytest.approx(1.0)
    if "fallback" not in info["source"]:  # the answer study's law is in the checkout
        assert info["source"].endswith("answer-standard/summary.json")
    g2, info2 = response_report.steady_shape(0.2, 1.0, path=Path("/nonexistent"))
    assert "fallback" in info2["source"] and g2(math.sqrt(0.2)) == pytest.approx(0.5)


def test_the_paired_test_welch_and_holm_give_the_textbook_answers():
    d = response_report.paired({0: 1.0, 1: 2.0, 2: 3.0})
    assert d["mean"] == 2.0 and d["se"] == pytest.approx(1 / math.sqrt(3))
    assert d["t_stat"] == pytest.approx(2 * math.sqrt(3))
    assert d["p"] == pytest.approx(2 * stats.t.sf(2 * math.sqrt(3), 2)) and d["same_sign"] == 3
    assert response_report.paired([0.5, 0.5])["p"] == 0.0  # shared by every bed exactly
    assert response_report.paired([0.0, 0.0])["p"] == 1.0
    w = response_report.welch([1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    ref = stats.ttest_ind([2.0, 4.0, 6.0], [1.0, 2.0, 3.0], equal_var=False)
    assert w["difference"] == 2.0 and w["p"] == pytest.approx(ref.pvalue)
    assert response_report.welch([1.0], [2.0, 3.0]) is None
    assert response_report.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_the_model_free_test_rejects_a_mass_that_falls_with_a_and_keeps_a_constant():
    """A mobilised mass that builds over 0.05 D of travel (m = 4): the short fast ramps
    show less of it, so the model-free mass falls with |a| and a constant added mass is
    rejected; the law's own prediction through the same procedure matches the data. A
    constant added mass as the truth is kept (no pair of |a| differs)."""
    truth = _model("mobilised", m=4.0, l_D=0.05)
    beds, refs = synthetic_beds(truth, n_beds=5, mags=(2.5, 20.0), noise=5e-4)
    mf = response_report.model_free(beds, refs)
    lin = response_report.linearity(mf)
    assert mf[2.5]["mass"]["mean"] > mf[20.0]["mass"]["mean"] + 0.5
    assert lin["rejects_constant"] and lin["pairs"][0]["p_holm"] < 0.05
    assert lin["pairs"][0]["same_sign"] == 5
    fitter = response_report.Fitter(beds, refs, response_report.noise_of(beds)["at"])
    pred = response_report.predicted_model_free(fitter, beds, refs, ["mobilised", "constant"])
    for mag in (2.5, 20.0):
        assert pred["mobilised"][mag] == pytest.approx(mf[mag]["mass"]["mean"], rel=0.05)
        assert pred["constant"][mag] == pytest.approx(pred["constant"][2.5], rel=1e-3)
    out = response_report.compare_models(fitter, models=["constant", "mobilised"], linearity=lin)
    assert out["selection"]["chosen"] == "mobilised"
    assert "the model-free test rejects" in out["selection"]["constant_rejected_by"][0]
    beds, refs = synthetic_beds(_model("constant", m_a=2.0), n_beds=5, mags=(2.5, 20.0), seed=4)
    lin = response_report.linearity(response_report.model_free(beds, refs))
    assert not lin["rejects_constant"]


def test_errors_are_split_into_ramp_and_hold_bins_above_the_floor_of_f_steady():
    """No response where the truth is a constant added mass: the error is large on the
    ramp bins and near the noise on the hold bins (the truth is 0 there); the floor is
    sqrt(1 + (se_F_steady / noise)^2) for a known SE."""
    beds, refs = synthetic_beds(_model("constant", m_a=3.0), n_beds=3)
    for ref in refs.values():
        ref.se_lo = ref.se_hi = 1e-3
    fitter = response_report.Fitter(beds, refs, lambda fr: np.full_like(np.asarray(fr), 2e-3))
    out = response_report.compare_models(fitter, models=["constant"])
    none, const = out["no_response"]["bed_folds"], out["models"]["constant"]["bed_folds"]
    assert none["error_ramp"] > 3 * none["error_hold"] and none["bins_hold"] > none["bins_ramp"]
    assert const["error_ramp"] < 0.5 * none["error_ramp"]
    assert out["bins"]["ramp"] + out["bins"]["hold"] == sum(
        len(fitter.data[r.key]["y"]) for r in fitter.runs
    )
    assert out["error_floor"]["all"] == pytest.approx(math.sqrt(1 + 0.5**2 * 0.5), rel=0.2)
    assert out["selection"]["response_exists"]["established"]


def test_the_recorded_momentum_series_check_finds_a_record_that_is_off():
    beds, _ = synthetic_beds(_model("constant", m_a=2.0), n_beds=1, noise=2e-3)
    r = beds[0].ramps[0]
    r.P = np.cumsum(
        np.r_[0.0, 0.5 * ((r.F - r.F_floor)[1:] + (r.F - r.F_floor)[:-1]) * np.diff(r.t)]
    )
    ok = response_report.series_check(r)
    assert abs(ok["discrepancy"]) < 1e-12 and abs(ok["z"]) < 1e-3
    r.P = r.P + 1e-7 * np.arange(len(r.P))  # a momentum record drifting off the forces
    bad = response_report.series_check(r)
    assert abs(bad["z"]) > 3 and bad["p"] < 1e-3


def test_the_thesis_travel_is_sustained_and_censored():
    s = (np.arange(50) + 0.5) * 0.02
    rise = np.minimum(s / 0.4, 1.05)
    assert response_report._sustained(s, rise) == pytest.approx(0.34, abs=0.021)
    spike = np.where(np.isclose(s, 0.05), 1.2, 0.5)  # one noisy bin at 1: no sustained rise
    assert response_report._sustained(s, spike) is None
    v = response_report._small_n({0: 0.5, 1: 0.7})
    assert v["mean"] == pytest.approx(0.6) and not np.isfinite(v["ci95"][0])


def test_the_depth_verdict_tells_column_scaling_from_a_constant_mass():
    """Per-bed masses of 4.5 +- 0.1 at covers 5, 11.25 and 17 (one bed there): the mass per
    column falls (column scaling excluded), the mass's slope is consistent with 0."""
    rng = np.random.default_rng(1)
    rows = []
    for c, n in ((5.0, 3), (11.25, 6), (17.0, 1)):
        per = {b: 4.5 + rng.normal(0, 0.1) for b in range(n)}
        rows.append(
            dict(
                cover_d=c,
                overburden_column=0.75 * c * 0.2 / 0.5,
                model_free={10.0: dict(per_bed=per)},
            )
        )
    v = response_report._depth_verdict(rows, 10.0)
    assert v["column_scaling_excluded"] and v["constant_mass"]["consistent"]
    assert v["single_bed_covers"] == [17.0] and v["beds"] == 10
    assert v["lines"]["constant"]["value"] == pytest.approx(4.5, abs=0.1)
    assert v["welch"][0]["mass"]["n"] == [3, 6] and v["welch"][1]["mass"] is None


# ------------------------------------------------------------------ end to end


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("response") / "study"
    with cache_at(tmp_path_factory.mktemp("cache")):
        r = CliRunner().invoke(
            app,
            ["study", "response", "--scale", "tiny", "--out", str(out), "--scheduler", "serial"],
        )
    assert r.exit_code == 0, r.output
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_tiny_response_study_writes_every_key_of_the_issue(tiny):
    out, s = tiny
    keys = {r.key for r in response.runs("tiny")}
    assert s["study"] == "response" and s["runs"] == len(keys) == 13
    assert s["runs_done"] == 13 and s["missing_runs"] == []
    for k in (
        "momentum_balance",
        "response_models",
        "model_free_added_mass",
        "added_mass_vs_cover",
        "acceleration_convergence",
        "thesis_protocol",
        "steady_reference",
        "noise",
        "position_matching",
    ):
        assert k in s
    mb = s["momentum_balance"]
    assert set(mb["per_run"]) == keys and mb["worst"] < 1e-10
    assert set(mb["mobilised"]) == {"-20.0", "-10.0", "10.0", "20.0"}
    # the lead-in repeats its starting speed's reference (one settled state per bed)
    assert s["lead_in_check"]["samples_compared"] > 0
    assert s["lead_in_check"]["worst_relative_difference"] < 1e-6
    mf = s["model_free_added_mass"]["by_magnitude"]
    assert set(mf) == {"10.0", "20.0"}
    for v in mf.values():
        assert v["mass"]["n"] == 2 and None not in v["mass"]["ci95"]
        assert len(v["by_froude"]) >= 4
    rm = s["response_models"]
    assert rm["folds"]["beds"] == [dict(train=[1], test=[0]), dict(train=[0], test=[1])]
    assert [f["test"] for f in rm["folds"]["magnitudes"]] == [10.0, 20.0]
    assert set(rm["models"]) == set(response_report.MODELS)
    assert sum(m["chosen"] for m in rm["models"].values()) == 1
    assert rm["models"][rm["selection"]["chosen"]]["chosen"]
    for m in rm["models"].values():
        assert m["bed_folds"]["error"] > 0 and m["magnitude_folds"]["error"] > 0
        assert all("ci95" in p for p in m["parameters"].values())
    assert s["added_mass_vs_cover"] is None and s["acceleration_convergence"] is None
    th = s["thesis_protocol"]["by_acceleration"]["20.0"]
    assert th["replicas"] == 1 and th["bins"]
    assert th["thesis_table_4_1"] is None  # 20 m/s2 is not in the thesis's table
    assert "KEPT" in s["steady_reference"]["policy"]  # tiny: fixed-travel references
    html = (out / "report.html").read_text()
    assert "How granular drag responds to acceleration" in html
    for f in (
        "f_prime_froude",
        "f_prime_travel",
        "momentum_split",
        "model_free_added_mass",
        "model_errors",
        "thesis_protocol",
    ):
        assert (out / "figures" / f"{f}.png").exists(), f


@pytest.mark.slow
def test_the_depth_and_convergence_analyses_run_on_the_tiny_study_s_own_runs(tiny):
    """The tiny scale has no depth or convergence part (CI time): their analyses are run
    here on its ramps part relabelled, where the answer is known: the same beds at two
    covers give the same model-free mass (a constant across covers, chi^2 = 0) and per-bed
    ratios to the column equal to the masses over the column; the same beds as a "large"
    bed change nothing and pass the 95 % rule."""
    import dataclasses

    from graindrag.studies.collect import StudyFolder

    out, s = tiny
    rs = response.scale("tiny")
    fr = tuple(rs.froude_range)
    runs = [
        response_report._run(e)
        for e in StudyFolder(out).select()
        if e.params.get("part") == "ramps"
    ]
    g = response_report.steady_shape(*fr)[0]
    relabelled = [
        dataclasses.replace(r, part=p, cover_d=c)
        for r in runs
        for p, c in (("depth", 4.0), ("depth", 8.0), ("convergence", r.cover_d))
    ]
    fams = response_report.families(relabelled, fr)
    chosen = s["response_models"]["selection"]["chosen"]
    d = response_report.depth_part(fams, g, chosen, strict=False)
    assert [row["cover_d"] for row in d["rows"]] == [4.0, 8.0]
    for row in d["rows"]:
        col = row["overburden_column"]
        d_p = response_report._grain_d(runs[0])
        assert col == pytest.approx(0.75 * row["cover_d"] * d_p / (runs[0].D / 2), rel=1e-9)
        for mag, mf in row["model_free"].items():
            ratio = row["mass_over_column"][mag]
            assert ratio["mean"] == pytest.approx(mf["mean"] / col)
            for b, x in mf["per_bed"].items():
                assert ratio["per_bed"][b] == pytest.approx(x / col)
        assert row["chosen_law"]["model"] == chosen
    for mag, v in d["verdict"].items():  # the same beds at both covers: slope 0
        assert v["constant_mass"]["slope"] == pytest.approx(0.0, abs=1e-9)
        assert v["constant_mass"]["consistent"] and v["welch"][0]["mass"]["difference"] == 0
    ramp_beds = list(fams[("ramps", None)].values()) if ("ramps", None) in fams else None
    std_beds = list(response_report.families(runs, fr)[("ramps", None)].values())
    std_refs = response_report._refs(std_beds, g, False)[0]
    std_mf = response_report.model_free(std_beds, std_refs)
    conv = response_report.convergence_part(fams, g, std_mf, std_beds, strict=False)
    assert ramp_beds is None and conv["beds"] == 2 and conv["rows"]
    for row in conv["rows"]:
        assert row["change"] == pytest.approx(0.0, abs=1e-9 * abs(row["standard"]))
        if row["within_1_96_se"] is not None:
            assert row["passes"]
