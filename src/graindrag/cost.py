"""What a scenario costs on this machine: the engine's rate measured now on a lattice of
the scenario's grains and contact law at a representative size, and the steps and
memory a scenario implies (``graindrag info``; a study's ``--dry-run``)."""

from __future__ import annotations

import math
import time

import numpy as np

from graindrag.scenario import Scenario, preset
from graindrag.simulation import Simulation
from graindrag.state import Box, State, cubic_lattice

#: the largest lattice the rate is measured on: per grain, beds from ~2e4 grains on run
#: at about one rate (bench/README.md: 1.99e7, 1.95e7, 1.91e7 particle-steps/s at 20k,
#: 141k, 505k on the Intel VM; 1.3e7, 1.1e7-1.5e7, 1.1e7-1.25e7 on the AMD VM), smaller
#: ones slower (a fixed cost per step: issue 15)
RATE_LATTICE_MAX = 20_000
#: bytes per grain: the engine's ~500 (bench/README.md) and the state's
BYTES_PER_GRAIN = 520 + 150


def measured_rate(
    sc: Scenario | None = None, n_grains: int | None = None, device: str = "cpu"
) -> tuple[float, int]:
    """(particle-steps per second, grains) of a lattice at rest of the scenario's grains
    and contact law (the thesis's without one), 8 layers deep, of about ``n_grains``
    (the scenario's own estimate; at least 4,608 and at most ``RATE_LATTICE_MAX``): the
    representative size, not the small-bed rate.  On ``device`` (the CPU unless told:
    ``info`` passes the scenario's, where it is there), in double precision on the CPU."""
    n = n_grains if n_grains is not None else (sc.n_grains_estimate() if sc else 4608)
    sc = sc or preset("thesis")
    want = dict(device="cuda") if device == "cuda" else dict(device="cpu", precision="double")
    if any(getattr(sc.numerics, k) != v for k, v in want.items()):
        sc = sc.with_changes(numerics=want)
    d = sc.grains.diameter_m
    side = int(max(24, min(round((n / 8) ** 0.5), round((RATE_LATTICE_MAX / 8) ** 0.5))))
    box = Box(length_x_m=side * d, length_z_m=side * d)
    pos = cubic_lattice(box, d / 2, 1.0 * d, 8)
    m = sc.grains.material()
    st = State.spheres(pos, d / 2, [m], velocity_m_per_s=np.zeros_like(pos))
    sim = Simulation.from_scenario(sc, st, [m], box=box)
    sim.run(30)  # on a CUDA device: its kernels compiled here, not timed
    # ~0.1-0.2 s of stepping on the CPU; ten times the steps on a GPU (as bench times it)
    steps = max(50, int(1.5e6 / sim.n)) * (10 if device == "cuda" else 1)
    sync = lambda: None  # noqa: E731
    if device == "cuda":
        from numba import cuda  # only where a CUDA device runs it

        sync = cuda.synchronize
    sync()
    t = time.perf_counter()
    sim.run(steps)
    sync()
    return sim.n * steps / (time.perf_counter() - t), sim.n


def estimate(sc: Scenario) -> dict:
    """What the scenario implies: ``grains`` (estimated), ``memory_bytes``,
    ``pour_steps`` (measured: the 10 d_p tiny bed settles in ~0.6 s; deeper beds fall
    and settle longer) and ``run_steps`` (the motion's duration)."""
    n = sc.n_grains_estimate()
    pour_s = 0.6 * math.sqrt(sc.bed.height_m / (10 * sc.grains.diameter_m))
    return dict(
        grains=n,
        memory_bytes=BYTES_PER_GRAIN * n,
        pour_steps=int(pour_s / sc.numerics.dt_s),
        run_steps=int(sc.motion.duration_s() / sc.numerics.dt_s),
    )


def hours(est: dict, rate: float) -> float:
    """The pour and the run of ``estimate`` at ``rate`` particle-steps per second."""
    return est["grains"] * (est["pour_steps"] + est["run_steps"]) / rate / 3600
