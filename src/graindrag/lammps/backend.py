"""LAMMPS as a second backend: a whole drag experiment of a scenario, run by LAMMPS.

``run(sc, ranks)`` = ``prepare`` + LAMMPS (in this process for one rank, ``mpirun
-np ranks`` for more) + ``collect``.  For a cluster, ``prepare`` alone writes the
data file and the input deck and returns the exact command; ``collect`` reads the
results back into the same Results dataset as our engine's.

What LAMMPS runs is the experiment of ``graindrag.experiment.run``, step for step:
the scenario's bed (poured by graindrag and cached, then exported as a LAMMPS data
file), the intruder placed the same way (type 2), ``motion.settle_time_s`` of
resettling with the intruder held, then the prescribed motion, in one ``run``,
as ``fix move variable`` with equal-style variables of the time t since the motion
started (zero before): x = v t (steady), v_i t + a t^2 / 2
(accelerating), the piecewise-quadratic integral of a table (table), or -v t in y
(vertical).  Every ``output.record_every_steps`` steps ``fix ave/time`` writes, at
full precision, the force and torque on the intruder (``compute reduce``), the
grains touching it (``compute contact/atom``) and the grains moving with it
(atom-style variables).  At the end the grains of the mid-plane slice are dumped
(the field frame's slice; LAMMPS runs carry no contact-force network).

A motion the intruder's dynamics decide (``motion.is_free``: free, force, spring) runs
in two ``run`` commands: the settle with the intruder held (in no integrating fix), then
its release: ``velocity ... set`` (a drop's speed at the surface), ``fix nve/sphere``
(``fix nve`` with ``hold_rotation``), its own ``fix gravity`` (unless
``intruder_gravity`` is false), its own ``fix wall/gran`` (the floor), ``fix
addforce``, constant (force) or of equal-style variables k (p(t) - xcm) of the puller's
position (spring), and with ``motion.held_axes`` a last ``fix setforce`` (0.0 on the held
components, NULL on the others; its vector, the force before it zeroed them, recorded:
minus the hold's force).  The second run's set-up evaluates the forces again at the
release, as ``Simulation.release`` does.  The intruder's unwrapped position, velocity
and spin are recorded; the contact force is LAMMPS's total force on it less its weight
and the applied force.  The deck runs ``max_time_s`` (a spring: the puller's travel)
whole: no stop at rest (``motion.stop_at_rest = false``; as_lammps_runs_it sets it).

Physics: ``bridge.physics_commands`` (gran/hooke/history, the granular
floor, nve/sphere).  LAMMPS has one gamma_n = eta_n / m_eff for all pairs, so the
grain-intruder damping differs from our default per-pair eta_n; this backend runs
the scenario as ``numerics.damping = "lammps_gran"``, and a scenario that asks for
``per_pair`` gets a warning saying so.  Our engine with ``lammps_gran`` and this
backend agree to round-off over the first thousand steps (tests/lammps/test_lammps_backend.py).
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from graindrag import bed
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.contact_models import ONE_GAMMA_N
from graindrag.errors import ConfigError, CorruptFile
from graindrag.experiment import (
    FREE_PARTS,
    add_crater,
    add_free_series,
    add_hold_series,
    add_intruder_series,
    free_load,
    free_report,
    immersed_state,
    intruder_ids,
    sample_steps,
    spring_point,
    surface_grid,
)
from graindrag.lammps import bridge
from graindrag.results import COLUMNS, COMOVING_FRACTIONS, Results
from graindrag.scenario import Scenario
from graindrag.simulation import Simulation
from graindrag.state import minimum_image

G = STANDARD_GRAVITY_M_PER_S2
RECORD_FILE = "record.txt"
INTRUDERS_FILE = "intruders.txt"  # several intruders: each one's force
HOLD_FILE = "hold.txt"  # held axes: the intruder's force before fix setforce zeroed it
FINAL_DUMP = "final.dump"
RELEASE_DUMP = "release.dump"  # a free motion: every atom at the release


def _num(x: float) -> str:
    return repr(float(x))


def as_lammps_runs_it(sc: Scenario) -> Scenario:
    """The scenario as the LAMMPS deck runs it: one gamma_n for all pairs
    (``numerics.damping = "lammps_gran"``; Hertz-Mindlin's ``pair granular`` damps per pair
    as graindrag does), the intruder inserted by deleting the grains it
    overlaps, the immersed bed settled for ``motion.settle_time_s`` (no speed check), and
    an adaptive steady run's whole ``travel_m`` (no stop once precise enough).
    graindrag's engine runs the same scenario alike, for side-by-side runs."""
    damping = sc.contact_model().lammps_damping
    motion = {"settle_speed_fraction": 0.0}
    if sc.motion.steady_error_fraction is not None:
        motion.update(steady_error_fraction=None, min_travel_m=0.0)
    if sc.motion.kind in ("free", "force"):  # the deck runs max_time_s whole
        motion.update(stop_at_rest=False)
    return sc.with_changes(
        numerics={"damping": damping}, intruder={"insertion": "delete"}, motion=motion
    )


LAMMPS_NOTE = (
    "LAMMPS backend: numerics.damping = 'lammps_gran' (one gamma_n for all pairs; "
    "hertz_mindlin: per pair, as pair granular), "
    "intruder.insertion = 'delete', motion.settle_speed_fraction = 0 (the deck "
    "settles for motion.settle_time_s), motion.steady_error_fraction = None (the "
    "whole travel)"
)


def motion_expressions(sc: Scenario, t: str = "v_t", motion=None) -> tuple[str, str]:
    """(displacement, speed) along the motion (``sc.motion``, or ``motion``: a companion's
    own) as LAMMPS equal-style expressions of ``t``."""
    m = sc.motion if motion is None else motion
    if m.kind in ("steady", "vertical"):
        return f"{_num(m.velocity_m_per_s)}*{t}", _num(m.velocity_m_per_s)
    if m.kind == "accelerating":
        v0, a = _num(m.initial_velocity_m_per_s), _num(m.acceleration_m_per_s2)
        if m.final_velocity_m_per_s is not None:  # the ramp ends at the final velocity
            tl, tr = _num(m.lead_in_s()), _num(m.ramp_s())
            dv = _num(m.final_velocity_m_per_s - m.initial_velocity_m_per_s)
            ta = f"ternary({t}>{tl},{t}-{tl},0.0)"
            # LAMMPS's min() and max() are special functions of computes, not of numbers
            tc = f"ternary({ta}<{tr},{ta},{tr})"
            after = f"ternary({ta}>{tr},{ta}-{tr},0.0)"
            return (f"{v0}*{t}+0.5*{a}*{tc}*{tc}+{dv}*{after}", f"{v0}+{a}*{tc}")
        if m.lead_in_m > 0:  # steady at v0 until the lead-in time, then accelerating
            tl = _num(m.lead_in_s())
            ta = f"ternary({t}>{tl},{t}-{tl},0.0)"
            return f"{v0}*{t}+0.5*{a}*{ta}*{ta}", f"{v0}+{a}*{ta}"
        return f"{v0}*{t}+0.5*{a}*{t}*{t}", f"{v0}+{a}*{t}"
    ts, vs = list(m.times_s), list(m.velocities_m_per_s)
    s_end = [m.displacement(tk) for tk in ts]
    disp = f"{_num(s_end[-1])}+{_num(vs[-1])}*({t}-{_num(ts[-1])})"
    speed = _num(vs[-1])
    for k in range(len(ts) - 2, -1, -1):
        slope = (vs[k + 1] - vs[k]) / (ts[k + 1] - ts[k])
        dt_ = f"({t}-{_num(ts[k])})"
        seg_s = f"{_num(s_end[k])}+{_num(vs[k])}*{dt_}+0.5*{_num(slope)}*{dt_}*{dt_}"
        seg_v = f"{_num(vs[k])}+{_num(slope)}*{dt_}"
        disp = f"ternary({t}<{_num(ts[k + 1])},{seg_s},{disp})"
        speed = f"ternary({t}<{_num(ts[k + 1])},{seg_v},{speed})"
    disp = f"ternary({t}<{_num(ts[0])},{_num(vs[0])}*{t},{disp})"
    speed = f"ternary({t}<{_num(ts[0])},{_num(vs[0])},{speed})"
    return disp, speed


def _simulation(sc: Scenario, state) -> Simulation:
    if sc.numerics.integrator != "verlet":
        raise ConfigError(
            "numerics.integrator",
            sc.numerics.integrator,
            "the LAMMPS backend runs velocity Verlet (nve/sphere) only",
        )
    model = sc.contact_model()
    return Simulation(
        state,
        bed.box_of(sc),
        [sc.grains.material(), sc.intruder.material()],
        sc.numerics.dt_s,
        integrator="verlet",
        skin_m=sc.numerics.skin_fraction * sc.grains.diameter_m,
        damping=model.lammps_damping,
        contact_model=model,
    )


def steps(sc: Scenario) -> tuple[int, int]:
    """(settle steps, motion steps), as ``experiment.run`` counts them (a vibrated floor:
    at least ``floor.vibration_time_s`` before the motion)."""
    dt = sc.numerics.dt_s
    settle = int(round(sc.motion.settle_time_s / dt))
    if sc.floor.vibrated:
        settle = max(settle, int(round(sc.floor.vibration_time_s / dt)))
    return settle, int(math.ceil(sc.motion.duration_s() / dt))


def prepare(sc: Scenario, workdir, ranks: int = 1, bed_progress=None) -> dict:
    """Write ``bed.data`` and ``in.drag`` for LAMMPS into ``workdir``; return the paths,
    the command that runs them, and what ``collect`` needs."""
    if sc.contact_model().lammps_damping == ONE_GAMMA_N:
        for j, c in enumerate(sc.companions):
            if sc.companion_diameter_m(c) != sc.intruder.diameter_m:
                raise ConfigError(
                    f"companions[{j}].diameter_m",
                    c.diameter_m,
                    "gran/hooke/history's one gamma_n is mirrored per species "
                    "mass: on the LAMMPS backend a companion has the first "
                    "intruder's diameter (or use hertz_mindlin)",
                )
    if sc.numerics.sleep:
        raise ConfigError(
            "numerics.sleep",
            True,
            "LAMMPS has no sleeping grains: run the LAMMPS backend with numerics.sleep = false",
        )
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)

    if sc.insertion_method not in ("delete", "surface"):
        raise ConfigError(
            "intruder.insertion",
            sc.intruder.insertion,
            "the LAMMPS backend "
            "inserts by deleting the grains the intruder overlaps (set 'delete'; "
            "as_lammps_runs_it does)",
        )
    if sc.gas.on:
        raise ConfigError(
            "gas.superficial_velocity_m_per_s",
            sc.gas.superficial_velocity_m_per_s,
            "LAMMPS has no drag law of a gas through the bed's local voidage "
            "(a CFD-DEM coupling such as CFDEMcoupling does): run it on graindrag",
        )
    if sc.motion.steady_error_fraction is not None:
        raise ConfigError(
            "motion.steady_error_fraction",
            sc.motion.steady_error_fraction,
            "the LAMMPS backend runs the whole travel_m (leave it out)",
        )
    if sc.motion.settle_speed_fraction != 0:
        raise ConfigError(
            "motion.settle_speed_fraction",
            sc.motion.settle_speed_fraction,
            "the LAMMPS deck settles for motion.settle_time_s only (set it to "
            "0; as_lammps_runs_it does)",
        )
    if sc.motion.stops_at_rest:
        raise ConfigError(
            "motion.stop_at_rest",
            sc.motion.stop_at_rest,
            "the LAMMPS deck runs max_time_s whole (set it false; as_lammps_runs_it does)",
        )
    if sc.motion.is_free and sc.floor.vibrated:
        raise ConfigError(
            "floor.vibration_amplitude_m",
            sc.floor.vibration_amplitude_m,
            f"a {sc.motion.kind} intruder gets its floor fix at the release, "
            "where LAMMPS's wiggle would start again: run it on graindrag",
        )
    grains, rep = bed.bed(sc, progress=bed_progress)
    if sc.bed.keep_contact_history and grains.history is not None and len(grains.history.pair_ids):
        warnings.warn(
            "a LAMMPS data file holds no pair history: this LAMMPS run starts from "
            "zeroed tangential springs (bed.keep_contact_history = false gives "
            "graindrag's engine the same start)",
            stacklevel=2,
        )
    surface = rep["free_surface_m"]
    state, centre = immersed_state(sc, grains, surface)
    sim = _simulation(sc, state)
    vibration = sc.floor.vibration()
    if vibration is not None:
        sim.vibrate_floor(vibration)
    bridge.write_data_file(
        workdir / "bed.data",
        sim,
        y_top_m=float(max(state.position_m[:, 1].max() + 2 * sc.intruder.diameter_m, surface * 2)),
    )
    n_settle, n_motion = steps(sc)
    every = sc.output.record_every_steps
    # ramps sampled more often: LAMMPS records at the common divisor of both intervals
    # and ``collect`` keeps the samples graindrag's run takes (``experiment.sample_steps``);
    # from the motion's start only. Where the divisor is small (the answer study's
    # 10 m/s^2 ramps sample every step) LAMMPS evaluates its records (contact/atom, the
    # co-moving counts) that often through the whole motion: slower, same samples
    rec_every = math.gcd(every, sc.output.ramp_record_every_steps or every)
    vertical = sc.motion.kind == "vertical"
    free = sc.motion.is_free
    e = tuple(float(c) for c in sc.motion.direction())
    if not free:
        disp, speed = motion_expressions(sc)
    cmds = bridge.physics_commands(sim, "bed.data")
    # One run for the settle and the motion (a second run would recompute the forces
    # with full-step velocities at its set-up and depart from an uninterrupted
    # Verlet integration); the timestep starts at t0 so that the motion starts at a
    # multiple of the recording interval, as the samples of graindrag's own run.
    t0 = (every - n_settle % every) % every
    start = t0 + n_settle
    # a vibrated floor's wiggle counts its time from the step its fix is defined: after
    # the timestep is set, so that it starts with the run, as graindrag's does
    floor_fix = [c for c in cmds if c.startswith("fix floor ")] if vibration else []
    cmds = [c for c in cmds if c not in floor_fix]
    cmds += [
        f"reset_timestep {t0}",
        *floor_fix,
        f"variable t equal (step-{start})*{_num(sc.numerics.dt_s)}",
        f"variable on equal step>{start}",
    ]
    if free:  # its speed along e (0 while it is held)
        cmds.append(
            "variable speed equal "
            + "+".join(f"vcm(driven,{ax})*({_num(c)})" for ax, c in zip("xyz", e) if c != 0)
        )
    else:
        cmds += [
            f"variable s equal v_on*({disp})",
            f"variable speed equal v_on*({speed})",
            "variable sneg equal -v_s",
            "variable vneg equal -v_speed",
            "variable zero equal 0.0",
        ]
    # every component given: a NULL one would be integrated from the forces (as fix nve)
    first = "driven"
    ids = intruder_ids(sc, state.n)  # the first, then the companions
    if sc.companions:  # one group and one fix move per intruder (LAMMPS ids are ours + 1)
        cmds += [f"group intr{j} id {i + 1}" for j, i in enumerate(ids)]
        first = "intr0"
    if free:
        pass  # held by no integrating fix until the release
    elif vertical:
        cmds.append(f"fix drive {first} move variable v_zero v_sneg v_zero v_zero v_vneg v_zero")
    else:
        cmds.append(f"fix drive {first} move variable v_s v_zero v_zero v_speed v_zero v_zero")
    for j, c in enumerate(sc.companions, start=1):
        # without a motion of its own a companion moves with the first
        dj, vj = motion_expressions(sc, motion=c.motion) if c.motion else (disp, speed)
        cmds += [
            f"variable s{j} equal v_on*({dj})",
            f"variable speed{j} equal v_on*({vj})",
            f"fix drive{j} intr{j} move variable v_s{j} v_zero v_zero v_speed{j} v_zero v_zero",
        ]
    along = f"vx*{_num(e[0])}+vy*{_num(e[1])}+vz*{_num(e[2])}"
    cmds += [f"variable along atom {along}"]
    names = []
    for frac in COMOVING_FRACTIONS:
        tag = f"c{int(round(100 * frac))}"
        cmds.append(f"variable {tag} atom (v_along>{_num(frac)}*v_speed)*(v_speed>0)")
        names.append(f"v_{tag}")
    cmds += [
        f"compute fdrv {first} reduce sum fx fy fz",
        f"compute tq {first} property/atom tqx tqy tqz",
        f"compute tdrv {first} reduce sum c_tq[1] c_tq[2] c_tq[3]",
        "compute cnt all contact/atom",
        f"compute cdrv {first} reduce sum c_cnt",
        f"compute comov grains reduce sum {' '.join(names)}",
    ]
    body = ""
    if free:  # its unwrapped position, velocity and spin (one atom: the group's sums)
        props = "xu yu zu vx vy vz omegax omegay omegaz"
        cmds += [
            f"compute pxi {first} property/atom {props}",
            f"compute pxr {first} reduce sum " + " ".join(f"c_pxi[{j}]" for j in range(1, 10)),
        ]
        body = " " + " ".join(f"c_pxr[{j}]" for j in range(1, 10))
    cmds += [
        f"fix rec all ave/time {rec_every} 1 {rec_every} c_fdrv[1] c_fdrv[2] c_fdrv[3] "
        f"c_tdrv[1] c_tdrv[2] c_tdrv[3] c_cdrv c_comov[1] c_comov[2] c_comov[3]{body} "
        f'start {start} file {RECORD_FILE} format " %.17g"'
    ]
    if sc.companions:  # each intruder's force, the first's first
        cmds += [f"compute f{j} intr{j} reduce sum fx fy fz" for j in range(len(ids))]
        cols = " ".join(f"c_f{j}[{k}]" for j in range(len(ids)) for k in (1, 2, 3))
        cmds.append(
            f"fix reci all ave/time {rec_every} 1 {rec_every} {cols} start {start} "
            f'file {INTRUDERS_FILE} format " %.17g"'
        )
    dump = "id type x y z vx vy vz radius modify format float %.17g"
    if free:  # the settle, the release (the crater's first profile), the motion
        cmds += [
            "thermo 1000",
            f"run {n_settle}",
            f"write_dump all custom {RELEASE_DUMP} {dump}",
            *release_commands(sc, sim, centre),
            *hold_record(sc, rec_every, start),
            f"run {n_motion}",
        ]
    else:
        cmds += ["thermo 1000", f"run {n_settle + n_motion}"]
    cmds.append(f"write_dump all custom {FINAL_DUMP} {dump}")
    deck = workdir / "in.drag"
    deck.write_text("\n".join(cmds) + "\n")
    meta = dict(
        surface_m=surface,
        centre_m=centre.tolist(),
        intruder_id=state.n,
        n_settle=n_settle,
        n_motion=n_motion,
        direction=e,
        motion_start_step=start,
        intruder_mass_kg=float(state.mass_kg[-1]),
        gravity_m_per_s2=[float(g) for g in sim.gravity],
    )
    (workdir / "graindrag.toml").write_text(sc.to_toml())
    (workdir / "graindrag-meta.json").write_text(json.dumps(meta))
    mpirun = Path(sys.prefix) / "bin" / "mpirun"
    command = [
        str(mpirun),
        "-np",
        str(ranks),
        str(bridge.lmp_executable()),
        "-in",
        "in.drag",
        "-log",
        "log.lammps",
        "-screen",
        "none",
        "-nocite",
    ]
    return dict(
        deck=deck,
        data=workdir / "bed.data",
        workdir=workdir,
        command=command,
        bed_report=rep,
        **meta,
    )


def release_commands(sc: Scenario, sim: Simulation, centre) -> list[str]:
    """The intruder's release (group ``driven``) for a free motion, between the settle's
    run and the motion's: its speed, its integration, its weight, its floor, its
    applied force (constant, or the spring's equal-style variables of the puller)."""
    m = sc.motion
    cmds = []
    if m.kind == "free" and m.impact_velocity_m_per_s() > 0:
        v = m.impact_velocity_m_per_s() * m.direction()
        cmds.append(f"velocity driven set {_num(v[0])} {_num(v[1])} {_num(v[2])} units box")
    cmds.append(f"fix nvei driven {'nve' if m.holds_rotation else 'nve/sphere'}")
    g = np.asarray(sim.gravity, float)
    gmag = float(np.linalg.norm(g))
    if m.gravity_on_intruder and gmag > 0:
        d = g / gmag
        cmds.append(
            f"fix gravi driven gravity {gmag!r} vector {_num(d[0])} {_num(d[1])} {_num(d[2])}"
        )
    if sim.box.floor:
        cmds.append(f"fix floori driven wall/gran granular {_intruder_wall(sim)} yplane 0.0 NULL")
    if m.kind == "force":
        f = m.applied_force_N
        cmds.append(f"fix push driven addforce {_num(f[0])} {_num(f[1])} {_num(f[2])}")
    elif m.kind == "spring":
        k, vp = m.spring_stiffness_N_per_m, m.puller_velocity()
        for ax, c, v in zip("xyz", centre, vp):
            cmds += [
                f"variable p{ax} equal {_num(c)}+({_num(v)})*v_t",
                f"variable fs{ax} equal {_num(k)}*(v_p{ax}-xcm(driven,{ax}))",
            ]
        cmds.append("fix push driven addforce v_fsx v_fsy v_fsz")
    if any(m.held):  # the last of the post_force fixes: it sees every other force
        comps = " ".join("0.0" if h else "NULL" for h in m.held)
        cmds.append(f"fix hold driven setforce {comps}")
    return cmds


def hold_record(sc: Scenario, every: int, start: int) -> list[str]:
    """Held axes: ``fix setforce``'s vector (the intruder's force before it zeroed the
    held components) every ``every`` steps from the motion's ``start``, at full
    precision (defined after the fix, which ``release_commands`` defines)."""
    if not any(sc.motion.held):
        return []
    return [
        f"fix rech all ave/time {every} 1 {every} f_hold[1] f_hold[2] f_hold[3] "
        f'start {start} file {HOLD_FILE} format " %.17g"'
    ]


def _intruder_wall(sim: Simulation) -> str:
    """The floor's ``fix wall/gran granular`` arguments for the intruder: the grains'
    (``model.lammps_contact``), its damping gamma_n = 2 zeta sqrt(k_n / m) from its own
    mass where they give one ``mass_velocity`` gamma for the grains' (graindrag's floor
    damps each body with its own mass)."""
    import re

    _, wall = sim.model.lammps_contact(sim)
    head = re.match(r"hooke (\S+) (\S+) damping mass_velocity", wall)
    if head is None or sim.table is None:
        return wall  # damped per particle already (coeff_restitution)
    t, f = sim.table, sim.table.floor_species
    kn, zeta = float(t.kn[1, f]), float(t.zeta[1, f])
    gamma = 2 * zeta * math.sqrt(kn / float(sim.mass_kg[-1]))
    return f"hooke {head.group(1)} {gamma!r} damping mass_velocity" + wall[head.end() :]


def execute(prep: dict, ranks: int = 1, timeout_s: float = 7 * 24 * 3600) -> None:
    """Run a prepared deck: in this process (one rank) or with mpirun."""
    import os

    workdir = Path(prep["workdir"])
    if ranks == 1:
        lammps = bridge.import_lammps()
        cwd = os.getcwd()
        os.chdir(workdir)
        lmp = lammps.lammps(cmdargs=["-log", "log.lammps", "-screen", "none", "-nocite"])
        try:
            lmp.file("in.drag")
        finally:
            lmp.close()
            os.chdir(cwd)
        return
    import subprocess

    env = dict(os.environ)
    d = bridge.mpi_library_dir()
    if d is not None:
        env["LD_LIBRARY_PATH"] = f"{d}:{env.get('LD_LIBRARY_PATH', '')}"
    env.setdefault("OMP_NUM_THREADS", "1")
    cmd = list(prep["command"])
    cmd[2] = str(ranks)
    subprocess.run(cmd, check=True, env=env, cwd=workdir, timeout=timeout_s)


def _read_record(path) -> np.ndarray:
    rows = [
        line.split()
        for line in Path(path).read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    return np.array(rows, dtype=float)


def _sampled(rec: np.ndarray, start: int, sc: Scenario, n_motion: int) -> np.ndarray:
    """Rows of a record (first column: the step) at the motion's sample steps; every
    sample step but the last (a partial chunk, not a multiple of the interval LAMMPS
    records at) must be there, or the record is incomplete (a run cut short)."""
    want = np.array(sample_steps(sc, n_motion)) + start
    steps = rec[:, 0].astype(np.int64)
    lost = np.setdiff1d(want[:-1], steps)
    if lost.size:
        raise CorruptFile(
            RECORD_FILE,
            f"{lost.size} of the motion's samples missing (the "
            f"first at step {int(lost[0])}): the LAMMPS run did not finish",
        )
    return np.isin(steps, want)


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def collect(workdir, sc: Scenario | None = None) -> Results:
    """Read a finished LAMMPS run of ``prepare`` back into Results."""
    workdir = Path(workdir)
    sc = sc or Scenario.from_toml((workdir / "graindrag.toml").read_text())
    meta = json.loads((workdir / "graindrag-meta.json").read_text())
    rec = _read_record(workdir / RECORD_FILE)
    start = meta["motion_start_step"]
    keep = _sampled(rec, start, sc, meta["n_motion"])
    rec = rec[keep]  # the samples of graindrag's run, after the motion started
    rec[:, 0] -= start
    dt = sc.numerics.dt_s
    e = np.array(meta["direction"])
    x0 = np.array(meta["centre_m"])
    m = sc.motion
    rows, free_rows = [], []
    held = np.array(m.held if m.is_free else (False,) * 3)
    if held.any():  # fix setforce's force before it zeroed them: -(the hold's force)
        rec_h = _read_record(workdir / HOLD_FILE)
        rec_h = rec_h[_sampled(rec_h, start, sc, meta["n_motion"])]
        hold_rows = np.where(held, -rec_h[:, 1:4], 0.0)
    weight = (
        meta.get("intruder_mass_kg", 0.0) * np.array(meta.get("gravity_m_per_s2", 0.0))
        if m.is_free and m.gravity_on_intruder
        else np.zeros(3)
    )
    for j, r in enumerate(rec):
        t = r[0] * dt
        acc = 0.0 if m.is_free else m.acceleration(t)
        f, tq = r[1:4], r[4:7]
        if m.is_free:  # recorded: its unwrapped position, velocity, spin
            x, vel, w = r[11:14], r[14:17], r[17:20]
            applied = free_load(sc, x, x0, t)
            if held.any():  # LAMMPS's force holds 0 there: with the hold's force
                f = f - hold_rows[j]
            f = f - weight - applied  # the contact force
            v, s = float(vel @ e), float((x - x0) @ e)
            ext = float((spring_point(sc, x0, t) - x) @ e) if m.kind == "spring" else math.nan
            pen = (
                meta["surface_m"] - (x[1] - sc.intruder_radius_m) if m.kind == "free" else math.nan
            )
            free_rows.append([*w, *applied, ext, pen])
        else:
            s, v = m.displacement(t), m.velocity(t)
            x = x0 + s * e
            vel = v * e
        drag = -float(f @ e)
        rows.append(
            [
                t,
                *x,
                *vel,
                acc,
                *f,
                *tq,
                drag,
                drag / (sc.grain_mass_kg * G),
                sc.froude(v),
                meta["surface_m"] - x[1],
                s,
                r[7],
                *r[8:11],
            ]
        )
    res = Results.from_rows(np.array(rows, dtype=float).reshape(-1, len(COLUMNS)), sc)
    if m.is_free:
        free_rows = np.array(free_rows, float).reshape(-1, len(FREE_PARTS))
        add_free_series(res.dataset, sc, free_rows)
        hold_rows = hold_rows if held.any() else np.zeros((0, 3))
        add_hold_series(res.dataset, sc, hold_rows)
        report = free_report(
            sc, SimpleNamespace(rows=rows, free_rows=free_rows, hold_rows=hold_rows), "time"
        )
        res.dataset.attrs["run_report"] = json.dumps(dict(free=report), default=float)
    if sc.companions:
        rec_i = _read_record(workdir / INTRUDERS_FILE)
        rec_i = rec_i[_sampled(rec_i, start, sc, meta["n_motion"])]
        t = (rec_i[:, 0] - start) * dt
        motions = [sc.motion] + [c.motion or sc.motion for c in sc.companions]
        a = np.empty((len(t), len(motions), 3))
        for j, m in enumerate(motions):
            a[:, j, 0] = -(rec_i[:, 1 + 3 * j : 4 + 3 * j] @ e)
            a[:, j, 1] = [m.displacement(tk) for tk in t]
            a[:, j, 2] = [m.velocity(tk) for tk in t]
        add_intruder_series(res.dataset, sc, a)
    # the arithmetic was LAMMPS's: not the Numba build Results records for graindrag's runs
    res.dataset.attrs.update(
        backend="lammps",
        numerics_damping="lammps_gran",
        lammps_workdir=str(workdir),
        build=json.dumps(dict(backend="lammps", lammps_package=_version("lammps"))),
    )
    dump = workdir / FINAL_DUMP
    if dump.exists():
        if m.is_free:  # where the intruder ended, and the crater (free)
            end = _read_dump_rows(dump)
            xi = end[end[:, 1] == 2][0, 2:5]
            if m.kind == "free" and (workdir / RELEASE_DUMP).exists():
                at = _read_dump_rows(workdir / RELEASE_DUMP)
                add_crater(
                    res.dataset,
                    *(
                        surface_grid(a[a[:, 1] == 1, 2:5], a[a[:, 1] == 1, 8], sc, x0)
                        for a in (at, end)
                    ),
                    meta["surface_m"],
                )
        else:
            xi = x0 + sc.motion.displacement(meta["n_motion"] * dt) * e
        res.add_frame(_slice_frame(dump, sc, meta, xi))
    return res


def _read_dump_rows(dump) -> np.ndarray:
    """The atoms of a one-frame text dump, as rows of numbers."""
    lines = Path(dump).read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    return np.array([ln.split() for ln in lines[start:]], dtype=float)


def _slice_frame(dump, sc, meta, xi) -> dict:
    a = _read_dump_rows(dump)
    a = a[a[:, 1] == 1]  # grains
    lx, lz = sc.bed.length_x_m, sc.bed.length_z_m
    rel = minimum_image(a[:, 2:5] - xi, lx, lz)
    sel = np.abs(rel[:, 2]) < 0.5 * sc.grains.diameter_m
    return {
        "slice_position_m": (("slice_grain", "xyz"), rel[sel], {"units": "m"}),
        "slice_velocity_m_per_s": (("slice_grain", "xyz"), a[sel, 5:8], {"units": "m/s"}),
        "frame_surface_height_m": ((), meta["surface_m"] - xi[1], {"units": "m"}),
        "xyz": (("xyz",), np.array(["x", "y", "z"]), {}),
    }


def run(sc: Scenario, ranks: int = 1, workdir=None, bed_progress=None) -> Results:
    """The whole experiment of ``sc`` in LAMMPS with ``ranks`` MPI ranks."""
    if not bridge.lammps_available():
        raise ImportError(bridge.INSTALL_HINT)
    if sc.numerics.damping != "lammps_gran":
        warnings.warn(
            "the LAMMPS backend uses one gamma_n for all pairs (numerics.damping = "
            "'lammps_gran'); graindrag's default 'per_pair' damps grain-intruder "
            "contacts differently",
            stacklevel=2,
        )
    if workdir is None:
        workdir = tempfile.mkdtemp(prefix="graindrag-lammps-")
    prep = prepare(sc, workdir, ranks, bed_progress=bed_progress)
    execute(prep, ranks)
    res = collect(workdir, sc)
    res.dataset.attrs["lammps_ranks"] = ranks
    res.bed_report = prep["bed_report"]
    return res
