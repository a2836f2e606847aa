"""Studies (issue 4): the analyses against synthetic data with known answers, the plans,
the Dask sweep against a serial one, resuming, and the report's verdicts."""

import math

import numpy as np
import pytest
import xarray as xr

from graindrag.scenario import MaterialSpec
from graindrag.studies import analysis, plan, registry, sweep, thesis
from helpers import cache_at, micro

D = 1.2e-3


# ------------------------------------------------------------- statistics


def ar1(n, phi, sigma, rng):
    x = np.zeros(n)
    e = rng.normal(0, sigma, n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    return x


def test_batch_means_error_of_a_correlated_series_matches_theory():
    """AR(1) with phi = 0.8: the error of the mean is sqrt((1+phi)/(1-phi)) = 3x s/sqrt(n);
    batch means recover it (averaged over realisations), the naive estimate does not."""
    rng = np.random.default_rng(1)
    n, phi = 4000, 0.8
    est = [analysis.batch_means_se(ar1(n, phi, 1.0, rng)) for _ in range(200)]
    sd = 1.0 / math.sqrt(1 - phi**2)
    exact = sd * math.sqrt((1 + phi) / (1 - phi)) / math.sqrt(n)
    assert abs(np.mean(est) / exact - 1) < 0.15
    assert sd / math.sqrt(n) < 0.5 * exact  # why a plain s/sqrt(n) would not do


def test_mser_finds_the_end_of_a_start_up_transient():
    rng = np.random.default_rng(2)
    t = np.arange(600)
    y = 50 * (1 - np.exp(-t / 30.0)) + rng.normal(0, 1.0, t.size)  # settles by ~150
    d = analysis.mser_start(y)
    assert 60 <= d <= 250
    assert abs(y[d:].mean() - 50) < 0.5
    assert analysis.mser_start(rng.normal(0, 1, 600)) < 100  # stationary: little is cut


def test_steady_fit_recovers_plateau_and_slope():
    fr = np.array([0.01, 0.03, 0.1, 0.3, 1, 2, 3, 5, 10])
    true = 40 + 6 * np.maximum(fr - 1, 0)
    rng = np.random.default_rng(3)
    se = np.full(fr.size, 0.5)
    fit = analysis.steady_fit(fr, true + rng.normal(0, 0.5, fr.size), se)
    assert abs(fit["plateau"] - 40) < 3 * fit["plateau_se"] + 1e-9
    assert abs(fit["slope"] - 6) < 3 * fit["slope_se"]
    assert fit["model"](0.05) == pytest.approx(fit["plateau"])


def test_power_law_fit_recovers_the_exponent():
    z = np.linspace(5, 40, 30)
    rng = np.random.default_rng(4)
    f = 2.0 * z**1.3 * np.exp(rng.normal(0, 0.03, z.size))
    fit = analysis.power_law_fit(z, f)
    assert abs(fit["exponent"] - 1.3) < 3 * fit["exponent_se"]
    assert fit["exponent_se"] < 0.05


def test_eqn_4_2_fit_recovers_table_4_1_coefficients():
    a, b, c = analysis.THESIS_TABLE_4_1[1.0]
    fr = analysis.froude_edges(0.01, 2.0, 6)
    rng = np.random.default_rng(5)
    y = a * fr**b + c + rng.normal(0, 0.002, fr.size)
    fit = analysis.power_fit(fr, y, np.full(fr.size, 0.002), p0=(-0.2, -0.3, 1.2))
    assert fit["ok"]
    for k, v in zip("abc", (a, b, c)):
        assert abs(fit[k] - v) < 4 * fit[k + "_se"], k
    assert not analysis.power_fit(fr[:3], y[:3], np.ones(3))[
        "ok"
    ]  # too few points: said, not faked


def test_fabric_of_isotropic_and_aligned_normals():
    rng = np.random.default_rng(6)
    n = rng.normal(size=(20000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    iso = analysis.fabric(n, np.ones(len(n)))
    assert iso["anisotropy"] < 0.03
    assert np.allclose(iso["eigenvalues"], 1 / 3, atol=0.02)
    aligned = n.copy()
    aligned[:, 1:] *= 0.1  # squeezed towards x
    aligned /= np.linalg.norm(aligned, axis=1)[:, None]
    al = analysis.fabric(aligned, np.ones(len(n)))
    assert al["anisotropy"] > 0.7
    exact = analysis.fabric(np.sign(n[:, :1]) * np.array([[1.0, 0, 0]]), np.ones(len(n)))
    assert exact["anisotropy"] == pytest.approx(1.0)
    assert min(abs(al["major_angle_deg"]), abs(abs(al["major_angle_deg"]) - 180)) < 5


def test_report_calls_a_disagreement_a_disagreement():
    assert thesis._verdict(1.31, 1.3, 0.02)[1] == "ok"
    v, cls = thesis._verdict(1.0, 1.3, 0.02)
    assert cls == "bad" and "DISAGREES" in v
    assert thesis._verdict(float("nan"), 1.3)[1] == "bad"


# -------------------------------------------------------------------- plans


def test_parametric_variants_change_one_grain_property_each():
    base = thesis.variant_scenario(thesis.scale("tiny"), "baseline")
    for name, change in plan.VARIANTS.items():
        if not change:
            continue
        v = thesis.variant_scenario(thesis.scale("tiny"), name)
        ((field, value),) = change.items()
        assert getattr(v.grains, field) == value
        diff = {k for k, x in v.grains.model_dump().items() if x != base.grains.model_dump()[k]}
        assert diff == {field}
        assert v.intruder == base.intruder
        assert v.bed.pour_material is None  # poured with its own grains
        assert (v.numerics.dt_s == plan.STIFF_DT_S) == (field == "stiffness_normal_N_per_m")
    for scale in thesis.SCALES:  # at every scale each variant pours its own bed
        digests = [
            thesis.variant_scenario(thesis.scale(scale), n).bed_digest() for n in plan.VARIANTS
        ]
        assert len(set(digests)) == len(digests)


def test_accelerating_runs_reach_the_target_froude_or_the_box():
    sc = thesis.scale("small")
    for r in thesis.accelerating_runs(sc):
        s = r.scenario
        assert s.froude(s.motion.initial_velocity_m_per_s) == pytest.approx(0.01)
        v_end = s.motion.velocity(s.motion.duration_s())
        assert s.froude(
            v_end
        ) >= sc.unsteady_froude_max * 0.999 or s.motion.travel_m == pytest.approx(
            s.bed.length_x_m - 2 * s.intruder.diameter_m
        )


@pytest.mark.slow
def test_pour_material_gives_the_grains_their_own_density(sweeps):
    from graindrag import bed

    base = micro()  # its bed is in the cache of the sweeps already
    heavy = base.with_changes(
        grains={"density_kg_per_m3": 5000.0},
        bed={"pour_material": base.grains.model_dump(include=set(MaterialSpec.model_fields))},
    )
    st0, _ = bed.bed(base)
    st1, rep = bed.bed(heavy)
    assert rep["cached"]  # the same pour
    assert np.allclose(st1.mass_kg, 2 * st0.mass_kg, rtol=1e-12)
    assert np.array_equal(st1.position_m, st0.position_m)


# ---------------------------------------------------------------- sweeps


def micro_runs():
    a = micro()
    b = micro(
        kind="accelerating",
        initial_velocity_m_per_s=0.01,
        acceleration_m_per_s2=20.0,
        velocity_m_per_s=0.1,
    )
    return [
        plan.Run("steady", "baseline", "v = 0.2", a, {"froude": a.froude(0.2)}),
        plan.Run("unsteady", "baseline", "a = 20", b, {"acceleration": 20.0}),
    ]


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweeps")
    with cache_at(root / "cache"):
        runs = micro_runs()
        serial = sweep.execute(runs, root / "serial", scheduler="serial", threads_per_run=1)
        dask = sweep.execute(runs, root / "dask", scheduler="local", workers=2, threads_per_run=1)
        yield root, runs, serial, dask


@pytest.mark.slow  # the sweeps fixture: two sweeps of four runs
def test_a_sweep_through_dask_equals_the_same_runs_done_serially(sweeps):
    root, runs, serial, dask = sweeps
    assert set(serial.values()) == {"done"} and set(dask.values()) == {"done"}
    for r in runs:
        with (
            xr.open_dataset(sweep.result_path(root / "serial", r.key), engine="h5netcdf") as a,
            xr.open_dataset(sweep.result_path(root / "dask", r.key), engine="h5netcdf") as b,
        ):
            assert a.sizes["time"] > 5
            for name in ("drag_N", "fx_N", "fy_N", "contacts", "grains_comoving_50"):
                np.testing.assert_array_equal(a[name].values, b[name].values)
            assert a.attrs["scenario_digest"] == b.attrs["scenario_digest"] == r.key


@pytest.mark.slow
def test_a_rerun_skips_finished_runs_and_redoes_only_the_missing_one(sweeps):
    root, runs, _, _ = sweeps
    folder = root / "serial"
    again = sweep.execute(runs, folder, scheduler="serial", threads_per_run=1)
    assert set(again.values()) == {"skipped"}
    lost = sweep.result_path(folder, runs[1].key)
    before = xr.open_dataset(lost, engine="h5netcdf").load()
    lost.unlink()  # as if the sweep had been killed before this run finished
    third = sweep.execute(runs, folder, scheduler="serial", threads_per_run=1)
    assert third == {runs[0].key: "skipped", runs[1].key: "done"}
    after = xr.open_dataset(lost, engine="h5netcdf").load()
    np.testing.assert_array_equal(before["drag_N"].values, after["drag_N"].values)


@pytest.mark.slow  # the sweeps fixture: two sweeps of four runs
def test_a_sweep_stopped_part_way_keeps_its_wall_time_to_its_last_finished_run(
    tmp_path, sweeps, monkeypatch
):
    """A sweep's entry in study.json is written when it starts and brought up to date as
    each run finishes: stopped (here: interrupted) in its second run, it still records the
    first run and the wall time up to it, and the report says it stopped part way; the
    rerun that finishes adds its own entry."""
    import json
    import time

    from graindrag.studies.collect import sweep_wall

    root, runs, _, _ = sweeps
    key_of = {r.scenario.to_toml(): r.key for r in runs}
    calls = []

    def run_task(toml, *a, **k):  # the fixture's finished result, after a second's work
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the session ends
        time.sleep(1.0)
        with xr.open_dataset(
            sweep.result_path(root / "serial", key_of[toml]), engine="h5netcdf"
        ) as ds:
            return ds.load(), 1.0, {"host": "test"}

    monkeypatch.setattr(sweep, "run_task", run_task)
    with cache_at(root / "cache"), pytest.raises(KeyboardInterrupt):
        sweep.execute(runs, tmp_path, scheduler="serial", threads_per_run=1, order="shortest")
    man = json.loads((tmp_path / "study.json").read_text())
    (entry,) = man["sweeps"]
    assert entry["finished"] is None and entry["runs_done"] == 1
    assert 1.0 <= entry["wall_s"] < 600
    assert "1 stopped part way" in sweep_wall(man["sweeps"], "min")
    with cache_at(root / "cache"):
        status = sweep.execute(runs, tmp_path, scheduler="serial", threads_per_run=1)
    assert sorted(status.values()) == ["done", "skipped"]
    man = json.loads((tmp_path / "study.json").read_text())
    assert [e["runs_done"] for e in man["sweeps"]] == [1, 1] and man["sweeps"][1]["finished"]
    assert "2 sweep(s), 1 stopped part way" in sweep_wall(man["sweeps"], "h")


@pytest.mark.slow
def test_a_failing_run_is_reported_and_the_others_finish(tmp_path, sweeps):
    runs = micro_runs()
    bad = micro(travel_m=0.3 * D).with_changes(bed={"max_settle_time_s": 1e-4, "seed": 99})
    status = sweep.execute(
        runs + [plan.Run("steady", "baseline", "bad", bad, {})],
        tmp_path,
        scheduler="serial",
        threads_per_run=1,
    )
    assert status[runs[0].key] == "done" and "did not settle" in status[bad.digest()]


def test_a_steady_lead_in_is_added_to_the_travel_and_left_out_of_f_prime():
    sc = thesis.scale("small")
    (plain,) = thesis.accelerating_runs(sc, accelerations=(1.0,))
    (led,) = thesis.accelerating_runs(sc, accelerations=(1.0,), lead_in_D=0.5)
    D = led.scenario.intruder.diameter_m
    assert led.scenario.motion.lead_in_m == pytest.approx(0.5 * D)
    assert led.scenario.motion.travel_m == pytest.approx(plain.scenario.motion.travel_m + 0.5 * D)
    assert led.key != plain.key
    assert (
        registry.runs("unsteady", "tiny")[0].key
        == thesis.accelerating_runs(thesis.scale("tiny"))[0].key
    )
    # F' uses only the accelerating part of a run
    from graindrag.studies.collect import Entry
    from graindrag.studies.thesis import unsteady_table

    t = np.linspace(0, 0.1, 200)
    acc = np.where(t < 0.05, 0.0, 1.0)
    fr = np.where(t < 0.05, 0.01, 0.01 + t)
    ds = xr.Dataset(
        {
            "froude": ("time", fr),
            "drag_star": ("time", np.where(t < 0.05, 7.0, 1.0)),
            "acceleration_m_per_s2": ("time", acc),
            "displacement_m": ("time", t),
        },
        coords={"time": t},
    )
    e = Entry("k", "unsteady", "baseline", "a = 1", {"acceleration": 1.0}, led.scenario, ds)
    steady = dict(fit=dict(model=lambda x: np.ones_like(np.asarray(x, float))))
    u = unsteady_table([e], steady)[1.0]
    assert np.all(u["f_prime"] == 1.0) and len(u["f_prime"]) == int((acc > 0).sum())


def test_vertical_profile_keeps_the_submerged_range_before_the_floor():
    """Only samples with the intruder fully under the surface (lowest point >= D deep) and
    its lowest point more than 1 D above the floor enter the fit, averaged per grain diameter."""
    d, R = D, 2.5 * D
    surface = 30 * d
    depth = np.linspace(-R, surface - R, 400)  # centre depth below the surface
    y = surface - depth
    ds = xr.Dataset(
        {
            "depth_m": ("time", depth),
            "y_m": ("time", y),
            "drag_star": ("time", 3.0 * ((depth + R) / d) ** 1.3),
        },
        coords={"time": np.arange(400.0)},
    )
    z, f = analysis.vertical_profile(ds, R, d)
    assert z.min() >= 2 * R / d and z.max() <= (surface - 2 * R) / d  # bottom >= D above floor
    assert len(z) >= 10
    assert analysis.power_law_fit(z, f)["exponent"] == pytest.approx(1.3, abs=0.02)


def test_zone_of_influence_and_the_free_surface_check():
    """Grains faster than 10 % of the intruder within 2 D, a still surface: reach 2 D and
    the surface undisturbed; a fast grain at the surface makes it disturbed."""
    Dm, v = 6e-3, 0.1
    rel = np.array([[2 * Dm, 0.0, 0.0], [0.0, -Dm, 0.0], [5 * Dm, 0.0, 0.0], [0.0, 9e-3, 0.0]])
    vel = np.array([[0.05, 0, 0], [0.02, 0, 0], [0.001, 0, 0], [0.0001, 0, 0]])
    ds = xr.Dataset(
        {
            "slice_position_m": (("g", "xyz"), rel),
            "slice_velocity_m_per_s": (("g", "xyz"), vel),
            "frame_surface_height_m": ((), 9.5e-3),
        }
    )
    z = analysis.zone_of_influence(ds, v, Dm, D)
    assert z["reach_D"] == pytest.approx(2.0)
    assert z["surface_undisturbed"] and z["surface_speed_over_intruder"] == pytest.approx(1e-3)
    ds["slice_velocity_m_per_s"][3, 0] = 0.03
    assert not analysis.zone_of_influence(ds, v, Dm, D)["surface_undisturbed"]


@pytest.mark.slow  # the sweeps fixture: two sweeps of four runs
def test_a_serial_sweep_leaves_the_callers_thread_count_alone(sweeps):
    """Its runs used one Numba thread each, in this process; the count is restored."""
    import numba

    _, _, serial, _ = sweeps
    assert set(serial.values()) == {"done"}
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS
    # under the suite's workers (tests/conftest.py: NUMBA_NUM_THREADS = cores / workers,
    # 1 on two cores) the count above cannot tell a restored count from a lost one: a
    # serial sweep again in a process of 2 threads, its run's experiment replaced by one
    # that records the count it runs with (the bed found in the sweeps' cache)
    import json
    import os
    import subprocess
    import sys

    root, runs, _, _ = sweeps
    code = f"""
import json, numba
from graindrag import experiment
from graindrag.scenario import Scenario
from graindrag.studies import plan, sweep
seen = []
def run(sc, **kw):
    seen.append(numba.get_num_threads())
    raise RuntimeError("not run")
experiment.run = run
before = numba.get_num_threads()
r = plan.Run("steady", "baseline", "x", Scenario.from_toml({runs[0].scenario.to_toml()!r}), {{}})
status = sweep.execute([r], {str(root / "threads")!r}, scheduler="serial", threads_per_run=1)
print(json.dumps(dict(before=before, seen=seen, after=numba.get_num_threads(),
                      status=list(status.values()))))
"""
    env = dict(os.environ, NUMBA_NUM_THREADS="2", GRAINDRAG_CACHE=str(root / "cache"))
    p = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stdout + p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["status"] == ["RuntimeError: not run"]
    assert out["before"] == 2 and out["seen"] == [1] and out["after"] == 2, out
