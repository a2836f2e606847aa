"""The simulation: binds a state, materials and numerics to the kernels.

The step order is written once, in :meth:`Simulation.step`::

    t_f = integrator.before_forces()     # Verlet: half kick + drift (t_f = t + dt)
                                         # Adams-Bashforth: nothing  (t_f = t)
    motion(t_f)                          # driven bodies take their prescribed x, v
    neighbours: rebuild if any particle moved more than skin / 2 since the last
                build (wrap into the periodic box, sort spatially every
                ``sort_every`` steps, carry the tangential history over)
    forces: pair contacts (history advanced), floor, gravity
    integrator.after_forces()            # Verlet: half kick; AB: the whole update
    step += 1, t += dt
    every ``check_every`` steps: blow-up check (non-finite values, overlap beyond
                ``max_overlap_fraction`` of the smaller radius)

Internally particles are kept in a spatially sorted order; every public reader
returns arrays in the order of the input state (particle id).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag._malloc import keep_freed_memory
from graindrag.errors import CapacityError, ConfigError, SimulationBlowUp
from graindrag.integrators import INTEGRATORS, check_time_step
from graindrag.kernels import forces as KF
from graindrag.kernels import neighbors as KN
from graindrag.contact_models import model_named
from graindrag.materials import Material
from graindrag.state import Box, ContactHistory, State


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
    contact_model : "linear_history", "hertz_mindlin" or a model object
        The contact law and how the materials bind to it (``graindrag.contact_models``);
        ``sim.params`` holds its packed parameters, ``params[s_i, s_j, :]`` (the last
        species the floor).
    """

    def __init__(self, state: State, box: Box, materials: list[Material], dt_s: float, *,
                 floor_material: Material | None = None,
                 gravity_m_per_s2=(0.0, -STANDARD_GRAVITY_M_PER_S2, 0.0), integrator: str = "verlet",
                 skin_m: float | None = None, no_attraction: bool = False,
                 clamp_damping: str = "lammps",
                 sort_every: int = 1000, max_overlap_fraction: float = 0.5,
                 check_every: int = 100, large_radius_factor: float = 2.0,
                 allow_unstable_dt: bool = False, damping: str = "per_pair",
                 contact_model="linear_history"):
        if not isinstance(state, State):
            raise ConfigError("state", type(state).__name__, "must be a graindrag State")
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise ConfigError("dt_s", dt_s, "must be a finite number > 0")
        if integrator not in INTEGRATORS:
            raise ConfigError("integrator", integrator, f"must be one of {sorted(INTEGRATORS)}")
        g = np.asarray(gravity_m_per_s2, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ConfigError("gravity_m_per_s2", gravity_m_per_s2, "must be 3 finite numbers")
        if state.n and state.species.max() >= len(materials):
            raise ConfigError("species", int(state.species.max()),
                              f"only {len(materials)} material(s) given")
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
        self.table = (self.model.table(materials, floor_material, clamped=self._clamped)
                      if self.model.name == "linear_history" else None)
        self.dt = float(dt_s)
        self.gravity = g
        self.no_attraction = bool(no_attraction)
        self.sort_every = sort_every
        self.max_overlap_fraction = float(max_overlap_fraction)
        self.check_every = check_every
        self.step_count = 0
        self.time_s = 0.0
        self.motions = []

        n = state.n
        self.n = n
        self.x = state.position_m.copy()
        self.v = state.velocity_m_per_s.copy()
        self.omega = state.omega_rad_per_s.copy()
        self.radius = state.radius_m.copy()
        self._built_radius = state.radius_m.copy()  # by id: the most set_radius allows
        self.mass = state.mass_kg.copy()
        self.species = state.species.astype(np.int32)
        self.driven = state.driven.copy()
        self.inv_mass = np.where(self.driven, 0.0, 1.0 / self.mass)
        self.inv_inertia = np.where(self.driven, 0.0, 1.0 / state.inertia_kg_m2)
        self.ids = np.arange(n, dtype=np.int64)
        self.image = np.zeros((n, 3), dtype=np.int32)
        self.f = np.zeros((n, 3))
        self.tau = np.zeros((n, 3))
        self.floor_idx = np.zeros(0, np.int64)   # particles near the floor (compact)
        self.floor_force = np.zeros((0, 3))
        self.floor_overlap = np.zeros(0)
        self.floor_hist = np.zeros((0, 3))
        # largest overlaps since the last check: (fraction, id, partner id, step)
        self._worst_pair = self._worst_floor = (0.0, -1, -1, -1)
        self._force_step = 0

        rmin = float(self.radius.min()) if n else 1.0
        self.large = self.radius > large_radius_factor * rmin
        small = ~self.large
        self.rmax_small = float(self.radius[small].max()) if small.any() else rmin
        self.skin = 0.2 * rmin if skin_m is None else float(skin_m)
        if not (self.skin > 0 and math.isfinite(self.skin)):
            raise ConfigError("skin_m", skin_m, "must be a finite number > 0")
        cutoff = 2 * self.rmax_small + self.skin
        largest = float(self.radius.max()) if n else rmin
        for axis, length in (("length_x_m", box.length_x_m), ("length_z_m", box.length_z_m)):
            if length < 2 * (largest + self.rmax_small + self.skin) or length < 2 * cutoff:
                raise ConfigError(f"box.{axis}", length,
                                  "shorter than twice the largest contact reach "
                                  f"({2 * (largest + self.rmax_small + self.skin):.4g} m)")

        try:
            self.contact_report = self._check_time_step(integrator)
        except ConfigError:
            if not allow_unstable_dt:
                raise
            self.contact_report = {}
        if damping not in ("per_pair", "lammps_gran"):
            raise ConfigError("damping", damping, "must be 'per_pair' or 'lammps_gran'")
        self.damping = damping
        self.params = self.model.pack(materials, self.floor_material, self._mass_of_species(),
                                      damping=damping, clamped=self._clamped)

        self.nthreads = numba.get_num_threads()
        self.stats = np.zeros((self.nthreads + 1, 4))
        self.row_ptr = np.zeros(n + 1, np.int64)
        self.nbr = np.zeros(0, np.uint32)
        self.hist = np.zeros((0, 3))
        self.x_ref = self.x.astype(np.float32)
        self.last_sort_step = None
        self.n_builds = 0

        self.integrator = INTEGRATORS[integrator]()
        self.integrator.attach(self)
        self._rebuild()
        if state.history is not None:
            self._seed_history(state.history)
        self._compute_forces(update=False)

    def _seed_history(self, h: ContactHistory):
        """Give the listed pairs and floor contacts the springs of ``h`` (by id; a pair
        listed as (b, a) gets -xi of (a, b)); springs of pairs not listed are dropped."""
        rows, cols = self._listed_pairs()
        if h.pair_ids.shape[0] and rows.size:
            self.hist[:] = h.pair_springs(self.ids[rows], self.ids[cols], self.n)
        if self.box.floor and h.floor_ids.size and self.floor_idx.size:
            order = np.argsort(h.floor_ids)
            ks = h.floor_ids[order]
            fid = self.ids[self.floor_idx]
            at = np.minimum(np.searchsorted(ks, fid), ks.size - 1)
            hit = ks[at] == fid
            self.floor_hist[hit] = h.floor_xi_m[order[at[hit]]]

    # ------------------------------------------------------------------ checks
    def _check_time_step(self, integrator: str) -> dict:
        """Contact time and stability of every kind of contact present."""
        kinds = []
        free = ~self.driven
        species_free = np.unique(self.species[free])
        m_min = {int(a): float(self.mass[free & (self.species == a)].min()) for a in species_free}
        r_min = {int(a): float(self.radius[free & (self.species == a)].min())
                 for a in species_free}
        driven = np.unique(self.species[self.driven])
        r_driven = {int(d): float(self.radius[self.driven & (self.species == d)].min())
                    for d in driven}
        params = self.model.pack(self.materials, self.floor_material, {},
                                 damping="per_pair", clamped=self._clamped)
        for a in species_free:
            count = {int(b): int(np.count_nonzero(free & (self.species == b))) for b in species_free}
            partners = [(f"species {a}-{b}", b, 1.0 / m_min[b], r_min[b]) for b in species_free
                        if b > a or (b == a and count[int(a)] > 1)]
            if self.box.floor:
                partners.append((f"species {a}-floor", self.floor_species, 0.0, None))
            partners += [(f"species {a}-driven species {d}", int(d), 0.0, r_driven[int(d)])
                         for d in driven]
            for label, b, inv_mb, rb in partners:
                kinds += self.model.modes(label, params[a, b], 1.0 / m_min[a], inv_mb,
                                          r_min[a], rb)
        if self.model.name == "hertz_mindlin":
            self.model.check_rayleigh([self.materials[a] for a in species_free],
                                      float(self.radius[free].min()), self.dt)
        return check_time_step(self.dt, integrator, kinds)

    def _mass_of_species(self) -> dict:
        """{species: the mass all its particles share} for the species that have one."""
        out = {}
        for a in range(len(self.materials)):
            ms = self.mass[self.species == a]
            if ms.size and np.all(ms == ms[0]):
                out[a] = float(ms[0])
        return out

    # ------------------------------------------------------------- neighbours
    def _grid(self, ymin=None, ymax=None):
        """Cells of at least the cutoff, over the particles' y range (from the host's
        positions unless given): (y0, cx, cy, cz, ncx, ncy, ncz)."""
        cutoff = 2 * self.rmax_small + self.skin
        lx, lz = self.box.length_x_m, self.box.length_z_m
        ncx = max(1, int(lx // cutoff))
        ncz = max(1, int(lz // cutoff))
        if ymin is None and self.n:
            ymin, ymax = float(self.x[:, 1].min()), float(self.x[:, 1].max())
        y0 = ymin - cutoff if self.n else 0.0
        y1 = ymax + cutoff if self.n else 1.0
        cy = cutoff
        ncy = max(1, int((y1 - y0) // cy) + 1)
        limit = 4 * self.n + 1000
        if ncx * ncy * ncz > limit:  # a few particles far up: coarser in y
            ncy = max(1, limit // (ncx * ncz))
            cy = (y1 - y0) / ncy * (1 + 1e-12)
        return y0, lx / ncx, cy, lz / ncz, ncx, ncy, ncz

    def _permute(self, perm):
        for name in ("x", "v", "omega", "radius", "mass", "species", "driven", "inv_mass",
                     "inv_inertia", "ids", "image", "f", "tau", "large"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[perm]))
        self.integrator.permute(perm)
        self._inv = None

    def _rebuild(self):
        lx, lz = self.box.length_x_m, self.box.length_z_m
        KN.wrap_periodic(self.x, self.image, lx, lz)
        y0, cx, cy, cz, ncx, ncy, ncz = self._grid()
        cell_start, cell_atoms, _ = KN.bin_particles(self.x, self.large, y0, cx, cy, cz,
                                                     ncx, ncy, ncz)
        old_of_new = np.arange(self.n, dtype=np.int64)
        new_floor_of_old = self.floor_idx
        sorted_now = False
        if self.last_sort_step is None or self.step_count - self.last_sort_step >= self.sort_every:
            # cell order (layer by layer in y, then z, then x): a row's partners lie in
            # the same and the next layer, a few monotonic streams through memory that
            # the hardware prefetcher follows (measured 15-20 % faster pair loop at
            # 141k-505k grains than 4 x 4-cell columns, and faster than Morton order)
            old_of_new = np.concatenate([cell_atoms, np.flatnonzero(self.large)])
            self._permute(old_of_new)
            new_of_old = np.empty(self.n, np.int64)
            new_of_old[old_of_new] = np.arange(self.n)
            new_floor_of_old = new_of_old[self.floor_idx]
            cell_start, cell_atoms, _ = KN.bin_particles(self.x, self.large, y0, cx, cy, cz,
                                                         ncx, ncy, ncz)
            self.last_sort_step = self.step_count
            sorted_now = True
        self._rebuild_floor_list(new_floor_of_old)
        large_ids = np.flatnonzero(self.large).astype(np.int64)
        args = (self.x, self.radius, self.large, large_ids, cell_start, cell_atoms,
                y0, cx, cy, cz, ncx, ncy, ncz, lx, lz, self.skin, self.rmax_small)
        old = (old_of_new, self.row_ptr, self.nbr, self.hist)
        row_touch = np.empty(self.n, np.int32)
        # rows sized from the last list (the first build: FIRST_ROW_GUESS partners a
        # row); a chunk that ran out of room is scanned again with twice the slack.  One
        # builder for every build: a run compiles no second (count, then fill) path.
        guess = None if self.n_builds else self.FIRST_ROW_GUESS
        slack = 1.1
        built = self._build_one_pass(args, old, row_touch, sorted_now, slack, guess)
        while built is None:
            slack *= 2.0
            if slack > 1e4:
                raise CapacityError("neighbour list: a thread's rows outgrew 1e4 x their "
                                    "estimate")
            built = self._build_one_pass(args, old, row_touch, sorted_now, slack, guess)
        self.row_ptr, self.nbr, self.hist = built
        if self.x_ref.shape == self.x.shape:  # enough to measure displacements of skin/2
            np.copyto(self.x_ref, self.x, casting="same_kind")
        else:
            self.x_ref = self.x.astype(np.float32)
        self._split_rows(row_touch)
        self.coord_scale = float(max(self.x.max(), -self.x.min())) if self.n else 0.0
        self.n_builds += 1

    # a touching pair costs the pair loop about 4 times a listed pair apart (the
    # law against the distance test; measured on settled and pouring beds)
    TOUCH_WEIGHT = 3

    def _split_rows(self, row_touch):
        """The small particles' rows (the large ones come last) in one chunk per thread of
        about equal cost, a row costing its listed pairs + TOUCH_WEIGHT x its touching
        ones: in cell order the dense bottom of a bed has more touching pairs per listed
        pair than its loose top."""
        n_small = self.n - int(np.count_nonzero(self.large))
        if self.large[:n_small].any():
            raise RuntimeError("internal order: large particles must follow the small ones")
        cost = np.zeros(n_small + 1, np.int64)
        np.cumsum(np.diff(self.row_ptr[:n_small + 1]) + self.TOUCH_WEIGHT
                  * row_touch[:n_small].astype(np.int64), out=cost[1:])
        targets = np.linspace(0, cost[-1], self.nthreads + 1)
        chunk = np.searchsorted(cost, targets, side="left").astype(np.int64)
        chunk[0], chunk[-1] = 0, n_small
        self.chunk_rows = np.maximum.accumulate(chunk)
        self._size_spills()

    def _size_spills(self):
        """Spill windows of the chunks for the current list (see ``kernels.forces``)."""
        self.spill_len = KF.spill_lengths(self.chunk_rows, self.row_ptr, self.nbr)
        w = int(self.spill_len.sum(axis=1).max()) if self.spill_len.size else 0
        nchunk = self.chunk_rows.shape[0] - 1
        if getattr(self, "spill_f", None) is None or self.spill_f.shape[:2] != (nchunk, w):
            self.spill_f = np.zeros((nchunk, w, 3))
            self.spill_t = np.zeros((nchunk, w, 3))

    # partners expected per row at the first build (a dense packing of equal spheres
    # lists ~6 per row of a half list with a skin of 0.1 d; large bodies fit in the
    # 256 spare slots of a chunk or trigger a rescan)
    FIRST_ROW_GUESS = 8

    def _build_one_pass(self, args, old, row_touch, sorted_now=True, slack=1.1, per_row=None):
        """Neighbour list in one scan, each thread's rows written into room sized from
        the last list, then moved to their place with their histories; None if some
        room was too small.

        Each particle is expected to have as many partners as its row had in the last
        list (``old[0]`` maps new indices to old ones); the threads' row ranges split
        that estimate evenly (in cell order the dense bottom of a bed and its sparse
        top have very different rows), and each gets ``slack`` x its estimate (10 %
        more by default) and 256 slots (as many more as the slack); ``per_row``: that many partners for every row
        instead (no last list)."""
        n, t = self.n, self.nthreads
        if per_row is not None:
            est = np.arange(n + 1, dtype=np.int64) * int(per_row)
        elif sorted_now:
            est = np.zeros(n + 1, np.int64)
            np.cumsum(np.diff(self.row_ptr)[old[0]], out=est[1:])
        else:  # same order as the last list
            est = self.row_ptr
        chunk_rows = np.searchsorted(est, np.linspace(0, est[-1], t + 1)).astype(np.int64)
        chunk_rows[0], chunk_rows[-1] = 0, n
        chunk_rows = np.maximum.accumulate(chunk_rows)
        room = (slack * np.diff(est[chunk_rows])).astype(np.int64) + int(256 * slack / 1.1)
        base = np.concatenate([[0], np.cumsum(room)])
        scratch = np.empty(int(base[-1]), np.uint32)
        row_len = np.empty(n, np.int64)
        used = KN.scan_neighbors_chunked(chunk_rows, base, row_len, scratch, *args)
        if np.any(used >= room):  # the last slot of a room is the kernel's scratch
            return None
        row_ptr = np.zeros(n + 1, np.int64)
        np.cumsum(row_len, out=row_ptr[1:])
        nnz = int(row_ptr[-1])
        nbr = np.empty(nnz, np.uint32)
        hist = np.empty((nnz, 3))
        KN.place_rows(chunk_rows, base, row_ptr, scratch, nbr, hist, row_touch, self.x,
                      self.radius, self.box.length_x_m, self.box.length_z_m, *old)
        return row_ptr, nbr, hist

    def _rebuild_floor_list(self, old_slots_new_index):
        """List the free particles within r + skin of the floor; carry their histories."""
        if not self.box.floor:
            return
        near = np.flatnonzero((self.x[:, 1] < self.radius + self.skin) & (self.inv_mass > 0))
        slot = np.full(self.n, -1, np.int32)
        slot[old_slots_new_index] = np.arange(old_slots_new_index.shape[0], dtype=np.int32)
        s = slot[near]
        hist = np.zeros((near.shape[0], 3))
        hist[s >= 0] = self.floor_hist[s[s >= 0]]
        self.floor_idx, self.floor_hist = near, hist
        self.floor_force = np.zeros((near.shape[0], 3))
        self.floor_overlap = np.zeros(near.shape[0])

    def _neighbours_due(self) -> bool:
        d2 = KN.max_displacement_sq(self.x, self.x_ref, self.nthreads)
        # x_ref is float32: allow for its rounding (relative 6e-8 of the coordinates)
        margin = 1.2e-7 * self.coord_scale
        return d2 > (0.5 * self.skin - margin) ** 2

    # ----------------------------------------------------------------- forces
    def _compute_forces(self, update: bool):
        g = self.gravity
        model = self.model.kernel_id
        KF.pair_forces(self.x, self.v, self.omega, self.radius, self.mass, self.species,
                       self.inv_mass, self.row_ptr, self.nbr, self.hist, self.chunk_rows,
                       self.box.length_x_m, self.box.length_z_m, model, self.params,
                       self.no_attraction, self.dt, update,
                       g[0], g[1], g[2], self.f, self.tau, self.spill_f, self.spill_t,
                       self.spill_len, self.stats)
        if self.floor_idx.shape[0]:
            KF.floor_forces(self.floor_idx, self.f, self.tau, self.x, self.v, self.omega,
                            self.radius, self.mass, self.species, self.floor_species,
                            model, self.params, self.no_attraction,
                            self.floor_hist, self.dt, update, self.floor_force,
                            self.floor_overlap)
        if update:
            self._track_overlaps()

    def _track_overlaps(self):
        """Keep the largest grain and floor overlaps since the last blow-up check, with
        their particle ids (a few array reads a step; the check sees every step's worst,
        not only the last step's)."""
        s = self.stats
        c = int(np.argmax(s[:, 1]))
        if s[c, 1] > self._worst_pair[0]:
            self._worst_pair = (float(s[c, 1]), int(self.ids[int(s[c, 2])]),
                                int(self.ids[int(s[c, 3])]), self._force_step)
        if self.floor_overlap.size:
            k = int(np.argmax(self.floor_overlap))
            if self.floor_overlap[k] > self._worst_floor[0]:
                self._worst_floor = (float(self.floor_overlap[k]),
                                     int(self.ids[self.floor_idx[k]]), -1, self._force_step)

    # ------------------------------------------------------------------- step
    def prescribe(self, particle_ids, motion):
        """Drive particles: ``motion(t_s) -> (position_m (k, 3), velocity_m_per_s (k, 3))``.

        The particles must be ``driven`` in the state.  Called at every step with
        the time at which forces are evaluated.
        """
        ids = np.atleast_1d(np.asarray(particle_ids, dtype=np.int64))
        inv = self._index_of()
        if not np.all(self.driven[inv[ids]]):
            raise ConfigError("particle_ids", ids.tolist(), "only driven particles can be prescribed")
        self.motions.append((ids, motion))

    def _apply_motions(self, t):
        if not self.motions:
            return
        inv = self._index_of()
        shift = np.array([self.box.length_x_m, 0.0, self.box.length_z_m])
        for ids, motion in self.motions:
            pos, vel = motion(t)
            k = inv[ids]
            # the prescribed (unwrapped) position in the frame of the last build: the
            # image count is the one that build gave, so the body moves continuously
            # like a free particle and only a rebuild wraps it (writing it unwrapped
            # with image 0 made every step after a crossing of x = L a rebuild)
            self.x[k] = np.asarray(pos, np.float64) - self.image[k] * shift
            self.v[k] = vel

    def step(self):
        """Advance one time step (the one place that knows the order)."""
        dt = self.dt
        offset = self.integrator.before_forces(dt)
        t_f = self.time_s + offset
        self._force_step = self.step_count + (1 if offset > 0 else 0)  # the forces' time
        self._apply_motions(t_f)
        if self._neighbours_due():
            self._rebuild()
        self._compute_forces(update=True)
        self.integrator.after_forces(dt)
        self.step_count += 1
        self.time_s = self.step_count * dt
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
        resistance in Eqns 3.1-3.5) would otherwise keep their speed for ever."""
        free = self.inv_mass > 0
        self.v[free] = 0.0
        self.omega[free] = 0.0

    def set_radius(self, particle_id: int, radius_m: float):
        """Change a driven body's radius (an intruder growing in place), not above the
        radius it was built with (which sized the neighbour search); the neighbour list is
        rebuilt at once."""
        k = int(self._index_of()[particle_id])
        if not self.driven[k]:
            raise ConfigError("particle_id", particle_id, "only a driven body can change size")
        top = float(self._built_radius[particle_id])
        if not (0 < radius_m <= top * (1 + 1e-12)):
            raise ConfigError("radius_m", radius_m, f"must be in (0, {top:g}] (the radius the "
                              "engine was built with)")
        self.radius[k] = float(radius_m)
        self._rebuild()

    def check(self):
        """Raise :class:`SimulationBlowUp` on non-finite values or a runaway overlap."""
        bad = KF.first_nonfinite(self.x, self.v)
        if bad >= 0:
            raise SimulationBlowUp(self.step_count, int(self.ids[bad]),
                                   "non-finite position or velocity")
        (worst, i, j, at), (fworst, fi, _, fat) = self._worst_pair, self._worst_floor
        self._worst_pair = self._worst_floor = (0.0, -1, -1, -1)
        if worst > self.max_overlap_fraction:
            raise SimulationBlowUp(at, i, f"overlap {worst:.3g} of the smaller radius with "
                                   f"particle {j} exceeds max_overlap_fraction "
                                   f"{self.max_overlap_fraction}")
        if fworst > self.max_overlap_fraction:
            raise SimulationBlowUp(fat, fi, f"floor overlap {fworst:.3g} of the radius "
                                   f"exceeds max_overlap_fraction {self.max_overlap_fraction}")

    # ------------------------------------------------------------ checkpoint
    _SAVED_ARRAYS = ("x", "v", "omega", "radius", "mass", "species", "driven", "inv_mass",
                     "inv_inertia", "ids", "image", "f", "tau", "floor_idx", "floor_force",
                     "floor_overlap", "floor_hist", "large", "row_ptr", "nbr", "hist", "x_ref",
                     "chunk_rows", "stats")
    _SAVED_SCALARS = ("step_count", "time_s", "last_sort_step", "n_builds", "coord_scale")

    def checkpoint(self) -> dict:
        """Everything needed to continue bit for bit (copies): arrays and counters.

        The neighbour list and its histories are saved as they are, so that the
        continued run sums forces in the same order as an uninterrupted one.
        Prescribed motions are functions: the caller prescribes them again.
        """
        out = {f"sim_{k}": np.array(getattr(self, k)) for k in self._SAVED_ARRAYS}
        out["sim_scalars"] = np.array([np.nan if getattr(self, k) is None else getattr(self, k)
                                       for k in self._SAVED_SCALARS], dtype=np.float64)
        out.update({f"integrator_{k}": np.array(v) for k, v in self.integrator.saved().items()})
        out["sim_worst"] = np.array([self._worst_pair, self._worst_floor], dtype=np.float64)
        return out

    def restore(self, saved: dict):
        """Continue from :meth:`checkpoint` output (same particles, materials, numerics)."""
        for k in self._SAVED_ARRAYS:
            setattr(self, k, np.array(saved[f"sim_{k}"]))
        for k, v in zip(self._SAVED_SCALARS, saved["sim_scalars"]):
            if k in ("step_count", "n_builds"):
                v = int(v)
            elif k == "last_sort_step":
                v = None if np.isnan(v) else int(v)
            else:
                v = float(v)
            setattr(self, k, v)
        self.integrator.restore({k[len("integrator_"):]: v for k, v in saved.items()
                                 if k.startswith("integrator_")})
        if "sim_worst" in saved:  # the overlaps seen since the last check
            (a, b) = np.asarray(saved["sim_worst"])
            self._worst_pair = (float(a[0]), int(a[1]), int(a[2]), int(a[3]))
            self._worst_floor = (float(b[0]), int(b[1]), int(b[2]), int(b[3]))
        # the saved split is kept (another thread count then sums in the same order)
        self._size_spills()
        if self.stats.shape[0] != self.chunk_rows.shape[0]:
            self.stats = np.zeros((self.chunk_rows.shape[0], 4))
        self._inv = None

    # ---------------------------------------------------------------- readers
    def _index_of(self):
        """Internal index of each particle id (cached until the next re-sort)."""
        if getattr(self, "_inv", None) is None:
            inv = np.empty(self.n, np.int64)
            inv[self.ids] = np.arange(self.n)
            self._inv = inv
        return self._inv

    def _by_id(self, arr):
        out = np.empty_like(arr)
        out[self.ids] = arr
        return out

    # per-particle properties by id (copies), for measurements outside the engine
    @property
    def radius_m(self):
        return self._by_id(self.radius)

    @property
    def mass_kg(self):
        return self._by_id(self.mass)

    @property
    def species_by_id(self):
        return self._by_id(self.species)

    @property
    def driven_by_id(self):
        return self._by_id(self.driven)

    def particle(self, particle_id: int) -> dict:
        """One particle's unwrapped position, velocity, force and torque (copies), without
        reordering the whole state as the array readers do."""
        i = int(self._index_of()[particle_id])
        lx, lz = self.box.length_x_m, self.box.length_z_m
        return dict(position_m=self.x[i] + self.image[i] * np.array([lx, 0.0, lz]),
                    velocity_m_per_s=self.v[i].copy(), force_N=self.f[i].copy(),
                    torque_N_m=self.tau[i].copy())

    @property
    def position_m(self):
        """Positions wrapped into the periodic box, by particle id (a copy)."""
        return self._by_id(self.x)

    @property
    def unwrapped_position_m(self):
        lx, lz = self.box.length_x_m, self.box.length_z_m
        return self._by_id(self.x + self.image * np.array([lx, 0.0, lz]))

    @property
    def velocity_m_per_s(self):
        return self._by_id(self.v)

    @property
    def omega_rad_per_s(self):
        return self._by_id(self.omega)

    @property
    def force_N(self):
        """Total force on each particle (contacts + floor + gravity; no gravity on driven)."""
        return self._by_id(self.f)

    @property
    def torque_N_m(self):
        return self._by_id(self.tau)

    @property
    def floor_force_N(self):
        """Force of the floor on each particle, by particle id."""
        full = np.zeros((self.n, 3))
        full[self.floor_idx] = self.floor_force
        return self._by_id(full)

    @property
    def state(self) -> State:
        """A copy of the current state, in particle-id order, with its contact history
        (a Simulation built from it continues with the same tangential springs)."""
        return State(self.position_m, self.velocity_m_per_s, self.omega_rad_per_s,
                     self._by_id(self.radius), self._by_id(self.mass), self._by_id(self.species),
                     self._by_id(self.driven), self.contact_history())

    def contact_history(self) -> ContactHistory:
        """The non-zero tangential springs of the grain pairs and floor contacts, by id
        (copies; a measurement)."""
        rows, cols = self._listed_pairs()
        nz = np.any(self.hist != 0.0, axis=1)
        fz = np.any(self.floor_hist != 0.0, axis=1)
        return ContactHistory(np.stack([self.ids[rows[nz]], self.ids[cols[nz]]], axis=1),
                              self.hist[nz].copy(), self.ids[self.floor_idx[fz]],
                              self.floor_hist[fz].copy())

    def _touching(self, i, j):
        """Which of the index pairs (i, j) overlap (minimum image)."""
        d = self.x[i] - self.x[j]
        d[:, 0] -= self.box.length_x_m * np.round(d[:, 0] / self.box.length_x_m)
        d[:, 2] -= self.box.length_z_m * np.round(d[:, 2] / self.box.length_z_m)
        return np.einsum("ij,ij->i", d, d) < (self.radius[i] + self.radius[j]) ** 2

    def _listed_pairs(self):
        return np.repeat(np.arange(self.n), np.diff(self.row_ptr)), self.nbr.astype(np.int64)

    def contact_counts(self):
        """Number of touching neighbours of each particle (floor not counted), by id."""
        rows, j = self._listed_pairs()
        touch = self._touching(rows, j)
        counts = np.bincount(rows[touch], minlength=self.n) + np.bincount(j[touch],
                                                                          minlength=self.n)
        return self._by_id(counts)

    def contacts_of(self, particle_id: int) -> int:
        """Number of particles touching this one (the floor not counted).

        A large particle (an intruder) holds all its pairs in its own row, but for
        those with other large particles of lower index: only those rows are read.
        """
        i = int(self._index_of()[particle_id])
        own = self.nbr[self.row_ptr[i]:self.row_ptr[i + 1]].astype(np.int64)
        if self.large[i]:
            others = [q for q in np.flatnonzero(self.large)
                      if q != i and np.any(self.nbr[self.row_ptr[q]:self.row_ptr[q + 1]] == i)]
            j = np.concatenate([own, np.asarray(others, np.int64)])
        else:
            ks = np.flatnonzero(self.nbr == i)
            j = np.concatenate([own, np.searchsorted(self.row_ptr, ks, side="right") - 1])
        return int(np.count_nonzero(self._touching(np.full(j.shape, i), j)))

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None):
        """How many particles (but ``exclude_id``) move along the unit vector ``direction``
        faster than each of ``speeds_m_per_s``: a measurement on the internal arrays,
        without reordering them by id."""
        e = np.asarray(direction, np.float64)
        skip = -1 if exclude_id is None else int(self._index_of()[exclude_id])
        return KF.count_faster_along(self.v, e[0], e[1], e[2],
                                     np.asarray(speeds_m_per_s, np.float64), skip)

    def contacts(self):
        """Touching pairs as (id_i, id_j) arrays."""
        rows, j = self._listed_pairs()
        touch = self._touching(rows, j)
        return self.ids[rows[touch]], self.ids[j[touch]]

    def contact_forces(self):
        """Every touching grain pair with its contact force; a measurement (no state change).

        Returns a dict of arrays, one row per contact: ``id_i``, ``id_j``,
        ``force_N`` (the force of j on i, (P, 3)), ``normal`` (unit vector from j to
        i), ``branch_m`` (x_i - x_j, minimum image) and ``position_m`` (the contact
        point).  The law is re-evaluated from the current positions, velocities and
        stored tangential displacements (the step's own evaluation used the
        half-step velocities, so dashpot terms can differ at O(dt)).
        """
        rows, j = self._listed_pairs()
        touch = self._touching(rows, j)
        k = np.flatnonzero(touch)
        rows, j = rows[touch], j[touch]
        force, normal = KF.listed_contact_forces(
            rows, j, self.x, self.v, self.omega, self.radius, self.mass, self.species,
            np.ascontiguousarray(self.hist[k]), self.box.length_x_m, self.box.length_z_m,
            self.model.kernel_id, self.params, self.no_attraction, self.dt)
        d = self.x[rows] - self.x[j]
        d[:, 0] -= self.box.length_x_m * np.round(d[:, 0] / self.box.length_x_m)
        d[:, 2] -= self.box.length_z_m * np.round(d[:, 2] / self.box.length_z_m)
        dist = np.linalg.norm(d, axis=1)
        # the middle of the overlap: r_j - delta/2 from j's centre towards i
        point = self.x[j] + d * ((self.radius[j] - 0.5 * (self.radius[rows] + self.radius[j]
                                                          - dist)) / dist)[:, None]
        return dict(id_i=self.ids[rows], id_j=self.ids[j], force_N=force, normal=normal,
                    branch_m=d, position_m=point)

    def diagnostics(self) -> dict:
        """Kinetic energies (J), contact counts and the largest overlaps (fractions)."""
        et, er = KF.kinetic_energy(self.v, self.omega, self.inv_mass, self.inv_inertia)
        return dict(
            step=self.step_count, time_s=self.time_s,
            kinetic_translational_J=float(et), kinetic_rotational_J=float(er),
            contacts=int(self.stats[:, 0].sum()),
            floor_contacts=int(np.count_nonzero(self.floor_overlap)),
            max_overlap_fraction=float(self.stats[:, 1].max()) if self.n else 0.0,
            max_floor_overlap_fraction=(float(self.floor_overlap.max())
                                        if self.floor_overlap.size else 0.0),
            neighbour_builds=self.n_builds,
            pairs_listed=int(self.row_ptr[-1]),
        )
