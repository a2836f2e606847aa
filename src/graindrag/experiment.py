"""Drag experiments: immerse the intruder in a settled bed, drive it, record the drag.

Step by step (``run``):

1. the settled bed of the scenario (``graindrag.bed.bed``, cached);
2. the intruder (diameter D, species 1, driven) is placed with its centre
   ``intruder.depth_m`` below the free surface (for ``vertical`` motion: resting on
   the surface), grains it overlaps are removed, and the bed settles again around
   it for ``motion.settle_time_s`` with the intruder held still;
3. the intruder follows its prescribed motion exactly (along +x, or -y for
   ``vertical``) over ``motion.travel_m``; every ``output.record_every_steps``
   steps a :class:`DragRecorder` samples it.  A free, force or spring motion
   (``motion.is_free``) releases it instead (``Simulation.release``: it starts resting
   on the surface for ``free``, at its depth for ``force`` and ``spring``), with the
   applied force or the spring (``Simulation.apply_force``), until it has come to
   rest, travelled ``travel_m`` or run ``max_time_s`` (a spring: the puller's travel).

The run is an :class:`Experiment`: steps 2 and 3 are two loops of operations on
triggers (``graindrag.operations``): the growth, the layer profile, the settle check and
the checkpoint; then the snapshots, the recorder (:class:`DragRecorder`), the progress,
the steady-state and rest stops, the caller's operations and the checkpoint.

Recorded (per sample): time, position, velocity, prescribed acceleration, the
contact force and torque on the intruder, drag = -F . e (positive when it opposes
the motion along e), F* = drag / (m_p g), Fr = 2 v / sqrt(g R), depth of the
centre below the free surface, number of touching grains, and the number of
grains moving along e faster than 10, 25 and 50 % of the intruder (thesis Fig 4-6).

At the end of the run a field frame is attached (``field_frame``): the grains of
the mid-plane slice through the intruder with their velocities (Fig 3-9) and the
contact network around the intruder with each contact's force (force chains).

A free motion also records (``add_free_series``) the intruder's spin, the applied force
(the constant force or the spring's), the spring's extension and the penetration (the
lowest point's depth below the free surface), and (``add_overlap_series``) the largest
overlap of any pair and of the intruder with a grain; the contact force (``fx_N`` ...) is the
force on it less its weight and the applied force.  The run report's ``free`` holds the
penetration, the stopping time and how the run ended; a ``free`` run's dataset holds the
crater: the free surface's height on a grid around the impact point at the release and
at the end (``crater_*``).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from graindrag import __version__, kernels
from graindrag import bed as bedmod
from graindrag._files import load_arrays, save_arrays
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError, CorruptFile
from graindrag.gas import ergun_minimum_fluidisation, minimum_fluidisation
from graindrag.operations import Loop, On, Operation, Periodic, WallClock, as_operation
from graindrag.results import COLUMNS, COMOVING_FRACTIONS, Results, build_info
from graindrag.scenario import SLEEP_FIELDS, Scenario
from graindrag.simulation import CHECKPOINT_FORMAT, Simulation
from graindrag.snapshots import write_snapshot
from graindrag.state import State, minimum_image
from graindrag.steady_state import steady_error

G = STANDARD_GRAVITY_M_PER_S2
COLUMN_INDEX = {name: i for i, (name, _, _) in enumerate(COLUMNS)}


def immersed_state(
    sc: Scenario, grains: State, surface_m: float, delete_radius_fraction: float | None = None
) -> tuple[State, np.ndarray]:
    """Grains plus the intruders: the companions (``sc.companions``, in order), then the
    first intruder (the last particle); grains overlapping an intruder (or, with
    ``delete_radius_fraction``, a sphere of that fraction of its radius at its centre)
    removed (the others keep their contact history).  Returns the state and the first
    intruder's centre."""
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    centre = start_centre(sc, surface_m)
    centres = intruder_centres(sc, centre)
    radii = intruder_radii(sc)
    keep = np.ones(grains.n, bool)
    for c, r in zip(centres, radii):
        d = minimum_image(grains.position_m - c, lx, lz)
        reach = r if delete_radius_fraction is None else delete_radius_fraction * r
        keep &= np.linalg.norm(d, axis=1) >= reach + grains.radius_m
    n = int(keep.sum())
    m = len(centres)
    # the companions first, the first intruder last (its index is state.n - 1)
    order = list(range(1, m)) + [0]
    pos = np.array([centres[i] for i in order])
    rad = np.array([radii[i] for i in order])
    mass = sc.intruder.density_kg_per_m3 * 4 / 3 * math.pi * rad**3
    history = None
    if grains.history is not None:  # the kept grains keep their springs, renumbered
        history = grains.history.renumbered(np.where(keep, np.cumsum(keep) - 1, -1))
    st = State(
        np.vstack([grains.position_m[keep], pos]),
        np.vstack([grains.velocity_m_per_s[keep], np.zeros((m, 3))]),
        np.vstack([grains.omega_rad_per_s[keep], np.zeros((m, 3))]),
        np.append(grains.radius_m[keep], rad),
        np.append(grains.mass_kg[keep], mass),
        np.append(np.zeros(n, np.int64), np.ones(m, np.int64)),
        np.append(np.zeros(n, bool), np.ones(m, bool)),
        history,
    )
    return st, centre


def start_centre(sc: Scenario, surface_m: float) -> np.ndarray:
    """The first intruder's centre at the start, in a bed whose free surface is at
    ``surface_m``: resting on it (vertical and free, ``insertion = "surface"``), else a
    quarter along x at its depth."""
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    if sc.insertion_method == "surface":
        return np.array([0.5 * lx, surface_m + sc.intruder_radius_m, 0.5 * lz])
    return np.array([0.25 * lx, surface_m - sc.intruder.depth_m, 0.5 * lz])


def _saved_count(saved: dict) -> int:
    """The number of particles a checkpoint holds."""
    arr = saved["portable_position_m"] if "portable_position_m" in saved else saved["sim_x"]
    return int(arr.shape[0])


def intruder_centres(sc: Scenario, centre) -> list:
    """The intruders' centres, the first's first: its centre plus each companion's
    offset, wrapped into the periodic box."""
    out = []
    for off in sc.intruder_offsets_m():
        c = np.asarray(centre, float) + off
        c[0] %= sc.bed.length_x_m
        c[2] %= sc.bed.length_z_m
        out.append(c)
    out[0] = np.asarray(centre, float)
    return out


def intruder_radii(sc: Scenario) -> list:
    return [sc.intruder_radius_m] + [0.5 * sc.companion_diameter_m(c) for c in sc.companions]


def intruder_ids(sc: Scenario, n: int) -> list:
    """The intruders' particle ids in a state of n particles, the first's first."""
    m = len(sc.companions)
    return [n - 1] + list(range(n - 1 - m, n - 1))


def insert_intruder(sc: Scenario, bed_progress=None) -> tuple[State, np.ndarray, float, dict]:
    """The bed with the intruder in it, by ``intruder.insertion``; returns (state with
    the intruder last, its centre, the free surface, the bed report with
    ``insertion``: the method, grains deleted, the depth reached)."""
    how = sc.insertion_method
    if how == "pour_around":
        state, centre, rep = bedmod.around_intruder(sc, progress=bed_progress)
        if not sc.bed.keep_contact_history:
            state = state.copy()
            state.history = None
        surface = rep["free_surface_m"]
        info = dict(method=how, grains_deleted=0)
    else:
        grains, rep = bedmod.bed(sc, progress=bed_progress)
        if not sc.bed.keep_contact_history:  # zeroed springs (as the LAMMPS backend starts)
            grains = grains.copy()
            grains.history = None
        surface = rep["free_surface_m"]
        frac = sc.intruder.grow_from_fraction if how == "grow" else None
        state, centre = immersed_state(sc, grains, surface, frac)
        info = dict(method=how, grains_deleted=int(grains.n - (state.n - 1 - len(sc.companions))))
    info["depth_m"] = float(surface - centre[1])
    return state, centre, surface, dict(rep, insertion=info)


def add_intruder_series(ds, sc: Scenario, a: np.ndarray) -> None:
    """Several intruders: each one's series into ``ds`` along an ``intruder`` dimension
    (0: the first); ``a[time, intruder]`` = (drag, displacement, speed) along e."""
    ds["intruder_drag_N"] = (
        ("time", "intruder"),
        a[:, :, 0],
        {"units": "N", "long_name": "-F . e on each intruder (0: the first)"},
    )
    ds["intruder_drag_star"] = (
        ("time", "intruder"),
        a[:, :, 0] / (sc.grain_mass_kg * G),
        {"units": "1", "long_name": "drag / (m_p g)"},
    )
    ds["intruder_displacement_m"] = (
        ("time", "intruder"),
        a[:, :, 1],
        {"units": "m", "long_name": "distance travelled along e"},
    )
    ds["intruder_speed_m_per_s"] = (
        ("time", "intruder"),
        a[:, :, 2],
        {"units": "m/s", "long_name": "v . e"},
    )
    ds["intruder_diameter_m"] = (("intruder",), 2 * np.array(intruder_radii(sc)), {"units": "m"})
    ds["intruder_offset_m"] = (
        ("intruder", "xyz"),
        np.array(sc.intruder_offsets_m()),
        {"units": "m", "long_name": "centre offset from the first intruder's at the start"},
    )


class DragRecorder:
    """Samples the intruder (prepare / sample / finalize); never changes the state."""

    def __init__(
        self,
        sc: Scenario,
        intruder_id: int,
        direction,
        surface_m: float,
        t0: float,
        x0: np.ndarray,
        others=(),
    ):
        self.sc, self.k, self.e = sc, intruder_id, np.asarray(direction, float)
        self.surface, self.t0, self.x0 = surface_m, t0, x0
        self.rows = []
        # several intruders: (id, starting centre) of every one, the first's first; per
        # sample each one's drag, displacement and speed along e
        self.others = list(others)
        self.intruder_rows = []
        # the free grains' momentum balance per sample (Simulation.momentum_balance):
        # momentum, force (dP/dt), floor, gas, driven, residual: 3 each
        self.balance_rows = []
        self.weight = None
        # a free motion: per sample the spin (3), the applied force (3), the spring's
        # extension along e and the penetration (``FREE_PARTS``); the crater's profile
        # at the release (``crater_profile``)
        self.free_rows = []
        self.crater0 = None
        # per sample: the grains asleep (graindrag.sleep; 0 without) and the kinetic
        # energy of the free particles (translational, rotational), J
        self.sleep_rows = []
        # a free motion, per sample: the largest overlap of any pair (fraction of the
        # smaller radius, the engine's last force evaluation) and the intruder's largest
        # overlap with a grain (m): ``OVERLAP_PARTS``
        self.overlap_rows = []
        # a free motion with held axes: per sample the force the hold supplies (3)
        self.hold_rows = []

    def sample(self, sim: Simulation):
        t = sim.time_s - self.t0
        k = self.k
        p = sim.particle(k)
        x, v, tq = p["position_m"], p["velocity_m_per_s"], p["torque_N_m"]
        # the contact force: a released intruder's force less its weight and the applied
        # force (a driven one's force is its contact force)
        f = sim.contact_force_of(k, p)
        speed = float(v @ self.e)
        drag = -float(f @ self.e)
        acc = self.sc.motion.acceleration(t)
        if speed > 0:
            comoving = [
                int(c)
                for c in sim.count_moving_along(
                    self.e, [frac * speed for frac in COMOVING_FRACTIONS], exclude_id=k
                )
            ]
            for i, _ in self.others[1:]:  # the companions are not grains
                vi = float(sim.particle(i)["velocity_m_per_s"] @ self.e)
                comoving = [
                    n - (vi > frac * speed) for n, frac in zip(comoving, COMOVING_FRACTIONS)
                ]
        else:
            comoving = [0] * len(COMOVING_FRACTIONS)
        self.rows.append(
            [
                t,
                *x,
                *v,
                acc,
                *f,
                *tq,
                drag,
                drag / (self.sc.grain_mass_kg * G),
                self.sc.froude(speed),
                self.surface - x[1],
                float((x - self.x0) @ self.e),
                sim.contacts_of(k),
                *comoving,
            ]
        )
        if self.others:
            row = []
            for i, x0 in self.others:
                q = sim.particle(i)
                row += [
                    -float(q["force_N"] @ self.e),
                    float((q["position_m"] - x0) @ self.e),
                    float(q["velocity_m_per_s"] @ self.e),
                ]
            self.intruder_rows.append(row)
        d = sim.diagnostics()
        self.sleep_rows.append(
            [d["grains_asleep"], d["kinetic_translational_J"], d["kinetic_rotational_J"]]
        )
        b = sim.momentum_balance()
        self.weight = b["weight"]
        self.balance_rows.append([v for k in BALANCE_PARTS for v in b[k]])
        m = self.sc.motion
        if m.is_free:
            applied, ext = free_load(self.sc, x, self.x0, t), math.nan
            if m.kind == "spring":
                ext = float((spring_point(self.sc, self.x0, t) - x) @ self.e)
            pen = (
                self.surface - (x[1] - self.sc.intruder_radius_m) if m.kind == "free" else math.nan
            )
            self.free_rows.append([*p["omega_rad_per_s"], *applied, ext, pen])
            self.overlap_rows.append(
                [d["max_overlap_fraction"], intruder_overlap_m(sim, self.sc, k)]
            )
            if any(m.held):
                self.hold_rows.append(list(sim.hold_force_N[k]))

    def latest(self) -> dict | None:
        """The last sample by column name (``results.COLUMNS``), or None before the first."""
        if not self.rows:
            return None
        return dict(zip(COLUMN_INDEX, self.rows[-1]))

    def arrays(self) -> dict:
        """Its samples so far as a checkpoint keeps them (``restore`` reads them back)."""
        out = dict(rows=np.array(self.rows, dtype=np.float64).reshape(len(self.rows), len(COLUMNS)))
        if self.others:
            out["intruder_rows"] = np.array(self.intruder_rows, np.float64).reshape(
                len(self.intruder_rows), 3 * len(self.others)
            )
        out["balance_rows"] = np.array(self.balance_rows, np.float64).reshape(
            len(self.balance_rows), 3 * len(BALANCE_PARTS)
        )
        out["sleep_rows"] = np.array(self.sleep_rows, np.float64).reshape(-1, 3)
        if self.sc.motion.is_free:
            out["free_rows"] = np.array(self.free_rows, np.float64).reshape(
                len(self.free_rows), len(FREE_PARTS)
            )
            out["overlap_rows"] = np.array(self.overlap_rows, np.float64).reshape(
                len(self.overlap_rows), len(OVERLAP_PARTS)
            )
            if any(self.sc.motion.held):
                out["hold_rows"] = np.array(self.hold_rows, np.float64).reshape(-1, 3)
            if self.crater0 is not None:
                out["crater_initial"] = np.array(True)
                out.update(
                    {
                        f"crater_initial_{c}": np.asarray(a, np.float64)
                        for c, a in zip("xzh", self.crater0)
                    }
                )
        return out

    def restore(self, saved: dict) -> None:
        """The samples of a checkpoint (``arrays``); an older checkpoint's missing
        series stay empty (those samples are NaN in the results)."""
        self.rows = [list(r) for r in saved["rows"]]
        for name in (
            "intruder_rows",
            "balance_rows",
            "free_rows",
            "sleep_rows",
            "overlap_rows",
            "hold_rows",
        ):
            if name in saved:
                setattr(self, name, [list(r) for r in saved[name]])
        if "crater_initial" in saved:
            self.crater0 = tuple(np.array(saved[f"crater_initial_{c}"]) for c in "xzh")

    def finalize(self, sim) -> Results:
        res = Results.from_rows(np.array(self.rows), self.sc)
        if self.others:
            a = np.array(self.intruder_rows, float).reshape(len(self.rows), len(self.others), 3)
            add_intruder_series(res.dataset, self.sc, a)
        if self.sc.motion.is_free:
            add_free_series(
                res.dataset, self.sc, np.array(self.free_rows, float).reshape(-1, len(FREE_PARTS))
            )
            add_overlap_series(
                res.dataset,
                np.array(self.overlap_rows, float).reshape(-1, len(OVERLAP_PARTS)),
            )
            add_hold_series(res.dataset, self.sc, np.array(self.hold_rows, float).reshape(-1, 3))
        if self.weight is None:
            self.weight = sim.momentum_balance()["weight"]
        add_momentum_balance(
            res.dataset,
            self.e,
            self.weight,
            np.array(self.balance_rows, float).reshape(-1, len(BALANCE_PARTS), 3),
            len(self.rows),
        )
        add_sleep_series(
            res.dataset, np.array(self.sleep_rows, float).reshape(-1, 3), len(self.rows)
        )
        return res


def add_sleep_series(ds, a: np.ndarray, n_samples: int) -> None:
    """The grains asleep and the free particles' kinetic energy per sample into ``ds``
    (samples a resumed run recorded before it kept them are NaN)."""
    full = np.full((n_samples, 3), np.nan)
    if a.shape[0]:
        full[n_samples - a.shape[0] :] = a
    ds["grains_asleep"] = (
        ("time",),
        full[:, 0],
        {"units": "1", "long_name": "grains asleep (numerics.sleep; 0 without)"},
    )
    ds["kinetic_energy_J"] = (
        ("time", "rotation"),
        full[:, 1:],
        {
            "units": "J",
            "long_name": "kinetic energy of the free particles: translational, rotational",
        },
    )


BALANCE_PARTS = ("momentum", "force", "floor", "gas", "driven", "residual")
FREE_PARTS = ("wx", "wy", "wz", "ax", "ay", "az", "extension", "penetration")
# the crater's grid: columns of one grain diameter, to this many intruder diameters
# either side of the impact point (at most half the box)
CRATER_HALF_WIDTH_D = 3.0


OVERLAP_PARTS = ("max_pair_overlap_fraction", "intruder_overlap_m")


def intruder_overlap_m(sim: Simulation, sc: Scenario, k: int) -> float:
    """The largest overlap (m) of particle ``k`` (an intruder) with a grain now: r_k + r_j
    less their distance (minimum image), 0 when it touches none."""
    x, r = sim.position_m, sim.radius_m
    grains = ~sim.bodies_by_id
    rel = minimum_image(x[grains] - x[k], sc.bed.length_x_m, sc.bed.length_z_m)
    if not len(rel):
        return 0.0
    gap = np.sqrt((rel * rel).sum(axis=1)) - r[grains] - r[k]
    return float(max(0.0, -gap.min()))


def add_overlap_series(ds, a: np.ndarray) -> None:
    """A free motion's largest overlaps per sample (``a[sample, OVERLAP_PARTS]``; a
    resumed run's samples from before it kept them are NaN)."""
    n = ds.sizes["time"]
    full = np.full((n, len(OVERLAP_PARTS)), np.nan)
    if a.shape[0]:
        full[n - a.shape[0] :] = a
    ds["max_pair_overlap_fraction"] = (
        ("time",),
        full[:, 0],
        {
            "units": "1",
            "long_name": "largest overlap of any pair (grain-grain or intruder-grain) over "
            "the smaller radius, at the last force evaluation before the sample",
        },
    )
    ds["intruder_overlap_m"] = (
        ("time",),
        full[:, 1],
        {"units": "m", "long_name": "the intruder's largest overlap with a grain"},
    )


def spring_point(sc: Scenario, x0, t: float) -> np.ndarray:
    """spring: where the puller is at time t of the motion (it starts at x0)."""
    return np.asarray(x0, float) + sc.motion.puller_velocity() * t


def free_load(sc: Scenario, x, x0, t: float) -> np.ndarray:
    """The applied force of a free motion on the intruder at x, time t of the motion:
    the constant force, the spring's k (p - x), or none (free)."""
    m = sc.motion
    if m.kind == "force":
        return np.array(m.applied_force_N, float)
    if m.kind == "spring":
        return m.spring_stiffness_N_per_m * (spring_point(sc, x0, t) - np.asarray(x, float))
    return np.zeros(3)


def add_free_series(ds, sc: Scenario, a: np.ndarray) -> None:
    """A free motion's series into ``ds`` (``a[sample, FREE_PARTS]``; a resumed run's
    samples from before it kept them are NaN)."""
    n = ds.sizes["time"]
    full = np.full((n, len(FREE_PARTS)), np.nan)
    if a.shape[0]:
        full[n - a.shape[0] :] = a
    ds["spin_rad_per_s"] = (
        ("time", "xyz"),
        full[:, 0:3],
        {"units": "rad/s", "long_name": "the intruder's angular velocity"},
    )
    ds["applied_force_N"] = (
        ("time", "xyz"),
        full[:, 3:6],
        {
            "units": "N",
            "long_name": "the applied force on the intruder (motion.kind force: "
            "applied_force_N; spring: k (puller - centre)); not in fx_N, the contact force",
        },
    )
    if sc.motion.kind == "spring":
        k = sc.motion.spring_stiffness_N_per_m
        ds["spring_extension_m"] = (
            ("time",),
            full[:, 6],
            {
                "units": "m",
                "long_name": "(puller - centre) . e: the spring's extension along the pull",
            },
        )
        ds["spring_force_N"] = (
            ("time",),
            k * full[:, 6],
            {"units": "N", "long_name": "the spring's force along the pull, k extension"},
        )
    if sc.motion.kind == "free":
        ds["penetration_m"] = (
            ("time",),
            full[:, 7],
            {
                "units": "m",
                "long_name": "depth of the intruder's lowest point below the initial free surface",
            },
        )


def add_hold_series(ds, sc: Scenario, a: np.ndarray) -> None:
    """The force the hold supplies per sample (``motion.held_axes``; ``a[sample, xyz]``,
    a resumed run's samples from before it kept them NaN) into ``ds`` as
    ``hold_force_N``; nothing where no axis is held."""
    held = sc.motion.held
    if not any(held):
        return
    n = ds.sizes["time"]
    full = np.full((n, 3), np.nan)
    if a.shape[0]:
        full[n - a.shape[0] :] = a
    ds["hold_force_N"] = (
        ("time", "xyz"),
        full,
        {
            "units": "N",
            "long_name": "the force the hold supplies to the intruder (motion.held_axes "
            f"{', '.join(a for a, h in zip('xyz', held) if h)}): minus the net force on "
            "the held components (contacts, weight, applied force), what a rod holding it "
            "carries; 0 on the free axes; not in fx_N, the contact force",
        },
    )


def crater_profile(sim: Simulation, sc: Scenario, centre) -> tuple:
    """The free surface around the impact point now (``surface_grid`` of the grains)."""
    grains = ~sim.bodies_by_id
    return surface_grid(sim.position_m[grains], sim.radius_m[grains], sc, centre)


def surface_grid(x, r, sc: Scenario, centre) -> tuple:
    """The free surface of the grains at x (radii r) around ``centre``: the highest grain
    top (m) in each column of one grain diameter on a square grid centred on it (x, z),
    ``CRATER_HALF_WIDTH_D`` intruder diameters either side (at most half the box); NaN
    where a column holds no grain.  Returns (x offsets, z offsets, heights [x, z])."""
    d = sc.grains.diameter_m
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    out = []
    for length in (lx, lz):
        half = min(CRATER_HALF_WIDTH_D * sc.intruder.diameter_m, 0.5 * length)
        n = max(1, int(2 * half // d))
        out.append((n, (np.arange(n) - 0.5 * (n - 1)) * d))
    (nx, ox), (nz, oz) = out
    x, r = np.asarray(x, float), np.asarray(r, float)
    rel = minimum_image(x - np.asarray(centre, float), lx, lz)
    ix = np.floor(rel[:, 0] / d + 0.5 * nx).astype(int)
    iz = np.floor(rel[:, 2] / d + 0.5 * nz).astype(int)
    inside = (ix >= 0) & (ix < nx) & (iz >= 0) & (iz < nz)
    top = np.full(nx * nz, np.nan)
    np.fmax.at(top, ix[inside] * nz + iz[inside], (x[:, 1] + r)[inside])
    return ox, oz, top.reshape(nx, nz)


def add_crater(ds, profile0, profile1, surface_m: float) -> None:
    """The crater's profiles (``crater_profile``) at the release and at the end."""
    ox, oz, h0 = profile0
    h1 = profile1[2]
    ds["crater_x_m"] = (
        ("crater_x",),
        ox,
        {"units": "m", "long_name": "column centre x relative to the impact point"},
    )
    ds["crater_z_m"] = (
        ("crater_z",),
        oz,
        {"units": "m", "long_name": "column centre z relative to the impact point"},
    )
    for name, h, when in (
        ("crater_initial_height_m", h0, "at the release"),
        ("crater_height_m", h1, "at the end of the run"),
    ):
        ds[name] = (
            ("crater_x", "crater_z"),
            h - surface_m,
            {
                "units": "m",
                "long_name": f"highest grain top of each column {when}, above "
                "the initial free surface (NaN: an empty column)",
            },
        )


def stopping_time(t, speed, threshold: float, starting_speed: float = math.inf):
    """When the speed fell below ``threshold`` for good: the time of the first sample of
    the last stretch below it (0 when every sample is, and the run started below it);
    None when the last sample is not below it."""
    t, speed = np.asarray(t, float), np.asarray(speed, float)
    if not len(t) or speed[-1] >= threshold:
        return None
    above = np.flatnonzero(speed >= threshold)
    if above.size:
        return float(t[above[-1] + 1])
    return 0.0 if starting_speed < threshold else float(t[0])


def free_report(sc: Scenario, rec: "DragRecorder", ended: str) -> dict:
    """The run report's ``free``: how the run ended; the stopping time (free, force);
    for free the penetration (the lowest point's depth below the initial free surface)
    at the end and the deepest; for spring the extension's mean over the run."""
    m = sc.motion
    rows = np.array(rec.rows, float).reshape(-1, len(COLUMNS))
    t = rows[:, COLUMN_INDEX["time_s"]]
    v = rows[:, [COLUMN_INDEX[c] for c in ("vx_m_per_s", "vy_m_per_s", "vz_m_per_s")]]
    speed = np.sqrt((v**2).sum(axis=1))
    out = dict(
        kind=m.kind,
        ended=ended,
        hold_rotation=m.holds_rotation,
        final_speed_m_per_s=float(speed[-1]) if len(speed) else None,
        travel_m=float(rows[-1, COLUMN_INDEX["displacement_m"]]) if len(rows) else None,
    )
    if m.kind in ("free", "force"):
        out.update(
            rest_speed_m_per_s=m.rest_speed,
            rest_time_s=m.rest_time,
            stopping_time_s=stopping_time(t, speed, m.rest_speed, m.starting_speed_m_per_s()),
        )
    if m.kind == "free":
        pen = np.array(rec.free_rows, float).reshape(-1, len(FREE_PARTS))[:, 7]
        out.update(
            drop_height_m=m.drop_height_m or 0.0,
            impact_speed_m_per_s=m.impact_velocity_m_per_s(),
            penetration_m=float(pen[-1]) if len(pen) else None,
            max_penetration_m=float(np.nanmax(pen)) if len(pen) else None,
        )
    if m.kind == "force":
        out.update(applied_force_N=list(m.applied_force_N), gravity=m.gravity_on_intruder)
    if any(m.held):
        hold = np.array(getattr(rec, "hold_rows", []), float).reshape(-1, 3)
        out.update(
            held_axes=list(m.held_axes),
            mean_hold_force_N=np.nanmean(hold, axis=0).tolist() if len(hold) else None,
        )
    if m.kind == "spring":
        ext = np.array(rec.free_rows, float).reshape(-1, len(FREE_PARTS))[:, 6]
        out.update(
            stiffness_N_per_m=m.spring_stiffness_N_per_m,
            puller_velocity_m_per_s=m.puller_velocity().tolist(),
            gravity=m.gravity_on_intruder,
            mean_extension_m=float(np.nanmean(ext)) if len(ext) else None,
        )
    return out


def at_rest(sc: Scenario, rec: "DragRecorder") -> bool:
    """Whether the intruder of a free or force run has been slower than
    ``motion.rest_speed_m_per_s`` for ``motion.rest_time_s`` (in samples)."""
    m = sc.motion
    rows = rec.rows
    if not rows:
        return False
    t = [r[0] for r in rows]
    speed = [math.sqrt(r[4] ** 2 + r[5] ** 2 + r[6] ** 2) for r in rows]
    t_stop = stopping_time(t, speed, m.rest_speed, m.starting_speed_m_per_s())
    return t_stop is not None and t[-1] - t_stop >= m.rest_time * (1 - 1e-9)


def start_free_motion(
    sim: Simulation, sc: Scenario, k: int, x0, t0: float, rec: "DragRecorder"
) -> None:
    """Release the intruder ``k`` (a run resumed after the release finds it free) at the
    start of a free motion, with its applied force: the constant force, or the spring to
    the puller (starting at x0 at time t0); its weight cancelled where
    ``motion.intruder_gravity`` is false; its translation held along
    ``motion.held_axes``.  A free run keeps the crater's profile at the release."""
    m = sc.motion
    if sim.driven_by_id[k]:
        v0 = m.impact_velocity_m_per_s() * m.direction() if m.kind == "free" else None
        try:
            sim.release([k], hold_rotation=m.holds_rotation, velocity_m_per_s=v0)
        except ConfigError as exc:
            raise ConfigError(
                "motion.kind", m.kind, f"the intruder cannot be released: {exc.field} {exc.reason}"
            ) from None
        if m.kind == "free":
            rec.crater0 = crater_profile(sim, sc, x0)
    cancel = (
        np.zeros(3)
        if m.gravity_on_intruder
        else -float(sim.mass_kg[k]) * np.asarray(sim.gravity, float)
    )
    if m.kind == "force":
        sim.apply_force([k], (free_load(sc, x0, x0, 0.0) + cancel)[None])
    elif m.kind == "spring":
        x0 = np.asarray(x0, float)

        def spring(t, x, v):
            return (free_load(sc, x[0], x0, t - t0) + cancel)[None]

        sim.apply_force([k], spring)
    if any(m.held):  # after its applied force: a held component of it goes to the hold
        sim.hold_axes([k], m.held_axes)


def add_momentum_balance(ds, e, weight, b: np.ndarray, n_samples: int) -> None:
    """The free grains' momentum balance into ``ds`` (``b[sample, part, xyz]`` in the
    order of ``BALANCE_PARTS``; samples a resumed run recorded before it kept them are
    NaN), with the drag on the driven bodies split along e into the grains' momentum
    change and the floor's load (with the weight and the gas):
    drag = -driven . e = force . e - (floor + weight + gas) . e."""
    full = np.full((n_samples, len(BALANCE_PARTS), 3), np.nan)
    if b.shape[0]:
        full[n_samples - b.shape[0] :] = b
    b = full
    e = np.asarray(e, float)
    weight = np.asarray(weight, float)
    meta = {
        "momentum": ("grains_momentum_kg_m_per_s", "kg m/s", "total momentum of the free grains"),
        "force": (
            "grains_force_N",
            "N",
            "total force on the free grains (contacts, floor, gravity, gas): dP/dt",
        ),
        "floor": ("floor_force_N", "N", "the floor's total force on the free grains"),
        "gas": ("gas_force_N", "N", "the gas's total force on the free grains"),
        "driven": ("driven_force_N", "N", "the grains' contact force on all driven bodies"),
        "residual": (
            "momentum_residual_N",
            "N",
            "driven - (floor + weight + gas - dP/dt): "
            "zero to round-off (pair forces equal and opposite)",
        ),
    }
    for k, part in enumerate(BALANCE_PARTS):
        name, units, doc = meta[part]
        ds[name] = (("time", "xyz"), b[:, k], {"units": units, "long_name": doc})
    ds["grains_weight_N"] = (
        ("xyz",),
        weight,
        {"units": "N", "long_name": "sum of m g over the free grains"},
    )
    scale = np.nanmax(np.abs(b[:, 1:5]), initial=0.0)
    scale = max(scale, float(np.abs(weight).max()))
    res = np.sqrt(np.sum(b[:, 5] ** 2, axis=1))
    ds["momentum_residual_fraction"] = (
        ("time",),
        res / scale,
        {"units": "1", "long_name": "|momentum_residual_N| / the largest force of the balance"},
    )
    ds["drag_momentum_N"] = (
        ("time",),
        b[:, 1] @ e,
        {
            "units": "N",
            "long_name": "the grains' momentum change along e, dP/dt . e: its part "
            "of the drag on the driven bodies",
        },
    )
    ds["drag_floor_N"] = (
        ("time",),
        -(b[:, 2] + weight + b[:, 3]) @ e,
        {
            "units": "N",
            "long_name": "the floor's load (with the grains' weight and the gas) "
            "along -e: the rest of the drag on the driven bodies",
        },
    )
    ds.attrs["momentum_residual_worst"] = float(np.nanmax(res / scale, initial=0.0))


def _motion_function(sc: Scenario, x0, e, t0, profile=None, motion_spec=None):
    """x(t), v(t) of the intruder: the scenario's motion (or ``motion_spec``), or
    ``profile(t) -> (s, v)``."""
    m = sc.motion if motion_spec is None else motion_spec
    if profile is None:

        def profile(t):
            return m.displacement(t), m.velocity(t)

    def motion(t):
        s, v = profile(max(t - t0, 0.0))
        return (x0 + s * e)[None], (v * e)[None]

    return motion


SETTLE_CHECK_STEPS = 1000  # the immersed bed's settle criterion is checked this often
STEADY_CHECK_SAMPLES = 20  # and an adaptive steady run's error every this many samples


def next_chunk(sc: Scenario, moved: int, n_motion: int, ramp_sampling: bool = True) -> int:
    """Steps to the next sample of the motion, ``moved`` steps into it: every
    ``output.record_every_steps``, or ``ramp_record_every_steps`` while the intruder
    accelerates (now or by the next regular sample); the last sample at the end."""
    every = sc.output.record_every_steps
    ramp = sc.output.ramp_record_every_steps
    dt = sc.numerics.dt_s
    a = sc.motion.acceleration
    if ramp is not None and ramp_sampling and (a(moved * dt) != 0 or a((moved + every) * dt) != 0):
        every = ramp
    return min(every, n_motion - moved)


def sample_steps(sc: Scenario, n_motion: int, ramp_sampling: bool = True) -> list:
    """The motion's steps at which ``run`` samples (``next_chunk`` from 0 to the end)."""
    out, moved = [], 0
    while moved < n_motion:
        moved += next_chunk(sc, moved, n_motion, ramp_sampling)
        out.append(moved)
    return out


def _steady_errors(rec: DragRecorder) -> list:
    """``steady_error`` of each intruder's drag so far, the first's first."""
    out = [steady_error([r[COLUMN_INDEX["drag_star"]] for r in rec.rows])]
    for j in range(1, len(rec.others)):
        out.append(steady_error([row[3 * j] for row in rec.intruder_rows]))
    return out


class LayerProfile:
    """The bed's packing fraction and granular temperature against height, averaged over
    snapshots (a measurement: it reads the simulation, never changes it).  Layers of
    ``dy_m`` from the floor; a grain counts in the layer of its centre (its whole volume);
    the granular temperature of a layer is T = <|v - <v>|^2> / 3 over its free grains
    (m^2/s^2), the mean velocity <v> the layer's own (a vibrated bed's layers move)."""

    def __init__(self, area_m2: float, dy_m: float, n_layers: int):
        self.area, self.dy, self.n = area_m2, dy_m, n_layers
        self.volume = np.zeros(n_layers)
        self.temperature = np.zeros(n_layers)
        self.counts = np.zeros(n_layers)
        self.snapshots = 0

    def add(self, sim: Simulation, skip_id: int):
        free = ~sim.driven_by_id
        free[skip_id] = False
        y = sim.position_m[free, 1]
        k = np.maximum((y / self.dy).astype(int), 0)
        inside = k < self.n  # grains thrown above the top layer are left out
        k = k[inside]
        v = sim.velocity_m_per_s[free][inside]
        r = sim.radius_m[free][inside]
        self.volume += np.bincount(k, 4 / 3 * np.pi * r**3, self.n)
        n = np.bincount(k, minlength=self.n).astype(float)
        mean = (
            np.stack([np.bincount(k, v[:, a], self.n) for a in range(3)], 1)
            / np.maximum(n, 1)[:, None]
        )
        dev = np.sum((v - mean[k]) ** 2, axis=1) / 3
        self.temperature += np.bincount(k, dev, self.n)
        self.counts += n
        self.snapshots += 1

    def saved(self) -> np.ndarray:
        """Its sums, for a checkpoint."""
        return np.concatenate([self.volume, self.temperature, self.counts, [self.snapshots]])

    def restore(self, a):
        a = np.asarray(a, float)
        if a.size != 3 * self.n + 1:
            return
        self.volume, self.temperature, self.counts = (
            a[i * self.n : (i + 1) * self.n].copy() for i in range(3)
        )
        self.snapshots = int(a[-1])

    def report(self) -> dict | None:
        if self.snapshots == 0:
            return None
        s = self.snapshots
        t = np.where(self.counts > 0, self.temperature / np.maximum(self.counts, 1), np.nan)
        return dict(
            layer_m=self.dy,
            snapshots=self.snapshots,
            y_m=((np.arange(self.n) + 0.5) * self.dy).tolist(),
            packing_fraction=(self.volume / (s * self.area * self.dy)).tolist(),
            granular_temperature_m2_per_s2=[None if not np.isfinite(x) else float(x) for x in t],
        )


PROFILE_SNAPSHOTS = 10


def _gas_report(sc, gas, bed_rep, flown_s):
    """The gas flow and the minimum-fluidisation velocities its law and Ergun's equation
    predict at the bed's bulk packing fraction."""
    eps = 1.0 - bed_rep["packing_fraction_bulk"]
    args = (
        eps,
        sc.grains.diameter_m,
        sc.grains.density_kg_per_m3,
        gas.density_kg_per_m3,
        gas.viscosity_pa_s,
    )
    u_law, u_ergun = minimum_fluidisation(gas.drag_law, *args), ergun_minimum_fluidisation(*args)
    u = gas.superficial_velocity_m_per_s
    return dict(
        superficial_velocity_m_per_s=u,
        drag_law=gas.drag_law,
        density_kg_per_m3=gas.density_kg_per_m3,
        viscosity_pa_s=gas.viscosity_pa_s,
        voidage_cell_m=gas.cell_size_m,
        bulk_voidage=eps,
        u_mf_law_m_per_s=u_law,
        u_mf_ergun_m_per_s=u_ergun,
        u_over_u_mf=u / u_law,
        flown_before_motion_s=flown_s,
    )


IMMERSION_CACHE = "immersed"  # under bed.cache_dir(): settled beds around the intruders
IMMERSION_VERSION = 2  # raise when the insertion or the settle around the intruder changes


def settle_speed_limit(sc: Scenario, v_start_m_per_s: float) -> float | None:
    """The speed every grain must be below before the motion starts: the settle fraction
    of the reference speed (``motion.settle_reference_speed_m_per_s``, else the starting
    speed ``v_start_m_per_s``; the bed's own settle speed if both are 0); None where the
    bed never settles (a vibrated floor, a gas flow) or the fraction is 0 (a fixed
    settle time)."""
    m = sc.motion
    if m.settle_speed_fraction == 0 or sc.floor.vibrated or sc.gas.on:
        return None
    v_ref = m.settle_reference_speed_m_per_s or v_start_m_per_s
    return m.settle_speed_fraction * v_ref if v_ref > 0 else sc.bed.settle_speed_m_per_s


def immersion_digest(
    sc: Scenario, speed_limit_m_per_s: float | None, bed_sha256: str | None
) -> str:
    """The key of the bed settled around the intruders, before any motion: what sets it
    (the scenario less its name, output and motions; whether the intruder rests on the
    surface; the settle's speed limit), the packing it started from (its fingerprint:
    another build's pour is another packing), the build (``results.build_info``: Numba,
    LLVM, NumPy, the CPU, the thread count: another rounds differently) and the versions
    of the physics, of the checkpoint format and of the insertion and settle code. Runs of
    one key start moving from one state, bit for bit."""
    d = sc.model_dump(mode="json", exclude_defaults=True)
    for k in ("name", "output", "motion"):
        d.pop(k, None)
    num = {k: v for k, v in d.pop("numerics", {}).items() if k not in SLEEP_FIELDS}
    if num:  # (sleep acts in the motion only)
        d["numerics"] = num
    for c in d.get("companions", ()):
        c.pop("motion", None)
    key = dict(
        scenario=d,
        insertion=sc.insertion_method,
        vertical=sc.insertion_method == "surface",  # resting on the surface
        settle_time_s=sc.motion.settle_time_s,
        speed_limit_m_per_s=speed_limit_m_per_s,
        bed=bed_sha256,
        build=build_info(),
        version=__version__,
        physics=kernels.PHYSICS_VERSION,
        checkpoint=CHECKPOINT_FORMAT,
        immersion=IMMERSION_VERSION,
    )
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _cached_immersion(path: Path) -> dict | None:
    """The cached immersion's arrays, or None (none there, or damaged: said, then settled
    afresh)."""
    if not path.exists():
        return None
    try:
        return load_arrays(path, "cached immersion")
    except CorruptFile as e:
        print(f"{e}; settling around the intruder afresh", file=sys.stderr, flush=True)
        path.unlink(missing_ok=True)
        return None


def _fits(cached: dict, sim: Simulation, max_settle_time_s: float, dt: float) -> bool:
    """Whether a cached immersion is one this run can start from: this engine's format
    and particle count (else it settles afresh), settled within the run's own limit (a
    run with a tighter max_settle_time_s settles itself, and fails as it would)."""
    return (
        str(cached.get("format")) == CHECKPOINT_FORMAT
        and cached["portable_position_m"].shape[0] == sim.n
        and int(cached["done"]) * dt <= max_settle_time_s
    )


def settle_steps(sc: Scenario, vibration=None, gas=None) -> dict:
    """The settle's step counts: ``grow`` (the intruder grows over these steps, in
    ``grow_stages`` stages), ``min`` (the settle lasts at least this long: the settle
    time, the growth, the floor's vibration and the gas flow before the motion) and
    ``window`` (a vibrated or gas-blown bed's layer profile is averaged over these last
    steps of it: a vibration period, or SETTLE_CHECK_STEPS; 0: a settled bed's, one
    snapshot at the end)."""
    dt = sc.numerics.dt_s
    grow = sc.insertion_method == "grow"
    n_grow = int(round(sc.intruder.grow_time_s / dt)) if grow else 0
    n_min = max(int(round(sc.motion.settle_time_s / dt)), n_grow)
    if vibration is not None:
        n_min = max(n_min, int(round(sc.floor.vibration_time_s / dt)))
    if gas is not None:
        n_min = max(n_min, int(round(sc.gas.flow_time_s / dt)))
    window = 0
    if vibration is not None or gas is not None:
        window = (
            int(round(1.0 / (vibration.frequency_hz * dt)))
            if vibration is not None
            else SETTLE_CHECK_STEPS
        )
        window = min(window, n_min)
    return dict(
        grow=n_grow,
        grow_stages=max(1, min(100, n_grow // 20)) if grow else 0,
        min=n_min,
        window=window,
    )


def motion_steps(sc: Scenario, profile=None) -> int:
    """The motion's steps: its duration, or the time a ``profile`` takes to cover
    ``motion.travel_m``."""
    dt = sc.numerics.dt_s
    if profile is None:
        return int(math.ceil(sc.motion.duration_s() / dt))
    t_end = dt
    while profile(t_end)[0] < sc.motion.travel_m:
        t_end *= 1.25
        if t_end > 1e4:
            raise ValueError("profile never covers motion.travel_m")
    return int(math.ceil(t_end / dt))


def profile_steps(n_grow: int, n_min: int, window: int) -> list:
    """The steps at which a vibrated or gas-blown bed's layer profile is snapshotted:
    PROFILE_SNAPSHOTS evenly spaced over the settle's last ``window`` steps (up to
    ``n_min``), none while the intruder still grows (where growth ends inside the window,
    at its end, then at the rest of them)."""
    if not window:
        return []
    start = n_min - window
    done = max(start, n_grow)
    out = [done] if start < done <= n_min else []
    while done < n_min:
        j = (done - start) * PROFILE_SNAPSHOTS // window + 1
        done += max(1, start + -(-j * window // PROFILE_SNAPSHOTS) - done)
        out.append(done)
    return out


def snapshot_steps(samples: list, every: int) -> list:
    """The samples at which a run writes particle snapshots: the first at or after each
    multiple of ``output.snapshot_every_steps`` (steps into the motion)."""
    return [s for p, s in zip([0] + samples, samples) if s // every != p // every]


class Experiment:
    """One drag experiment of a scenario, as two loops of operations on triggers
    (:mod:`graindrag.operations`): the settle around the intruder (the intruder growing,
    the layer profile, the settle check, the checkpoint), then the motion (particle
    snapshots, the recorder, progress, the steady-state and rest stops, the operations
    attached by the caller, the checkpoint).  ``run()`` returns the Results; the
    arguments are :func:`run`'s.

    ``attach(fn, trigger=None, interval=None)`` adds an operation to the motion:
    ``fn(experiment)`` every ``interval`` steps of the motion, or where ``trigger``
    (``Periodic``, ``On``, ``After``, ``WallClock``) fires, after the recorder's sample
    and the stops (so it sees this stop's sample) and before the checkpoint. A measurement
    reads ``experiment.sim`` (``step``: steps into the motion; ``recorder.rows``: the
    samples so far) and never changes it; ``experiment.stop(reason)`` ends the motion
    there.  Stepping splits at the stops only (``Simulation.run(a)`` then ``run(b)`` is
    ``run(a + b)``), so an attached measurement leaves the drag series as it was, bit
    for bit; a resumed run calls it again from where its checkpoint was written."""

    def __init__(
        self,
        sc: Scenario,
        progress=None,
        bed_progress=None,
        checkpoint_path=None,
        resume: bool = False,
        snapshot_dir=None,
        profile=None,
        use_cache: bool = True,
        operations=(),
    ):
        if profile is not None and sc.motion.is_free:
            raise ConfigError(
                "motion.kind",
                sc.motion.kind,
                "a profile prescribes the motion: the intruder's dynamics decide a free one",
            )
        self.sc, self.profile, self.use_cache = sc, profile, use_cache
        self.progress, self.bed_progress = progress, bed_progress
        self.checkpoint_path = None if checkpoint_path is None else Path(checkpoint_path)
        self.resume = resume
        self.snapshot_dir = None if snapshot_dir is None else Path(snapshot_dir)
        self.operations = [as_operation(op) for op in operations]
        self.loop = self.checkpointer = None
        # how far the run is, as its checkpoint keeps it: the step the bed settled at (-1:
        # settling), the settle's quenches and last check (ke, vmax), the gas's share of
        # the weight at the start, whether the settled bed came from the cache
        self.settle_end, self.quenches, self.settle_state = -1, 0, (math.nan, math.nan)
        self.gas_carried, self.from_cache = math.nan, False
        self.ended = "time"  # how a free motion ended: "rest", "travel" or "time"

    def attach(self, fn, trigger=None, interval: int | None = None, name: str | None = None):
        """An operation on the motion (see the class docstring); returns it."""
        op = as_operation(fn, trigger, interval, name)
        self.operations.append(op)
        return op

    @property
    def step(self) -> int:
        """Steps into the current loop's phase (the motion: since the bed settled)."""
        return 0 if self.loop is None else self.loop.step

    def stop(self, reason: str = "stopped") -> None:
        """End the current loop at this stop (its other operations still act)."""
        self.loop.stop(reason)

    def run(self) -> Results:
        self._build()
        self._restore()
        self.checkpointer = (
            None
            if self.checkpoint_path is None
            else Operation(
                self._save_checkpoint, WallClock(self.sc.output.checkpoint_every_s), "checkpoint"
            )
        )
        if self.settle_end < 0:
            self._settle()
        self._move()
        return self._results()

    # ---------------------------------------------------------------- the setup
    def _build(self) -> None:
        """The bed with the intruders in it, the simulation, the step counts, the
        recorder and the layer profile."""
        state, self.centre, self.surface, self.rep = insert_intruder(self.sc, self.bed_progress)
        self._setup(state)

    def _setup(self, state: State) -> None:
        """The simulation of ``state`` (the intruders last), its step counts, recorder and
        layer profile (``centre``, ``surface`` and ``rep`` set)."""
        sc, m = self.sc, self.sc.motion
        self.sim = sim = Simulation.from_scenario(sc, state)
        self.k = state.n - 1
        self.ids = intruder_ids(sc, state.n)  # the first (k), then the companions
        self.radii = intruder_radii(sc)
        self.vibration = sc.floor.vibration()
        self.gas = sc.gas.flow(sc.grains.diameter_m)
        self.n = settle_steps(sc, self.vibration, self.gas)
        self.n_motion = motion_steps(sc, self.profile)
        if self.n["grow"]:  # from grow_from_fraction of its radius, in stages (_grow)
            for i, r in zip(self.ids, self.radii):
                sim.set_radius(i, sc.intruder.grow_from_fraction * r)
        self.stability = bedmod.bed_stability(sim)  # the bed with the intruder, before any step
        if self.vibration is not None:  # from the start of the experiment on (t = 0)
            sim.vibrate_floor(self.vibration)
        if self.gas is not None:  # so is the gas flow
            sim.flow_gas(self.gas)
        self.e = m.direction()  # -y (vertical, free), along the force or the puller, else +x
        if (
            sc.insertion_method != "surface"
            and m.travel_m > sc.bed.length_x_m - 2 * sc.intruder.diameter_m
        ):
            warnings.warn(
                f"motion.travel_m = {m.travel_m:g} approaches the periodic length "
                f"{sc.bed.length_x_m:g} m: the intruder meets its own wake",
                stacklevel=4,
            )
        self.v_start = (
            m.starting_speed_m_per_s() if self.profile is None else abs(self.profile(0.0)[1])
        )
        self.speed_limit = settle_speed_limit(sc, self.v_start)
        self.starts = intruder_centres(sc, self.centre)
        self.recorder = DragRecorder(
            sc,
            self.k,
            self.e,
            self.surface,
            0.0,
            self.centre,
            others=list(zip(self.ids, self.starts)) if sc.companions else (),
        )
        top = sc.bed.height_m + 2 * sc.intruder.diameter_m
        self.layers = LayerProfile(
            sc.bed.length_x_m * sc.bed.length_z_m,
            sc.grains.diameter_m,
            max(1, int(math.ceil(top / sc.grains.diameter_m))),
        )

    def _restore(self) -> None:
        """From the run's checkpoint (``resume``), else from the bed settled around the
        intruders in the cache (``use_cache`` and a settle reference speed)."""
        sc = self.sc
        if self.resume and self.checkpoint_path is not None and self.checkpoint_path.exists():
            saved = self._read_checkpoint()
            if _saved_count(saved) != self.sim.n:  # another packing: the checkpoint's own
                self._setup_from_checkpoint(saved)
            self._continue_from(saved)
            self.recorder.restore(saved)
        # the bed the run started from, as its report and its checkpoint keep it
        rep = self.rep
        self.started_from = dict(
            {k: rep.get(k) for k in BED_REPORT_KEYS},
            speed_limit_m_per_s=rep.get("speed_limit_m_per_s", sc.bed.settle_speed_m_per_s),
        )
        self.immersion = None
        if not (self.use_cache and sc.motion.settle_reference_speed_m_per_s > 0):
            return
        key = immersion_digest(sc, self.speed_limit, rep.get("state_sha256"))
        self.immersion = dict(key=key, path=bedmod.cache_dir() / IMMERSION_CACHE / f"{key}.npz")
        cached = _cached_immersion(self.immersion["path"]) if self.sim.step_count == 0 else None
        if cached is not None and _fits(
            cached, self.sim, sc.motion.max_settle_time_s, sc.numerics.dt_s
        ):
            self._continue_from(cached)
            self.from_cache = True

    def _setup_from_checkpoint(self, saved: dict) -> None:
        """The run set up on the particles of its checkpoint, where today's cached bed
        is another packing with another number of grains (poured by another build): the
        grains' masses follow from their radii (the pour's rule), the intruders' are
        today's, the start from the surface of the packing the run started from."""
        sc, old = self.sc, self.sim
        n = _saved_count(saved)
        if "portable_position_m" not in saved:  # written before checkpoints were portable
            raise CorruptFile(
                self.checkpoint_path,
                f"holds {n} particles, the cached bed "
                f"{old.n}, and no portable state to continue from; "
                f"{_RESTART}",
            )
        ids_new, ids_old = intruder_ids(sc, n), intruder_ids(sc, old.n)
        radius = np.array(saved["portable_radius_m"], np.float64)
        radius[ids_new] = self.radii  # built at their full size (a growing one shrinks)
        if "portable_mass_kg" in saved:
            mass = np.array(saved["portable_mass_kg"], np.float64)
            species = np.array(saved["portable_species"], np.int64)
        else:  # a checkpoint written before it kept them
            mass = sc.grains.density_kg_per_m3 * (4.0 / 3.0) * math.pi * radius**3
            species = np.zeros(n, np.int64)
            mass[ids_new] = old.mass_kg[ids_old]
            species[ids_new] = old.species_by_id[ids_old]
        driven = np.zeros(n, bool)
        driven[ids_new] = old.driven_by_id[ids_old]
        state = State(
            saved["portable_position_m"],
            saved["portable_velocity_m_per_s"],
            saved["portable_omega_rad_per_s"],
            radius,
            mass,
            species,
            driven,
        )
        if "start_m" in saved:  # the first intruder's centre and the surface at the start
            start = np.asarray(saved["start_m"], np.float64)
            self.centre, self.surface = start[:3].copy(), float(start[3])
        else:  # an older checkpoint: from today's surface
            self.surface = float(self.rep["free_surface_m"])
            if sc.insertion_method != "pour_around":
                self.centre = start_centre(sc, self.surface)
        self._setup(state)

    def _read_checkpoint(self) -> dict:
        """The checkpoint's arrays, refused where it is another scenario's; the bed report
        becomes the one of the packing the run started from."""
        path, sc = self.checkpoint_path, self.sc
        saved = load_checkpoint(path)
        if str(saved["digest"]) != sc.digest():
            raise CorruptFile(
                path,
                "belongs to another scenario (digest "
                f"{saved['digest']}, this one {sc.digest()}); resume with that "
                "scenario or delete the file",
            )
        if "bed_report" in saved:  # the packing the run started from, not today's cache's
            started = json.loads(str(saved["bed_report"]))
            if started.get("state_sha256") != self.rep.get("state_sha256"):
                print(
                    f"the cached bed {sc.bed_digest()} is another packing than the one "
                    f"{path.name} started from (poured again by another build); the run "
                    "goes on from its checkpoint and records the packing it started from",
                    file=sys.stderr,
                    flush=True,
                )
            self.rep = dict(self.rep, **started)
        return saved

    def _continue_from(self, saved: dict) -> None:
        """The simulation, the settle's phase and the layer profile of saved arrays (a
        checkpoint, or a cached immersion: its phase and profile as a checkpoint keeps
        them)."""
        self.sim.restore(saved)
        if "layer_profile" in saved:
            self.layers.restore(saved["layer_profile"][:-1])
            self.gas_carried = float(saved["layer_profile"][-1])
        if "phase" in saved:
            phase = saved["phase"]
            self.settle_end, self.quenches = int(phase[0]), int(phase[1])
            self.settle_state = (float(phase[2]), float(phase[3]))
            self.from_cache = len(phase) > 4 and bool(phase[4])
        else:  # a checkpoint of a run with a fixed settle time
            self.settle_end = self.n["min"] if int(saved["done"]) >= self.n["min"] else -1

    # ------------------------------------------------------------ the settle
    def _settle(self) -> None:
        """The bed settles around the intruders (held; growing first, by
        ``intruder.insertion = "grow"``): at least ``n["min"]`` steps, then until the
        settle check passes (every SETTLE_CHECK_STEPS steps)."""
        n = self.n
        self.loop = loop = Loop(self.sim, self, max_stretch=SETTLE_CHECK_STEPS)
        if n["grow"]:
            per = max(1, n["grow"] // n["grow_stages"])
            loop.attach(self._grow, On(range(0, n["grow"], per)), name="grow", before=True)
        if n["window"]:
            loop.attach(
                lambda exp: self.layers.add(self.sim, self.k),
                On(profile_steps(n["grow"], n["min"], n["window"])),
                name="layers",
            )
        check = loop.attach(
            self._settle_check, Periodic(SETTLE_CHECK_STEPS, phase=n["min"]), name="settle check"
        )
        if self.checkpointer is not None:
            loop.operations.append(self.checkpointer)
        if self.speed_limit is None and self.sim.step_count >= n["min"]:
            check.act(self)  # a fixed settle time already over: settled now
        else:
            loop.run()

    def _grow(self, exp) -> None:
        """The intruders' radii for the growth stage starting now."""
        n, done = self.n, self.sim.step_count
        per = max(1, n["grow"] // n["grow_stages"])
        grown = min(1.0, (done // per + 1) * per / n["grow"])
        for i, r in zip(self.ids, self.radii):
            f0 = self.sc.intruder.grow_from_fraction * r
            self.sim.set_radius(i, f0 + (r - f0) * grown)

    def _settle_check(self, exp) -> None:
        """The settle criterion (``bed.settle_check``, with its quench; a fixed settle
        time: settled); settled: the loop stops, too long: ``NotSettled``."""
        sim, sc = self.sim, self.sc
        if self.speed_limit is None:
            ok, ke, vmax = bedmod.settled(sim, sc)
            ok, quenched = True, False
        else:
            ok, ke, vmax, quenched = bedmod.settle_check(sim, sc, self.speed_limit)
        self.quenches += quenched
        self.settle_state = (ke, vmax)
        if ok:
            self._settled()
            if self.loop is not None:
                self.loop.stop("settled")
        elif sim.step_count * sc.numerics.dt_s > sc.motion.max_settle_time_s:
            bedmod.not_settled(
                sim,
                sc,
                "bed around the intruder",
                sc.motion.max_settle_time_s,
                ke,
                vmax,
                self.speed_limit,
            )

    def _settled(self) -> None:
        """The bed is settled now: the layer profile of a settled bed, the gas's share of
        the weight, the cached immersion written."""
        sim, done = self.sim, self.sim.step_count
        self.settle_end = done
        self.recorder.t0 = done * self.sc.numerics.dt_s
        if not self.n["window"]:
            self.layers.add(sim, self.k)
        if self.gas is not None:
            free = ~sim.driven_by_id
            self.gas_carried = float(sim.gas_force_N[free, 1].sum() / (sim.mass_kg[free].sum() * G))
        if self.immersion is not None:
            save_arrays(
                self.immersion["path"],
                dict(
                    **sim.checkpoint(),
                    done=np.array(done),
                    phase=np.array([done, self.quenches, *self.settle_state], float),
                    layer_profile=np.append(self.layers.saved(), self.gas_carried),
                ),
            )

    # ------------------------------------------------------------ the motion
    def _move(self) -> None:
        """The intruders move (prescribed, or released) from the settled bed, sampled, to
        the end of the motion or a stop."""
        self.loop = loop = Loop(self.sim, self, origin=self.settle_end)
        loop.operations.extend(self._motion_operations())
        if loop.step < self.n_motion:
            self._start_motion()
        loop.run(until=self.n_motion)

    def _motion_operations(self) -> list:
        sc, m = self.sc, self.sc.motion
        samples = sample_steps(sc, self.n_motion, self.profile is None)
        at_samples = On(samples)
        ops = []
        snap = sc.output.snapshot_every_steps
        if self.snapshot_dir is not None and snap:
            ops.append(Operation(self._snapshot, On(snapshot_steps(samples, snap)), "snapshots"))
        ops.append(Operation(lambda exp: self.recorder.sample(self.sim), at_samples, "recorder"))
        if self.progress is not None:
            ops.append(
                Operation(
                    lambda exp: self.progress(self.sim, self.recorder, exp.step, self.n_motion),
                    at_samples,
                    "progress",
                )
            )
        if m.steady_error_fraction is not None:
            every = samples[STEADY_CHECK_SAMPLES - 1 :: STEADY_CHECK_SAMPLES]
            ops.append(Operation(self._steady_stop, On(every), "steady stop"))
        if m.stops_at_rest or m.kind in ("free", "force"):
            ops.append(Operation(self._free_stop, at_samples, "rest or travel stop"))
        ops += self.operations
        if self.checkpointer is not None:
            ops.append(self.checkpointer)
        return ops

    def _start_motion(self) -> None:
        """The intruder released (a free motion) or prescribed its motion, the companions
        theirs (without a motion of its own a companion moves with the first, by the
        profile if one drives the first)."""
        sc, sim, rec = self.sc, self.sim, self.recorder
        rec.t0 = self.settle_end * sc.numerics.dt_s
        if sc.numerics.sleep:  # sleeping grains while it moves
            sim.set_sleep(sc.sleep_thresholds())
        if sc.motion.is_free:  # released: its own dynamics from now on
            start_free_motion(sim, sc, self.k, self.centre, rec.t0, rec)
            return
        sim.prescribe([self.k], _motion_function(sc, self.centre, self.e, rec.t0, self.profile))
        for i, c, x0 in zip(self.ids[1:], sc.companions, self.starts[1:]):
            sim.prescribe(
                [i],
                _motion_function(
                    sc, x0, self.e, rec.t0, self.profile if c.motion is None else None, c.motion
                ),
            )

    def _snapshot(self, exp) -> None:
        write_snapshot(self.snapshot_dir, self.sim, self.sim.step_count)

    def _steady_stop(self, exp) -> None:
        """An adaptive steady run stops once every intruder's steady mean is precise
        enough (``motion.steady_error_fraction``), after ``motion.min_travel_m``."""
        m, rec = self.sc.motion, self.recorder
        if rec.rows[-1][COLUMN_INDEX["displacement_m"]] >= m.min_travel_m and all(
            inside and err < m.steady_error_fraction for err, inside in _steady_errors(rec)
        ):
            exp.stop("steady")

    def _free_stop(self, exp) -> None:
        """A free or force run stops at rest, or once it has travelled ``travel_m``."""
        m, rec = self.sc.motion, self.recorder
        if m.stops_at_rest and at_rest(self.sc, rec):
            self.ended = "rest"
        elif (
            m.kind in ("free", "force")
            and rec.rows[-1][COLUMN_INDEX["displacement_m"]] >= m.travel_m
        ):
            self.ended = "travel"
        else:
            return
        exp.stop(self.ended)

    def _save_checkpoint(self, exp=None) -> None:
        imm = bool(self.immersion and self.from_cache)
        save_checkpoint(
            self.checkpoint_path,
            self.sim,
            self.recorder,
            self.sim.step_count,
            self.sc,
            phase=np.array([self.settle_end, self.quenches, *self.settle_state, imm], float),
            layer_profile=np.append(self.layers.saved(), self.gas_carried),
            bed_report=self.started_from,
            start_m=np.append(self.centre, self.surface),
        )

    # ------------------------------------------------------------ the results
    def _results(self) -> Results:
        sc, sim, rec = self.sc, self.sim, self.recorder
        res = rec.finalize(sim)
        if sc.motion.kind == "free" and rec.crater0 is not None:
            add_crater(res.dataset, rec.crater0, crater_profile(sim, sc, self.centre), self.surface)
        frame = field_frame(sim, sc, self.k, self.e, self.surface)
        if sc.output.end_frame == "slice":
            frame = {n: v for n, v in frame.items() if not n.startswith("contact_")}
        res.add_frame(frame)
        run_rep = self._run_report(res)
        res.dataset.attrs["run_report"] = json.dumps(run_rep, default=float)
        res.bed_report = dict(self.rep, stability_at_start=self.stability, run=run_rep)
        return res

    def _steady_report(self, res) -> dict | None:
        m = self.sc.motion
        if m.steady_error_fraction is None:
            return None
        each = _steady_errors(self.recorder)
        err, inside = each[0]
        out = dict(
            target=m.steady_error_fraction,
            relative_error=err,
            mser_inside=inside,
            reached=all(i and e < m.steady_error_fraction for e, i in each),
            travel_m=float(res.dataset["displacement_m"].values[-1]),
        )
        if self.sc.companions:  # the run stops once every intruder's mean is precise enough
            out["per_intruder"] = [
                dict(
                    relative_error=e, mser_inside=i, reached=bool(i and e < m.steady_error_fraction)
                )
                for e, i in each
            ]
        return out

    def _run_report(self, res) -> dict:
        sc, vib, gas = self.sc, self.vibration, self.gas
        t_settled = self.settle_end * sc.numerics.dt_s
        imm = self.immersion
        return dict(
            insertion=self.rep["insertion"],
            intruders=None
            if not sc.companions
            else dict(
                diameter_m=[2 * r for r in self.radii],
                offset_m=[o.tolist() for o in sc.intruder_offsets_m()],
            ),
            floor=None
            if vib is None
            else dict(
                amplitude_m=vib.amplitude_m,
                frequency_hz=vib.frequency_hz,
                axis=vib.axis,
                gamma=vib.gamma(),
                vibrated_before_motion_s=t_settled,
            ),
            gas=None
            if gas is None
            else dict(
                _gas_report(sc, gas, self.rep, t_settled), weight_carried_fraction=self.gas_carried
            ),
            bed_profile=self.layers.report(),
            settle=dict(
                time_s=t_settled,
                kinetic_ratio=self.settle_state[0],
                max_speed_m_per_s=self.settle_state[1],
                quenches=self.quenches,
                speed_limit_m_per_s=self.speed_limit,
                starting_speed_m_per_s=self.v_start,
                reference_speed_m_per_s=sc.motion.settle_reference_speed_m_per_s or self.v_start,
                immersion=None if imm is None else dict(key=imm["key"], from_cache=self.from_cache),
            ),
            steady_stop=self._steady_report(res),
            free=free_report(sc, self.recorder, self.ended) if sc.motion.is_free else None,
            bed=self.started_from,
        )


def run(
    sc: Scenario,
    progress=None,
    bed_progress=None,
    checkpoint_path=None,
    resume: bool = False,
    snapshot_dir=None,
    profile=None,
    use_cache: bool = True,
    operations=(),
) -> Results:
    """Run the whole experiment of a scenario; returns its Results.

    Phases: the intruder is inserted (``intruder.insertion``), the bed settles around
    it (at least ``motion.settle_time_s``, then until every grain is slower than
    ``motion.settle_speed_fraction`` of the intruder's starting speed, with the quench
    of ``bed.settle_check``), then the intruder moves (a steady run with
    ``motion.steady_error_fraction`` stops once its steady mean is that precise).

    With ``checkpoint_path``, the run is saved there (atomically) every
    ``output.checkpoint_every_s`` of wall time; ``resume=True`` continues from it, and
    the continued run equals an uninterrupted one bit for bit (same thread count).
    With ``snapshot_dir`` and ``output.snapshot_every_steps`` > 0, particle snapshots
    (VTK and LAMMPS dump) are written there during the motion.
    With ``use_cache`` and ``motion.settle_reference_speed_m_per_s`` set (the opt-in: runs
    at several speeds that share the settle criterion), the bed settled around the
    intruders is kept in the cache (:func:`immersion_digest`) and a run of the same key
    starts moving from it: the same state, bit for bit, as settling again.
    ``profile(t) -> (displacement_m, velocity_m_per_s)`` along the motion direction
    replaces the scenario's motion (any Python callable; ``motion.travel_m`` still
    sets when the run ends, with ``motion.kind`` giving the direction).
    ``progress(sim, recorder, steps_moved, steps_of_the_motion)`` is called at every
    sample; ``operations``: more operations on the motion
    (``graindrag.operations.Operation(fn, trigger)``, see :class:`Experiment`).
    """
    return Experiment(
        sc,
        progress,
        bed_progress,
        checkpoint_path,
        resume,
        snapshot_dir,
        profile,
        use_cache,
        operations,
    ).run()


def field_frame(
    sim: Simulation,
    sc: Scenario,
    intruder_id: int,
    direction,
    surface_m: float,
    slice_half_width_d: float = 0.5,
    network_radius_D: float = 2.0,
) -> dict:
    """Fields around the intruder now, as dataset variables ``{name: (dims, values, attrs)}``.

    ``slice_*``: grains whose centres lie within ``slice_half_width_d`` grain
    diameters of the vertical mid-plane through the intruder along its motion
    (for horizontal motion the x-y plane at the intruder's z); their position and
    velocity.  ``contact_*``: every grain-grain or grain-intruder contact whose
    point lies within ``network_radius_D`` intruder diameters of the intruder
    centre, with its force (``Simulation.contact_forces``).  A measurement only.
    """
    d, big = sc.grains.diameter_m, sc.intruder.diameter_m
    lx, lz = sim.box.length_x_m, sim.box.length_z_m
    xi = sim.particle(intruder_id)["position_m"]
    x = sim.position_m
    dz = minimum_image(x - xi, lx, lz)[:, 2]
    sel = np.flatnonzero(np.abs(dz) < slice_half_width_d * d)
    sel = sel[~sim.bodies_by_id[sel]]  # grains only (every intruder left out)
    rel = minimum_image(x[sel] - xi, lx, lz)  # z too: a slice can straddle z = 0
    c = sim.contact_forces()
    cp = minimum_image(c["position_m"] - xi, lx, lz)
    near = np.linalg.norm(cp, axis=1) < network_radius_D * big
    fn = np.einsum("ij,ij->i", c["force_N"][near], c["normal"][near])
    xyz = ("x", "y", "z")
    return {
        "slice_position_m": (
            ("slice_grain", "xyz"),
            rel,
            {"units": "m", "long_name": "grain centre relative to the intruder (minimum image)"},
        ),
        "slice_velocity_m_per_s": (
            ("slice_grain", "xyz"),
            sim.velocity_m_per_s[sel],
            {"units": "m/s"},
        ),
        "contact_position_m": (
            ("contact", "xyz"),
            cp[near],
            {"units": "m", "long_name": "contact point relative to the intruder centre"},
        ),
        "contact_normal": (("contact", "xyz"), c["normal"][near], {"units": "1"}),
        "contact_force_N": (
            ("contact", "xyz"),
            c["force_N"][near],
            {"units": "N", "long_name": "force of j on i"},
        ),
        "contact_normal_force_N": (
            ("contact",),
            fn,
            {"units": "N", "long_name": "normal force (positive: compressive)"},
        ),
        "contact_with_intruder": (
            ("contact",),
            ((c["id_i"][near] == intruder_id) | (c["id_j"][near] == intruder_id)).astype(np.int8),
            {"units": "1"},
        ),
        "frame_surface_height_m": (
            (),
            surface_m - xi[1],
            {"units": "m", "long_name": "free surface above the intruder centre"},
        ),
        "xyz": (("xyz",), np.array(xyz), {}),
    }


# the bed's report a run records (``run_report.bed``), kept in its checkpoint
BED_REPORT_KEYS = (
    "n_grains",
    "packing_fraction_bulk",
    "settle_time_s",
    "quenches",
    "max_speed_m_per_s",
    "speed_limit_m_per_s",
    "state_sha256",
)


def save_checkpoint(
    path, sim, rec, done, sc, phase=None, layer_profile=None, bed_report=None, start_m=None
):
    """The run so far, written atomically, with the SHA-256 of its arrays inside
    (``phase``: settle end step, quenches, the last settle check's ke and vmax, whether
    the settled bed came from the cache)."""
    arrays = dict(**sim.checkpoint(), done=np.array(done), digest=np.array(sc.digest()))
    if phase is not None:
        arrays["phase"] = np.asarray(phase, np.float64)
    if layer_profile is not None:
        arrays["layer_profile"] = np.asarray(layer_profile, np.float64)
    if start_m is not None:  # the first intruder's centre, the free surface
        arrays["start_m"] = np.asarray(start_m, np.float64)
    if bed_report is not None:
        arrays["bed_report"] = np.array(json.dumps(bed_report, default=float))
    arrays.update(rec.arrays())
    save_arrays(path, arrays)


_RESTART = "delete it to start the run afresh, or put back a good copy"


def load_checkpoint(path) -> dict:
    """A checkpoint's arrays, checked against the checksum inside; a truncated or damaged
    file raises :class:`CorruptFile` naming it and what to do (never a traceback of the
    zip reader)."""
    return load_arrays(path, "checkpoint", advice=_RESTART)
