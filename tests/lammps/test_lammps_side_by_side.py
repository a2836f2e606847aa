"""The same initial state in LAMMPS and in graindrag (velocity Verlet), side by side.

LAMMPS: ``pair_style gran/hooke/history``, ``fix wall/gran granular hooke ...
tangential linear_history`` for the floor, ``fix gravity``, ``fix nve/sphere``.
The test does not skip when LAMMPS is missing: CI installs it (``[lammps]``).

The two codes sum contact forces in different orders, so they differ by round-off
at the first step; dense granular dynamics amplify that difference exponentially.
Measured on this 2016-grain bed: about 1e-11 d after 1000 steps from the
still-settling state used here, but 1e-8 to 3e-6 d from the violent early pour
(3000 steps in), where the growth is about 20x per 100 steps.
"""

import numpy as np
import pytest

import graindrag as gd
from graindrag.lammps import bridge as lammps_bridge
from helpers import D, R, intruder_force_in_both, small


@pytest.fixture(scope="module")
def settling_state():
    """About 2000 grains that are falling, colliding and resting on the floor."""
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=12 * D, length_z_m=12 * D)
    rng = np.random.default_rng(3)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 14)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    st = gd.State.spheres(
        pos,
        R,
        [m],
        velocity_m_per_s=rng.normal(0, 0.05, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    pre = gd.Simulation(st, box, [m], 1e-5)
    pre.run(6000)  # a bed still settling: lasting contacts, sliding, rolling
    st = pre.state
    st.history = None  # a LAMMPS data file carries no pair history: both start without
    return st, box, m


@pytest.mark.lammps
@pytest.mark.parametrize("no_attraction", [False, True])
def test_positions_after_1000_steps_agree_with_lammps(tmp_path, settling_state, no_attraction):
    st, box, m = settling_state
    sim = gd.Simulation(st, box, [m], 1e-5, no_attraction=no_attraction)
    d0 = sim.diagnostics()
    assert d0["contacts"] > st.n and d0["floor_contacts"] > 100  # a dense, touching state
    x_l, v_l, w_l = lammps_bridge.run_inprocess(sim, tmp_path, 1000)
    sim.run(1000)
    dx = np.abs(box.minimum_image(sim.position_m - x_l)).max()
    moved = np.abs(box.minimum_image(sim.position_m - st.position_m)).max()
    assert moved > 0.01 * D  # the comparison is not between two resting states
    assert dx < 1e-8 * D
    assert np.abs(sim.velocity_m_per_s - v_l).max() < 1e-6 * np.abs(v_l).max()
    assert np.abs(sim.omega_rad_per_s - w_l).max() < 1e-6 * np.abs(w_l).max()


@pytest.mark.lammps
def test_bed_exported_to_lammps_and_read_back_is_the_same_bed(tmp_path, settling_state):
    """graindrag -> data file -> LAMMPS (read_data, write_data) -> graindrag."""
    st, box, m = settling_state
    sim = gd.Simulation(st, box, [m], 1e-5)
    ours = tmp_path / "ours.data"
    lammps_bridge.write_data_file(ours, sim)
    lammps = lammps_bridge.import_lammps()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        for c in [
            "units si",
            "atom_style sphere",
            "atom_modify map array",
            "boundary p fm p",
            f"read_data {ours}",
            f"write_data {tmp_path / 'back.data'}",
        ]:
            lmp.command(c)
    finally:
        lmp.close()
    for path in (ours, tmp_path / "back.data"):
        back, (lx, lz), _ = lammps_bridge.read_data_file(path)
        assert (lx, lz) == (box.length_x_m, box.length_z_m)
        d = box.minimum_image(back.position_m - st.position_m)
        assert np.abs(d).max() < 1e-15
        np.testing.assert_allclose(back.radius_m, st.radius_m, rtol=1e-15)
        np.testing.assert_allclose(back.mass_kg, st.mass_kg, rtol=1e-14)
        np.testing.assert_allclose(back.velocity_m_per_s, st.velocity_m_per_s, rtol=1e-15, atol=0)
        np.testing.assert_allclose(back.omega_rad_per_s, st.omega_rad_per_s, rtol=1e-15, atol=0)
        assert np.array_equal(back.species, st.species)


@pytest.mark.slow
@pytest.mark.lammps
def test_drag_on_a_moving_intruder_agrees_with_lammps(tmp_path, monkeypatch):
    """An intruder ploughing at 0.05 m/s through a settled bed, 1000 steps, both codes.

    LAMMPS: the intruder as type 2 under ``fix move linear``, the force on it from
    ``compute reduce``; graindrag with ``damping="lammps_gran"`` (one gamma_n).
    """
    from graindrag import bed, experiment

    monkeypatch.setenv("GRAINDRAG_CACHE", str(tmp_path / "cache"))
    sc = small()
    grains, rep = bed.bed(sc)
    grains.history = None  # as the LAMMPS data file
    st, _ = experiment.immersed_state(sc, grains, rep["free_surface_m"])
    st.velocity_m_per_s[-1] = [0.05, 0.0, 0.0]
    mats = [sc.grains.material(), sc.intruder.material()]
    sim = gd.Simulation(
        st, bed.box_of(sc), mats, 1e-5, skin_m=sc.numerics.skin_fraction * D, damping="lammps_gran"
    )
    ours, theirs, x_l = intruder_force_in_both(sim, tmp_path)
    scale = np.abs(theirs).max()
    assert scale > 1e-4  # the grains push on it
    # measured: 5e-9 of the largest force after 1000 steps (round-off, amplified)
    assert np.abs(ours - theirs).max() < 1e-7 * scale
    # measured: 1e-10 to 2e-10 D, depending on the order in which forces are summed
    # (round-off amplified by the contacts over 1000 steps)
    assert np.abs(sim.box.minimum_image(sim.position_m - x_l)).max() < 1e-9 * D


@pytest.mark.slow
@pytest.mark.lammps
def test_lammps_openmp_styles_of_the_bench_agree_with_graindrag(tmp_path, settling_state):
    """The bench's third LAMMPS (one rank, ``-sf omp -pk omp 2``: pair
    gran/hooke/history/omp, ...) runs the same physics: the positions after 300 steps
    agree with graindrag to round-off grown over the run (measured 2.2e-13 D; the
    threads sum forces in another order, so not to the bit).  Not 1000 steps: a
    contact that ends one step sooner drops its tangential spring force kt xi a step
    sooner (the model's one discontinuity), and between 300 and 1000 steps of this bed
    that turns the threads' reordered round-off into 5e-6 D (LAMMPS OpenMP against
    LAMMPS plain: the same; graindrag against LAMMPS plain stays at 1e-11 D: the
    same summation order)."""
    st, box, m = settling_state
    sim = gd.Simulation(st, box, [m], 1e-5)
    data = tmp_path / "state.data"
    lammps_bridge.write_data_file(data, sim)
    deck = lammps_bridge.input_deck(sim, str(data), 300)
    deck.append(f"write_data {tmp_path / 'end.data'}")
    (tmp_path / "in.omp").write_text("\n".join(deck) + "\n")
    loops = lammps_bridge.run_mpi(tmp_path / "in.omp", 1, tmp_path / "log.omp", threads=2)
    assert loops[-1]["steps"] == 300 and loops[-1]["atoms"] == st.n
    log = (tmp_path / "log.omp").read_text()
    assert "2 OpenMP" in log and "pair gran/hooke/history/omp" in log  # the threaded styles
    end, _, _ = lammps_bridge.read_data_file(tmp_path / "end.data")
    sim.run(300)
    dx = np.abs(box.minimum_image(sim.position_m - end.position_m)).max()
    assert np.abs(box.minimum_image(sim.position_m - st.position_m)).max() > 0.1 * D
    assert dx < 1e-10 * D
