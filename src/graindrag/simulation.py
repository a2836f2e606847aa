"""The simulation: binds a state, materials and numerics to an engine.

The step order is written once, in :meth:`Simulation.step`::

    t_f = integrator.before_forces()     # Verlet: half kick + drift (t_f = t + dt)
                                         # Adams-Bashforth: nothing  (t_f = t)
    motion(t_f)                          # driven bodies take their prescribed x, v
    neighbours: rebuild if any particle moved more than skin / 2 since the last
                build (wrap into the periodic box, sort spatially every
                ``sort_every`` steps, carry the tangential history over)
    forces: pair contacts (history advanced), floor, gravity (on every body not
                driven), the gas flow if any
    loads(t_f)                           # applied forces (apply_force) added to f
    sleep: wakes                         # (set_sleep) grains pushed past the force
                                         # threshold, touched anew or by a body wake
    integrator.after_forces()            # Verlet: half kick; AB: the whole update
    step += 1, t += dt
    sleep: calm counts; every ``every_steps`` steps the calm grains fall asleep
    every ``check_every`` steps: blow-up check (non-finite values, overlap beyond
                ``max_overlap_fraction`` of the smaller radius)

The Simulation holds its parts: the contact model (``graindrag.contact_models``:
the law, its packed parameters, its dt modes) and an engine, the backend that owns
the particles' arrays and runs each item above on them: ``device="cpu"``
(:class:`graindrag.cpu.engine.CpuEngine`: a neighbour list, Numba force kernels and an
integrator) or ``device="cuda"`` (:class:`graindrag.cuda.engine.CudaEngine`).  Both
have one protocol (see ``cpu.engine``); the Simulation's readers, checkpoints and
diagnostics are written once against it, so they are the same on both devices.

Internally an engine keeps particles in its own order; every public reader returns
arrays in the order of the input state (particle id).

Bodies: the particles ``driven`` in the input state are its bodies (the intruders, not
grains).  A driven body follows its prescribed motion; :meth:`Simulation.release` lets
it move under its own dynamics from then on (integrated like a grain, with gravity on
it, or with its rotation held), and :meth:`Simulation.apply_force` adds a force to a
released body at every step (a constant force, a spring to a moving point).  A released
body stays a body: :meth:`Simulation.momentum_balance` keeps it apart from the grains.
"""

from __future__ import annotations

import math

import numpy as np

from graindrag._malloc import keep_freed_memory
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.contact_models import DEFAULT_MODEL, PER_PAIR, model_named
from graindrag.cpu.engine import CpuEngine
from graindrag.cuda import engine as cuda_engine
from graindrag.engines import Engine
from graindrag.errors import ConfigError, CorruptFile
from graindrag.gas import VoidageGrid
from graindrag.integrators import INTEGRATORS
from graindrag.kernels import forces as KF
from graindrag.materials import Material
from graindrag.sleep import SleepThresholds
from graindrag.state import Box, ContactHistory, State

# a checkpoint's layout: ``format``, ``device``, ``clock`` (step, time), ``portable_*``
# (the state by particle id with its contact springs and last forces: any engine
# continues from it) and the engine's own exact arrays (``sim_*`` for the CPU engine,
# ``cuda_*`` for the CUDA one: the same engine continues bit for bit from them)
CHECKPOINT_FORMAT = "graindrag-simulation-2"
DEVICES = ("cpu", "cuda")
# a body is released only where it overlaps no particle (nor the floor) by more than this
# fraction of the smaller radius: the contacts of a settled bed are below ~2e-3 of it, an
# overlap of a few per cent would throw the body out
RELEASE_OVERLAP_FRACTION = 0.05


class Simulation:
    """A DEM simulation of spheres in a box periodic in x and z with a floor at y = 0.

    Parameters
    ----------
    state : State
        Initial particles (copied).
    box : Box
        Periodic lengths and whether the floor is present.
    materials : list of Material
        ``materials[s]`` is the material of species s.
    dt_s : float
        Time step.  Refused when beyond the integrator's stability limit for any pair
        mode (normal or tangential) of the stiffest, lightest contact; a warning is
        issued below 10 steps per contact.  A packed bed's collective modes are
        faster: ``graindrag.stability.check_bed(sim)``.
    floor_material : Material, optional
        Defaults to ``materials[0]``.
    gravity_m_per_s2 : 3 floats
        Any direction (a tilted vector stands in for an inclined floor).
    integrator : "verlet" or "ab4"
    skin_m : float, optional
        Verlet skin; default 0.1 of the smallest grain diameter.
    no_attraction : bool
        Clamp the normal contact force at zero (LAMMPS ``limit_damping``).  The
        bodies then leave a contact when its force first vanishes, before the overlap
        closes, and rebound faster than the restitution says: 0.718 for e = 0.7, 0.325
        for e = 0.2 (``materials.clamped_restitution``, measured in
        ``test_binary_collision.py``).
    clamp_damping : "lammps" or "restitution"
        With ``no_attraction``: ``lammps`` (default) keeps the damping of the unclamped
        law (as LAMMPS does); ``restitution`` re-solves zeta so that the clamped rebound
        has the materials' restitution exactly (``damping_ratio(e, clamped=True)``;
        the LAMMPS deck then carries that gamma_n).
    sort_every : int
        Re-sort particles spatially at the first rebuild after this many steps.
    max_overlap_fraction : float
        Largest overlap / smaller radius tolerated before the run is stopped.
    check_every : int
        Steps between blow-up checks.
    large_radius_factor : float
        Particles larger than this times the smallest radius are not binned in
        cells (they scan the cells they overlap instead).
    allow_unstable_dt : bool
        Run even when dt is beyond a stability limit (for studying the instability).
    damping : "per_pair" or "lammps_gran"
        ``per_pair`` (default): eta_n = 2 zeta sqrt(k_n m_eff) for every pair, so every
        pair rebounds with its restitution.  ``lammps_gran``: LAMMPS ``gran/*`` pair
        styles' one global gamma_n, taken from the species-0 grain-grain pair, with
        eta_n = m_eff gamma_n for every particle pair (the floor keeps its own, as
        ``fix wall/gran`` does); for side-by-side runs with an intruder.
    contact_model : a model's name ("linear_history", "hertz_mindlin") or a model object
        The contact law and how the materials bind to it (``graindrag.contact_models``);
        ``sim.params`` holds its packed parameters, ``params[s_i, s_j, :]`` (the last
        species the floor).
    device : "cpu" or "cuda"
        The engine that holds the particles and runs the step (``sim.engine``).  The
        CUDA engine integrates with velocity Verlet only and never re-sorts.
    precision : "double" or "single"
        The CUDA engine's storage of velocities, spins, forces and histories
        (``cuda.engine``); the CPU engine is double only.
    sleep : graindrag.sleep.SleepThresholds, optional
        Sleeping grains from the start (:meth:`set_sleep`); default none.
    """

    def __init__(
        self,
        state: State,
        box: Box,
        materials: list[Material],
        dt_s: float,
        *,
        floor_material: Material | None = None,
        gravity_m_per_s2=(0.0, -STANDARD_GRAVITY_M_PER_S2, 0.0),
        integrator: str = "verlet",
        skin_m: float | None = None,
        no_attraction: bool = False,
        clamp_damping: str = "lammps",
        sort_every: int = 1000,
        max_overlap_fraction: float = 0.5,
        check_every: int = 100,
        large_radius_factor: float = 2.0,
        allow_unstable_dt: bool = False,
        damping: str = "per_pair",
        contact_model=DEFAULT_MODEL,
        device: str = "cpu",
        precision: str = "double",
        sleep=None,
    ):
        if not isinstance(state, State):
            raise ConfigError("state", type(state).__name__, "must be a graindrag State")
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise ConfigError("dt_s", dt_s, "must be a finite number > 0")
        if integrator not in INTEGRATORS:
            raise ConfigError("integrator", integrator, f"must be one of {sorted(INTEGRATORS)}")
        if device not in DEVICES:
            raise ConfigError("device", device, f"must be one of {list(DEVICES)}")
        if device == "cuda" and integrator != "verlet":
            raise ConfigError(
                "integrator", integrator, "the CUDA engine integrates with velocity Verlet only"
            )
        if precision not in ("double", "single"):
            raise ConfigError("precision", precision, "must be one of ['double', 'single']")
        if precision != "double" and device != "cuda":
            raise ConfigError(
                "precision",
                precision,
                "the CPU engine computes in double "
                "precision only; single precision is an option of "
                "device = 'cuda'",
            )
        g = np.asarray(gravity_m_per_s2, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ConfigError("gravity_m_per_s2", gravity_m_per_s2, "must be 3 finite numbers")
        if state.n and state.species.max() >= len(materials):
            raise ConfigError(
                "species", int(state.species.max()), f"only {len(materials)} material(s) given"
            )
        if not (0 < max_overlap_fraction <= 1):
            raise ConfigError("max_overlap_fraction", max_overlap_fraction, "must be in (0, 1]")
        for name, val in (("sort_every", sort_every), ("check_every", check_every)):
            if not (isinstance(val, int) and val >= 1):
                raise ConfigError(name, val, "must be an integer >= 1")

        if clamp_damping not in ("lammps", "restitution"):
            raise ConfigError("clamp_damping", clamp_damping, "must be 'lammps' or 'restitution'")
        if clamp_damping == "restitution" and not no_attraction:
            raise ConfigError("clamp_damping", clamp_damping, "needs no_attraction=True")

        keep_freed_memory()  # list rebuilds reuse freed memory (see graindrag._malloc)
        self.box = box
        self.model = model_named(contact_model)
        self._clamped = clamp_damping == "restitution"
        self.materials = tuple(materials)
        self.floor_material = floor_material if floor_material is not None else materials[0]
        self.model.check_materials(list(materials) + [self.floor_material])
        self.floor_species = len(materials)
        # the linear model's per-pair tables, as LAMMPS's gran/* decks are written from them
        self.table = self.model.table(materials, floor_material, clamped=self._clamped)
        self.dt = float(dt_s)
        self.gravity = g
        self.no_attraction = bool(no_attraction)
        self.sort_every = sort_every
        self.max_overlap_fraction = float(max_overlap_fraction)
        self.check_every = check_every
        self.step_count = 0
        self.time_s = 0.0
        self.motions = []
        # the floor: the plane y = floor_state[0] moving at floor_state[1:] (fixed unless
        # vibrate_floor gives it a motion)
        self.floor_motion = None
        self.floor_state = np.zeros(4)
        # a prescribed upward gas flow (flow_gas) and its voidage cells
        self.gas = None
        self._gas_grid = None
        self.device = device
        self.precision = precision
        self._integrator_name = integrator

        n = state.n
        self.n = n
        # the particle table by id: what the engine was built with
        self._built_radius = state.radius_m.copy()  # the most set_radius allows
        self._mass = state.mass_kg.copy()
        self._species = state.species.astype(np.int32)
        self._driven = state.driven.copy()
        # the bodies that are not grains: the driven ones, and those released since
        self._bodies = state.driven.copy()
        self._held = np.zeros(n, bool)  # released bodies whose rotation is held
        # released bodies whose translation is held along x, y, z (hold_axes)
        self._held_axes = np.zeros((n, 3), bool)
        # applied forces (apply_force): (ids, force(t, x, v) or a constant (k, 3)), and the
        # total of them that the engine's f holds now, by body id
        self.loads = []
        self._applied = {}
        self._allow_unstable_dt = bool(allow_unstable_dt)

        radius = state.radius_m
        rmin = float(radius.min()) if n else 1.0
        self._large = radius > large_radius_factor * rmin
        small = ~self._large
        self._rmax_small = float(radius[small].max()) if small.any() else rmin
        self.skin = 0.2 * rmin if skin_m is None else float(skin_m)
        if not (self.skin > 0 and math.isfinite(self.skin)):
            raise ConfigError("skin_m", skin_m, "must be a finite number > 0")
        cutoff = 2 * self._rmax_small + self.skin
        largest = float(radius.max()) if n else rmin
        for axis, length in (("length_x_m", box.length_x_m), ("length_z_m", box.length_z_m)):
            if length < 2 * (largest + self._rmax_small + self.skin) or length < 2 * cutoff:
                raise ConfigError(
                    f"box.{axis}",
                    length,
                    "shorter than twice the largest contact reach "
                    f"({2 * (largest + self._rmax_small + self.skin):.4g} m)",
                )
        if damping not in ("per_pair", "lammps_gran"):
            raise ConfigError("damping", damping, "must be 'per_pair' or 'lammps_gran'")
        self.damping = damping
        self.params = self.model.pack(
            materials,
            self.floor_material,
            self._mass_of_species(),
            damping=damping,
            clamped=self._clamped,
        )
        try:
            self.contact_report = self._check_time_step(integrator, radius)
        except ConfigError:
            if not allow_unstable_dt:
                raise
            self.contact_report = {}
        self._sleep = None
        self.engine = self._make_engine(state)
        if sleep is not None:
            self.set_sleep(sleep)

    @classmethod
    def from_scenario(
        cls, sc, state: State, materials: list[Material] | None = None, box: Box | None = None
    ) -> "Simulation":
        """The Simulation a scenario (``graindrag.scenario.Scenario``) describes for this
        state: its box (the bed's periodic lengths, unless ``box``), materials (the
        grains', then the intruder's, unless ``materials``), time step, integrator, skin,
        damping, contact model, device and precision.  The one place a scenario becomes
        a simulation (the pour, the run, the kernels' warm-up, the rate estimate)."""
        if sc.numerics.device == "cuda":
            if not cuda_engine.cuda_available():
                raise ConfigError(
                    "numerics.device",
                    "cuda",
                    "no CUDA device (or CUDA driver) "
                    "found; use 'cpu', or set NUMBA_ENABLE_CUDASIM=1 to simulate "
                    "one",
                )
        mats = materials or [sc.grains.material(), sc.intruder.material()]
        box = box or Box(length_x_m=sc.bed.length_x_m, length_z_m=sc.bed.length_z_m)
        return cls(
            state,
            box,
            mats,
            sc.numerics.dt_s,
            integrator=sc.numerics.integrator,
            skin_m=sc.numerics.skin_fraction * sc.grains.diameter_m,
            damping=sc.numerics.damping,
            contact_model=sc.contact_model(),
            device=sc.numerics.device,
            precision=sc.numerics.precision,
        )

    def _make_engine(self, state: State, forces=None) -> Engine:
        """The device's engine for ``state``, its list built, its springs seeded and its
        forces computed (or set to ``forces``: (f, tau) by id, a continued run's)."""
        kw = dict(large=self._large, rmax_small=self._rmax_small)
        if self.device == "cuda":
            engine = cuda_engine.CudaEngine(self, state, precision=self.precision, **kw)
        else:
            engine = CpuEngine(self, state, self._integrator_name, sort_every=self.sort_every, **kw)
        self.engine = engine
        engine.rebuild()
        if state.history is not None:
            engine.seed_history(state.history)
        engine.compute_forces(update=False, step=self.step_count)
        if forces is not None:
            engine.set_forces(*forces)
            if state.history is not None:  # the set-up evaluation caps a sliding contact's
                engine.seed_history(state.history)  # spring: a continued run keeps its own
        return engine

    @property
    def integrator(self):
        """The engine's integrator (``name``: "verlet" or "ab4")."""
        return self.engine.integrator

    @property
    def n_builds(self) -> int:
        return self.engine.n_builds

    # ------------------------------------------------------------------ checks
    def _check_time_step(self, integrator: str, radius) -> dict:
        """Contact time and stability of every kind of contact present."""
        species, mass, driven = self._species, self._mass, self._driven
        free = ~driven
        species_free = np.unique(species[free])
        m_min = {int(a): float(mass[free & (species == a)].min()) for a in species_free}
        r_min = {int(a): float(radius[free & (species == a)].min()) for a in species_free}
        kinds_driven = np.unique(species[driven])
        r_driven = {int(d): float(radius[driven & (species == d)].min()) for d in kinds_driven}
        # the dt modes of per-pair damping whatever ``damping`` says, and without the
        # shared m_eff (each mode takes its own masses)
        params = self.model.pack(
            self.materials, self.floor_material, {}, damping=PER_PAIR, clamped=self._clamped
        )
        pairs = []
        for a in species_free:
            count = {int(b): int(np.count_nonzero(free & (species == b))) for b in species_free}
            partners = [
                (f"species {a}-{b}", b, 1.0 / m_min[b], r_min[b])
                for b in species_free
                if b > a or (b == a and count[int(a)] > 1)
            ]
            if self.box.floor:
                partners.append((f"species {a}-floor", self.floor_species, 0.0, None))
            partners += [
                (f"species {a}-driven species {d}", int(d), 0.0, r_driven[int(d)])
                for d in kinds_driven
            ]
            pairs += [
                (label, a, b, 1.0 / m_min[a], inv_mb, r_min[a], rb)
                for label, b, inv_mb, rb in partners
            ]
        return self.model.time_step_report(
            self.dt,
            integrator,
            params,
            pairs,
            materials=[self.materials[a] for a in species_free],
            smallest_radius_m=float(radius[free].min()) if free.any() else None,
        )

    def _mass_of_species(self) -> dict:
        """{species: the mass all its particles share} for the species that have one."""
        out = {}
        for a in range(len(self.materials)):
            ms = self._mass[self._species == a]
            if ms.size and np.all(ms == ms[0]):
                out[a] = float(ms[0])
        return out

    # --------------------------------------------------------- sleeping grains
    def set_sleep(self, thresholds):
        """Let calm grains sleep from now on (``graindrag.sleep``: the rules, the step
        order), with these :class:`graindrag.sleep.SleepThresholds`; None: every grain
        awake again, sleeping no more.  A run that sleeps already keeps its state (a
        resumed run's).  The CPU engine with velocity Verlet only."""
        if thresholds is not None:
            if not isinstance(thresholds, SleepThresholds):
                raise ConfigError(
                    "sleep", thresholds, "must be a graindrag.sleep.SleepThresholds or None"
                )
            if self.device != "cpu":
                raise ConfigError(
                    "numerics.sleep",
                    True,
                    "sleeping grains are a feature of "
                    "the CPU engine (device = 'cpu'); the CUDA engine has none",
                )
            if self._integrator_name != "verlet":
                raise ConfigError(
                    "numerics.sleep",
                    True,
                    "sleeping grains need "
                    f"integrator = 'verlet' (not {self._integrator_name!r}: "
                    "AB4's history of a woken grain would be stale)",
                )
        self._sleep = thresholds
        if self.device == "cpu":
            self.engine.set_sleep(thresholds)

    @property
    def sleep(self):
        """The sleep thresholds (``graindrag.sleep.SleepThresholds``), or None."""
        return self._sleep

    @property
    def asleep_count(self) -> int:
        """How many grains sleep now (0 without sleep)."""
        return int(getattr(self.engine, "asleep_count", 0))

    @property
    def asleep_by_id(self):
        """Which grains sleep now, by particle id (all False without sleep)."""
        out = np.zeros(self.n, bool)
        if self._sleep is not None:
            h = self.engine.host()
            out[h.ids] = h.asleep != 0
        return out

    # ------------------------------------------------------------------- step
    def prescribe(self, particle_ids, motion):
        """Drive particles: ``motion(t_s) -> (position_m (k, 3), velocity_m_per_s (k, 3))``.

        The particles must be ``driven`` in the state.  Called at every step with
        the time at which forces are evaluated.
        """
        ids = np.atleast_1d(np.asarray(particle_ids, dtype=np.int64))
        if not np.all(self._driven[ids]):
            raise ConfigError(
                "particle_ids", ids.tolist(), "only driven particles can be prescribed"
            )
        self.motions.append((ids, motion))

    def vibrate_floor(self, vibration):
        """Move the floor (``graindrag.floor.FloorVibration``, LAMMPS ``wiggle``'s
        convention); ``None`` fixes it again at y = 0.  The floor list is rebuilt at once
        for the floor's highest position."""
        if vibration is not None and not self.box.floor:
            raise ConfigError("floor", vibration, "the box has no floor to vibrate")
        self.floor_motion = vibration
        self.floor_state[:] = 0.0 if vibration is None else vibration.state(self.time_s)
        self.engine.rebuild()

    def flow_gas(self, gas):
        """Blow a prescribed upward gas flow through the bed (``graindrag.gas.GasFlow``,
        one-way coupled); ``None`` stops it.  On either engine (CUDA: the same functions
        compiled for the device, the cells' volumes summed with atomics)."""
        self.gas = gas
        self._gas_grid = None if gas is None else VoidageGrid(self.box, gas.cell_size_m)

    @property
    def gas_force_N(self):
        """The gas's force (interaction and buoyancy) on each particle at the last step,
        by particle id (zeros without a gas flow)."""
        if self.gas is None or getattr(self.engine.host(), "gas_force", None) is None:
            return np.zeros((self.n, 3))
        return self._by_id("gas_force")

    @property
    def floor_top_m(self) -> float:
        """The highest the floor gets (0 for a fixed floor)."""
        return 0.0 if self.floor_motion is None else self.floor_motion.top_m

    def _apply_motions(self, t):
        if self.floor_motion is not None:
            self.floor_state[:] = self.floor_motion.state(t)
        for ids, motion in self.motions:
            pos, vel = motion(t)
            self.engine.set_bodies(ids, pos, vel)

    # ------------------------------------------------- bodies' own dynamics
    def release(
        self,
        particle_ids,
        hold_rotation: bool = False,
        velocity_m_per_s=None,
        max_overlap_fraction: float = RELEASE_OVERLAP_FRACTION,
    ):
        """Let driven bodies move under their own dynamics from now on.

        Each is integrated like a grain from the next step: ``inv_mass`` = 1 / m and
        ``inv_inertia`` = 1 / (2/5 m r^2) (0 with ``hold_rotation``: its spin is kept as
        it is, 0 for a body that was driven), gravity on it; it leaves its prescribed
        motion and ``driven``; it stays a body (``bodies_by_id``), apart from the grains
        in :meth:`momentum_balance`.  ``velocity_m_per_s`` ((k, 3) or (3,)): its velocity
        at the release (an impact's speed at the surface); else the one it has.

        Refused where a body overlaps a particle or the floor by more than
        ``max_overlap_fraction`` of the smaller radius (the contact would throw it out),
        and where dt is beyond the stability limit of a contact with the free body.

        The forces are evaluated again at the release, at the positions and velocities
        of now, with the bodies free (gravity on them, their new velocity in the
        dashpots, the applied forces), as a LAMMPS run's set-up evaluates them: the next
        step's first half kick uses them.  (Under Verlet the forces of the step just
        taken were evaluated with the half-step velocities and the bodies still held.)
        """
        ids = self._ids(particle_ids)
        if not np.all(self._driven[ids]):
            raise ConfigError(
                "particle_ids",
                ids.tolist(),
                "only driven bodies can be released (the others move freely already)",
            )
        k = ids.size
        vel = None
        if velocity_m_per_s is not None:
            vel = np.array(np.broadcast_to(np.asarray(velocity_m_per_s, np.float64), (k, 3)))
            if not np.all(np.isfinite(vel)):
                raise ConfigError("velocity_m_per_s", vel.tolist(), "must be finite")
        self._check_release_overlap(ids, float(max_overlap_fraction))
        self._drop_motions(ids)
        radius = self.radius_m[ids]
        inv_mass = 1.0 / self._mass[ids]
        inv_inertia = np.zeros(k) if hold_rotation else 1.0 / (0.4 * self._mass[ids] * radius**2)
        driven_before = self._driven.copy()
        self._driven[ids] = False
        try:  # the free body's contacts are a little faster than the driven body's
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.contact_report = self._check_time_step(self._integrator_name, self.radius_m)
        except ConfigError:
            if not self._allow_unstable_dt:
                self._driven = driven_before
                raise
        self._held[ids] = bool(hold_rotation)
        engine = self.engine
        engine.set_free(ids, inv_mass, inv_inertia)
        if vel is not None:
            engine.set_velocity(ids, vel)
        engine.rebuild()  # the floor list takes the free bodies in
        self._evaluate_forces()
        engine.integrator.restart(engine.index_of()[ids])

    def apply_force(self, particle_ids, force):
        """Add a force to released bodies at every step, after the contacts, gravity and
        the gas, at the forces' time (before the integrator's update).

        ``force``: ``force(t_s, position_m, velocity_m_per_s) -> (k, 3)`` N, given the
        bodies' unwrapped positions and velocities at that time (under Verlet: the
        half-step velocities, as the contacts see them), or a constant, (k, 3) or (3,).
        The force of now is added at once (the next step's first half kick uses it).  A
        function is not saved by :meth:`checkpoint`: after a restore apply it again (the
        engine's forces then stay as saved)."""
        ids = self._ids(particle_ids)
        if np.any(self._driven[ids]) or not np.all(self._bodies[ids]):
            raise ConfigError(
                "particle_ids",
                ids.tolist(),
                "forces are applied to released bodies only (release them first)",
            )
        if callable(force):
            load = force
        else:
            load = np.array(np.broadcast_to(np.asarray(force, np.float64), (ids.size, 3)))
        first = self._load_of(ids, load, self.time_s)
        if not np.all(np.isfinite(first)):
            raise ConfigError("force", first.tolist(), "must be finite")
        self.loads.append((ids, load))
        totals = self._load_totals(self.time_s)
        for i, total in totals.items():  # what f holds already (a restored run: all of it)
            delta = total - self._applied.get(i, 0.0)
            if np.any(delta != 0.0):
                self.engine.add_forces(np.array([i]), delta[None])
        self._applied = totals
        self.engine.apply_holds(fresh=False)  # a held component of it goes to the hold

    def hold_axes(self, particle_ids, axes):
        """Hold released bodies' translation along ``axes`` (some of "x", "y", "z"; none:
        free again), as a rod holds a pulled sphere at its depth: LAMMPS ``fix setforce``
        0 on those components.  At every step, after the contacts, gravity, the gas and
        the applied forces, each held component of the body's force is set to 0, so its
        velocity component stays as it is (0 for a body released at rest) and, under
        either integrator, its position component fixed; what that took is the force the
        hold supplies, :attr:`hold_force_N` (minus the net force on the held components,
        what the rod carries).  The force of now is held at once (the next step's first
        half kick uses it); apply forces before or after, either way."""
        ids = self._ids(particle_ids)
        if np.any(self._driven[ids]) or not np.all(self._bodies[ids]):
            raise ConfigError(
                "particle_ids",
                ids.tolist(),
                "only released bodies can be held along axes (release them first)",
            )
        names = list(axes)
        bad = [a for a in names if a not in ("x", "y", "z")]
        if bad or len(set(names)) != len(names):
            raise ConfigError("axes", names, "must be distinct axes of 'x', 'y', 'z'")
        held_ids, hold = self.engine.hold_forces()
        if held_ids.size:  # the old holds undone: f as it was before them
            self.engine.add_forces(held_ids, -hold)
        self._held_axes[ids] = [[a in names for a in "xyz"]] * ids.size
        self._set_holds()
        self.engine.apply_holds(fresh=False)

    def _set_holds(self, hold_by_id=None):
        """Give the engine the held bodies and their axes (the holds' forces of now from
        ``hold_by_id`` (n, 3), else 0)."""
        ids = np.flatnonzero(self._held_axes.any(axis=1))
        hold = None if hold_by_id is None else np.asarray(hold_by_id, np.float64)[ids]
        self.engine.set_holds(ids, self._held_axes[ids], hold)

    @property
    def held_axes_by_id(self):
        """Whether each particle's translation is held along x, y, z (n, 3; a copy)."""
        return self._held_axes.copy()

    @property
    def hold_force_N(self):
        """The force each hold (:meth:`hold_axes`) supplies now, by particle id (n, 3):
        minus the net force on the held components at the last evaluation (what a rod
        holding the body carries), 0 on the free components and the bodies not held."""
        out = np.zeros((self.n, 3))
        ids, hold = self.engine.hold_forces()
        if ids.size:
            out[ids] = hold
        return out

    def _ids(self, particle_ids):
        ids = np.atleast_1d(np.asarray(particle_ids, dtype=np.int64))
        if ids.size == 0 or ids.min() < 0 or ids.max() >= self.n or np.unique(ids).size != ids.size:
            raise ConfigError(
                "particle_ids", ids.tolist(), f"must be distinct particle ids in [0, {self.n})"
            )
        return ids

    def _check_release_overlap(self, ids, limit):
        x, r = self.position_m, self.radius_m
        for i in ids:
            d = self.box.minimum_image(x - x[i])
            gap = r + r[i] - np.sqrt(np.einsum("ij,ij->i", d, d))
            gap[i] = -np.inf
            frac = gap / np.minimum(r, r[i])
            j = int(np.argmax(frac))
            if frac[j] > limit:
                raise ConfigError(
                    "particle_ids",
                    int(i),
                    f"overlaps particle {j} by "
                    f"{frac[j]:.3g} of the smaller radius (more than "
                    f"{limit:g}): released there it would be thrown out",
                )
            if self.box.floor:
                into = (r[i] - (x[i, 1] - self.floor_state[0])) / r[i]
                if into > limit:
                    raise ConfigError(
                        "particle_ids",
                        int(i),
                        f"overlaps the floor by {into:.3g} of its radius (more than {limit:g})",
                    )

    def _drop_motions(self, ids):
        """The prescribed motions without the bodies ``ids`` (a motion of several bodies
        keeps the others)."""
        kept = []
        for mids, motion in self.motions:
            stay = ~np.isin(mids, ids)
            if stay.all():
                kept.append((mids, motion))
            elif stay.any():

                def part(t, motion=motion, stay=stay):
                    pos, vel = motion(t)
                    return np.asarray(pos)[stay], np.asarray(vel)[stay]

                kept.append((mids[stay], part))
        self.motions = kept

    def _load_of(self, ids, load, t):
        if not callable(load):
            return load
        rows = [self.engine.particle(int(i)) for i in ids]
        pos = np.array([p["position_m"] for p in rows])
        vel = np.array([p["velocity_m_per_s"] for p in rows])
        out = np.asarray(load(t, pos, vel), np.float64)
        return np.array(np.broadcast_to(out, (ids.size, 3)))

    def _load_totals(self, t) -> dict:
        """{body id: the sum of its applied forces at time t}."""
        totals = {}
        for ids, load in self.loads:
            for i, f in zip(ids.tolist(), self._load_of(ids, load, t)):
                totals[i] = totals[i] + f if i in totals else f.copy()
        return totals

    def _add_loads(self, t):
        """Add the applied forces at time t to the freshly computed f."""
        totals = self._load_totals(t)
        if totals:
            ids = np.fromiter(totals, np.int64, len(totals))
            self.engine.add_forces(ids, np.array([totals[i] for i in ids.tolist()]))
        self._applied = totals

    def _evaluate_forces(self):
        """The forces of now, evaluated again without advancing the springs (a run's
        set-up): contacts, floor, gravity, the gas, the applied forces."""
        engine = self.engine
        engine.compute_forces(update=False, step=self.step_count)
        if self.gas is not None:
            engine.add_gas_forces(self.gas, self._gas_grid, self.gas.velocity_at(self.time_s))
        self._add_loads(self.time_s)
        engine.apply_holds(fresh=True)

    def _refree(self, hold_by_id=None):
        """Give the engine the released bodies' inverse masses and inertias, and the
        holds with their forces (``hold_by_id``) (after a restore: the engine was built
        from the state's ``driven``)."""
        ids = np.flatnonzero(self._bodies & ~self._driven)
        if ids.size:
            m, r = self._mass[ids], self.radius_m[ids]
            self.engine.set_free(
                ids, 1.0 / m, np.where(self._held[ids], 0.0, 1.0 / (0.4 * m * r**2))
            )
        self._set_holds(hold_by_id)

    @property
    def bodies_by_id(self):
        """The bodies (not grains): the particles driven in the input state, released or
        not (a copy)."""
        return self._bodies.copy()

    @property
    def applied_force_N(self):
        """The applied forces (apply_force) in the engine's forces now, by particle id."""
        out = np.zeros((self.n, 3))
        for i, f in self._applied.items():
            out[i] = f
        return out

    def contact_force_of(self, particle_id: int, row: dict | None = None):
        """The contact force (grains, bodies and the floor) on one particle now: its total
        force less its weight (a body not driven), its applied force and the gas's
        (``row``: its :meth:`particle` of now, if read already)."""
        i = int(particle_id)
        row = self.engine.particle(i) if row is None else row
        f = np.array(row["force_N"], np.float64)  # held components: with the hold's force
        if not self._driven[i]:
            f -= self._mass[i] * self.gravity
        if i in self._applied:
            f -= self._applied[i]
        if self._held_axes[i].any():
            f -= self.hold_force_N[i]
        if self.gas is not None and not self._driven[i]:
            f -= self.gas_force_N[i]
        return f

    def step(self):
        """Advance one time step (the one place that knows the order)."""
        dt = self.dt
        engine = self.engine
        offset = engine.integrator.before_forces(dt)
        t_f = self.time_s + offset
        force_step = self.step_count + (1 if offset > 0 else 0)  # the forces' time
        self._apply_motions(t_f)
        if engine.neighbours_due():
            engine.rebuild()
        engine.compute_forces(update=True, step=force_step)
        if self.gas is not None:
            engine.add_gas_forces(self.gas, self._gas_grid, self.gas.velocity_at(t_f))
        if self.loads:
            self._add_loads(t_f)
        engine.apply_holds(fresh=True)  # after every other force (held: none)
        sleeping = self._sleep is not None
        if sleeping:  # a vibrated floor or a gas flow drives every grain: none sleeps
            driven_all = self.floor_motion is not None or self.gas is not None
            engine.wake_grains(wake_all=driven_all)
        engine.integrator.after_forces(dt)
        self.step_count += 1
        self.time_s = self.step_count * dt
        if sleeping and not driven_all:
            engine.settle_grains(self.step_count)
        if self.step_count % self.check_every == 0:
            self.check()

    def run(self, n_steps: int, callback=None, every: int = 0):
        """Advance ``n_steps``; ``callback(sim)`` every ``every`` steps if given."""
        for _ in range(int(n_steps)):
            self.step()
            if callback is not None and every and self.step_count % every == 0:
                callback(self)

    def stop_grains(self):
        """Zero the velocity and spin of every free grain (LAMMPS ``velocity all set 0 0 0``
        on the grains): the settle's quench, which leaves the contact springs, and with
        them the forces, as they are. Rattlers rolling on the flat floor (no rolling
        resistance in Eqns 3.1-3.5) would otherwise keep their speed for ever.  A released
        body (a body, not a grain) keeps its velocity."""
        self.engine.stop_grains(np.flatnonzero(self._bodies & ~self._driven))

    def set_radius(self, particle_id: int, radius_m: float):
        """Change a driven body's radius (an intruder growing in place), not above the
        radius it was built with (which sized the neighbour search); the neighbour list is
        rebuilt at once."""
        if not self._driven[int(particle_id)]:
            raise ConfigError("particle_id", particle_id, "only a driven body can change size")
        top = float(self._built_radius[particle_id])
        if not (0 < radius_m <= top * (1 + 1e-12)):
            raise ConfigError(
                "radius_m",
                radius_m,
                f"must be in (0, {top:g}] (the radius the engine was built with)",
            )
        self.engine.set_radius(int(particle_id), float(radius_m))

    def check(self):
        """Raise :class:`SimulationBlowUp` on non-finite values or a runaway overlap."""
        self.engine.check(self.step_count, self.max_overlap_fraction)

    # ------------------------------------------------------------ checkpoint
    def checkpoint(self) -> dict:
        """Everything needed to continue (copies), in one format on both devices.

        ``portable_*``: the state by particle id (unwrapped positions, velocities, spins,
        radii, the last step's forces and torques, every non-zero contact spring): any
        engine, of either device, continues from it (the same physics; the sums of forces
        then run in another order, so the same to round-off).  The engine's own arrays
        (its order, neighbour list and integrator history) are saved beside them: the
        same device continues bit for bit.  Prescribed motions are functions: the caller
        prescribes them again.
        """
        h = self.contact_history()
        applied = sorted(self._applied)
        out = dict(
            format=np.array(CHECKPOINT_FORMAT),
            device=np.array(self.device),
            clock=np.array([self.step_count, self.time_s], np.float64),
            portable_position_m=self.unwrapped_position_m,
            portable_velocity_m_per_s=self.velocity_m_per_s,
            portable_omega_rad_per_s=self.omega_rad_per_s,
            portable_radius_m=self.radius_m,
            portable_mass_kg=self._mass.copy(),
            portable_species=self._species.copy(),
            portable_force_N=self.force_N,
            portable_torque_N_m=self.torque_N_m,
            portable_pair_ids=h.pair_ids,
            portable_pair_xi_m=h.pair_xi_m,
            portable_floor_ids=h.floor_ids,
            portable_floor_xi_m=h.floor_xi_m,
            # which bodies are driven, released (with their rotation held), and the
            # applied forces the saved forces hold
            portable_driven=self._driven.copy(),
            portable_bodies=self._bodies.copy(),
            portable_held_rotation=self._held.copy(),
            portable_held_axes=self._held_axes.copy(),
            portable_hold_force_N=self.hold_force_N,
            portable_applied_ids=np.array(applied, np.int64),
            portable_applied_force_N=np.array(
                [self._applied[i] for i in applied], np.float64
            ).reshape(-1, 3),
        )
        integ = self.engine.integrator
        if integ.name == "ab4":  # its history by id (a portable restore continues it)
            ids = self.engine.host().ids
            for k in ("hist_v", "hist_a", "hist_alpha"):
                a = getattr(integ, k)
                by_id = np.empty_like(a)
                by_id[:, ids] = a
                out[f"portable_integrator_{k}"] = by_id
            out["portable_integrator_counters"] = np.array([integ.head, integ.steps_done])
        if self._sleep is not None:  # the thresholds and which grains sleep, by id
            out["sleep_thresholds"] = self._sleep.as_array()
            out["portable_asleep_ids"] = np.flatnonzero(self.asleep_by_id).astype(np.int64)
            if self.device == "cpu" and getattr(self.engine, "sleep", None) is not None:
                out["portable_calm_steps"] = self._by_id("calm")  # each grain's calm count
        out.update(self.engine.exact_state())
        return out

    def restore(self, saved: dict, exact: bool = True):
        """Continue from :meth:`checkpoint` output (same particles, materials, numerics).

        From the engine's own arrays when they are this device's (bit for bit), else
        (or with ``exact=False``) from the portable state.  A checkpoint written before
        the portable state existed (CPU arrays only) is read as the CPU engine's."""
        fmt = str(saved["format"]) if "format" in saved else None
        device = str(saved["device"]) if "device" in saved else "cpu"
        if fmt not in (None, CHECKPOINT_FORMAT):
            raise CorruptFile("checkpoint", f"format {fmt!r}, expected {CHECKPOINT_FORMAT!r}")
        if "clock" in saved:
            step, t = saved["clock"]
        else:
            step, t = saved["sim_scalars"][:2]
        n_saved = (
            saved["portable_position_m"].shape[0]
            if "portable_position_m" in saved
            else saved["sim_x"].shape[0]
        )
        if n_saved != self.n:
            raise CorruptFile("checkpoint", f"holds {n_saved} particles, this simulation {self.n}")
        self.step_count, self.time_s = int(step), float(t)
        if "portable_driven" in saved:  # released bodies: free in the continued run too
            self._driven = np.array(saved["portable_driven"], bool)
            self._bodies = np.array(saved["portable_bodies"], bool)
            self._held = np.array(saved["portable_held_rotation"], bool)
            if "portable_held_axes" in saved:  # (a checkpoint from before holds: none)
                self._held_axes = np.array(saved["portable_held_axes"], bool)
            self._applied = {
                int(i): np.array(f, np.float64)
                for i, f in zip(saved["portable_applied_ids"], saved["portable_applied_force_N"])
            }
        # (the CUDA engine has no sleeping grains: a CPU run's continues there awake)
        self._sleep = (
            SleepThresholds.from_array(saved["sleep_thresholds"])
            if "sleep_thresholds" in saved and self.device == "cpu"
            else None
        )
        hold = saved.get("portable_hold_force_N")
        if exact and device == self.device and self.engine.has_exact(saved):
            self.engine.restore_exact(saved)
            self._refree(hold)
            return
        if fmt is None:
            raise CorruptFile(
                "checkpoint",
                "has no portable state (written by an older "
                "graindrag for the CPU engine); restore it on device 'cpu'",
            )
        st = State(
            saved["portable_position_m"],
            saved["portable_velocity_m_per_s"],
            saved["portable_omega_rad_per_s"],
            saved["portable_radius_m"],
            self._mass,
            self._species,
            self._driven,
            ContactHistory(
                saved["portable_pair_ids"],
                saved["portable_pair_xi_m"],
                saved["portable_floor_ids"],
                saved["portable_floor_xi_m"],
            ),
        )
        engine = self._make_engine(
            st, forces=(saved["portable_force_N"], saved["portable_torque_N_m"])
        )
        integ = engine.integrator
        if integ.name == "ab4" and "portable_integrator_counters" in saved:
            ids = engine.host().ids  # index k holds particle ids[k]
            for k in ("hist_v", "hist_a", "hist_alpha"):
                setattr(
                    integ,
                    k,
                    np.ascontiguousarray(np.asarray(saved[f"portable_integrator_{k}"])[:, ids]),
                )
            integ.head, integ.steps_done = (int(c) for c in saved["portable_integrator_counters"])
        self._refree(hold)
        if self._sleep is not None and self.device == "cpu":  # frozen sums made anew
            engine.set_sleep(
                self._sleep,
                asleep_ids=saved["portable_asleep_ids"],
                calm_by_id=saved.get("portable_calm_steps"),
            )

    # ---------------------------------------------------------------- readers
    def _by_id(self, name):
        """The engine's array ``name`` in particle-id order (a copy)."""
        h = self.engine.host()
        arr = getattr(h, name)
        out = np.empty_like(arr)
        out[h.ids] = arr
        return out

    # per-particle properties by id (copies), for measurements outside the engine
    @property
    def radius_m(self):
        return self._by_id("radius")

    @property
    def mass_kg(self):
        return self._mass.copy()

    @property
    def species_by_id(self):
        return self._species.copy()

    @property
    def driven_by_id(self):
        return self._driven.copy()

    def particle(self, particle_id: int) -> dict:
        """One particle's unwrapped position, velocity, spin, force and torque (copies),
        without reordering the whole state as the array readers do."""
        return self.engine.particle(int(particle_id))

    @property
    def position_m(self):
        """Positions wrapped into the periodic box, by particle id (a copy)."""
        return self._by_id("x")

    @property
    def unwrapped_position_m(self):
        lx, lz = self.box.length_x_m, self.box.length_z_m
        h = self.engine.host()
        out = np.empty_like(h.x)
        out[h.ids] = h.x + h.image * np.array([lx, 0.0, lz])
        return out

    @property
    def velocity_m_per_s(self):
        return self._by_id("v")

    @property
    def omega_rad_per_s(self):
        return self._by_id("omega")

    @property
    def force_N(self):
        """Total force on each particle (contacts + floor + gravity + gas + applied
        forces; no gravity on driven bodies)."""
        return self._by_id("f")

    @property
    def torque_N_m(self):
        return self._by_id("tau")

    def momentum_balance(self, bodies=None) -> dict:
        """The free grains' momentum balance now (SI, vectors of 3; a measurement).

        The grains are the particles that are not ``bodies`` (ids; default the bodies,
        ``bodies_by_id``: the driven ones and those released).
        In a box periodic in x and z the grain-grain forces cancel in pairs, so the
        grains' contact force on the bodies (``driven``: each body's total force less
        the floor's, its weight where it is free, its applied force and the gas's) equals
        the floor's force on the free grains plus their weight and the gas's force on
        them, less the rate of change of their momentum: driven = floor + weight + gas -
        dP/dt, with dP/dt =
        ``force``, the total force on the free grains (contacts, floor, gravity, gas).
        ``residual`` is driven - (floor + weight + gas - force): zero to round-off where
        every pair force is equal and opposite and no periodic image is dropped (a force
        on one body of a pair alone, or a contact across the boundary seen from one side
        only, shows in it).  ``momentum``: P = sum m v of the free grains."""
        h = self.engine.host()
        if bodies is None:
            is_body = self._bodies
        else:
            is_body = np.zeros(self.n, bool)
            is_body[np.asarray(bodies, np.int64)] = True
        free = ~is_body[h.ids]  # the grains, in the engine's order
        m = h.mass[free]
        g = np.asarray(self.gravity, np.float64)
        floor_all = self.engine.floor_force_by_index()
        gas = getattr(h, "gas_force", None) if self.gas is not None else None
        gas = np.zeros((self.n, 3)) if gas is None else np.asarray(gas, np.float64)
        body = ~free
        integrated = body & (h.inv_mass > 0)  # released: gravity on them
        loads = np.zeros(3)
        for i, f in self._applied.items():
            if is_body[i]:
                loads = loads + f
        held_ids, hold = self.engine.hold_forces()  # the holds' forces are loads too
        for i, f in zip(held_ids.tolist(), hold):
            if is_body[i]:
                loads = loads + f
        arrays = (h.mass, h.v, h.f, floor_all, gas)
        if all(a.dtype == np.float64 for a in arrays):  # one pass, the same bits
            sums = KF.momentum_sums(free, *arrays)
        else:  # (NumPy sums another precision in that precision)
            sums = [(m[:, None] * h.v[free]).sum(axis=0)] + [
                a[sel].sum(axis=0) for sel in (free, body) for a in (h.f, floor_all, gas)
            ]
        driven = sums[4] - sums[5] - sums[6] - float(h.mass[integrated].sum()) * g - loads
        out = dict(
            momentum=sums[0],
            force=sums[1],
            floor=sums[2],
            weight=float(m.sum()) * g,
            gas=sums[3],
            driven=driven,
        )
        out["residual"] = out["driven"] - (out["floor"] + out["weight"] + out["gas"] - out["force"])
        return out

    @property
    def floor_force_N(self):
        """Force of the floor on each particle, by particle id."""
        h = self.engine.host()
        full = self.engine.floor_force_by_index()
        out = np.empty_like(full)
        out[h.ids] = full
        return out

    @property
    def state(self) -> State:
        """A copy of the current state, in particle-id order, with its contact history
        (a Simulation built from it continues with the same tangential springs)."""
        return State(
            self.position_m,
            self.velocity_m_per_s,
            self.omega_rad_per_s,
            self.radius_m,
            self.mass_kg,
            self.species_by_id,
            self.driven_by_id,
            self.contact_history(),
        )

    def contact_history(self) -> ContactHistory:
        """The non-zero tangential springs of the grain pairs and floor contacts, by id
        (copies; a measurement)."""
        return self.engine.contact_history()

    @staticmethod
    def _touching(h, i, j):
        """Which of the index pairs (i, j) of the host arrays ``h`` overlap (minimum
        image)."""
        d = h.sim.box.minimum_image(h.x[i] - h.x[j])
        return np.einsum("ij,ij->i", d, d) < (h.radius[i] + h.radius[j]) ** 2

    def listed_pairs(self):
        """(id_i, id_j): each pair of the engine's neighbour list once (a measurement)."""
        h = self.engine.host()
        rows, cols, _ = self.engine.pairs()
        return h.ids[rows], h.ids[cols]

    def contact_counts(self):
        """Number of touching neighbours of each particle (floor not counted), by id."""
        h = self.engine.host()
        rows, j, _ = self.engine.pairs()
        touch = self._touching(h, rows, j)
        counts = np.bincount(rows[touch], minlength=self.n) + np.bincount(
            j[touch], minlength=self.n
        )
        out = np.empty_like(counts)
        out[h.ids] = counts
        return out

    def contacts_of(self, particle_id: int) -> int:
        """Number of particles touching this one (the floor not counted)."""
        return self.engine.contacts_of(int(particle_id), self._touching)

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None):
        """How many particles (but ``exclude_id``) move along the unit vector ``direction``
        faster than each of ``speeds_m_per_s``: a measurement on the engine's arrays,
        without reordering them by id."""
        return self.engine.count_moving_along(direction, speeds_m_per_s, exclude_id)

    def contacts(self):
        """Touching pairs as (id_i, id_j) arrays."""
        h = self.engine.host()
        rows, j, _ = self.engine.pairs()
        touch = self._touching(h, rows, j)
        return h.ids[rows[touch]], h.ids[j[touch]]

    def contact_forces(self):
        """Every touching grain pair with its contact force; a measurement (no state change).

        Returns a dict of arrays, one row per contact: ``id_i``, ``id_j``,
        ``force_N`` (the force of j on i, (P, 3)), ``normal`` (unit vector from j to
        i), ``branch_m`` (x_i - x_j, minimum image) and ``position_m`` (the contact
        point).  The law is re-evaluated from the current positions, velocities and
        stored tangential displacements (the step's own evaluation used the
        half-step velocities, so dashpot terms can differ at O(dt)).
        """
        h = self.engine.host()
        rows, j, hist = self.engine.pairs()
        touch = self._touching(h, rows, j)
        k = np.flatnonzero(touch)
        rows, j = rows[touch], j[touch]
        force, normal = KF.listed_contact_forces(
            rows,
            j,
            h.x,
            h.v,
            h.omega,
            h.radius,
            h.mass,
            h.species,
            np.ascontiguousarray(hist[k], np.float64),
            self.box.length_x_m,
            self.box.length_z_m,
            self.model.kernel_id,
            self.params,
            self.no_attraction,
            self.dt,
        )
        d = self.box.minimum_image(h.x[rows] - h.x[j])
        dist = np.linalg.norm(d, axis=1)
        # the middle of the overlap: r_j - delta/2 from j's centre towards i
        point = (
            h.x[j]
            + d * ((h.radius[j] - 0.5 * (h.radius[rows] + h.radius[j] - dist)) / dist)[:, None]
        )
        return dict(
            id_i=h.ids[rows],
            id_j=h.ids[j],
            force_N=force,
            normal=normal,
            branch_m=d,
            position_m=point,
        )

    def diagnostics(self) -> dict:
        """Kinetic energies (J), contact counts, the largest overlaps (fractions), list
        builds and the engine's memory: the same keys on both devices."""
        h = self.engine.host()
        et, er = KF.kinetic_energy(h.v, h.omega, h.inv_mass, h.inv_inertia)
        return dict(
            step=self.step_count,
            time_s=self.time_s,
            kinetic_translational_J=float(et),
            kinetic_rotational_J=float(er),
            **self.engine.contact_stats(),
            grains_asleep=self.asleep_count,
            device=self.device,
            precision=self.precision,
        )
