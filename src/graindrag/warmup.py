"""The kernels compiled (or loaded from Numba's cache, ``graindrag._numba_cache``) before
the real work: every kernel a pour or a drag run calls, called once on a tiny
simulation of the scenario's materials and numerics.  The command line announces it
(``compiling kernels (first run only) ...``); a Dask worker or a test session calls it
so that its runs do not all compile at once."""

from __future__ import annotations

import numpy as np

from graindrag import bed
from graindrag.scenario import Scenario, preset
from graindrag.simulation import Simulation
from graindrag.state import State


def compile_kernels(sc: Scenario | None = None, run: bool = True) -> None:
    """Two grains (one on the floor) and, with ``run``, a driven intruder, moved through
    a few neighbour-list builds: every kernel a pour or (``run``) a drag run calls (a
    driven intruder, its samples, the contact network), called once. Nothing for
    ``numerics.device = "cuda"`` (its kernels compile on the device as they run)."""
    sc = sc or preset("tiny")
    if sc.numerics.device != "cpu":
        return
    d, big = sc.grains.diameter_m, sc.intruder.diameter_m
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    pos = [[0.25 * lx, 0.5 * d, 0.25 * lz], [0.25 * lx + 1.5 * d, 0.5 * d, 0.25 * lz]]
    vel = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]  # crosses skin / 2 within a few steps
    radius, species, driven = [0.5 * d] * 2, [0, 0], [False, False]
    mats = [sc.grains.material()]
    if run:
        pos.append([0.5 * lx, 2 * d + 0.5 * big, 0.5 * lz])
        vel.append([0.0, 0.0, 0.0])
        radius.append(0.5 * big)
        species.append(1)
        driven.append(True)
        mats.append(sc.intruder.material())
    st = State.spheres(
        np.array(pos),
        np.array(radius),
        mats,
        species=np.array(species),
        velocity_m_per_s=np.array(vel),
        driven=np.array(driven),
    )
    sim = Simulation.from_scenario(sc, st, mats)
    if run:
        x0 = np.array(pos[-1])
        sim.prescribe(
            [2], lambda t: ((x0 + [0.1 * t, 0.0, 0.0])[None], np.array([[0.1, 0.0, 0.0]]))
        )
    for _ in range(100):  # a few rebuilds: the first build and the later ones
        sim.run(20)
        if sim.n_builds >= 3:
            break
    sim.check()
    bed.settled(sim, sc)
    sim.diagnostics()
    if run:
        sim.count_moving_along([1.0, 0.0, 0.0], [0.01, 0.1], exclude_id=2)
        sim.contacts_of(2)
        sim.contact_forces()
