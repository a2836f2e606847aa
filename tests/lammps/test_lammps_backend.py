"""LAMMPS as a second backend (issue 5): whole experiments of a scenario run by LAMMPS and
read back into Results, against graindrag's own engine on the same scenario."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from graindrag import experiment
from graindrag.cli import app
from graindrag.errors import ConfigError
from graindrag.lammps import backend as lammps_backend
from graindrag.lammps import bridge as lammps_bridge
from graindrag.studies import analysis, plan, registry, sweep
from helpers import cache_at, micro, shared_bed_cache

pytestmark = pytest.mark.lammps
D = 1.2e-3
K = 10  # micro() records every 10 steps


@pytest.fixture(scope="module", autouse=True)
def cache(tmp_path_factory):
    with cache_at(tmp_path_factory.mktemp("cache")):
        yield


def both(sc, tmp_path, ranks=1):
    # LAMMPS has one gamma_n and a data file carries no pair history: graindrag alike
    sc = lammps_backend.as_lammps_runs_it(sc).with_changes(bed={"keep_contact_history": False})
    ours = experiment.run(sc).dataset
    theirs = lammps_backend.run(sc, ranks=ranks, workdir=tmp_path / "lammps").dataset
    return ours, theirs


MOTIONS = {
    "steady": dict(velocity_m_per_s=0.2),
    "accelerating": dict(
        kind="accelerating", initial_velocity_m_per_s=0.01, acceleration_m_per_s2=20.0
    ),
    "table": dict(kind="table", times_s=(0.0, 0.002, 0.005), velocities_m_per_s=(0.0, 0.3, 0.1)),
    "vertical": dict(kind="vertical", velocity_m_per_s=0.2),
    "lead_in": dict(
        kind="accelerating",
        initial_velocity_m_per_s=0.1,
        acceleration_m_per_s2=20.0,
        lead_in_m=0.2 * D,
    ),
}
# a lead-in, a ramp and the final speed held (the answer study's ramps): the expression only
EXPRESSIONS = dict(
    MOTIONS,
    ramp_to_final=dict(
        kind="accelerating",
        initial_velocity_m_per_s=0.1,
        acceleration_m_per_s2=20.0,
        lead_in_m=0.2 * D,
        final_velocity_m_per_s=0.14,
    ),
)


@pytest.mark.slow
@pytest.mark.parametrize("kind", MOTIONS)
def test_drag_series_over_the_first_thousand_steps_agrees_to_round_off(kind, tmp_path):
    """The same scenario in both backends (velocity Verlet, one gamma_n): 200 steps of
    resettling, then 1000 steps of each kind of motion, sampled every 10 steps."""
    sc = micro(**MOTIONS[kind]).with_changes(motion={"travel_m": 2.5 * D, "settle_time_s": 0.002})
    _agree_over_the_first_thousand_steps(sc, tmp_path)


def test_a_run_on_a_vibrated_floor_agrees_with_lammps_wiggle(tmp_path):
    """The floor vibrated (Gamma = 1.5 at 100 Hz, from the insertion on) under a steady
    intruder: LAMMPS's wiggle fix is defined when its run starts, so both floors move
    alike."""
    import math

    f = 100.0
    sc = micro(velocity_m_per_s=0.2).with_changes(
        motion={"travel_m": 2.5 * D, "settle_time_s": 0.002},
        floor={
            "vibration_amplitude_m": 1.5 * 9.81 / (2 * math.pi * f) ** 2,
            "vibration_frequency_hz": f,
            "vibration_time_s": 0.002,
        },
    )
    ours = _agree_over_the_first_thousand_steps(sc, tmp_path)
    rep = __import__("json").loads(ours.attrs["run_report"])
    assert rep["floor"]["gamma"] == pytest.approx(1.5)


def _agree_over_the_first_thousand_steps(sc, tmp_path, n_steps=1000):
    ours, theirs = both(sc, tmp_path)
    n = int(
        np.searchsorted(ours["time"].values, n_steps * sc.numerics.dt_s * (1 + 1e-9), side="right")
    )
    assert n >= n_steps // K
    assert ours.sizes["time"] >= n and theirs.sizes["time"] >= n
    # each file names the build that did its arithmetic
    assert json.loads(theirs.attrs["build"])["backend"] == "lammps"
    assert "numba" in json.loads(ours.attrs["build"])
    np.testing.assert_allclose(theirs["time"].values[:n], ours["time"].values[:n], rtol=1e-12)
    for name in ("x_m", "y_m", "vx_m_per_s", "vy_m_per_s", "displacement_m"):
        np.testing.assert_allclose(
            theirs[name].values[:n], ours[name].values[:n], rtol=1e-12, atol=1e-15
        )
    scale = np.abs(ours["fx_N"].values[:n]).max() + np.abs(ours["fy_N"].values[:n]).max()
    assert scale > 1e-3  # the intruder pushes through grains: a force worth comparing
    for name in ("fx_N", "fy_N", "fz_N", "drag_N"):
        np.testing.assert_allclose(
            theirs[name].values[:n], ours[name].values[:n], rtol=0, atol=1e-6 * scale, err_msg=name
        )
    for name in ("contacts", "grains_comoving_10", "grains_comoving_50"):
        np.testing.assert_array_equal(theirs[name].values[:n], ours[name].values[:n], name)
    assert theirs.attrs["backend"] == "lammps"
    assert theirs.attrs["scenario_digest"] == ours.attrs["scenario_digest"]
    return ours


@pytest.mark.slow
def test_a_ramp_sampled_more_often_and_an_adaptive_run_go_through_lammps(tmp_path):
    """A lead-in then a ramp recorded every 2 steps while it accelerates (every 10
    otherwise): LAMMPS records at the common divisor and the backend keeps graindrag's
    samples, so both series are the same samples and agree to round-off. An adaptive
    steady run is refused as it is and, as as_lammps_runs_it makes it, its deck runs the
    whole travel (no stop once precise enough)."""
    sc = micro(**MOTIONS["lead_in"]).with_changes(
        motion={"travel_m": 2.5 * D, "settle_time_s": 0.002, "final_velocity_m_per_s": 0.14},
        output={"ramp_record_every_steps": 2},
    )
    ours = _agree_over_the_first_thousand_steps(sc, tmp_path / "ramp")
    steps = np.round(ours["time"].values / sc.numerics.dt_s).astype(int)
    assert set(np.diff(steps)) == {2, 10}  # both intervals in the series compared
    adaptive = micro().with_changes(
        motion={"travel_m": 1.0 * D, "steady_error_fraction": 0.5, "min_travel_m": 0.1 * D}
    )
    as_run = lammps_backend.as_lammps_runs_it(adaptive)
    with pytest.raises(ConfigError, match="steady_error_fraction"):
        lammps_backend.prepare(
            as_run.with_changes(motion={"steady_error_fraction": 0.5}), tmp_path / "refused"
        )  # adaptive as it is: refused, naming it
    prep = lammps_backend.prepare(as_run, tmp_path / "adaptive")  # as LAMMPS runs it: the whole
    assert (
        prep["n_motion"]
        == lammps_backend.steps(as_run)[1]
        == int(np.ceil(1.0 * D / 0.2 / as_run.numerics.dt_s))
    )  # travel at 0.2 m/s


@pytest.mark.slow
def test_two_intruders_each_on_its_own_motion_agree_with_lammps_fix_move_per_group(tmp_path):
    """Two intruders side by side (the second on a ramp of its own): one ``fix move``
    group each in LAMMPS; each one's drag, displacement and speed agree with graindrag's
    over the first thousand steps, to round-off. (A companion of another diameter is
    refused for the linear model: graindrag mirrors LAMMPS's one gamma_n per species
    mass.)"""
    sc = micro(velocity_m_per_s=0.2).with_changes(
        motion={"travel_m": 2.5 * D, "settle_time_s": 0.002},
        bed={"length_z_m": 20 * D},
        companions=[
            {
                "across_m": 9 * D,
                "motion": {
                    "kind": "accelerating",
                    "initial_velocity_m_per_s": 0.05,
                    "acceleration_m_per_s2": 30.0,
                    "travel_m": 2.5 * D,
                },
            }
        ],
    )
    ours = _agree_over_the_first_thousand_steps(sc, tmp_path)
    theirs = lammps_backend.collect(tmp_path / "lammps").dataset
    n = 1000 // K
    assert ours.sizes["intruder"] == theirs.sizes["intruder"] == 2
    a, b = ours["intruder_drag_N"].values[:n], theirs["intruder_drag_N"].values[:n]
    scale = np.abs(a).max()
    assert np.abs(a[:, 1]).max() > 1e-3 * scale > 0  # the companion pushes grains too
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(b[:, 0], theirs["drag_N"].values[:n], rtol=1e-12)
    for name in ("intruder_displacement_m", "intruder_speed_m_per_s"):
        np.testing.assert_allclose(
            theirs[name].values[:n], ours[name].values[:n], rtol=1e-12, atol=1e-15, err_msg=name
        )
    assert ours["intruder_speed_m_per_s"].values[n - 1, 1] > 0.05 + 20.0 * 0.009  # ramping
    np.testing.assert_array_equal(
        theirs["intruder_diameter_m"].values, ours["intruder_diameter_m"].values
    )
    other = sc.with_changes(companions=[{"across_m": 9 * D, "diameter_m": 2 * D}])
    with pytest.raises(ConfigError, match=r"companions\[0\].diameter_m"):
        lammps_backend.prepare(lammps_backend.as_lammps_runs_it(other), tmp_path / "other")


def test_two_mpi_ranks_give_the_one_rank_result(tmp_path):
    sc = lammps_backend.as_lammps_runs_it(micro()).with_changes(
        motion={"travel_m": 1.0 * D, "settle_time_s": 0.001}
    )
    one = lammps_backend.run(sc, ranks=1, workdir=tmp_path / "one").dataset
    two = lammps_backend.run(sc, ranks=2, workdir=tmp_path / "two").dataset
    assert (tmp_path / "two" / "log.lammps").read_text().count("on 2 procs") >= 1
    scale = np.abs(one["fx_N"].values).max()
    np.testing.assert_allclose(two["drag_N"].values, one["drag_N"].values, atol=1e-6 * scale)


@pytest.mark.parametrize("kind", ["table", "lead_in", "ramp_to_final"])
def test_motion_expression_equals_the_scenario_motion(kind):
    """The LAMMPS variables (piecewise quadratic; steady lead-in then acceleration) against
    MotionSpec, evaluated by LAMMPS."""
    sc = micro(**EXPRESSIONS[kind])
    disp, speed = lammps_backend.motion_expressions(sc, t="v_tt")
    lmp = lammps_bridge.import_lammps().lammps(
        cmdargs=["-log", "none", "-screen", "none", "-nocite"]
    )
    try:
        for t in (0.0, 0.0007, 0.002, 0.00239, 0.0031, 0.0043, 0.005, 0.009):
            lmp.command(f"variable tt equal {t!r}")
            lmp.command(f"variable s equal {disp}")
            lmp.command(f"variable v equal {speed}")
            assert lmp.extract_variable("s") == pytest.approx(
                sc.motion.displacement(t), rel=1e-12, abs=1e-18
            )
            assert lmp.extract_variable("v") == pytest.approx(sc.motion.velocity(t), rel=1e-12)
    finally:
        lmp.close()


@pytest.mark.slow
def test_study_steady_on_lammps_agrees_with_graindrag_at_three_froude_numbers(
    tmp_path, tmp_path_factory
):
    """`graindrag study steady --backend lammps --scale tiny`, then graindrag's engine on the
    same scenarios (one gamma_n) at three Froude numbers: the block-averaged steady drag
    agrees within twice the combined standard error."""
    folder = tmp_path / "steady-lammps"
    with cache_at(shared_bed_cache(tmp_path_factory)):  # the thesis tiny study's bed
        r = CliRunner().invoke(
            app, ["study", "steady", "--backend", "lammps", "--scale", "tiny", "--out", str(folder)]
        )
        assert r.exit_code == 0, r.output
        assert (folder / "report.html").exists()
        runs = plan.for_backend(registry.runs("steady", "tiny"), "lammps")
        assert all(sweep.result_path(folder, x.key).exists() for x in runs)
        three = [x for x in runs if x.params["froude"] in (0.3, 1.0, 3.0)]
        assert len(three) == 3
        g = sweep.execute(three, tmp_path / "g", scheduler="serial", backend="graindrag")
    assert set(g.values()) == {"done"}
    import xarray as xr

    for x in three:
        a = xr.open_dataset(sweep.result_path(tmp_path / "g", x.key), engine="h5netcdf").load()
        b = xr.open_dataset(sweep.result_path(folder, x.key), engine="h5netcdf").load()
        assert b.attrs["backend"] == "lammps" and "backend" not in a.attrs
        sa, sb = analysis.steady_value(a), analysis.steady_value(b)
        err = np.hypot(sa["se"], sb["se"])
        assert abs(sa["mean"] - sb["mean"]) < 2 * err, (x.label, sa, sb)


def test_cli_run_backend_lammps_and_deck_for_a_cluster(tmp_path):
    p = tmp_path / "micro.toml"
    p.write_text(micro(travel_m=0.3 * D).to_toml())
    r = CliRunner().invoke(
        app, ["run", str(p), "--backend", "lammps", "--out", str(tmp_path / "runs")]
    )
    assert r.exit_code == 0, r.output
    assert "LAMMPS (1 rank) ran" in r.output
    assert len(list((tmp_path / "runs").glob("micro-*.nc"))) == 1
    r = CliRunner().invoke(
        app,
        [
            "run",
            str(p),
            "--backend",
            "lammps",
            "--ranks",
            "2",
            "--deck-only",
            "--out",
            str(tmp_path / "deck"),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "mpirun -np 2" in r.output and "graindrag collect" in r.output
    work = next((tmp_path / "deck").glob("*-lammps"))
    assert (work / "in.drag").exists() and (work / "bed.data").exists()
    assert not (work / "record.txt").exists()
    # run the printed command as a cluster user would, then read the results back
    prep = {
        "workdir": work,
        "command": lammps_backend.prepare(
            lammps_backend.as_lammps_runs_it(micro(travel_m=0.3 * D)), work, 2
        )["command"],
    }
    lammps_backend.execute(prep, 2)
    r = CliRunner().invoke(app, ["collect", str(work)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "deck" / (work.name.removesuffix("-lammps") + ".nc")).exists()


def test_asking_for_lammps_without_it_says_how_to_install(monkeypatch, tmp_path):
    monkeypatch.setattr(lammps_bridge, "lammps_available", lambda: False)
    p = tmp_path / "micro.toml"
    p.write_text(micro().to_toml())
    r = CliRunner().invoke(app, ["run", str(p), "--backend", "lammps"])
    assert r.exit_code == 2 and "pip install 'graindrag[lammps]'" in r.output
    with pytest.raises(ImportError, match="graindrag\\[lammps\\]"):
        lammps_backend.run(lammps_backend.as_lammps_runs_it(micro()))


@pytest.mark.slow
def test_a_bed_through_lammps_dump_and_data_file_comes_back_the_same(tmp_path):
    """graindrag's bed -> LAMMPS (read_data, write_dump, write_data) -> graindrag: the same
    grains, and a scenario can start from either file instead of a pour."""
    from graindrag import bed

    sc = micro()
    grains, rep = bed.bed(sc)
    sim = bed.make_simulation(sc, grains, [sc.grains.material()])
    lammps_bridge.write_data_file(tmp_path / "in.data", sim)
    lmp = lammps_bridge.import_lammps().lammps(
        cmdargs=["-log", "none", "-screen", "none", "-nocite"]
    )
    try:
        for c in lammps_bridge.physics_commands(sim, str(tmp_path / "in.data")):
            lmp.command(c)
        lmp.command("run 0")
        lmp.command(
            f"write_dump all custom {tmp_path / 'bed.dump'} id type radius x y z vx vy "
            "vz omegax omegay omegaz modify format float %.17g"
        )
        lmp.command(f"write_data {tmp_path / 'bed.data'}")
    finally:
        lmp.close()
    for name in ("bed.dump", "bed.data"):
        sc2 = sc.with_changes(bed={"import_file": str(tmp_path / name)})
        st, rep2 = bed.bed(sc2)
        assert rep2["imported_from"].endswith(name)
        d = st.position_m - grains.position_m
        d[:, 0] -= sc.bed.length_x_m * np.round(d[:, 0] / sc.bed.length_x_m)
        d[:, 2] -= sc.bed.length_z_m * np.round(d[:, 2] / sc.bed.length_z_m)
        assert np.abs(d).max() < 1e-15
        np.testing.assert_allclose(
            st.velocity_m_per_s, grains.velocity_m_per_s, rtol=1e-14, atol=1e-20
        )
        np.testing.assert_allclose(st.mass_kg, grains.mass_kg, rtol=1e-14)
        assert rep2["n_grains"] == rep["n_grains"]
        assert rep2["free_surface_m"] == pytest.approx(rep["free_surface_m"], rel=1e-12)
        assert sc2.bed_digest() != sc.bed_digest()
    res = experiment.run(
        sc.with_changes(
            bed={"import_file": str(tmp_path / "bed.dump")}, motion={"travel_m": 0.1 * D}
        )
    )
    assert res.dataset.sizes["time"] > 0


def test_an_imported_bed_of_another_box_is_refused(tmp_path):
    from graindrag import bed

    sc = micro()
    grains, _ = bed.bed(sc)
    sim = bed.make_simulation(sc, grains, [sc.grains.material()])
    lammps_bridge.write_data_file(tmp_path / "in.data", sim)
    wider = sc.with_changes(bed={"import_file": str(tmp_path / "in.data"), "length_x_m": 20 * D})
    with pytest.raises(ConfigError, match="bed.length_x_m"):
        bed.bed(wider)


def test_a_lammps_record_cut_short_is_reported_not_read_as_a_shorter_run(tmp_path):
    """A record that lost samples (a run killed part way, a file cut) is refused in one
    line naming the file and the first missing step, not collected as a shorter run."""
    from graindrag.errors import CorruptFile

    sc = lammps_backend.as_lammps_runs_it(micro()).with_changes(
        motion={"travel_m": 0.5 * D, "settle_time_s": 0.001}
    )
    lammps_backend.run(sc, workdir=tmp_path / "run")
    rec = tmp_path / "run" / lammps_backend.RECORD_FILE
    lines = rec.read_text().splitlines()
    rec.write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    with pytest.raises(CorruptFile, match=r"record.txt: \d+ of the motion's samples missing"):
        lammps_backend.collect(tmp_path / "run")
