"""Drag experiments: immerse the intruder in a settled bed, drive it, record the drag.

Step by step (``run``):

1. the settled bed of the scenario (``graindrag.bed.bed``, cached);
2. the intruder (diameter D, species 1, driven) is placed with its centre
   ``intruder.depth_m`` below the free surface (for ``vertical`` motion: resting on
   the surface), grains it overlaps are removed, and the bed settles again around
   it for ``motion.settle_time_s`` with the intruder held still;
3. the intruder follows its prescribed motion exactly (along +x, or -y for
   ``vertical``) over ``motion.travel_m``; every ``output.record_every_steps``
   steps a :class:`DragRecorder` samples it.

Recorded (per sample): time, position, velocity, prescribed acceleration, the
contact force and torque on the intruder, drag = -F . e (positive when it opposes
the motion along e), F* = drag / (m_p g), Fr = 2 v / sqrt(g R), depth of the
centre below the free surface, number of touching grains.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from graindrag import bed as bedmod
from graindrag.results import Results
from graindrag.scenario import Scenario
from graindrag.simulation import Simulation
from graindrag.state import State

G = 9.81


def immersed_state(sc: Scenario, grains: State, surface_m: float) -> tuple[State, np.ndarray]:
    """Grains plus the intruder (last particle); grains it overlaps removed."""
    R = sc.intruder_radius_m
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    if sc.motion.kind == "vertical":
        centre = np.array([0.5 * lx, surface_m + R, 0.5 * lz])
    else:
        centre = np.array([0.25 * lx, surface_m - sc.intruder.depth_m, 0.5 * lz])
    d = grains.position_m - centre
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 2] -= lz * np.round(d[:, 2] / lz)
    keep = np.linalg.norm(d, axis=1) >= R + grains.radius_m
    n = int(keep.sum())
    mass = sc.intruder.density_kg_per_m3 * 4 / 3 * math.pi * R**3
    st = State(np.vstack([grains.position_m[keep], centre]),
               np.vstack([grains.velocity_m_per_s[keep], np.zeros(3)]),
               np.vstack([grains.omega_rad_per_s[keep], np.zeros(3)]),
               np.append(grains.radius_m[keep], R), np.append(grains.mass_kg[keep], mass),
               np.append(np.zeros(n, np.int64), 1), np.append(np.zeros(n, bool), True))
    return st, centre


class DragRecorder:
    """Samples the intruder (prepare / sample / finalize); never changes the state."""

    def __init__(self, sc: Scenario, intruder_id: int, direction, surface_m: float, t0: float,
                 x0: np.ndarray):
        self.sc, self.k, self.e = sc, intruder_id, np.asarray(direction, float)
        self.surface, self.t0, self.x0 = surface_m, t0, x0
        self.rows = []

    def sample(self, sim: Simulation):
        t = sim.time_s - self.t0
        k = self.k
        x = sim.unwrapped_position_m[k]
        v = sim.velocity_m_per_s[k]
        f = sim.force_N[k]
        tq = sim.torque_N_m[k]
        speed = float(v @ self.e)
        drag = -float(f @ self.e)
        acc = self.sc.motion.acceleration_m_per_s2 if self.sc.motion.kind == "accelerating" else 0.0
        self.rows.append([t, *x, *v, acc, *f, *tq, drag, drag / (self.sc.grain_mass_kg * G),
                          self.sc.froude(speed), self.surface - x[1],
                          float((x - self.x0) @ self.e), sim.contacts_of(k)])

    def finalize(self, sim) -> Results:
        return Results.from_rows(np.array(self.rows), self.sc)


def _motion_function(sc: Scenario, x0, e, t0):
    m = sc.motion

    def motion(t):
        s = m.displacement(max(t - t0, 0.0))
        return (x0 + s * e)[None], (m.velocity(max(t - t0, 0.0)) * e)[None]

    return motion


def run(sc: Scenario, progress=None, bed_progress=None, checkpoint=None) -> Results:
    """Run the whole experiment of a scenario; returns its Results."""
    grains, rep = bedmod.bed(sc, progress=bed_progress)
    surface = rep["free_surface_m"]
    state, centre = immersed_state(sc, grains, surface)
    sim = bedmod.make_simulation(sc, state)
    k = state.n - 1
    # the bed settles again around the intruder, held still
    if sc.motion.settle_time_s > 0:
        sim.run(int(round(sc.motion.settle_time_s / sc.numerics.dt_s)))
    e = np.array([0.0, -1.0, 0.0]) if sc.motion.kind == "vertical" else np.array([1.0, 0.0, 0.0])
    if sc.motion.kind != "vertical" and sc.motion.travel_m > sc.bed.length_x_m - \
            2 * sc.intruder.diameter_m:
        warnings.warn(f"motion.travel_m = {sc.motion.travel_m:g} approaches the periodic length "
                      f"{sc.bed.length_x_m:g} m: the intruder meets its own wake", stacklevel=2)
    t0 = sim.time_s
    sim.prescribe([k], _motion_function(sc, centre, e, t0))
    rec = DragRecorder(sc, k, e, surface, t0, centre)
    n_steps = int(math.ceil(sc.motion.duration_s() / sc.numerics.dt_s))
    every = sc.output.record_every_steps
    done = 0
    while done < n_steps:
        chunk = min(every, n_steps - done)
        sim.run(chunk)
        done += chunk
        rec.sample(sim)
        if progress is not None:
            progress(sim, rec, done, n_steps)
    res = rec.finalize(sim)
    res.bed_report = rep
    return res
