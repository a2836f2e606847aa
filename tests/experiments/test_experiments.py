"""Scenarios, beds and drag experiments (issue 3), on a bed of ~1,800 grains."""

import json
import math

import numpy as np
import pydantic
import pytest

from graindrag import bed, experiment
from graindrag.results import Results
from graindrag.scenario import Scenario, preset
from helpers import ROOT, cache_at, small

D = 1.2e-3


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("cache")):
        yield


@pytest.mark.parametrize("name", ["thesis", "small", "tiny", "standard"])
def test_presets_round_trip_through_toml(name):
    sc = preset(name)
    assert Scenario.from_toml(sc.to_toml()) == sc
    assert sc.grains.friction == 0.2  # Tables 3-2/3-3 (the text's 0.1 is reachable)


def test_standard_preset_is_the_bed_the_finite_size_table_chose():
    """The committed finite-size study's choice (per dimension the smallest level from which
    every further 1.5x step passes), as the preset and the answer study's bed."""
    import json

    from graindrag.studies import plan

    summary = ROOT / "docs/studies/finite-size-standard/summary.json"
    chosen = json.loads(summary.read_text())["finite_size"]["standard"]
    assert all(c["converged"] and not c["not_yet_measured"] for c in chosen.values())
    sc = preset("standard")
    cover = chosen["cover"]["d"] * D
    assert sc.bed.length_x_m == pytest.approx(chosen["length"]["d"] * D)
    assert sc.bed.length_z_m == pytest.approx(chosen["width"]["d"] * D)
    assert sc.intruder.depth_m == pytest.approx(cover + 0.5 * sc.intruder.diameter_m)
    assert sc.bed.height_m == pytest.approx(
        chosen["below"]["d"] * D + cover + sc.intruder.diameter_m
    )
    bed = plan.BED_RULES["standard"].bed
    assert (bed.length_d, bed.width_d, bed.below_d, bed.cover_d) == tuple(
        chosen[k]["d"] for k in ("length", "width", "below", "cover")
    )


def test_thesis_preset_is_full_scale():
    sc = preset("thesis")
    assert 4.5e5 < sc.n_grains_estimate() < 5.2e5
    assert sc.bed.length_x_m == pytest.approx(160 * D) and sc.intruder.diameter_m == 5 * D


@pytest.mark.parametrize(
    "change,field,value",
    [
        ({"grains": {"diameter_m": -1e-3}}, "diameter_m", "-0.001"),
        ({"grains": {"restitution": 0.0}}, "restitution", "0.0"),
        ({"bed": {"lenght_x_m": 1.0}}, "lenght_x_m", "1.0"),
        ({"intruder": {"depth_m": 6e-3}}, "intruder.depth_m", "0.006"),
        ({"bed": {"length_z_m": 0.012}}, "bed.length_z_m", "0.012"),
        ({"numerics": {"dt_s": 1e-4}}, "numerics.dt_s", "0.0001"),
    ],
)
def test_bad_scenario_is_refused_naming_field_and_value(change, field, value):
    with pytest.raises(pydantic.ValidationError) as e:
        small(**change)
    text = str(e.value)
    assert field in text and value in text


@pytest.mark.slow
def test_pour_settles_by_the_criterion_and_is_cached(cache):
    sc = small()
    st, rep = bed.bed(sc)
    assert rep["cached"] is False
    assert rep["kinetic_ratio"] < sc.bed.settle_kinetic_fraction
    assert rep["max_speed_m_per_s"] < sc.bed.settle_speed_m_per_s
    assert rep["floor_load_over_weight"] == pytest.approx(1.0, abs=5e-3)  # loose criterion
    assert 0.55 < rep["packing_fraction_bulk"] < 0.65
    assert 4 * D < rep["free_surface_m"] < 8 * D
    st2, rep2 = bed.bed(sc)
    assert rep2["cached"] is True and np.array_equal(st2.position_m, st.position_m)
    # the packing's checksum survives the cache, and tells a bed rounded differently apart
    assert rep2["state_sha256"] == rep["state_sha256"] == bed.state_fingerprint(st)
    x = st.position_m.copy()
    x[7, 1] = np.nextafter(x[7, 1], 1.0)  # one ulp of one coordinate
    moved = bed.State(
        x,
        st.velocity_m_per_s,
        st.omega_rad_per_s,
        st.radius_m,
        st.mass_kg,
        st.species,
        history=st.history,
    )
    assert bed.state_fingerprint(moved) != rep["state_sha256"]
    h = st.history.arrays()
    assert len(h["pair_xi_m"]) > 0  # a settled bed holds its springs
    h["pair_xi_m"] = h["pair_xi_m"].copy()
    h["pair_xi_m"][0, 0] = np.nextafter(h["pair_xi_m"][0, 0], 1.0)
    sprung = bed.State(
        st.position_m,
        st.velocity_m_per_s,
        st.omega_rad_per_s,
        st.radius_m,
        st.mass_kg,
        st.species,
        history=bed.ContactHistory(**h),
    )
    assert bed.state_fingerprint(sprung) != rep["state_sha256"]
    assert bed.state_fingerprint(st) == rep["state_sha256"]  # nothing above changed the bed


@pytest.mark.parametrize(
    "motion",
    [
        {"kind": "steady", "velocity_m_per_s": 0.05},
        {"kind": "accelerating", "initial_velocity_m_per_s": 0.01, "acceleration_m_per_s2": 5.0},
        # down from resting on the surface: 1 d_p (0.5 d_p ended above the grains in a bed
        # poured on one Numba thread, leaving the force check below nothing to compare)
        {"kind": "vertical", "velocity_m_per_s": 0.05, "travel_m": D},
        {"kind": "table", "times_s": (0.0, 0.005, 0.02), "velocities_m_per_s": (0.0, 0.08, 0.02)},
    ],
)
@pytest.mark.slow
def test_intruder_follows_its_prescribed_motion_exactly(cache, motion):
    sc = small(motion=motion)
    res = experiment.run(sc)
    ds = res.dataset
    t = ds["time"].values
    s = np.array([sc.motion.displacement(tt) for tt in t])
    v = np.array([sc.motion.velocity(tt) for tt in t])
    axis = "y_m" if motion["kind"] == "vertical" else "x_m"
    sign = -1 if motion["kind"] == "vertical" else 1
    x = ds[axis].values
    assert np.allclose(sign * (x - x[0]), s - s[0], atol=1e-12)
    # time alignment: the displacement recorded at time t is the motion's s(t) itself
    # (not s(t +- dt): a one-step shift is 5e-7 m here), from the start point
    np.testing.assert_allclose(ds["displacement_m"].values, s, rtol=0, atol=1e-12)
    assert np.all(np.diff(t) > 0) and t[0] == pytest.approx(
        sc.output.record_every_steps * sc.numerics.dt_s, rel=1e-9
    )
    # the recorded force is the sum of the grains' contact forces on the intruder,
    # re-evaluated independently from the final state (Simulation.contact_forces, in
    # the field frame): they differ only by the dashpot's O(dt) velocity lag
    on = ds["contact_with_intruder"].values.astype(bool)
    assert on.sum() == ds["contacts"].values[-1] > 0  # the intruder pushes on grains
    f_frame = ds["contact_force_N"].values[on]
    fn = ds["contact_normal"].values[on]
    rel = ds["contact_position_m"].values[on]
    # orient each contact's force as the force on the intruder: its normal points
    # from j to i, and the contact point lies on the intruder's side opposite i's
    # centre when the intruder is j
    on_intruder = np.where(np.einsum("ij,ij->i", rel, fn)[:, None] < 0, f_frame, -f_frame)
    f_last = np.array([ds[c].values[-1] for c in ("fx_N", "fy_N", "fz_N")])
    assert np.linalg.norm(on_intruder.sum(axis=0) - f_last) < 0.05 * np.linalg.norm(f_last)
    drag = -f_last @ (np.array([0, -1.0, 0]) if motion["kind"] == "vertical" else [1.0, 0, 0])
    assert ds["drag_N"].values[-1] == pytest.approx(drag, rel=1e-12)
    vel = ds["vy_m_per_s" if motion["kind"] == "vertical" else "vx_m_per_s"].values
    assert np.allclose(sign * vel, v, atol=1e-12)
    assert ds["displacement_m"].values[-1] >= sc.motion.travel_m - 1e-9
    # in the bed: grains touch it through most of its travel (a few grains only, after
    # 0.005 s of settling: the first samples can catch it between contacts)
    assert np.mean(ds["contacts"].values > 0) > 0.9 or motion["kind"] == "vertical"
    assert np.allclose(ds["froude"].values, 2 * np.abs(vel) / math.sqrt(9.81 * 1.5 * D))


@pytest.mark.slow
def test_resting_intruder_carries_what_the_floor_does_not(cache):
    """Held still in a settled bed: floor load + grains' push on the intruder = their weight."""
    sc = small()
    grains, rep = bed.bed(sc)
    state, _ = experiment.immersed_state(sc, grains, rep["free_surface_m"])
    sim = bed.make_simulation(sc, state)
    bed.settle(sim, sc, 1.0, what="bed around the intruder")
    sim.run(20000)  # the criterion is loose here (5 mm/s): let the slow creep end
    k = state.n - 1
    weight = state.mass_kg[:-1].sum() * 9.81
    support = sim.floor_force_N[:, 1].sum() - sim.force_N[k, 1]  # the grains push down on it
    # the intruder carries grains: 5.5e-4 of the weight in this pour (over 2e-3 in the
    # pour before the contact-model tier changed the round-off); the balance holds to
    # 6e-7, so the intruder's share is resolved 50-fold
    assert -sim.force_N[k, 1] > 1e-4 * weight
    assert support == pytest.approx(weight, rel=1e-5)


@pytest.mark.slow
def test_results_are_written_atomically_with_provenance(cache, tmp_path):
    sc = small()
    res = experiment.run(sc)
    path = res.write(tmp_path / "run.nc")
    assert not (tmp_path / "run.nc.tmp").exists()
    back = Results.read(path)
    assert Scenario.from_toml(back.dataset.attrs["scenario_toml"]) == sc
    assert back.dataset.attrs["scenario_digest"] == sc.digest()
    assert back.dataset["drag_N"].attrs["units"] == "N"
    np.testing.assert_array_equal(back.dataset["drag_star"].values, res.dataset["drag_star"].values)
    # what else rounds the run: the build, and the packing it started from
    import json

    import numba

    build = json.loads(back.dataset.attrs["build"])
    assert build["numba"] == numba.__version__ and build["cpu"] and build["numba_threads"] >= 1
    grains, _ = bed.bed(sc)
    bed_rep = json.loads(back.dataset.attrs["run_report"])["bed"]
    assert bed_rep["state_sha256"] == bed.state_fingerprint(grains)


@pytest.mark.slow
def test_snapshots_open_as_vtk_and_lammps_dump(cache, tmp_path):
    import meshio

    sc = small(output={"snapshot_every_steps": 200, "record_every_steps": 20})
    experiment.run(sc, snapshot_dir=tmp_path)
    vtus = sorted(tmp_path.glob("*.vtu"))
    dumps = sorted(tmp_path.glob("*.dump"))
    assert len(vtus) == len(dumps) >= 3
    mesh = meshio.read(vtus[-1])
    n = mesh.points.shape[0]
    assert set(mesh.point_data) >= {"velocity", "force", "contacts", "radius"}
    assert mesh.point_data["contacts"].max() > 3  # a packed bed
    text = dumps[-1].read_text().splitlines()
    assert text[0] == "ITEM: TIMESTEP" and int(text[3]) == n
    assert text[8].startswith("ITEM: ATOMS id type radius x y z vx vy vz fx fy fz contacts")
    rows = np.loadtxt(dumps[-1], skiprows=9)
    assert rows.shape == (n, 13)
    np.testing.assert_allclose(rows[:, 3:6], mesh.points, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_intruder_follows_a_python_callable_profile_exactly(cache):
    sc = small(motion={"travel_m": 0.4 * D})
    omega = 200.0

    def profile(t):  # v = 0.05 (1 - cos w t): starts from rest
        return 0.05 * (t - np.sin(omega * t) / omega), 0.05 * (1 - np.cos(omega * t))

    ds = experiment.run(sc, profile=profile).dataset
    t = ds["time"].values
    s = np.array([profile(tt)[0] for tt in t])
    np.testing.assert_allclose(ds["x_m"].values - ds["x_m"].values[0], s - s[0], atol=1e-12)
    np.testing.assert_allclose(ds["vx_m_per_s"].values, [profile(tt)[1] for tt in t], atol=1e-12)


@pytest.mark.slow
def test_travel_close_to_the_periodic_length_warns(cache):
    sc = small(
        motion={"velocity_m_per_s": 1.0, "travel_m": 13 * D}, output={"record_every_steps": 200}
    )
    with pytest.warns(UserWarning, match="meets its own wake"):
        experiment.run(sc)


@pytest.mark.slow
def test_runs_of_one_immersion_settle_once_and_move_from_the_state_settling_gives(tmp_path, capsys):
    """Two speeds with one settle reference share the bed settled around the intruder: the
    second run starts from the cached state, and its drag series, settle and layer profile
    equal, bit for bit, the run that settles itself (use_cache=False). Another reference
    is another entry; a run without one caches nothing; a damaged entry is said and
    settled afresh."""
    from graindrag.bed import cache_dir
    from graindrag.experiment import IMMERSION_CACHE

    slow = small(motion={"velocity_m_per_s": 0.05, "settle_reference_speed_m_per_s": 0.05})
    fast = small(
        motion={
            "velocity_m_per_s": 0.2,
            "travel_m": 1.0 * D,
            "settle_reference_speed_m_per_s": 0.05,
        }
    )
    own = small(
        motion={"velocity_m_per_s": 0.2, "travel_m": 1.0 * D, "settle_reference_speed_m_per_s": 0.2}
    )

    def report(res):
        return json.loads(res.dataset.attrs["run_report"])

    with cache_at(tmp_path):
        experiment.run(small())  # no reference: no entry
        assert not (cache_dir() / IMMERSION_CACHE).exists()
        first = report(experiment.run(slow))["settle"]
        shared = experiment.run(fast)
        alone = experiment.run(fast, use_cache=False)
        other = report(experiment.run(own))["settle"]
        entries = sorted((cache_dir() / IMMERSION_CACHE).glob("*.npz"))
        assert len(entries) == 2
        for f in entries:
            f.write_bytes(f.read_bytes()[:1000])  # truncated
        again = experiment.run(fast)
    s, a = report(shared), report(alone)
    assert not first["immersion"]["from_cache"] and s["settle"]["immersion"]["from_cache"]
    assert s["settle"]["immersion"]["key"] == first["immersion"]["key"] != other["immersion"]["key"]
    assert a["settle"]["immersion"] is None
    assert other["speed_limit_m_per_s"] == pytest.approx(4 * s["settle"]["speed_limit_m_per_s"])
    assert s["settle"] == dict(a["settle"], immersion=s["settle"]["immersion"])
    assert s["bed_profile"] == a["bed_profile"]
    for name in ("drag_N", "x_m", "time"):
        np.testing.assert_array_equal(shared.dataset[name].values, alone.dataset[name].values)
        np.testing.assert_array_equal(again.dataset[name].values, alone.dataset[name].values)
    assert not report(again)["settle"]["immersion"]["from_cache"]
    assert "cached immersion" in capsys.readouterr().err
