"""The experiment as operations on triggers (issue 36 item 2): the loop stops where an
operation's trigger fires and nowhere else matters (stepping split at the stops is the
same stepping, bit for bit); the refactored run gives the series the hand-scheduled loop
before it recorded (tests/data/experiment_loop_reference.json, on the build that recorded
it), and resumes the checkpoints that loop wrote."""

import ast
import importlib.util
import json
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import graindrag as gd
from graindrag import experiment
from graindrag.operations import After, Loop, On, Operation, Periodic, WallClock
from graindrag.results import Results, build_info
from graindrag.scenario import Scenario
from helpers import DATA, cache_at

_spec = importlib.util.spec_from_file_location(
    "record_experiment_loop_reference", DATA / "record_experiment_loop_reference.py"
)
REF = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REF)
REFERENCE = json.loads(REF.REFERENCE.read_text())
# the build that wrote the checkpoints, and the series of each build recorded (the old code
# run again on another, e.g. CI's one Numba thread per worker: ``other_builds``)
SAME_BUILD = build_info() == REFERENCE["build"]
SERIES = next(
    (
        b["cases"]
        for b in [REFERENCE, *REFERENCE.get("other_builds", [])]
        if b["build"] == build_info()
    ),
    None,
)
# series a run gained after the reference was recorded (at 1d7ce8d), each a new variable
# that leaves the others as they were: the sleeping grains' per-sample record
# variables recorded since the reference (the sleeping grains; the free runs' overlaps, issue 35)
ADDED_SINCE = {
    "grains_asleep",
    "kinetic_energy_J",
    "intruder_overlap_m",
    "max_pair_overlap_fraction",
}
_BUILDS = [b["build"] for b in [REFERENCE, *REFERENCE.get("other_builds", [])]]
OTHER_BUILD = (
    f"recorded on {_BUILDS}, this is {build_info()}: another build "
    "rounds differently (docs/guide/experiments.md)"
)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("loop-cache")):
        yield


def test_no_function_of_experiment_py_is_longer_than_80_lines():
    path = Path(experiment.__file__)
    tree = ast.parse(path.read_text())
    long = [
        (n.name, n.end_lineno - n.lineno + 1)
        for n in ast.walk(tree)
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
        and n.end_lineno - n.lineno + 1 > 80
    ]
    assert not long, f"functions of {path.name} over 80 lines: {long}"


def test_triggers_fire_where_they_say_and_stop_the_loop_there():
    p = Periodic(100, phase=30)
    assert [p(s) for s in (0, 30, 100, 130, 230)] == [False, True, False, True, True]
    assert (p.next_step(0), p.next_step(30), p.next_step(129)) == (30, 130, 130)
    on = On([50, 10, 20])
    assert (on.next_step(0), on.next_step(20), on.next_step(50)) == (10, 50, None)
    assert After(5).next_step(0) is None and After(5)(6) and not After(5)(5)
    wall = WallClock(3600.0)
    assert wall.next_step(0) is None and not wall(1)
    with pytest.raises(ValueError, match="period"):
        Periodic(0)


def _two_grains():
    d = 1.2e-3
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=10 * d, length_z_m=10 * d)
    st = gd.State.spheres(
        np.array([[2 * d, 0.6 * d, 2 * d], [3.05 * d, 0.6 * d, 2 * d]]),
        d / 2,
        [m],
        velocity_m_per_s=np.array([[0.05, 0, 0], [-0.05, 0, 0]]),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gd.Simulation(st, box, [m], 1e-5)


def test_a_loop_acts_its_operations_in_order_at_their_steps_and_steps_as_one_run():
    """A writer every 7 steps, an updater before the stretches from 10 on, a stop at 40:
    they act where their triggers fire, in the order attached, the updater also where
    the loop starts from; the loop, split at its stops, steps the grains as one run."""
    ref = _two_grains()
    ref.run(40)
    sim = _two_grains()
    seen = []
    loop = Loop(sim, origin=0, max_stretch=15)
    loop.attach(lambda lp: seen.append(("every 7", lp.step)), Periodic(7))
    loop.attach(lambda lp: seen.append(("before", lp.step)), On([0, 10, 21]), before=True)
    loop.attach(lambda lp: lp.stop("enough") if lp.step >= 40 else None, After(0), name="stop")
    assert loop.run() == "enough"
    assert sim.step_count == 42  # the first stop at or after 40: 42 (every 7)
    assert [s for k, s in seen if k == "every 7"] == [7, 14, 21, 28, 35, 42]
    assert [s for k, s in seen if k == "before"] == [0, 10, 21]
    assert seen.index(("every 7", 21)) < seen.index(("before", 21))
    ref.run(2)
    assert np.array_equal(ref.unwrapped_position_m, sim.unwrapped_position_m)
    assert np.array_equal(ref.velocity_m_per_s, sim.velocity_m_per_s)
    assert Loop(sim, origin=42).run(until=5) is None and sim.step_count == 47


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFERENCE["cases"]))
def test_the_run_gives_the_series_the_hand_scheduled_loop_recorded(name, cache, tmp_path):
    """Every variable of the dataset (series, end frame, crater, momentum balance) and the
    run report, bit for bit, and the snapshots' names and bytes (``graindrag run``)."""
    if SERIES is None:
        pytest.skip(OTHER_BUILD)
    # the same scenario (fields added since take their defaults) and the same digest
    sc = REF.scenario(name)
    assert sc == Scenario.from_toml(REFERENCE["scenarios"][name])
    assert sc.digest() == Scenario.from_toml(REFERENCE["scenarios"][name]).digest()
    ds, extra = REF.run_case(name, tmp_path)
    got = dict(REF.fingerprint(ds), **extra)
    want = SERIES[name]
    assert sorted(set(got) - ADDED_SINCE) == sorted(want)
    assert [k for k in want if got[k] != want[k]] == []


@pytest.mark.slow
@pytest.mark.parametrize("name", ["steady-cli", "grow-adaptive"])
def test_a_checkpoint_of_the_hand_scheduled_loop_resumes(name, cache, tmp_path):
    """Checkpoints the loop before the operations wrote (one after the 4th sample of the
    motion, one while the intruder grew) resume: the samples they kept come back as they
    were, the run ends, and on the build that wrote them it ends with the uninterrupted
    run's every variable, bit for bit."""
    sc = REF.scenario(name)
    if name == "grow-adaptive":
        sc = sc.with_changes(output={"checkpoint_every_s": 1e-9})
    path = tmp_path / "old.ckpt.npz"
    shutil.copy(DATA / f"experiment_loop_{name}.ckpt.npz", path)
    saved = experiment.load_checkpoint(path)
    assert str(saved["digest"]) == sc.digest()
    res = experiment.run(sc, checkpoint_path=path, resume=True)
    if REF.scenarios()[name][1] == "cli":  # its reference was read back from its file
        res = Results.read(res.write(tmp_path / "resumed.nc"))
    res = res.dataset
    kept = saved["rows"]
    n = len(kept)
    assert np.array_equal(res["drag_N"].values[:n], kept[:, experiment.COLUMN_INDEX["drag_N"]])
    assert res.sizes["time"] > n
    if name == "grow-adaptive":
        assert saved["phase"][0] == -1 and n == 0  # saved while still growing
    if SAME_BUILD:
        got, want = REF.fingerprint(res), REFERENCE["cases"][name]
        assert [k for k in got if k not in ADDED_SINCE and got[k] != want[k]] == []


@pytest.mark.slow
def test_an_attached_operation_reads_the_run_and_leaves_its_series_bit_for_bit(cache):
    """A measurement every 7 steps of the motion (not a sample step: the loop stops for
    it) sees the step, the simulation and the samples so far, and the series is the
    run's without it; an operation that stops the run ends it at that stop."""
    sc = REF.scenario("profile").with_changes(name="attached")
    plain = experiment.run(sc).dataset
    seen = []

    def watch(exp):
        seen.append((exp.step, len(exp.recorder.rows), exp.sim.particle(exp.k)["position_m"][0]))

    watched = experiment.run(sc, operations=[Operation(watch, Periodic(7), "watch")]).dataset
    assert REF.fingerprint(watched) == REF.fingerprint(plain)
    n_motion = experiment.motion_steps(sc)
    assert [s for s, _, _ in seen] == list(range(7, n_motion + 1, 7))
    every = sc.output.record_every_steps
    assert all(rows == step // every for step, rows, _ in seen)
    both = {step: x for step, _, x in seen if step % every == 0}  # a sample step too
    assert both and all(x == plain["x_m"].values[step // every - 1] for step, x in both.items())

    def halt(exp):
        exp.stop("enough")

    cut = experiment.Experiment(sc)
    cut.attach(halt, On([3 * every]))
    ds = cut.run().dataset
    assert ds.sizes["time"] == 3
    np.testing.assert_array_equal(ds["drag_N"].values, plain["drag_N"].values[:3])


@pytest.mark.slow
def test_checkpoints_are_written_at_the_wall_clock_stops(cache, tmp_path, monkeypatch):
    """The checkpoint is one operation of both loops on a wall clock: with a short
    interval it is written in the settle and in the motion, each one readable."""
    sc = REF.scenario("profile").with_changes(name="clocked", output={"checkpoint_every_s": 0.02})
    real, written = experiment.save_checkpoint, []

    def save(path, sim, rec, done, sc_, **kw):
        real(path, sim, rec, done, sc_, **kw)
        written.append((done, int(kw["phase"][0])))
        time.sleep(0.025)  # the next stop is due again

    monkeypatch.setattr(experiment, "save_checkpoint", save)
    experiment.run(sc, checkpoint_path=tmp_path / "c.ckpt.npz")
    assert any(end < 0 for _, end in written) and any(end >= 0 for _, end in written)
    assert experiment.load_checkpoint(tmp_path / "c.ckpt.npz")["done"] == written[-1][0]
