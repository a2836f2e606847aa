"""The methods behind the answer (issue 13): insertion, settling for the run, decelerating
and adaptive steady motion, and the analyses (build-up, three regimes, added mass,
finite-size rule), each against what it must give by construction of the physics."""

import math

import numpy as np
import pytest

import graindrag as gd
from graindrag import bed, experiment
from graindrag.errors import ConfigError, ScenarioError
from graindrag.scenario import MotionSpec
from graindrag.studies import added_mass
from helpers import SYNTHETIC_M_DISP, SYNTHETIC_M_P_G, cache_at, small, synthetic_beds

D = 1.2e-3
R = 0.5 * D


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("cache")):
        yield


# ------------------------------------------------------------------ motion


def test_decelerating_ramp_integrates_to_its_displacement_and_holds_the_final_speed():
    m = MotionSpec(
        kind="accelerating",
        initial_velocity_m_per_s=0.2,
        acceleration_m_per_s2=-10.0,
        final_velocity_m_per_s=0.01,
        lead_in_m=2e-3,
        travel_m=8e-3,
    )
    lead = m.lead_in_s()
    assert lead == pytest.approx(0.01)
    ramp = m.ramp_s()
    assert ramp == pytest.approx(0.019)
    t = np.linspace(0, m.duration_s(), 20001)
    v = np.array([m.velocity(x) for x in t])
    s = np.array([m.displacement(x) for x in t])
    # the displacement is the integral of the velocity (trapezoid, exact for piecewise linear)
    integral = np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.allclose(s, integral, atol=1e-9)
    assert m.velocity(lead + 0.5 * ramp) == pytest.approx(0.2 - 10 * 0.5 * ramp)
    assert m.velocity(lead + ramp + 0.05) == pytest.approx(0.01)
    assert m.acceleration(0.5 * lead) == 0 and m.acceleration(lead + 0.5 * ramp) == -10.0
    assert m.acceleration(lead + ramp + 1e-4) == 0
    assert m.starting_speed_m_per_s() == pytest.approx(0.2)


@pytest.mark.parametrize(
    "motion, field",
    [
        (
            dict(kind="accelerating", initial_velocity_m_per_s=0.1, acceleration_m_per_s2=-1.0),
            "motion.acceleration_m_per_s2",
        ),
        (
            dict(
                kind="accelerating",
                initial_velocity_m_per_s=0.1,
                acceleration_m_per_s2=-1.0,
                final_velocity_m_per_s=0.2,
            ),
            "motion.final_velocity_m_per_s",
        ),
        (
            dict(kind="steady", velocity_m_per_s=0.1, final_velocity_m_per_s=0.2),
            "motion.final_velocity_m_per_s",
        ),
        (
            dict(kind="vertical", velocity_m_per_s=0.1, steady_error_fraction=0.02),
            "motion.steady_error_fraction",
        ),
    ],
)
def test_impossible_ramps_are_refused_naming_the_field(motion, field):
    with pytest.raises(ConfigError) as e:
        MotionSpec(**motion)
    assert field in str(e.value)


def test_insertion_methods_are_refused_where_they_cannot_work(tmp_path):
    bed = tmp_path / "bed.data"
    bed.write_text("a LAMMPS data file")
    with pytest.raises(ScenarioError, match="intruder.insertion"):
        small(intruder={"insertion": "pour_around"}, bed={"import_file": str(bed)})
    # a vertical run starts on the surface: nothing is inserted, whatever the field says
    a = small(intruder={"insertion": "grow"}, motion={"kind": "vertical"})
    b = small(intruder={"insertion": "delete"}, motion={"kind": "vertical"})
    assert a.insertion_method == b.insertion_method == "surface"


# ----------------------------------------------------------------- settling


def test_a_rattler_rolling_on_the_floor_keeps_its_speed_until_the_quench_stops_it():
    """No rolling resistance in the contact law: a sphere rolling without slipping on a
    flat floor is a free motion (v = omega R, no force at the contact), so it never
    settles by itself; the quench zeroes it and the settle criterion is met."""
    m = gd.thesis_grain()
    mass = gd.State.spheres(np.zeros((1, 3)), R, [m]).mass_kg[0]
    v0 = 2e-3
    st = gd.State.spheres(
        np.array([[5 * D, R - mass * 9.81 / 800, 5 * D]]),
        R,
        [m],
        velocity_m_per_s=np.array([[v0, 0.0, 0.0]]),
        omega_rad_per_s=np.array([[0.0, 0.0, -v0 / R]]),
    )
    sim = gd.Simulation(st, gd.Box(length_x_m=10 * D, length_z_m=10 * D), [m], 1e-5)
    sim.run(5000)
    assert sim.velocity_m_per_s[0, 0] == pytest.approx(v0, rel=1e-3)
    sc = small(bed={"settle_speed_m_per_s": 1e-4, "settle_kinetic_fraction": 1e-3})
    ok, ke, vmax = bed.settled(sim, sc)
    assert not ok and vmax == pytest.approx(v0, rel=1e-3)
    ok, ke, vmax, quenched = bed.settle_check(sim, sc)
    assert quenched and not ok
    sim.run(1000)
    ok, ke, vmax, quenched = bed.settle_check(sim, sc)
    assert ok and not quenched and vmax < 1e-6


@pytest.mark.slow
def test_an_immersed_bed_settles_below_a_tenth_of_the_intruder_speed(cache):
    sc = small(motion={"velocity_m_per_s": 0.01, "settle_speed_fraction": 0.1})
    res = experiment.run(sc)
    rep = res.bed_report["run"]["settle"]
    assert rep["speed_limit_m_per_s"] == pytest.approx(1e-3)
    assert rep["max_speed_m_per_s"] < 1e-3
    assert rep["time_s"] >= sc.motion.settle_time_s
    # the motion starts when the bed is settled: the first sample is one interval later
    assert res.dataset["time"].values[0] == pytest.approx(
        sc.output.record_every_steps * sc.numerics.dt_s
    )


# --------------------------------------------------------------- insertion


def test_a_growing_body_pushes_grains_out_instead_of_deleting_them():
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=12 * D, length_z_m=12 * D)
    centre = np.array([6 * D, 3 * D, 6 * D])
    shell = (
        centre
        + 1.6
        * D
        * np.array([[1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1], [0, 1, 0], [0.7, 0.7, 0]])
        / np.linalg.norm(
            [[1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1], [0, 1, 0], [0.7, 0.7, 0]], axis=1
        )[:, None]
    )
    n = len(shell)
    big = 1.5 * D
    st = gd.State(
        np.vstack([shell, centre]),
        np.zeros((n + 1, 3)),
        np.zeros((n + 1, 3)),
        np.append(np.full(n, R), big),
        np.append(np.full(n, 2.26e-6), 1.0),
        np.append(np.zeros(n, np.int64), 1),
        np.append(np.zeros(n, bool), True),
    )
    sim = gd.Simulation(st, box, [m, m], 1e-5, gravity_m_per_s2=(0, 0, 0))
    with pytest.raises(ConfigError, match="radius_m"):
        sim.set_radius(n, 1.1 * big)
    sim.set_radius(n, 0.5 * D)
    assert sim.contacts_of(n) == 0
    for r in np.linspace(0.5 * D, big, 60):
        sim.set_radius(n, r)
        sim.run(100)
    sim.run(3000)
    d = np.linalg.norm(sim.position_m[:n] - centre, axis=1)
    # every grain pushed to (about) contact distance and none lost
    assert np.all(d > big + R - 0.02 * D)
    assert sim.n == n + 1


@pytest.mark.slow
@pytest.mark.parametrize("how", ["grow", "pour_around"])
def test_insertion_methods_give_an_intruder_in_a_settled_bed_at_its_depth(cache, how):
    sc = small(intruder={"insertion": how, "grow_time_s": 0.01}, bed={"max_settle_time_s": 1.5})
    res = experiment.run(sc)
    ins = res.bed_report["insertion"]
    assert ins["method"] == how
    if how == "grow":
        # only those inside 30 % of the radius: a fraction of what deleting removes
        grains, rep = bed.bed(sc)
        st, _ = experiment.immersed_state(sc, grains, rep["free_surface_m"])
        deleted = grains.n - (st.n - 1)
        assert ins["grains_deleted"] < deleted / 4
        assert ins["depth_m"] == pytest.approx(sc.intruder.depth_m)
    else:
        assert ins["grains_deleted"] == 0
        assert abs(ins["depth_m"] - sc.intruder.depth_m) < 1.0 * D  # the pour's own surface
    ds = res.dataset
    assert np.all(np.isfinite(ds["drag_N"].values)) and ds["drag_N"].values[-1] > 0
    assert ds["contacts"].values[-1] > 3


# ------------------------------------------------------------ steady stop


def test_steady_error_falls_as_one_over_root_n_for_white_noise():
    rng = np.random.default_rng(1)
    y = 100 + 10 * rng.standard_normal(4000)
    e1, inside = experiment.steady_error(y[:400])
    e2, _ = experiment.steady_error(y)
    assert inside
    assert e1 == pytest.approx(10 / math.sqrt(400) / 100, rel=0.5)
    assert e2 == pytest.approx(10 / math.sqrt(4000) / 100, rel=0.5)
    # a series still rising all along: MSER's start sits at its limit, never steady
    _, inside = experiment.steady_error(np.linspace(0, 100, 400) + rng.standard_normal(400))
    assert not inside


@pytest.mark.slow
def test_an_adaptive_steady_run_stops_once_precise_enough(cache):
    sc = small(motion={"travel_m": 3 * D, "steady_error_fraction": 0.5, "min_travel_m": 0.3 * D})
    res = experiment.run(sc)
    stop = res.bed_report["run"]["steady_stop"]
    assert stop["reached"] and stop["relative_error"] < 0.5
    assert 0.3 * D <= stop["travel_m"] < 3 * D


# --------------------------------------------------------------- analyses


def test_buildup_fit_recovers_the_length_of_an_exponential_rise():
    rng = np.random.default_rng(2)
    s = np.linspace(0, 2 * 6e-3, 500)
    f = 1e-2 * (1 - np.exp(-s / (0.15 * 6e-3))) * (1 + 0.05 * rng.standard_normal(500))
    fit = added_mass.buildup_fit(s, f, 6e-3)
    assert fit["ok"]
    assert fit["lambda_D"] == pytest.approx(0.15, abs=3 * fit["lambda_se_D"] + 0.005)
    assert fit["f_ss"] == pytest.approx(1e-2, rel=0.02)


def test_kumar_fit_recovers_plateau_crossovers_and_quadratic_term():
    fr = np.array([0.01, 0.03, 0.1, 0.3, 0.6, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0])
    truth = dict(f0=20.0, fr1=0.8, s=4.0, fr2=3.0, c=1.5)
    f = added_mass._kumar(fr, *truth.values())
    fit = added_mass.kumar_fit(fr, f * (1 + 0.002 * np.sin(7 * fr)), 0.01 * f)
    assert fit["ok"]
    assert fit["plateau"] == pytest.approx(20.0, rel=0.01)
    assert fit["froude_1"] == pytest.approx(0.8, abs=0.1)
    assert fit["froude_2"] == pytest.approx(3.0, abs=0.4)
    assert fit["quadratic"] == pytest.approx(1.5, rel=0.15)


@pytest.mark.parametrize("m_a", [0.8, -0.3])
def test_added_mass_fit_recovers_the_sign_and_size_of_a_known_added_mass(m_a):
    """Synthetic ramps built as F = F_steady(v) + m_a a + noise (30 % of the drag, as granular drag
    fluctuates), accelerating and decelerating, with F_steady refitted from noisy steady
    replicas."""
    rng = np.random.default_rng(3)
    m_p_g, m_disp, R_ = 2.2e-5, 1.7e-4, 3e-3

    def fsteady(fr):
        return 30 + 5 * np.maximum(np.asarray(fr) - 1, 0)

    steady = [
        [
            dict(froude=fr, mean=fsteady(fr) * (1 + 0.01 * rng.standard_normal()), se=0.3)
            for _ in range(3)
        ]
        for fr in (0.01, 0.1, 0.3, 1, 2, 3, 5)
    ]
    runs = []
    for a in (1.0, 10.0, -10.0):
        for _ in range(3):
            v = np.linspace(0.01, 0.13, 300)
            fr = 2 * v / math.sqrt(9.81 * R_)
            f = m_p_g * fsteady(fr) + m_a * m_disp * a
            runs.append(
                dict(
                    froude=fr,
                    a=np.full(300, a),
                    acceleration=a,
                    drag_N=f + 0.3 * m_p_g * 30 * rng.standard_normal(300),
                )
            )

    def fit(fr, mean, se):
        from graindrag.studies.analysis import steady_fit

        return steady_fit(fr, mean, se)["model"]

    out = added_mass.added_mass(runs, steady, fit, m_p_g, m_disp, n_boot=200)
    lo, hi = out["ci95"]
    assert lo < out["value"] < hi and hi - lo < 0.2
    # within its interval's width of the truth (a bootstrap over 3 replicas is narrow)
    assert out["value"] == pytest.approx(m_a, abs=max(hi - lo, 0.01))
    assert ("positive" in out["sign"]) == (m_a > 0)
    # one run per acceleration: no scatter to resample, so no interval (not a zero-width one)
    one = added_mass.added_mass(runs[::3], steady, fit, m_p_g, m_disp, n_boot=50)
    assert np.isfinite(one["value"]) and np.all(np.isnan(one["ci95"]))
    assert "no interval" in one["sign"]


def test_finite_size_rule_picks_the_first_level_whose_next_step_is_within_tolerance():
    def e(m, se=0.5):
        return dict(mean=m, se=se, n=3, scatter=True)

    rows = [dict(dimension="base", factor=1.0, froude=0.3, fstar=e(100))]
    # width: 100 -> 110 (fails) -> 111 (passes); cover: 100 -> 101 (passes)
    rows += [
        dict(dimension="width", factor=1.5, froude=0.3, fstar=e(110)),
        dict(dimension="width", factor=2.25, froude=0.3, fstar=e(111)),
        dict(dimension="cover", factor=1.5, froude=0.3, fstar=e(101)),
        dict(dimension="cover", factor=2.25, froude=0.3, fstar=e(101.5)),
    ]
    t = added_mass.finite_size_table(rows)
    assert not t[0.3]["width"]["steps"][0]["passes"] and t[0.3]["width"]["steps"][1]["passes"]
    assert t[0.3]["cover"]["steps"][0]["passes"]
    choice = added_mass.standard_shape(
        t, dict(length_d=30, width_d=25, below_d=5, cover_d=5), (1.0, 1.5, 2.25)
    )
    assert choice["width"]["factor"] == 1.5 and choice["width"]["d"] == 37.5
    assert choice["cover"]["factor"] == 1.0
    assert not choice["length"]["converged"]  # never tested: no step, largest level


def test_the_95_percent_rule_judges_each_step_and_the_drift_over_all_steps():
    """The 95 % rule (issue 34): a step passes when |change| < 1.96 SE and < 3 %: a 2 %
    change resolved at 95 % fails (the one-SE rule passes it, under its 3 % floor), a 4 %
    change within its large SE fails; steps of +2 % that each pass add up to a cumulative
    +6 % that fails; the bed each rule chooses follows its verdicts."""

    def e(m, se):
        return dict(mean=m, se=se, n=3, scatter=True)

    rows = [dict(dimension="base", factor=1.0, froude=0.3, fstar=e(100.0, 0.3))]
    rows += [  # length: +2 % resolved (SE of the difference 0.42 %): fails at 95 %
        dict(dimension="length", factor=1.5, froude=0.3, fstar=e(102.0, 0.3)),
        dict(dimension="length", factor=2.25, froude=0.3, fstar=e(102.1, 0.3)),
    ]
    rows += [  # width: +4 % within 1.96 SE (SE 4 %) but over 3 %: fails at 95 %
        dict(dimension="width", factor=1.5, froude=0.3, fstar=e(104.0, 4.0)),
        dict(dimension="width", factor=2.25, froude=0.3, fstar=e(104.5, 4.0)),
    ]
    rows += [  # cover: +2 % steps of large SE pass one by one; over all, +6.1 %
        dict(dimension="cover", factor=f, froude=0.3, fstar=e(100.0 * 1.02**k, 1.5))
        for k, f in ((1, 1.5), (2, 2.25), (3, 3.375))
    ]
    t = added_mass.finite_size_table(rows)[0.3]
    length, width, cover = t["length"]["steps"][0], t["width"]["steps"][0], t["cover"]
    assert length["passes"] and not length["passes_95"]
    assert length["within_floor"] and not length["within_1_96_se"]
    assert width["passes"] and width["within_1_96_se"] and not width["within_floor"]
    assert not width["passes_95"]
    assert all(s["passes_95"] for s in cover["steps"])
    cu = cover["cumulative"]
    assert (cu["from_factor"], cu["to_factor"]) == (1.0, 3.375)
    assert cu["change"] == pytest.approx(1.02**3 - 1) and not cu["passes_95"]
    assert t["length"]["cumulative"]["change"] == pytest.approx(0.021)
    base = dict(length_d=30, width_d=25, below_d=5, cover_d=5)
    one_se = added_mass.standard_shape({0.3: t}, base, lambda d: (1.0, 1.5, 2.25, 3.375))
    at_95 = added_mass.standard_shape(
        {0.3: t}, base, lambda d: (1.0, 1.5, 2.25, 3.375), verdict="passes_95"
    )
    assert one_se["length"]["factor"] == 1.0 and at_95["length"]["factor"] == 1.5
    assert at_95["cover"]["factor"] == 1.0 and at_95["cover"]["converged"]


def test_cover_is_judged_on_drag_per_depth_and_extra_factors_extend_a_dimension():
    """Drag grows with depth (F ~ z): a cover whose F* grows as the intruder's depth
    z = cover + D/2 passes on F*/z; F*/z growing 10 % more fails. A dimension with extra
    factors is chosen among them, from the level on which every further step passes (a
    step that passes before one that fails is not convergence)."""
    from graindrag.studies import finite_size
    from graindrag.studies.finite_size import _per_depth
    from graindrag.studies.plan import BedShape

    base = BedShape(30, 25, 5, 5)

    def row(dim, f, fstar):
        shape = base.grown(dim, f).describe() if dim != "base" else base.describe()
        return dict(
            dimension=dim,
            factor=f,
            froude=0.3,
            shape=shape,
            fstar=dict(mean=fstar, se=0.5, n=3, scatter=True),
        )

    z = {f: 5 * f + 2.5 for f in (1.0, 1.5, 2.25, 3.375)}
    hydro = [row("base", 1.0, 100.0)] + [
        row("cover", f, 100.0 * z[f] / z[1.0]) for f in (1.5, 2.25)
    ]
    t = added_mass.finite_size_table([_per_depth(r, base) for r in hydro])
    assert all(s["passes"] for s in t[0.3]["cover"]["steps"])
    raw = added_mass.finite_size_table(hydro)[0.3]["cover"]["steps"][0]
    assert not raw["passes"]  # raw F* grows
    deeper = [
        hydro[0],
        row("cover", 1.5, 100.0 * z[1.5] / z[1.0]),
        row("cover", 2.25, 110.0 * z[2.25] / z[1.0]),
        row("cover", 3.375, 110.5 * z[3.375] / z[1.0]),
    ]
    t = added_mass.finite_size_table([_per_depth(r, base) for r in deeper])
    sc = finite_size.SCALES["standard"]
    assert sc.factors_of("cover") == (1.0, 1.5, 2.25, 3.375)
    choice = added_mass.standard_shape(t, base.describe(), sc.factors_of)
    # its first step passes but the next fails: converged only from 2.25 on
    assert not t[0.3]["cover"]["steps"][1]["passes"] and t[0.3]["cover"]["steps"][2]["passes"]
    assert choice["cover"]["factor"] == 2.25 and choice["cover"]["converged"]
    deeper[1] = row("cover", 1.5, 110.0 * z[1.5] / z[1.0])  # now the first step fails too
    t = added_mass.finite_size_table([_per_depth(r, base) for r in deeper])
    choice = added_mass.standard_shape(t, base.describe(), sc.factors_of)
    assert choice["cover"]["factor"] == 1.5 and choice["cover"]["converged"]
    assert choice["cover"]["d"] == 7.5


def test_hydrostatic_coefficient_of_a_lithostatic_load_is_one():
    phi, rho, h, Rr = 0.6, 2500.0, 0.012, 3e-3
    f = phi * rho * 9.81 * h * math.pi * Rr**2
    assert added_mass.hydrostatic_k(f, phi, rho, h, Rr) == pytest.approx(1.0)


def test_a_study_takes_over_finished_runs_of_the_same_scenarios(tmp_path):
    import json

    from graindrag.studies import finite_size, sweep

    runs = finite_size.runs("tiny")[:3]
    other = tmp_path / "other"
    sweep.write_manifest(other, "finite-size", "tiny", runs)
    sweep.result_path(other, runs[0].key).parent.mkdir(parents=True, exist_ok=True)
    sweep.result_path(other, runs[0].key).write_bytes(b"finished run")
    man = json.loads((other / "study.json").read_text())
    man["timings"][runs[0].key] = dict(wall_s=12.5)
    (other / "study.json").write_text(json.dumps(man))
    here = tmp_path / "here"
    man = sweep.write_manifest(here, "answer", "tiny", runs)
    assert sweep.adopt(here, man, runs, [other]) == 1
    assert sweep.result_path(here, runs[0].key).read_bytes() == b"finished run"
    t = json.loads((here / "study.json").read_text())["timings"][runs[0].key]
    assert t["wall_s"] == 12.5 and t["adopted_from"] == str(other)
    assert not sweep.result_path(here, runs[1].key).exists()
    assert sweep.adopt(here, man, runs, [other]) == 0  # nothing left to take over


@pytest.mark.slow
def test_a_run_killed_while_the_intruder_grows_resumes_to_the_same_series(
    cache, tmp_path, monkeypatch, capfd
):
    sc = small(
        intruder={"insertion": "grow", "grow_time_s": 0.01}, output={"checkpoint_every_s": 1e-6}
    )
    ref = experiment.run(sc).dataset
    real = experiment.save_checkpoint
    calls = []

    class Killed(Exception):
        pass

    def save(*a, **k):
        real(*a, **k)
        calls.append(1)
        if len(calls) == 3:
            raise Killed

    monkeypatch.setattr(experiment, "save_checkpoint", save)
    ck = tmp_path / "ck.npz"
    with pytest.raises(Killed):
        experiment.run(sc, checkpoint_path=ck)
    monkeypatch.setattr(experiment, "save_checkpoint", real)
    saved = experiment.load_checkpoint(ck)
    assert saved["phase"][0] == -1  # killed while still growing and settling
    k = int(np.flatnonzero(saved["sim_ids"] == saved["sim_ids"].max())[0])
    assert saved["sim_radius"][k] < sc.intruder_radius_m  # part-grown
    # resumed where the cache now holds another packing of the bed (a fresh machine that
    # poured it again): the run goes on from its checkpoint and records where it started
    monkeypatch.setattr(bed, "state_fingerprint", lambda st: "another packing")
    capfd.readouterr()
    res = experiment.run(sc, checkpoint_path=ck, resume=True).dataset
    assert np.array_equal(res["drag_N"].values, ref["drag_N"].values)
    assert np.array_equal(res["time"].values, ref["time"].values)
    import json

    started = json.loads(res.attrs["run_report"])["bed"]
    assert started == json.loads(ref.attrs["run_report"])["bed"]
    assert started["state_sha256"] not in (None, "another packing")
    assert "is another packing than the one ck.npz started from" in capfd.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("kept", ["today", "before"])
def test_a_checkpoint_resumes_where_the_cache_holds_another_number_of_grains(
    cache, tmp_path, monkeypatch, capfd, kept
):
    """A fresh machine's build pours the bed again with one grain fewer (CI's failure of
    2026-12-25: 898 grains in the checkpoint, 899 in the cache): the run goes on from its
    checkpoint's particles, to the uninterrupted run's series bit for bit, from a
    checkpoint of today's layout and from one written before it kept the masses, the
    species and the start (``kept = "before"``)."""
    from graindrag._files import save_arrays

    sc = small(output={"checkpoint_every_s": 1e-6})
    ref = experiment.run(sc).dataset
    real = experiment.save_checkpoint

    class Killed(Exception):
        pass

    def save(*a, **k):
        real(*a, **k)
        if len(a[2].rows) >= 3:  # in the motion, three samples taken
            raise Killed

    monkeypatch.setattr(experiment, "save_checkpoint", save)
    ck = tmp_path / "ck.npz"
    with pytest.raises(Killed):
        experiment.run(sc, checkpoint_path=ck)
    monkeypatch.setattr(experiment, "save_checkpoint", real)
    saved = experiment.load_checkpoint(ck)
    assert saved["phase"][0] > 0 and len(saved["rows"]) > 0  # killed in the motion
    if kept == "before":
        for key in ("start_m", "portable_mass_kg", "portable_species"):
            saved.pop(key)
        saved.pop("checksum", None)
        save_arrays(ck, saved)
    insert = experiment.insert_intruder

    def one_grain_fewer(sc, progress=None):
        st, centre, surface, rep = insert(sc, progress)
        keep = np.arange(st.n) != 0
        fewer = gd.State(
            st.position_m[keep],
            st.velocity_m_per_s[keep],
            st.omega_rad_per_s[keep],
            st.radius_m[keep],
            st.mass_kg[keep],
            st.species[keep],
            st.driven[keep],
        )
        return fewer, centre, surface, dict(rep, state_sha256="another packing")

    monkeypatch.setattr(experiment, "insert_intruder", one_grain_fewer)
    capfd.readouterr()
    res = experiment.run(sc, checkpoint_path=ck, resume=True).dataset
    for name in ("drag_N", "time", "position_m", "velocity_m_per_s"):
        if name in ref:
            assert np.array_equal(res[name].values, ref[name].values), name
    assert "is another packing than the one ck.npz started from" in capfd.readouterr().err


def test_replica_limits_only_drop_runs_and_leave_the_others_digests(monkeypatch):
    """The standard scale was cut after runs had finished: the cut must drop runs, never
    change a kept run's scenario (its digest names its finished result file)."""
    import dataclasses

    from graindrag.studies import answer

    cut = answer.runs("standard")
    full_scale = dataclasses.replace(answer.SCALES["standard"], replica_limits=())
    monkeypatch.setitem(answer.SCALES, "standard", full_scale)
    full = answer.runs("standard")
    assert {r.key for r in cut} < {r.key for r in full}
    answer = [r for r in cut if r.study == "answer"]
    reps = {}
    for r in answer:
        reps.setdefault(f"{r.variant}: {r.label}", set()).add(r.params["replica"])
    assert "baseline: steady Fr = 0.01" not in reps
    assert reps["baseline: steady Fr = 0.03"] == {0}
    assert reps["friction 0.5: steady Fr = 0.1"] == {0, 1}
    assert reps["baseline: vertical, width 60 d_p"] == {0}
    assert reps["baseline: steady Fr = 0.1"] == {0, 1, 2}
    # the finite-size and insertion runs are not the answer study's to cut
    assert len([r for r in cut if r.study != "answer"]) == len(
        [r for r in full if r.study != "answer"]
    )


def test_a_sweep_runs_the_shortest_or_the_longest_runs_first(tmp_path, monkeypatch):
    from graindrag.studies import answer, sweep

    runs = [r for r in answer.runs("tiny") if r.study == "answer"][:4]
    seen = []
    key_of = {r.scenario.to_toml(): r.key for r in runs}

    def not_run(toml, ckpt, threads, backend):
        seen.append(key_of[toml])
        raise RuntimeError("not run")

    monkeypatch.setattr(sweep, "run_task", not_run)
    monkeypatch.setattr(sweep, "bed_task", lambda toml, threads: None)
    cost = {r.key: sweep.run_cost(r) for r in runs}
    for order, sign in (("shortest", 1), ("longest", -1)):
        seen.clear()
        sweep.execute(runs, tmp_path / order, scheduler="serial", order=order)
        assert [sign * cost[k] for k in seen] == sorted(sign * cost[k] for k in seen)
        assert len(seen) == len(runs) and len(set(cost.values())) > 1
    with pytest.raises(ConfigError, match="order"):
        sweep.execute(runs, tmp_path / "x", scheduler="serial", order="fastest")


def test_a_dask_sweep_runs_its_runs_in_the_order_it_chose(tmp_path, monkeypatch):
    """Submits batched into one graph update share one Dask priority, and Dask then runs
    them in no set order: the sweep gives each run (and its bed) its rank, so one worker
    runs the runs of a poured bed shortest first when asked to (found: without the ranks
    it did not). Which bed is poured when is Dask's: the scheduler queues bed tasks."""
    import time

    from distributed import LocalCluster

    from graindrag.studies import answer, sweep

    runs = sweep.unique_runs(answer.runs("tiny"))  # several beds
    key_of = {r.scenario.to_toml(): r.key for r in runs}
    log = tmp_path / "order.txt"  # the task is pickled by value: a list would be a copy

    def not_run(toml, ckpt, threads, backend, *beds):
        with open(log, "a") as f:
            f.write(key_of[toml] + "\n")
        time.sleep(0.02)
        raise RuntimeError("not run")

    def bed(toml, threads):  # long enough for every submit to arrive meanwhile: the
        time.sleep(0.3)  # order below is then Dask's choice, not the race

    monkeypatch.setattr(sweep, "run_task", not_run)
    monkeypatch.setattr(sweep, "bed_task", bed)
    cost = {r.key: sweep.run_cost(r) for r in runs}
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        sweep.execute(
            runs,
            tmp_path / "s",
            scheduler=cluster.scheduler_address,
            threads_per_run=1,
            order="shortest",
        )
    seen = log.read_text().split()
    assert len(seen) == len(runs) and len(set(cost.values())) > 1
    # a worker runs what is ready: the runs of a bed already poured, shortest first (a
    # bed waits in the scheduler's queue, so the next bed's runs may come later)
    bed = {r.key: r.scenario.bed_digest() for r in runs}
    for dg in set(bed.values()):
        mine = [cost[k] for k in seen if bed[k] == dg]
        assert mine == sorted(mine), dg


def test_the_reports_plan_line_is_what_the_studys_manifest_planned_not_todays_preset(monkeypatch):
    """Replica counts and the ramps' Froude range are read from the manifest's runs, so a
    preset changed after the runs cannot misdescribe them; groups of a variant that all
    share one reduced count collapse to "variant:"; a group the cut left out entirely is
    in no manifest and is named from the preset."""
    import dataclasses

    from graindrag.studies import answer

    def run(variant, label, n, **params):
        return [
            dict(study="answer", variant=variant, label=label, params=dict(params, replica=i))
            for i in range(n)
        ]

    runs = (
        run("baseline", "steady Fr = 0.3", 3, kind="steady")
        + run("baseline", "steady Fr = 0.03", 1, kind="steady")
        + run(
            "baseline",
            "accelerating 1 m/s2",
            3,
            kind="accelerating",
            initial_froude=0.2,
            final_froude=1.2,
        )
        + run("friction 0.5", "steady Fr = 1", 2, kind="steady")
        + run("friction 0.5", "steady Fr = 3", 2, kind="steady")
        + [dict(study="finite-size", variant="baseline", label="base", params={})] * 5
    )
    manifest = dict(scale="standard", runs=runs)
    monkeypatch.setitem(
        answer.SCALES,
        "standard",
        dataclasses.replace(
            answer.SCALES["standard"],
            initial_froude=0.05,
            replica_limits=(("baseline: steady Fr = 0.01", 0), ("baseline: steady Fr = 0.03", 4)),
        ),
    )
    p = answer.planned(manifest)
    assert p["ramps_froude"] == [0.2, 1.2] and p["replicas"] == 3
    assert p["replica_limits"] == [
        dict(runs="baseline: steady Fr = 0.01", replicas=0),
        dict(runs="baseline: steady Fr = 0.03", replicas=1),
        dict(runs="friction 0.5:", replicas=2),
    ]
    assert answer.planned(dict(scale="standard", runs=runs[-5:])) is None


def test_a_log_axis_of_less_than_two_decades_is_labelled_with_plain_round_values():
    """F' against Fr spans 0.4-1.5: its ticks read 0.4 ... 1.5, not 4x10^-1; a wide axis
    keeps Matplotlib's decades."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from graindrag.studies.report import plain_log_ticks

    fig, ax = plt.subplots()
    ax.set_xscale("log")
    ax.set_xlim(0.35, 1.6)
    ticks = plain_log_ticks(ax)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["0.4", "0.5", "0.6", "0.8", "1", "1.5"]
    assert all(0.35 <= t <= 1.6 for t in ticks)
    ax.set_xlim(0.03, 10)
    assert plain_log_ticks(ax) == []
    plt.close(fig)


def test_added_mass_interval_is_over_beds_and_a_bed_s_own_steady_drag_cancels():
    """Ramps and steady runs on one bed share its packing: synthetic beds (F* ~ 2000 and
    m_a a ~ 20 % of the drag at 10 m/s^2, as measured) whose steady drag differs by -6, 0
    and +6 % (their ramps carrying the same offset) and whose added mass is 4.6, 5.6 and
    6.6, each with two accelerating ramps and one decelerating.  Per bed, m_a against that
    bed's own steady runs recovers the bed's value (against the beds' mean steady drag the
    offset would shift it by about 0.5); the interval is the pooled value +- t(0.975, 2)
    x the per-bed values' standard error, wider than the bootstrap over runs, which sees
    only the scatter within each bed."""
    from scipy import stats

    rng = np.random.default_rng(5)
    m_p_g, m_disp = SYNTHETIC_M_P_G, SYNTHETIC_M_DISP
    m_bed = (4.6, 5.6, 6.6)
    steady, runs = synthetic_beds(m_bed, rng)

    def fit(fr, mean, se):
        return added_mass.interpolated_steady(fr, mean)

    out = added_mass.added_mass(runs, steady, fit, m_p_g, m_disp, n_boot=100)
    per = out["by_bed"]["per_bed"]
    for b in range(3):
        assert per[b] == pytest.approx(m_bed[b], abs=0.15)  # noise: 0.04 (1 SD)
    # the same bed's ramps against the beds' mean steady drag: shifted by the offset
    mean_model = added_mass.interpolated_steady(
        [g[0]["froude"] for g in steady], [np.mean([x["mean"] for x in g]) for g in steady]
    )
    shifted = (
        added_mass.added_mass_of([r for r in runs if r["replica"] == 2], mean_model, m_p_g) / m_disp
    )
    assert shifted - m_bed[2] > 0.3
    vals = np.array(list(per.values()))
    half = stats.t.ppf(0.975, 2) * vals.std(ddof=1) / math.sqrt(3)
    assert out["ci95"] == pytest.approx([out["value"] - half, out["value"] + half])
    assert out["ci95"][0] < 5.6 < out["ci95"][1]
    lo, hi = out["ci95_run_bootstrap"]
    assert hi - lo < 0.5 * (out["ci95"][1] - out["ci95"][0])
    assert "3 beds" in out["interval"] and "positive" in out["sign"]


def test_a_common_offset_is_fitted_apart_from_the_added_mass_and_windows_see_a_change():
    """Synthetic ramps F = F_steady (1 + 3 %) + m_a a with m_a = 5 below Fr 0.5 and 2 above:
    fitted without an offset the 3 % shifts m_a (accelerating ramps outnumber decelerating
    ones 2 : 1); with it, c = 3 % of F_steady and m_a is the pooled 5 / 2 mix; the Froude
    windows give 5 and 2; the term m_a a as a fraction of the drag is what was put in."""
    m_p_g, m_disp = 2.2e-5, 1.7e-4
    runs = []
    for a in (10.0, 10.0, -10.0):
        fr = np.linspace(0.2, 1.0, 400)
        m = np.where(fr < 0.5, 5.0, 2.0)
        runs.append(
            dict(
                froude=fr,
                a=np.full(400, a),
                acceleration=a,
                drag_N=m_p_g * 2000 * 1.03 + m * m_disp * a,
            )
        )
    model = added_mass.interpolated_steady([0.1, 1.0, 3.0], [2000.0, 2000.0, 2000.0])
    wo = added_mass.added_mass_with_offset(runs, model, m_p_g, m_disp)
    assert wo["offset_fraction"] == pytest.approx(0.03, rel=1e-6)
    plain = added_mass.added_mass_of(runs, model, m_p_g) / m_disp
    # the offset's share: c sum(a) / sum(a^2) / m_disp = 0.26
    assert plain - wo["value"] == pytest.approx(0.03 * m_p_g * 2000 / 30 / m_disp, rel=1e-6)
    # the 3 % offset adds to each window's (accelerating-heavy) fit the same way as to
    # the whole: compare the windows through the offset-free ramps
    clean = [dict(r, drag_N=r["drag_N"] - m_p_g * 2000 * 0.03) for r in runs]
    win = added_mass.added_mass_in_windows(clean, model, m_p_g, m_disp, [0.2, 0.5, 1.0 + 1e-9])
    assert [w["both"] for w in win] == pytest.approx([5.0, 2.0], rel=1e-9)
    off = added_mass.ramp_offsets(clean, model, m_p_g, m_disp, 2.0)
    assert off[10.0]["term_fraction"] == pytest.approx(2.0 * m_disp * 10 / (m_p_g * 2000))


def test_runs_of_one_bed_poured_twice_into_different_packings_are_flagged():
    """A bed digest hashes the pour's inputs, not its result: a fresh machine that rounds
    differently pours another packing of the same seed. The report finds it from each
    run's recorded state checksum where every run of the bed has one, else from the bed's
    packing fraction to the last bit (older files record no checksum)."""
    import json
    from types import SimpleNamespace

    from graindrag.studies.beds import packings
    from graindrag.studies.beds import packings_html as _packings_html

    PHI = 0.5990282266842941

    def entry(key, label, replica, digest, bed, how="grow", depth=0.01):
        ds = SimpleNamespace(
            attrs=dict(
                bed_digest=digest, run_report=json.dumps(dict(bed=bed, insertion=dict(method=how)))
            )
        )
        sc = SimpleNamespace(intruder=SimpleNamespace(diameter_m=6e-3, depth_m=depth))
        return SimpleNamespace(
            key=key, label=label, params=dict(replica=replica), ds=ds, scenario=sc
        )

    es = [
        entry(
            "a", "steady Fr = 0.3", 0, "bed0", dict(state_sha256="1111", packing_fraction_bulk=PHI)
        ),
        entry("b", "ramp", 0, "bed0", dict(state_sha256="1111", packing_fraction_bulk=PHI)),
        entry(
            "c",
            "steady Fr = 0.03",
            0,
            "bed0",
            dict(state_sha256="2222", packing_fraction_bulk=0.5986),
        ),
        # an older file and a newer one of one packing: compared by phi, not flagged
        entry("d", "steady Fr = 0.3", 1, "bed1", dict(packing_fraction_bulk=PHI)),
        entry("e", "ramp", 1, "bed1", dict(state_sha256="3333", packing_fraction_bulk=PHI)),
        # deleting and growing start from the one cached bed: compared with each other
        entry("g", "delete", 1, "bed1", dict(packing_fraction_bulk=PHI), "delete"),
        # pouring around the intruder makes its own packing by design: a bed of its own
        # per intruder position, so two depths are not a mix-up
        entry("f", "pour_around", 1, "bed1", dict(packing_fraction_bulk=0.5979), "pour_around"),
        entry(
            "h",
            "pour_around deep",
            1,
            "bed1",
            dict(packing_fraction_bulk=0.5971),
            "pour_around",
            depth=0.02,
        ),
    ]
    study = SimpleNamespace(select=lambda **kw: es)
    pk = packings(study)
    assert pk["beds"] == 4
    assert len(pk["mixed"]) == 1
    m = pk["mixed"][0]
    assert (m["bed_digest"], m["replica"], sorted(m["runs_per_packing"])) == ("bed0", 0, [1, 2])
    assert m["packings"]["2222"] == ["steady Fr = 0.03"] and m["compared_by"] == "state checksum"
    assert "1 of 4 beds" in _packings_html(pk)
    # one bit of the packing fraction is another packing (bed1 has a file without checksum)
    es[5].ds.attrs["run_report"] = json.dumps(
        dict(
            bed=dict(packing_fraction_bulk=np.nextafter(PHI, 1.0)), insertion=dict(method="delete")
        )
    )
    mixed = {m["bed_digest"]: m for m in packings(study)["mixed"]}
    assert sorted(mixed) == ["bed0", "bed1"] and mixed["bed1"]["compared_by"] == "packing fraction"
    assert sorted(mixed["bed1"]["runs_per_packing"]) == [1, 2]
    es[2].ds.attrs["run_report"] = es[0].ds.attrs["run_report"]
    es[5].ds.attrs["run_report"] = es[3].ds.attrs["run_report"]
    assert packings(study)["mixed"] == [] and "One packing per bed" in _packings_html(
        packings(study)
    )


def test_settling_summary_counts_vibrated_and_gas_runs_apart_from_the_speed_criterion():
    """A bed on a vibrated floor or in a gas flow never settles: its run starts after a
    fixed time with no speed limit. The report counts those runs apart (with their fastest
    grain over the intruder's speed) instead of calling the criterion missed, and gives
    the limit over each run's own speed as a range where the runs of one immersion settled
    to the criterion of the slowest (``settle_reference_speed_m_per_s``)."""
    import json
    from types import SimpleNamespace

    from graindrag.studies.beds import settling

    def entry(key, limit, vmax, start, ref=None, floor=None, gas=None):
        settle = dict(
            speed_limit_m_per_s=limit,
            max_speed_m_per_s=vmax,
            time_s=0.1,
            quenches=1,
            starting_speed_m_per_s=start,
            reference_speed_m_per_s=ref,
        )
        rr = dict(
            settle=settle,
            bed=dict(speed_limit_m_per_s=1e-3, max_speed_m_per_s=5e-4),
            floor=floor,
            gas=gas,
        )
        return SimpleNamespace(key=key, ds=SimpleNamespace(attrs=dict(run_report=json.dumps(rr))))

    es = [
        entry("slow", 0.01, 0.009, 0.1, ref=0.1),  # the reference itself: 0.1 of v
        entry("fast", 0.01, 0.002, 1.0, ref=0.1),  # settled to the slow run's limit
        entry("vib", None, 0.5, 1.0, ref=0.1, floor=dict(gamma=2.0)),
        entry("gas", None, 0.03, 1.0, ref=0.1, gas=dict(u_over_u_mf=0.8)),
    ]
    st = settling(SimpleNamespace(select=lambda **kw: es))
    assert (st["runs"], st["criterion_runs"], st["driven_runs"]) == (4, 2, 2)
    assert st["all_below"] and st["worst_vmax_over_limit"] == pytest.approx(0.9)
    assert st["limit_over_start_speed_range"] == pytest.approx([0.01, 0.1])
    assert st["limit_over_reference_speed"] == pytest.approx(0.1)
    assert st["driven_vmax_over_start_speed"] == pytest.approx([0.03, 0.5])
    # a run of the criterion that started too fast is still caught
    es.append(entry("bad", 0.01, 0.02, 0.1, ref=0.1))
    st = settling(SimpleNamespace(select=lambda **kw: es))
    assert not st["all_below"] and st["worst_vmax_over_limit"] == pytest.approx(2.0)
    # only driven runs: counted as such, not taken for a smoke test's fixed settle
    only = settling(SimpleNamespace(select=lambda **kw: es[2:4]))
    assert (only["criterion_runs"], only["driven_runs"]) == (0, 2)
    # no criterion and nothing driven: the smoke test's fixed settle
    smoke = [entry("s", None, 0.3, 1.0)]
    assert settling(SimpleNamespace(select=lambda **kw: smoke))["speed_criterion"] is False


def test_values_short_of_their_precision_target_are_listed_as_kept_or_left_out():
    """The report's list of steady values short of the 2 % target says of each whether
    it is in the ensemble means (its MSER cut inside the run) or left out (MSER at its
    limit), as the analysis decides (``added_mass.steady_groups``)."""
    from graindrag.studies.beds import short_of_target_html

    html = short_of_target_html(
        [
            dict(name="a", relative_error=0.025, mser_inside=True),
            dict(name="b", relative_error=0.31, mser_inside=False),
        ],
        lambda x: x["name"],
    )
    assert "<li>a: relative error 2.5 %, kept (MSER cut inside the run)</li>" in html
    assert "<li>b: relative error 31.0 %, left out (MSER at its limit)</li>" in html
    assert short_of_target_html([], lambda x: x) == ""
    html = short_of_target_html(
        [dict(name="c", relative_error=math.inf, mser_inside=False)], lambda x: x["name"]
    )
    assert "<li>c: no error (fewer than 2 whole cycles), left out" in html


def test_a_drag_modulated_at_the_floor_period_is_averaged_over_whole_cycles():
    """On a vibrated floor the drag repeats over the bed's cycle (two floor periods where
    its flight doubles the period) with an amplitude as large as its mean. Over 4.7
    cycles, as at Fr 3, a mean that ends part-way through a cycle is biased by the phase
    it ends at, and batch means that cut through the cycles read the modulation as noise.
    The whole-cycle mean recovers the cycle average; its error is the cycles' scatter."""
    import xarray as xr

    from graindrag.studies import added_mass, analysis

    f0, amp, cycle = 1500.0, 1400.0, 0.04  # N-ish, N, s: two periods at 50 Hz
    t = np.arange(1, 4.7 * 87 + 1) * (cycle / 87)  # 87 samples per cycle, 4.7 cycles
    rng = np.random.default_rng(3)

    def run(noise):
        y = f0 + amp * np.sin(2 * np.pi * t / cycle) + noise * rng.standard_normal(t.size)
        return xr.Dataset(
            dict(drag_star=("time", y), displacement_m=("time", 0.25 * t)), coords=dict(time=t)
        )

    ds = run(0.0)
    whole = analysis.cycle_steady_value(ds, cycle)
    assert whole["cycles"] == 4 and whole["cycles_in_run"] == 4
    assert whole["mean"] == pytest.approx(f0, rel=1e-9)  # a pure cycle: exact
    assert whole["se"] == pytest.approx(0.0, abs=1e-9)
    # the samples' mean ends 0.7 of a cycle in: off by amp * (1 - cos(1.4 pi)) / (2 pi 4.7)
    assert abs(float(ds["drag_star"].mean()) - f0) > 0.03 * f0
    # with noise on top: the mean within its own error, the error the noise's over cycles
    sv = added_mass.cycle_steady_of(run(300.0), cycle)
    assert abs(sv["mean"] - f0) < 4 * sv["se"]
    assert sv["se"] == pytest.approx(300 / math.sqrt(87 * 4), rel=0.8)  # 4 cycle means
    assert sv["mser_inside"] and sv["steady"] == (sv["relative_error"] < 0.02)
    # a transient first cycle is dropped
    y = ds["drag_star"].values.copy()
    y[t < cycle] += 5000.0
    sv = analysis.cycle_steady_value(ds.assign(drag_star=("time", y)), cycle)
    assert sv["start_cycle"] == 1 and sv["mean"] == pytest.approx(f0, rel=1e-9)
    # a drag still drifting over its 9 whole cycles: MSER's start at its limit, left out
    t10 = np.arange(1, 10 * 87 + 1) * (cycle / 87)
    drift = xr.Dataset(
        dict(
            drag_star=("time", f0 * (1 + t10 / t10[-1]) + amp * np.sin(2 * np.pi * t10 / cycle)),
            displacement_m=("time", 0.25 * t10),
        ),
        coords=dict(time=t10),
    )
    sv = added_mass.cycle_steady_of(drift, cycle)
    assert sv["cycles_in_run"] == 9 and sv["start_cycle"] == 4  # 9 // 2: its limit
    assert not sv["mser_inside"] and not sv["steady"]
    # one whole cycle gives no error: never steady
    short = added_mass.cycle_steady_of(ds.isel(time=slice(0, 100)), cycle)
    assert not short["mser_inside"] and not short["steady"]


def test_a_ramp_shorter_than_two_cycles_of_a_vibrated_floor_is_no_added_mass_measurement():
    """At 10 m/s^2 from Fr 0.3 to 1.5 the standard ramp lasts 0.01 s, half a period of the
    50 Hz floor: its samples see one phase of a drag that swings by about itself over a
    cycle, and the m_a a term is a sixth of the drag. The fluidised analysis marks such
    ramps (``phase_dominated``) and keeps them out of the report's lead; a ramp over many
    cycles, or on a fixed floor, is not marked."""
    import json
    from types import SimpleNamespace

    import xarray as xr

    from graindrag.studies import fluidised

    def ramp(duration_s, hz):
        t = np.linspace(0, duration_s + 0.02, 400)
        a = np.where((t > 0.01) & (t <= 0.01 + duration_s), 10.0, 0.0)
        floor = dict(frequency_hz=hz, gamma=2.0) if hz else None
        ds = xr.Dataset(dict(acceleration_m_per_s2=("time", a)), coords=dict(time=t))
        ds.attrs["run_report"] = json.dumps(dict(floor=floor))
        return SimpleNamespace(ds=ds)

    short = fluidised._vibrated_ramps([ramp(0.0103, 50.0)], dict(added_mass={}))
    assert short["phase_dominated"] and short["ramp_floor_periods"] == pytest.approx(0.5, abs=0.03)
    long = fluidised._vibrated_ramps([ramp(0.5, 50.0)], dict(added_mass={}))
    assert not long["phase_dominated"] and long["ramp_floor_periods"] == pytest.approx(25, rel=0.01)
    fixed = fluidised._vibrated_ramps([ramp(0.0103, None)], dict(added_mass={}))
    assert "phase_dominated" not in fixed


def test_a_grouped_sweep_runs_each_cached_immersion_s_runs_together():
    """``--order grouped`` keeps the runs that start from one cached immersion (one bed
    and intruder placement, settled once to the slowest speed's criterion) together, so
    a session's end leaves at most one group settled but unfinished. The standard depth
    and fluidised plans settle 12 and 14 times for their 44 and 84 runs (README); the
    groups with runs finished go first; within a group the shortest run first."""
    from graindrag.studies import answer, registry, sweep

    for study, n_runs, n_groups in (("depth", 44, 12), ("fluidised", 84, 14)):
        runs = sweep.unique_runs(registry.runs(study, "standard"))
        assert len(runs) == n_runs
        assert len({sweep.immersion_group(r) for r in runs}) == n_groups
    runs = sweep.unique_runs(registry.runs("depth", "standard"))
    done = [runs[5]]  # one finished run: its group's settle may be cached
    todo = [r for r in runs if r.key != done[0].key]
    order = sweep.order_runs(todo, "grouped", done)
    assert sorted(r.key for r in order) == sorted(r.key for r in todo)
    groups = [sweep.immersion_group(r) for r in order]
    # each group's runs contiguous, the started group first, shortest first within
    assert len([g for i, g in enumerate(groups) if i == 0 or g != groups[i - 1]]) == 12
    assert groups[0] == sweep.immersion_group(done[0])
    for g in set(groups):
        costs = [sweep.run_cost(r) for r in order if sweep.immersion_group(r) == g]
        assert costs == sorted(costs)
    # a run stopped part way (a checkpoint) goes first, its group with it
    order = sweep.order_runs(todo, "grouped", done, {todo[30].key})
    assert order[0].key == todo[30].key
    n = sum(sweep.immersion_group(r) == sweep.immersion_group(todo[30]) for r in todo)
    assert {sweep.immersion_group(r) for r in order[:n]} == {sweep.immersion_group(todo[30])}
    # a run that settles for itself (no reference speed) is a group of its own
    lone = [r for r in answer.runs("tiny") if r.study == "answer"][:3]
    assert all(sweep.immersion_group(r) is None for r in lone)
    assert len(sweep.order_runs(lone, "grouped")) == 3
    # two workers: two groups at a time, their runs interleaved, so the two workers
    # start on two groups and neither settles the other's again
    one = sweep.order_runs(todo, "grouped", done)
    two = sweep.order_runs(todo, "grouped", done, workers=2)
    assert sorted(r.key for r in two) == sorted(r.key for r in todo)
    g2 = [sweep.immersion_group(r) for r in two]
    first = list(dict.fromkeys(groups))  # the one-worker order of the groups
    assert g2[0] == first[0] and g2[1] == first[1]
    n01 = sum(g in first[:2] for g in groups)
    assert set(g2[:n01]) == set(first[:2])  # the first two groups first
    assert all(g2[i] != g2[i + 1] for i in range(min(4, n01 - 1)))  # alternating
    for g in set(g2):  # each group's runs still shortest first
        assert [r.key for r in two if sweep.immersion_group(r) == g] == [
            r.key for r in one if sweep.immersion_group(r) == g
        ]


def test_two_beds_that_agree_by_chance_keep_the_runs_own_error_beside_their_scatter():
    """Two replicas' scatter can fall far below what their own errors allow (the
    fluidised study at 1.2 U_mf: two beds agreeing to 0.05 % with runs of 20 % error).
    The ensemble keeps sqrt(sum se_i^2) / n beside the scatter's SE, skipping a failed
    replica with its error; one replica keeps its own error as before."""
    from graindrag.studies.added_mass import ensemble

    e = ensemble([100.0, 100.1], [5.0, 5.0])
    assert e["se"] == pytest.approx(0.05) and e["n"] == 2
    assert e["within_se"] == pytest.approx(math.sqrt(50.0) / 2)
    e = ensemble([1.0, math.nan, 3.0], [1.0, 100.0, 1.0])
    assert e["n"] == 2 and e["within_se"] == pytest.approx(math.sqrt(2.0) / 2)
    assert "within_se" not in ensemble([1.0, 3.0])
    one = ensemble([7.0], [0.3])
    assert one["se"] == 0.3 and not one["scatter"] and "within_se" not in one
