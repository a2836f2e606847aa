"""Several intruders in one bed (issue 16; `[[companions]]` in a scenario): each one's drag
recorded (netCDF variables with an `intruder` dimension), and far apart each feels the
drag of a single intruder: two intruders 16 d_p apart across the motion in a 32 d_p wide
periodic box are, by symmetry, the periodic images of one intruder in a 16 d_p box."""

import json

import numpy as np
import pytest

from graindrag import experiment
from graindrag.errors import ConfigError
from graindrag.scenario import Scenario
from helpers import D, cache_at, small


@pytest.fixture(scope="module")
def pair_bed_cache(tmp_path_factory):
    """One cache for the module's runs: they share the 16 x 32 d_p bed (one pour)."""
    return tmp_path_factory.mktemp("pair-bed-cache")


TRAVEL = 4.5 * D  # 1.5 intruder diameters at 0.05 m/s (Fr 0.75)


def _tail_mean(series):
    """Mean of the second half and its standard error from 8 block means."""
    tail = np.asarray(series)[len(series) // 2 :]
    blocks = np.array([b.mean() for b in np.array_split(tail, 8)])
    return float(tail.mean()), float(blocks.std(ddof=1) / np.sqrt(len(blocks)))


@pytest.mark.slow
def test_far_apart_intruders_each_feel_the_single_intruder_s_drag(pair_bed_cache):
    fast = {"grow_time_s": 0.01}  # both grown in place, quickly (CI time)
    one = small(motion={"travel_m": TRAVEL}, bed={"length_z_m": 32 * D}, intruder=fast)
    two = small(
        motion={"travel_m": TRAVEL},
        bed={"length_z_m": 32 * D},
        intruder=fast,
        companions=[{"across_m": 16 * D}],
    )
    with cache_at(pair_bed_cache):
        r1 = experiment.run(one)
        r2 = experiment.run(two)
    ds = r2.dataset
    assert ds["intruder_drag_N"].shape == (ds.sizes["time"], 2)
    # the first intruder's column is the run's own drag series, the companion's its own
    assert np.array_equal(ds["intruder_drag_N"].values[:, 0], ds["drag_N"].values)
    assert not np.array_equal(ds["intruder_drag_N"].values[:, 1], ds["drag_N"].values)
    # both moved as prescribed, together
    disp = ds["intruder_displacement_m"].values
    assert disp[-1] == pytest.approx([TRAVEL, TRAVEL], rel=2e-3)
    assert ds["intruder_offset_m"].values[1] == pytest.approx([0, 0, 16 * D])
    rep = json.loads(ds.attrs["run_report"])
    assert rep["intruders"]["diameter_m"] == pytest.approx([3 * D, 3 * D])
    single = _tail_mean(r1.dataset["drag_N"].values)
    for i in range(2):
        each = _tail_mean(ds["intruder_drag_N"].values[:, i])
        assert abs(each[0] - single[0]) < 3 * np.hypot(each[1], single[1]) + 0.05 * single[0], (
            i,
            each,
            single,
        )
    assert single[0] > 0


def test_several_intruders_are_refused_where_they_cannot_be(tmp_path):
    """Overlapping companions, a vertical run and an intruder out of the bed are refused
    in one line naming the field."""
    with pytest.raises(ConfigError, match=r"companions\[0\].*overlaps the first"):
        small(companions=[{"along_m": 2 * D}])
    with pytest.raises(ConfigError, match=r"companions\[1\].*overlaps companions\[0\]"):
        small(bed={"length_z_m": 40 * D}, companions=[{"across_m": 10 * D}, {"across_m": 12 * D}])
    with pytest.raises(ConfigError, match=r"companions\[0\].below_m"):
        small(companions=[{"across_m": 8 * D, "below_m": -2.5 * D}])
    with pytest.raises(ConfigError, match="companions"):
        small(
            motion={"kind": "vertical", "velocity_m_per_s": 0.1}, companions=[{"across_m": 8 * D}]
        )
    sc = small(companions=[{"across_m": 8 * D, "diameter_m": 2 * D}])
    assert Scenario.from_toml(sc.to_toml()) == sc  # [[companions]] round-trips


@pytest.mark.slow
def test_a_run_of_two_intruders_killed_part_way_resumes_to_the_same_series(
    tmp_path, pair_bed_cache
):
    """Each intruder's series is in the checkpoint: a run stopped after 20 samples and
    resumed from its last checkpoint ends with the same series, bit for bit, as the run
    that was never stopped."""
    fast = {"grow_time_s": 0.01}
    two = small(
        motion={"travel_m": 1.5 * D},
        bed={"length_z_m": 32 * D},
        intruder=fast,
        companions=[{"across_m": 16 * D}],
        output={"checkpoint_every_s": 1e-3},
    )

    class Crash(Exception):
        pass

    def crash(sim, rec, moved, n_motion):
        if len(rec.rows) == 20:
            raise Crash

    ck = tmp_path / "two.ckpt.npz"
    with cache_at(pair_bed_cache):
        whole = experiment.run(two)
        with pytest.raises(Crash):
            experiment.run(two, progress=crash, checkpoint_path=ck)
        assert ck.exists()
        again = experiment.run(two, checkpoint_path=ck, resume=True)
    for name in ("drag_N", "intruder_drag_N", "intruder_displacement_m", "intruder_speed_m_per_s"):
        assert np.array_equal(whole.dataset[name].values, again.dataset[name].values), name
    assert whole.dataset.sizes["time"] > 20


@pytest.mark.slow
def test_an_adaptive_run_stops_only_once_every_intruder_is_steady(pair_bed_cache):
    """The adaptive steady stop watches each intruder's drag, not only the first's: a
    companion whose drag still rises (MSER finds no steady start) keeps the run going;
    a real adaptive run of two reports each intruder's stop, and stops only when every
    one is precise enough."""
    rng = np.random.default_rng(1)
    rec = experiment.DragRecorder(
        small(),
        0,
        (1.0, 0.0, 0.0),
        0.0,
        0.0,
        np.zeros(3),
        others=[(0, np.zeros(3)), (1, np.zeros(3))],
    )
    n = 200
    first = 100 + rng.normal(0, 5, n)  # steady: 0.5 % error
    rising = np.linspace(10, 200, n) + rng.normal(0, 5, n)
    rec.rows = [[0.0] * experiment.COLUMN_INDEX["drag_star"] + [f] for f in first]
    rec.intruder_rows = [[f, 0.0, 0.0, g, 0.0, 0.0] for f, g in zip(first, rising)]
    (e0, in0), (e1, in1) = experiment._steady_errors(rec)
    assert in0 and e0 < 0.02 and not in1
    fast = {"grow_time_s": 0.01}
    adaptive = {"travel_m": 1.2 * D, "steady_error_fraction": 0.2, "min_travel_m": 0.3 * D}
    ramp = {
        "kind": "accelerating",
        "initial_velocity_m_per_s": 0.01,
        "acceleration_m_per_s2": 10.0,
        "travel_m": 1.2 * D,
    }
    two = small(
        motion=adaptive,
        bed={"length_z_m": 32 * D},
        intruder=fast,
        companions=[{"across_m": 16 * D, "motion": ramp}],
    )
    with cache_at(pair_bed_cache):
        ds = experiment.run(two).dataset
    stop = json.loads(ds.attrs["run_report"])["steady_stop"]
    each = stop["per_intruder"]
    assert len(each) == 2 and each[0]["relative_error"] == stop["relative_error"]
    for j, p in enumerate(each):  # each one's error is that of its own series
        err, inside = experiment.steady_error(ds["intruder_drag_N"].values[:, j])
        assert p["relative_error"] == pytest.approx(err, rel=1e-9)
    if stop["travel_m"] < 1.2 * D * 0.99:  # stopped early: every intruder was steady
        assert all(p["reached"] for p in each)


def test_a_companion_on_its_own_faster_motion_that_catches_the_first_is_refused():
    """Tandem, the follower 2 D behind on a faster steady motion: it would reach the first
    intruder part way through the run; the scenario is refused naming the companion's
    motion and the instant. Slower, or beside the first, it is accepted."""
    Di = 3 * D
    behind = {"along_m": -2 * Di}
    with pytest.raises(
        ConfigError,
        match=r"companions\[0\]\.motion.*runs into the first "
        r"intruder at t = 0\.0[0-9]+ s",
    ):
        small(
            motion={"travel_m": 4 * Di},
            bed={"length_x_m": 40 * D},
            companions=[dict(behind, motion={"velocity_m_per_s": 0.1, "travel_m": 4 * Di})],
        )
    small(
        motion={"travel_m": 4 * Di},
        bed={"length_x_m": 40 * D},
        companions=[dict(behind, motion={"velocity_m_per_s": 0.04, "travel_m": 4 * Di})],
    )
    small(
        motion={"travel_m": 4 * Di},
        bed={"length_z_m": 32 * D},
        companions=[{"across_m": 16 * D, "motion": {"velocity_m_per_s": 0.5, "travel_m": 4 * Di}}],
    )


@pytest.mark.slow
def test_companions_are_neither_comoving_grains_nor_in_the_slice(pair_bed_cache):
    """Every grain at rest and both intruders moving at v: no grain moves with the first
    (a companion moving at v is not counted), and the mid-plane slice of the field frame
    holds grains only, though a tandem companion lies in it."""
    from graindrag import bed as bedmod

    Di = 3 * D
    sc = small(bed={"length_x_m": 32 * D}, companions=[{"along_m": -2 * Di}])
    with cache_at(pair_bed_cache):
        state, centre, surface, _ = experiment.insert_intruder(sc)
    ids = experiment.intruder_ids(sc, state.n)
    state.velocity_m_per_s[:] = 0.0
    state.velocity_m_per_s[ids] = (0.05, 0.0, 0.0)
    sim = bedmod.make_simulation(sc, state)
    e = np.array([1.0, 0.0, 0.0])
    rec = experiment.DragRecorder(
        sc,
        ids[0],
        e,
        surface,
        0.0,
        centre,
        others=list(zip(ids, experiment.intruder_centres(sc, centre))),
    )
    rec.sample(sim)
    comoving = rec.rows[-1][-len(experiment.COMOVING_FRACTIONS) :]
    assert comoving == [0] * len(experiment.COMOVING_FRACTIONS)
    # the same count with only the first left out sees the companion: the test can fail
    assert list(sim.count_moving_along(e, [0.5 * 0.05], exclude_id=ids[0])) == [1]
    frame = experiment.field_frame(sim, sc, ids[0], e, surface)
    n_slice = len(frame["slice_position_m"][1])
    x = sim.position_m
    dz = x[:, 2] - x[ids[0], 2]
    dz -= sc.bed.length_z_m * np.round(dz / sc.bed.length_z_m)
    in_plane = np.abs(dz) < 0.5 * D
    assert in_plane[ids[1]]  # the companion is in the plane
    assert n_slice == int(in_plane.sum()) - 2  # and left out of the slice, as the first
