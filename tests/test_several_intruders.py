"""Several intruders in one bed (issue 16; `[[companions]]` in a scenario): each one's drag
recorded (netCDF variables with an `intruder` dimension), and far apart each feels the
drag of a single intruder: two intruders 16 d_p apart across the motion in a 32 d_p wide
periodic box are, by symmetry, the periodic images of one intruder in a 16 d_p box."""

import json

import numpy as np
import pytest
from conftest import D, cache_at
from test_experiments import small

from graindrag import experiment, lammps_backend
from graindrag.errors import ConfigError
from graindrag.scenario import Scenario

@pytest.fixture(scope="module")
def pair_bed_cache(tmp_path_factory):
    """One cache for the module's runs: they share the 16 x 32 d_p bed (one pour)."""
    return tmp_path_factory.mktemp("pair-bed-cache")


TRAVEL = 4.5 * D   # 1.5 intruder diameters at 0.05 m/s (Fr 0.75)


def _tail_mean(series):
    """Mean of the second half and its standard error from 8 block means."""
    tail = np.asarray(series)[len(series) // 2:]
    blocks = np.array([b.mean() for b in np.array_split(tail, 8)])
    return float(tail.mean()), float(blocks.std(ddof=1) / np.sqrt(len(blocks)))


def test_far_apart_intruders_each_feel_the_single_intruder_s_drag(pair_bed_cache):
    fast = {"grow_time_s": 0.01}   # both grown in place, quickly (CI time)
    one = small(motion={"travel_m": TRAVEL}, bed={"length_z_m": 32 * D}, intruder=fast)
    two = small(motion={"travel_m": TRAVEL}, bed={"length_z_m": 32 * D}, intruder=fast,
                companions=[{"across_m": 16 * D}])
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
        assert abs(each[0] - single[0]) < 3 * np.hypot(each[1], single[1]) + 0.05 * single[0], \
            (i, each, single)
    assert single[0] > 0


def test_several_intruders_are_refused_where_they_cannot_be(tmp_path):
    """Overlapping companions, a vertical run, an intruder out of the bed and the LAMMPS
    backend are refused in one line naming the field."""
    with pytest.raises(ConfigError, match=r"companions\[0\].*overlaps the first"):
        small(companions=[{"along_m": 2 * D}])
    with pytest.raises(ConfigError, match=r"companions\[1\].*overlaps companions\[0\]"):
        small(bed={"length_z_m": 40 * D}, companions=[{"across_m": 10 * D},
                                                       {"across_m": 12 * D}])
    with pytest.raises(ConfigError, match=r"companions\[0\].below_m"):
        small(companions=[{"across_m": 8 * D, "below_m": -2.5 * D}])
    with pytest.raises(ConfigError, match="companions"):
        small(motion={"kind": "vertical", "velocity_m_per_s": 0.1},
              companions=[{"across_m": 8 * D}])
    sc = small(companions=[{"across_m": 8 * D, "diameter_m": 2 * D}])
    assert Scenario.from_toml(sc.to_toml()) == sc     # [[companions]] round-trips
    with pytest.raises(ConfigError, match="companions"):
        lammps_backend.prepare(sc, tmp_path / "lammps")


def test_a_run_of_two_intruders_killed_part_way_resumes_to_the_same_series(tmp_path,
                                                                          pair_bed_cache):
    """Each intruder's series is in the checkpoint: a run stopped after 20 samples and
    resumed from its last checkpoint ends with the same series, bit for bit, as the run
    that was never stopped."""
    fast = {"grow_time_s": 0.01}
    two = small(motion={"travel_m": 1.5 * D}, bed={"length_z_m": 32 * D}, intruder=fast,
                companions=[{"across_m": 16 * D}], output={"checkpoint_every_s": 1e-3})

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
    for name in ("drag_N", "intruder_drag_N", "intruder_displacement_m",
                 "intruder_speed_m_per_s"):
        assert np.array_equal(whole.dataset[name].values, again.dataset[name].values), name
    assert whole.dataset.sizes["time"] > 20
