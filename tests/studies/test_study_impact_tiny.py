"""`graindrag study impact --scale tiny` end to end (issue 35, item 3: the CI check of the
impact study): one bed, a 4 d_p intruder of two densities dropped from two heights; the
summary carries the angle of repose, the Uehara and Katsuragi-Durian comparisons, the
stopping time, the largest overlaps and the checks, and the physics every impact must
show (deeper from higher, deeper when heavier).  And the study's fits against cases
with known answers: Uehara et al.'s exponents from synthetic penetrations, Katsuragi and
Durian's d_1 and k from a trajectory integrated with them, the checks' verdicts, and the
plan's beds (the stiffness check on the grid's packing, the finite-size step's larger
bed)."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.studies import impact, registry
from helpers import cache_at

G = STANDARD_GRAVITY_M_PER_S2  # the code's g (9.81)


# ------------------------------------------------------------------ Uehara et al.
def synthetic_penetrations(exponents=(0.45, 0.7, 0.3), A=0.05, noise=0.0, beds=3, seed=0):
    """Penetrations d = A (rho_i/rho_g)^a D^b H^c on a grid of 3 densities x 3 diameters
    x 4 drop distances per bed, times exp(noise N(0, 1)) each."""
    rng = np.random.default_rng(seed)
    rows = []
    for bed in range(beds):
        for rho in (1.5, 5.0, 13.0):
            for D in (4.8e-3, 7.2e-3, 9.6e-3):
                for H in (2e-3, 8e-3, 3e-2, 9e-2):
                    a, b, c = exponents
                    d = A * rho**a * D**b * H**c * math.exp(noise * rng.standard_normal())
                    rows.append((d, rho, D, H, bed))
    return [np.array(x) for x in zip(*rows)]


def test_the_uehara_fit_recovers_exact_exponents_and_fixes_an_unvaried_one():
    d, rho, D, H, bed = synthetic_penetrations()
    fit = impact.uehara_fit(d, rho, D, H, replica=bed)
    assert fit["ok"] and fit["free"] == ["rho", "D", "H"]
    for k, want in zip(("rho", "D", "H"), (0.45, 0.7, 0.3)):
        e = fit["exponents"][k]
        assert e["value"] == pytest.approx(want, abs=1e-10)
        assert e["ci95"][1] - e["ci95"][0] < 1e-8  # exact data: no residual
        assert e["uehara_inside"] == (abs(want - impact.UEHARA[k]) < 1e-8)
    assert math.exp(fit["intercept"]) == pytest.approx(0.05, rel=1e-9)
    # one diameter only: its exponent is Uehara's, fixed, the others still recovered; so
    # is one density whose rho_i / rho_g the beds' packings move by 1 %
    one = D == D[0]
    fit1 = impact.uehara_fit(d[one], rho[one], D[one], H[one])
    assert fit1["fixed"] == ["D"] and fit1["exponents"]["D"]["fixed"]
    assert fit1["exponents"]["H"]["value"] == pytest.approx(0.3, abs=1e-10)
    light = rho == rho[0]
    wobble = rho[light] * (1 + 0.01 * (bed[light] - 1))
    fit2 = impact.uehara_fit(d[light], wobble, D[light], H[light])
    assert fit2["free"] == ["D", "H"] and fit2["exponents"]["rho"]["fixed"]


def test_the_uehara_fit_s_intervals_cover_the_truth_in_noisy_beds_and_reject_uehara():
    """3 % scatter per run: the fitted exponents' 95 % intervals hold the truth (over 40
    realisations: at least 34 of 40 per exponent, i.e. about 95 %, for residual and
    bed intervals alike), and Uehara's 1/2 for rho (the truth 0.3) lies outside."""
    held = {k: 0 for k in ("rho", "D", "H")}
    beds_held = {k: 0 for k in ("rho", "D", "H")}
    rejected = 0
    for seed in range(40):
        d, rho, D, H, bed = synthetic_penetrations((0.3, 0.7, 0.3), noise=0.03, seed=seed)
        fit = impact.uehara_fit(d, rho, D, H, replica=bed)
        for k, want in zip(("rho", "D", "H"), (0.3, 0.7, 0.3)):
            e = fit["exponents"][k]
            held[k] += e["ci95"][0] <= want <= e["ci95"][1]
            b = e["over_beds"]["ci95"]
            beds_held[k] += b[0] <= want <= b[1]
        rejected += not fit["exponents"]["rho"]["uehara_inside"]
    assert min(held.values()) >= 34 and min(beds_held.values()) >= 34
    assert rejected == 40


def test_the_uehara_prefactor_carries_the_measured_mu_and_its_interval():
    d, rho, D, H, bed = synthetic_penetrations((0.5, 2 / 3, 1 / 3), A=0.05)
    rows = [
        dict(
            penetration_m=x,
            drop_height_m=h - x,
            rho_i=r * 1500.0,
            rho_g=1500.0,
            D_m=dd,
            replica=int(b),
        )
        for x, r, dd, h, b in zip(d, rho, D, H, bed)
    ]
    mu = dict(mu=dict(mean=0.25, ci95=[0.2, 0.3]))
    pre = impact.uehara_prefactor(rows, mu)
    # d = (A / mu) mu^-1 ... with A / mu = 0.05: A = 0.05 x 0.25, mu's 20 % half-width
    assert pre["A_over_mu"]["mean"] == pytest.approx(0.05, rel=1e-10)
    assert pre["A"]["mean"] == pytest.approx(0.0125, rel=1e-10)
    assert pre["A"]["relative_half_width"] == pytest.approx(0.2, rel=1e-6)
    assert not pre["A"]["uehara_inside"] and pre["A"]["ratio_to_uehara"] == pytest.approx(
        0.0125 / 0.14
    )


def test_the_repose_study_gives_mu_for_the_thesis_grains():
    grains = registry.runs("impact", "tiny")[0].scenario.grains.model_dump(mode="json")
    mu = impact.repose_mu(grains)
    rep = json.loads(impact.REPOSE_SUMMARY.read_text())["angle_of_repose"]["thesis-0.2"]
    assert mu["material"] == "thesis-0.2" and mu["mu"]["mean"] == rep["mu"]["mean"]
    # mu = tan(theta_r) bed by bed
    assert mu["mu"]["mean"] == pytest.approx(
        np.mean(np.tan(np.radians(rep["theta_r_deg"]["values"]))), rel=1e-9
    )
    assert impact.repose_mu(dict(grains, friction=0.33)) is None


# ----------------------------------------------------------- Katsuragi & Durian
def test_the_kd_trajectory_is_the_harmonic_solution_without_inertial_drag():
    """With no v^2 term, z'' = g - (k/m) z from z = 0, v = v_0: z = g/w^2 (1 - cos wt)
    + v_0/w sin wt to the first stop."""
    w2, v0 = 400.0, 0.5
    w = math.sqrt(w2)
    t = np.linspace(0, 0.2, 800)
    z, v = impact.kd_trajectory(v0, math.inf, w2, t)
    t_stop = (math.pi - math.atan(v0 * w / G)) / w  # v = v0 cos wt + g/w sin wt = 0
    assert t_stop < t[-1] and np.any(t > t_stop)
    m = t < t_stop
    exact = G / w2 * (1 - np.cos(w * t)) + v0 / w * np.sin(w * t)
    np.testing.assert_allclose(z[m], exact[m], rtol=1e-8, atol=1e-12)
    assert np.all(v[t > t_stop] == 0.0)


@pytest.mark.parametrize("v0", [0.0, 0.4, 1.2])
def test_the_kd_fit_recovers_d1_and_k_from_a_trajectory_integrated_with_them(v0):
    """Sampled every 2e-4 s as a run is (every 20 steps), a trajectory of the law with
    d_1 = 6 mm and k/m = 900 s^-2 (released at rest: sinking) gives them back to 0.2 %
    (the trapezoid means of the interval); with 2 % noise on the speed, inside the
    fit's 95 % intervals."""
    d1, km = 6e-3, 900.0
    t = np.arange(0, 0.2, 2e-4)
    z, v = impact.kd_trajectory(v0, d1, km, t)
    f = impact.kd_fit(t, z, v)
    assert f["ok"] and f["n"] > 30
    assert 1 / f["c_v"] == pytest.approx(d1, rel=2e-3 if v0 > 0 else 0.2)
    assert f["c_z"] == pytest.approx(km, rel=2e-3)
    if v0 == 0:
        return
    rng = np.random.default_rng(1)
    noisy = v * (1 + 0.02 * rng.standard_normal(len(v)))
    f2 = impact.kd_fit(t, z, noisy)
    lo, hi = f2["d1_ci95_m"]
    assert lo < d1 < hi and hi / lo < 3
    assert abs(f2["c_z"] - km) < f2["t95"] * f2["c_z_se"]


def test_a_constant_friction_fits_each_trajectory_but_its_d1_grows_with_the_impact_speed():
    """A depth-independent friction (m dv/dt = m g - 3 m g, decelerating at 2 g): along
    one trajectory v^2 + 4 g z = v_0^2, so the K&D law fits it exactly, with d_1 = v_0^2 /
    (3 g) and k/m = 12 g^2 / v_0^2; only across impact speeds does the law fail, its d_1
    changing with v_0 (the slope the study reports, its interval far from zero)."""
    t = np.arange(0, 0.2, 2e-4)
    speeds, d1s = (0.4, 0.8, 1.2, 1.6), []
    for v0 in speeds:
        v = np.maximum(v0 - 2 * G * t, 0.0)
        z = np.minimum(v0 * t - G * t**2, v0**2 / (4 * G))
        f = impact.kd_fit(t, z, v)
        assert np.abs(f["_resid"]).max() < 1e-9 * G
        assert 1 / f["c_v"] == pytest.approx(v0**2 / (3 * G), rel=1e-6)
        assert f["c_z"] == pytest.approx(12 * G**2 / v0**2, rel=1e-6)
        d1s.append(1 / f["c_v"])
    slope = impact.slope_ci(speeds, d1s)
    assert not slope["zero_inside"] and slope["ci95"][0] > 0
    assert impact.slope_ci(speeds, [6.0e-3, 6.1e-3, 5.9e-3, 6.0e-3])["zero_inside"]


# ----------------------------------------------------------------- the checks
def test_a_check_passes_inside_three_percent_fails_outside_and_says_when_it_cannot_tell():
    base = [1.00, 1.01, 0.99]
    assert impact.change_check(base, [1.002, 1.012, 0.992])["verdict"] == "passes"
    c = impact.change_check(base, [1.10, 1.11, 1.09])
    assert c["verdict"] == "fails" and c["change"] == pytest.approx(0.1, rel=1e-9)
    assert c["ci95"][0] < 0.1 < c["ci95"][1]
    assert impact.change_check(base, [0.9, 1.1, 1.0])["verdict"] == "inconclusive"
    assert impact.change_check(base, [1.0])["verdict"] == "inconclusive"
    assert impact.change_check([], [1.0])["verdict"] == "not run"


def test_a_check_compares_the_grid_s_beds_at_its_condition_with_its_own():
    """The finite-size step at (8, 8, 0.08): the grid's three beds there against the grown
    beds' (the other conditions and parts ignored; a run not at rest left out), and the
    largest overlaps per part."""
    at = (8.0, 8.0, 0.08)

    def row(part, pen, h=0.08, ended="rest", ov=0.05):
        return dict(
            part=part,
            diameter_d=8.0,
            density_ratio=8.0,
            drop_height_m=h,
            penetration_m=pen,
            ended=ended,
            stopping_time_s=0.06,
            overlap_intruder_d=ov,
            overlap_any_d=ov,
            label=f"{part} {pen}",
        )

    rows = [row(impact.GRID, p) for p in (0.030, 0.0303, 0.0297)]
    rows += [row(impact.GRID, 0.01, h=0.01), row(impact.STIFF, 0.05)]
    rows += [row(impact.FINITE, p) for p in (0.0301, 0.0302, 0.0299)]
    rows += [row(impact.FINITE, 0.09, ended="time", ov=0.2)]
    c = impact.check(rows, impact.FINITE, at)
    assert c["beds_base"] == 3 and c["base"]["n"] == 3 and c["test"]["n"] == 3
    assert c["change"] == pytest.approx((0.0301 + 0.0302 + 0.0299) / 3 / 0.0300 - 1, rel=1e-9)
    assert c["verdict"] == "passes"
    assert impact.check(rows, impact.STIFF, at)["verdict"] == "inconclusive"  # one bed
    assert impact.check(rows, impact.FINITE, None)["verdict"] == "not run"
    mo = impact.max_overlap(rows, 0.1)
    assert mo[impact.FINITE]["intruder_grain_d"] == 0.2 and mo["within_cap"]


def test_the_checks_run_on_the_grid_s_packing_and_on_a_bed_grown_in_width_and_depth():
    """At standard scale: the stiffness check's bed is the grid's own poured bed (the
    same digest: poured with the thesis grains at 1e-5 s), its grains and intruder
    4x stiffer at dt / 2 (the same steps per contact); the finite-size step's bed 1.5x
    wider and deeper; both at the largest impact, one per grid bed."""
    runs = registry.runs("impact", "standard")
    D_d, rho, h = impact.SCALES["standard"].check_at
    assert (h, rho, D_d) == (
        max(impact.HEIGHTS_M),
        max(impact.DENSITIES),
        max(x.diameter_d for x in impact.SCALES["standard"].series),
    )
    grid = {
        r.params["replica"]: r
        for r in runs
        if r.variant == impact.GRID
        and (r.params["diameter_d"], r.params["density_ratio"], r.params["drop_height_m"])
        == (D_d, rho, h)
    }
    stiff = [r for r in runs if r.variant == impact.STIFF]
    grown = [r for r in runs if r.variant == impact.FINITE]
    assert len(grid) == len(stiff) == len(grown) == 3
    for s in stiff:
        g = grid[s.params["replica"]].scenario
        sc = s.scenario
        assert sc.bed_digest() == g.bed_digest()
        assert sc.numerics.dt_s == pytest.approx(g.numerics.dt_s / 2)
        for part in (sc.grains, sc.intruder):
            assert part.stiffness_normal_N_per_m == pytest.approx(3200.0)
            assert part.stiffness_tangential_N_per_m == pytest.approx(2800.0)
        assert sc.check_time_step()["steps_per_contact"] == pytest.approx(
            g.check_time_step()["steps_per_contact"]
        )
    for s in grown:
        g = grid[s.params["replica"]].scenario
        assert s.scenario.bed.length_x_m == pytest.approx(1.5 * g.bed.length_x_m)
        assert s.scenario.bed.height_m == pytest.approx(1.5 * g.bed.height_m)
        assert s.scenario.bed_digest() != g.bed_digest()


def test_the_tiny_plan_drops_every_intruder_onto_one_bed():
    runs = registry.runs("impact", "tiny")
    assert len({r.scenario.bed_digest() for r in runs}) == 1
    for r in runs:
        m = r.scenario.motion
        assert m.kind == "free" and m.drop_height_m == r.params["drop_height_m"]
        assert r.scenario.intruder.diameter_m == pytest.approx(
            r.params["diameter_d"] * r.scenario.grains.diameter_m
        )
        assert r.scenario.bed.length_x_m >= 5 * r.scenario.intruder.diameter_m
    assert {(r.params["density_ratio"], r.params["drop_height_m"]) for r in runs} == {
        (1.5, 0.01),
        (1.5, 0.03),
        (4.0, 0.01),
        (4.0, 0.03),
    }


# ------------------------------------------------------------------ end to end
@pytest.mark.slow
def test_impact_study_at_tiny_scale_writes_its_report(tmp_path):
    out = tmp_path / "impact"
    runner = CliRunner()
    with cache_at(tmp_path / "cache"):
        r = runner.invoke(
            app, ["study", "impact", "--scale", "tiny", "--out", str(out), "--scheduler", "serial"]
        )
        assert r.exit_code == 0, r.output
        keys = {x.key for x in registry.runs("impact", "tiny")}
        assert f"{len(keys)} runs done" in r.output
        s = json.loads((out / "summary.json").read_text())
        for k in (
            "angle_of_repose",
            "uehara",
            "katsuragi_durian",
            "stopping_time",
            "finite_size",
            "stiffness_check",
            "max_overlap",
        ):
            assert k in s, k
        assert s["angle_of_repose"]["material"] == "thesis-0.2"
        cond = {(c["density_ratio"], c["drop_height_m"]): c for c in s["conditions"]}
        pen = {k: c["penetration_m"]["mean"] for k, c in cond.items()}
        assert all(c["at_rest"] == 1 for c in cond.values())
        # deeper from higher, deeper when heavier; within the bed, short of the floor
        assert pen[(1.5, 0.03)] > pen[(1.5, 0.01)] and pen[(4.0, 0.03)] > pen[(4.0, 0.01)]
        assert pen[(4.0, 0.01)] > pen[(1.5, 0.01)] and pen[(4.0, 0.03)] > pen[(1.5, 0.03)]
        d = 1.2e-3
        assert all(0.5 * d < p < 12 * d for p in pen.values())
        assert all(c["floor_gap_d"] > 2 for c in cond.values())
        u = s["uehara"]
        assert u["ok"] and u["fixed"] == ["D"] and u["n_runs"] == 4
        assert 0 < u["exponents"]["H"]["value"] < 1 and u["exponents"]["rho"]["value"] > 0
        assert u["prefactor"]["A"]["mean"] > 0
        kd = s["katsuragi_durian"]
        assert kd["ok"] and len(kd["runs"]) == 4
        assert all(x["k_star"] > 0 for x in kd["runs"])
        st = s["stopping_time"]
        assert all(
            0 < c["stopping_time_s"]["mean"] < impact.SCALES["tiny"].max_time_s
            for c in st["conditions"]
        )
        mo = s["max_overlap"]["grid"]
        assert 0 < mo["intruder_grain_d"] <= mo["any_pair_d"] < 0.25  # the blow-up limit
        assert s["finite_size"]["verdict"] == s["stiffness_check"]["verdict"] == "not run"
        html = (out / "report.html").read_text()
        for text in ("Uehara et al. 2003", "Katsuragi and Durian 2007", "Agrees with"):
            assert text in html
        for f in ("uehara", "katsuragi_durian", "stopping_time"):
            assert (out / "figures" / f"{f}.png").exists()
        again = runner.invoke(
            app, ["study", "impact", "--scale", "tiny", "--out", str(out), "--no-report"]
        )
        assert again.exit_code == 0 and f"0 runs done, {len(keys)} already there" in again.output
