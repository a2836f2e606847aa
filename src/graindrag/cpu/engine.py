"""The CPU engine: the particles' arrays, in a spatially sorted order, and the parts that
act on them: a neighbour list (``cpu.neighbour_list``), the force kernels
(``kernels.forces``, Numba threads) and an integrator (``graindrag.integrators``).

It is the backend a :class:`graindrag.Simulation` holds for ``device="cpu"``; the
Simulation keeps the step order, the prescribed motions, the checks of its input and
the public readers.  The engine's protocol (the CUDA engine, ``cuda.engine``, has the
same one): ``set_bodies``, ``neighbours_due``, ``rebuild``, ``compute_forces``,
``check``, ``stop_grains``, ``set_radius``, ``set_free``, ``set_velocity``,
``add_forces``, ``seed_history``, ``host()`` (the arrays in
the engine's index order, with ``ids``), ``pairs()``, ``particle``,
``count_moving_along``, ``contacts_of``, ``contact_history``, ``contact_stats``,
``exact_state`` / ``restore_exact`` (bit-for-bit continuation on the same engine) and
``set_forces``.
"""

from __future__ import annotations

import numba
import numpy as np

from graindrag.cpu.neighbour_list import NeighbourList
from graindrag.errors import SimulationBlowUp
from graindrag.gas import LAWS
from graindrag.integrators import INTEGRATORS
from graindrag.kernels import forces as KF
from graindrag.kernels import gas as KG
from graindrag.kernels import sleep as KS
from graindrag.sleep import SleepThresholds
from graindrag.state import ContactHistory


def particle_arrays(state) -> dict:
    """The per-particle arrays an engine holds, from a State (copies, index = id): x, v,
    omega, radius, mass, species, driven, inv_mass and inv_inertia (0 for driven bodies),
    ids, image, f, tau.  Both engines start from them."""
    n = state.n
    driven = state.driven.copy()
    return dict(
        x=state.position_m.copy(),
        v=state.velocity_m_per_s.copy(),
        omega=state.omega_rad_per_s.copy(),
        radius=state.radius_m.copy(),
        mass=state.mass_kg.copy(),
        species=state.species.astype(np.int32),
        driven=driven,
        inv_mass=np.where(driven, 0.0, 1.0 / state.mass_kg),
        inv_inertia=np.where(driven, 0.0, 1.0 / state.inertia_kg_m2),
        ids=np.arange(n, dtype=np.int64),
        image=np.zeros((n, 3), dtype=np.int32),
        f=np.zeros((n, 3)),
        tau=np.zeros((n, 3)),
    )


def uniform_species(species, large) -> int:
    """The one species of every small particle (the rows ``kernels.forces.pair_forces``
    may run with one set of constants), or -1 where they have several or there are none."""
    small = species[~np.asarray(large, bool)]
    if small.size == 0 or np.any(small != small[0]):
        return -1
    return int(small[0])


class CpuEngine:
    """The particles of a Simulation on the CPU (index order: cell order, large bodies
    last; ``ids[k]`` is the particle id at index k)."""

    device = "cpu"
    precision = "double"
    # the engine's own arrays a checkpoint saves, then its neighbour list's
    _SAVED_ARRAYS = (
        "x",
        "v",
        "omega",
        "radius",
        "mass",
        "species",
        "driven",
        "inv_mass",
        "inv_inertia",
        "ids",
        "image",
        "f",
        "tau",
        "large",
        "stats",
    )
    _PERMUTED = (
        "x",
        "v",
        "omega",
        "radius",
        "mass",
        "species",
        "driven",
        "inv_mass",
        "inv_inertia",
        "ids",
        "image",
        "f",
        "tau",
        "large",
    )
    # sleeping grains (``graindrag.sleep``): the thresholds, or None (sleep off); with
    # them, per grain, the arrays below (``kernels.sleep``), permuted and saved with the
    # others
    sleep = None
    _SLEEP_ARRAYS = ("asleep", "calm", "f_frozen", "tau_frozen")

    def __init__(self, sim, state, integrator: str, *, large, rmax_small, sort_every):
        self.sim = sim  # the configuration it runs: box, dt, model, params, gravity
        n = state.n
        self.n = n
        self.__dict__.update(particle_arrays(state))
        self.set_holds([], np.zeros((0, 3)))  # no translation held (set_holds)
        self.large = np.asarray(large, bool).copy()
        self._uniform = uniform_species(self.species, self.large)
        self.nthreads = numba.get_num_threads()
        self.stats = np.zeros((self.nthreads + 1, 4))
        # largest overlaps since the last check: (fraction, id, partner id, step)
        self._worst_pair = self._worst_floor = (0.0, -1, -1, -1)
        self._inv = None
        self.neighbours = NeighbourList(
            n, sim.box, sim.skin, rmax_small, self.nthreads, sort_every, sim.model.history_width
        )
        self.integrator = INTEGRATORS[integrator]()
        self.integrator.attach(self)

    # ------------------------------------------------------------ step parts
    def permute(self, perm):
        """Put the particles in the order ``perm`` (new index -> old index)."""
        for name in self._PERMUTED + (self._SLEEP_ARRAYS if self.sleep is not None else ()):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[perm]))
        if getattr(self, "gas_force", None) is not None:
            self.gas_force = np.ascontiguousarray(self.gas_force[perm])
        self.integrator.permute(perm)
        self._inv = None

    def set_bodies(self, ids, pos, vel):
        """Driven bodies at their prescribed unwrapped positions and velocities."""
        k = self.index_of()[ids]
        shift = np.array([self.sim.box.length_x_m, 0.0, self.sim.box.length_z_m])
        # the prescribed (unwrapped) position in the frame of the last build: the
        # image count is the one that build gave, so the body moves continuously
        # like a free particle and only a rebuild wraps it (writing it unwrapped
        # with image 0 made every step after a crossing of x = L a rebuild)
        self.x[k] = np.asarray(pos, np.float64) - self.image[k] * shift
        self.v[k] = vel

    def neighbours_due(self) -> bool:
        return self.neighbours.due(self.x)

    def rebuild(self):
        self.neighbours.rebuild(self, self.sim.step_count)
        if self.sleep is not None:
            self._transpose()
            self._mark_rows(split=True)

    def compute_forces(self, update: bool, step: int):
        s, nl = self.sim, self.neighbours
        g = s.gravity
        model = s.model.kernel_id
        if self.sleep is not None:
            KF.pair_forces_sleeping(
                self.x,
                self.v,
                self.omega,
                self.radius,
                self.mass,
                self.species,
                self.inv_mass,
                nl.row_ptr,
                nl.nbr,
                nl.hist,
                nl.chunk_rows,
                s.box.length_x_m,
                s.box.length_z_m,
                model,
                s.params,
                s.no_attraction,
                s.dt,
                update,
                g[0],
                g[1],
                g[2],
                self.f,
                self.tau,
                nl.spill_f,
                nl.spill_t,
                nl.spill_len,
                self.stats,
                self._uniform,
                self.asleep,
                self.row_skip,
                self.wake,
                self.f_frozen,
                self.tau_frozen,
            )
        else:
            KF.pair_forces(
                self.x,
                self.v,
                self.omega,
                self.radius,
                self.mass,
                self.species,
                self.inv_mass,
                nl.row_ptr,
                nl.nbr,
                nl.hist,
                nl.chunk_rows,
                s.box.length_x_m,
                s.box.length_z_m,
                model,
                s.params,
                s.no_attraction,
                s.dt,
                update,
                g[0],
                g[1],
                g[2],
                self.f,
                self.tau,
                nl.spill_f,
                nl.spill_t,
                nl.spill_len,
                self.stats,
                self._uniform,
            )
        if nl.floor_idx.shape[0]:
            KF.floor_forces(
                nl.floor_idx,
                self.f,
                self.tau,
                self.x,
                self.v,
                self.omega,
                self.radius,
                self.mass,
                self.species,
                s.floor_species,
                model,
                s.params,
                s.no_attraction,
                nl.floor_hist,
                s.dt,
                update,
                nl.floor_force,
                nl.floor_overlap,
                *s.floor_state,
            )
        if update:
            self._track_overlaps(step)

    def add_gas_forces(self, gas, grid, u_m_per_s):
        """Add the gas flow's force on every free grain (``kernels.gas``), its voidage
        from this step's positions; kept per particle in ``gas_force``."""
        if getattr(self, "gas_force", None) is None or self.gas_force.shape[0] != self.n:
            self.gas_force = np.zeros((self.n, 3))
        skip = self.inv_mass == 0.0
        grid.update(self.x, self.radius, skip)
        g = self.sim.gravity
        KG.gas_forces(
            self.x,
            self.v,
            self.radius,
            self.mass,
            self.inv_mass,
            self.f,
            *grid.args(),
            LAWS[gas.drag_law],
            float(u_m_per_s),
            gas.density_kg_per_m3,
            gas.viscosity_pa_s,
            g[0],
            g[1],
            g[2],
            self.gas_force,
        )

    def _track_overlaps(self, step):
        """Keep the largest grain and floor overlaps since the last blow-up check, with
        their particle ids (a few array reads a step; the check sees every step's worst,
        not only the last step's)."""
        s = self.stats
        c = int(np.argmax(s[:, 1]))
        if s[c, 1] > self._worst_pair[0]:
            self._worst_pair = (
                float(s[c, 1]),
                int(self.ids[int(s[c, 2])]),
                int(self.ids[int(s[c, 3])]),
                step,
            )
        fo = self.neighbours.floor_overlap
        if fo.size:
            k = int(np.argmax(fo))
            if fo[k] > self._worst_floor[0]:
                self._worst_floor = (
                    float(fo[k]),
                    int(self.ids[self.neighbours.floor_idx[k]]),
                    -1,
                    step,
                )

    def check(self, step: int, max_overlap_fraction: float):
        """Raise :class:`SimulationBlowUp` on non-finite values or a runaway overlap."""
        bad = KF.first_nonfinite(self.x, self.v)
        if bad >= 0:
            raise SimulationBlowUp(step, int(self.ids[bad]), "non-finite position or velocity")
        if self.sleep is not None:
            self.check_sleep_state()
        (worst, i, j, at), (fworst, fi, _, fat) = self._worst_pair, self._worst_floor
        self._worst_pair = self._worst_floor = (0.0, -1, -1, -1)
        if worst > max_overlap_fraction:
            raise SimulationBlowUp(
                at,
                i,
                f"overlap {worst:.3g} of the smaller radius with "
                f"particle {j} exceeds max_overlap_fraction "
                f"{max_overlap_fraction}",
            )
        if fworst > max_overlap_fraction:
            raise SimulationBlowUp(
                fat,
                fi,
                f"floor overlap {fworst:.3g} of the radius "
                f"exceeds max_overlap_fraction {max_overlap_fraction}",
            )

    # -------------------------------------------------------- state changes
    def stop_grains(self, skip_ids=()):
        free = self.inv_mass > 0
        if len(skip_ids):
            free[self.index_of()[np.asarray(skip_ids, np.int64)]] = False
        self.v[free] = 0.0
        self.omega[free] = 0.0

    def set_free(self, ids, inv_mass, inv_inertia):
        """Bodies (by id) integrated from now on with these inverse masses and inertias
        (a released body; inv_inertia 0 holds its rotation)."""
        k = self.index_of()[np.asarray(ids, np.int64)]
        self.inv_mass[k] = inv_mass
        self.inv_inertia[k] = inv_inertia
        self.driven[k] = False

    def set_velocity(self, ids, vel):
        self.v[self.index_of()[np.asarray(ids, np.int64)]] = vel

    def add_forces(self, ids, forces):
        """Add forces (k, 3) to the bodies ``ids`` (applied forces, after the contacts)."""
        self.f[self.index_of()[np.asarray(ids, np.int64)]] += forces

    def set_holds(self, ids, mask, hold=None):
        """Bodies (by id) whose translation is held along the axes of ``mask`` (k, 3)
        (LAMMPS ``fix setforce`` 0 on those components), with the force each hold
        supplies now (``hold`` (k, 3), default 0); no ids: none held."""
        self.hold_ids = np.asarray(ids, np.int64).reshape(-1)
        self.hold_mask = np.asarray(mask, bool).reshape(-1, 3)
        k = self.hold_ids.size
        self.hold = np.zeros((k, 3)) if hold is None else np.array(hold, np.float64).reshape(k, 3)

    def apply_holds(self, fresh: bool):
        """Set the held components of the held bodies' forces to 0 and keep what that
        took as the hold's force: -f of a new evaluation (``fresh``), or less the -f of a
        force added since."""
        if not self.hold_ids.size:
            return
        k = self.index_of()[self.hold_ids]
        f = self.f[k]
        took = np.where(self.hold_mask, f, 0.0)
        self.hold = np.where(self.hold_mask, -f if fresh else self.hold - f, 0.0)
        self.f[k] = f - took

    def hold_forces(self):
        """The held bodies' ids and the force each hold supplies now (k, 3), N."""
        return self.hold_ids.copy(), self.hold.copy()

    def set_radius(self, particle_id: int, radius_m: float):
        self.radius[int(self.index_of()[particle_id])] = float(radius_m)
        self.rebuild()

    def set_forces(self, f_by_id, tau_by_id):
        """The forces and torques of the last step (by id), as a continued run needs."""
        self.f[:] = np.asarray(f_by_id)[self.ids]
        self.tau[:] = np.asarray(tau_by_id)[self.ids]

    def seed_history(self, h: ContactHistory):
        """Give the listed pairs and floor contacts the springs of ``h`` (by id; a pair
        listed as (b, a) gets -xi of (a, b)); springs of pairs not listed are dropped."""
        nl = self.neighbours
        h = h.with_width(nl.width)
        rows, cols = nl.pairs()
        if h.pair_ids.shape[0] and rows.size:
            nl.hist[:] = h.pair_springs(self.ids[rows], self.ids[cols], self.n)
        if self.sim.box.floor and h.floor_ids.size and nl.floor_idx.size:
            order = np.argsort(h.floor_ids)
            ks = h.floor_ids[order]
            fid = self.ids[nl.floor_idx]
            at = np.minimum(np.searchsorted(ks, fid), ks.size - 1)
            hit = ks[at] == fid
            nl.floor_hist[hit] = h.floor_xi_m[order[at[hit]]]

    # ------------------------------------------------------- sleeping grains
    def set_sleep(self, thresholds, asleep_ids=None, calm_by_id=None):
        """Sleeping grains with these thresholds (``graindrag.sleep.SleepThresholds``), or
        none (None: every grain awake, the arrays dropped).  The state of a run that
        sleeps already is kept (new thresholds apply from now on); ``asleep_ids``: these
        grains asleep from now on (a portable restore), their frozen sums made anew, and
        ``calm_by_id`` each grain's count of calm steps (by particle id)."""
        if thresholds is None:
            self.sleep = None
            for name in self._SLEEP_ARRAYS + (
                "wake",
                "changed",
                "changed_idx",
                "row_skip",
                "_cols",
            ):
                self.__dict__.pop(name, None)
            return
        if self.sleep is not None and asleep_ids is None:  # sleeping already: kept as is
            self.sleep = thresholds
            return
        self._allocate_sleep(thresholds)
        self._transpose()
        if calm_by_id is not None:
            self.calm[:] = np.asarray(calm_by_id, np.int32)[self.ids]
        if asleep_ids is not None and len(asleep_ids):
            k = self.index_of()[np.asarray(asleep_ids, np.int64)]
            k = np.sort(k[~self.large[k] & (self.inv_mass[k] > 0) & (self.asleep[k] == 0)])
            self.changed[k] = 1
            self.asleep[k] = 1
            self.v[k] = 0.0
            self.omega[k] = 0.0
            self.changed_idx[: k.size] = k
            self._refreeze(k.size)
        self._mark_rows(split=True)

    def _allocate_sleep(self, thresholds):
        """The sleep arrays (every grain awake), unless there already."""
        if self.sleep is None:
            n = self.n
            self.asleep = np.zeros(n, np.uint8)
            self.calm = np.zeros(n, np.int32)
            self.f_frozen = np.zeros((n, 3))
            self.tau_frozen = np.zeros((n, 3))
            self.row_skip = np.zeros(n, np.uint8)
            self.frozen_contacts = 0
        self.sleep = thresholds
        self.wake = np.zeros(self.n, np.uint8)
        self.changed = np.zeros(self.n, np.uint8)
        self.changed_idx = np.zeros(self.n, np.int64)
        self._hist_scratch = np.zeros((1, self.neighbours.width))

    def _transpose(self):
        """The list by column (the rows each grain appears in), for the frozen sums."""
        nl = self.neighbours
        self._cols = KS.transpose(nl.row_ptr, nl.nbr, self.n)

    def _force_threshold_sq(self, wake: bool = False) -> float:
        g2 = float(np.dot(self.sim.gravity, self.sim.gravity))
        th = self.sleep
        frac = th.wake_force_weight_fraction if wake else th.force_weight_fraction
        return frac**2 * g2

    def _refreeze(self, n_changed: int):
        s, nl = self.sim, self.neighbours
        col_ptr, col_pair, col_row = self._cols
        self.frozen_contacts += int(
            KS.refreeze(
                nl.row_ptr,
                nl.nbr,
                col_ptr,
                col_pair,
                col_row,
                nl.hist,
                self.changed,
                self.changed_idx,
                n_changed,
                self.asleep,
                self.x,
                self.v,
                self.omega,
                self.radius,
                self.mass,
                self.species,
                s.box.length_x_m,
                s.box.length_z_m,
                s.model.kernel_id,
                s.params,
                s.no_attraction,
                s.dt,
                self.f_frozen,
                self.tau_frozen,
                self._hist_scratch,
                self.row_skip,
            )
        )

    def _mark_rows(self, split: bool):
        """The rows the pair loop skips; with ``split``, the threads' rows split again
        by the rows left."""
        nl = self.neighbours
        KS.mark_skipped_rows(nl.row_ptr, nl.nbr, self.asleep, self.row_skip)
        self.row_skip[self.large] = 0  # the bodies' rows are always visited
        if split:
            nl.split_awake_rows(self, self.row_skip)
            if self.stats.shape[0] != nl.chunk_rows.shape[0]:
                self.stats = np.zeros((nl.chunk_rows.shape[0], 4))

    def check_sleep_state(self):
        """Raise RuntimeError where an awake grain keeps a frozen force or torque (a woken
        grain whose pairs were not thawed would carry a stale force for ever) or a wake
        flag is left set after the step's wakes (the blow-up check runs this)."""
        awake = self.asleep == 0
        problems = []
        if np.any(self.f_frozen[awake] != 0.0) or np.any(self.tau_frozen[awake] != 0.0):
            problems.append("an awake grain keeps a frozen force")
        if np.any(self.wake != 0):
            problems.append("a wake flag was left set")
        if problems:
            raise RuntimeError("sleeping grains: " + "; ".join(problems))

    def wake_grains(self, wake_all: bool = False) -> int:
        """After the step's forces: wake the sleeping grains flagged by the pair loop or
        whose net force exceeds the threshold (all with ``wake_all``); returns how many."""
        n = int(
            KS.wake_grains(
                self.f,
                self.mass,
                self.asleep,
                self.wake,
                self.calm,
                self.changed,
                self.changed_idx,
                self._force_threshold_sq(wake=True),
                bool(wake_all),
            )
        )
        if n:  # (refreeze marks the rows to visit again)
            self._refreeze(n)
        return n

    def settle_grains(self, step: int) -> int:
        """After the step: count the calm steps of the awake grains; at a multiple of
        ``every_steps``, put those calm for ``steps`` to sleep; returns how many fell
        asleep."""
        th = self.sleep
        KS.count_calm(
            self.v,
            self.omega,
            self.f,
            self.mass,
            self.inv_mass,
            self.large,
            self.asleep,
            self.calm,
            th.speed_m_per_s**2,
            th.spin_rad_per_s**2,
            self._force_threshold_sq(),
        )
        if step % th.every_steps:
            return 0
        n = int(
            KS.fall_asleep(
                self.v, self.omega, self.calm, th.steps, self.asleep, self.changed, self.changed_idx
            )
        )
        if n:
            self._refreeze(n)
        self._mark_rows(split=True)
        return n

    @property
    def asleep_count(self) -> int:
        return 0 if self.sleep is None else int(np.count_nonzero(self.asleep))

    # -------------------------------------------------------------- readers
    def index_of(self):
        """Internal index of each particle id (cached until the next re-sort)."""
        if self._inv is None:
            inv = np.empty(self.n, np.int64)
            inv[self.ids] = np.arange(self.n)
            self._inv = inv
        return self._inv

    def host(self):
        """The arrays in index order (here the engine's own: no copy)."""
        return self

    def pairs(self):
        """(rows, cols, hist): each listed pair once, in index order, with its spring."""
        rows, cols = self.neighbours.pairs()
        return rows, cols, self.neighbours.hist

    def floor_force_by_index(self):
        full = np.zeros((self.n, 3))
        full[self.neighbours.floor_idx] = self.neighbours.floor_force
        return full

    def particle(self, particle_id: int) -> dict:
        i = int(self.index_of()[particle_id])
        b = self.sim.box
        return dict(
            position_m=self.x[i] + self.image[i] * np.array([b.length_x_m, 0.0, b.length_z_m]),
            velocity_m_per_s=self.v[i].copy(),
            omega_rad_per_s=self.omega[i].copy(),
            force_N=self.f[i].copy(),
            torque_N_m=self.tau[i].copy(),
        )

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None):
        e = np.asarray(direction, np.float64)
        skip = -1 if exclude_id is None else int(self.index_of()[exclude_id])
        return KF.count_faster_along(
            self.v, e[0], e[1], e[2], np.asarray(speeds_m_per_s, np.float64), skip
        )

    def contacts_of(self, particle_id: int, touching) -> int:
        """Number of particles touching this one (the floor not counted).

        A large particle (an intruder) holds all its pairs in its own row, but for
        those with other large particles of lower index: only those rows are read.
        """
        nl = self.neighbours
        i = int(self.index_of()[particle_id])
        own = nl.nbr[nl.row_ptr[i] : nl.row_ptr[i + 1]].astype(np.int64)
        if self.large[i]:
            others = [
                q
                for q in np.flatnonzero(self.large)
                if q != i and np.any(nl.nbr[nl.row_ptr[q] : nl.row_ptr[q + 1]] == i)
            ]
            j = np.concatenate([own, np.asarray(others, np.int64)])
        else:
            ks = np.flatnonzero(nl.nbr == i)
            j = np.concatenate([own, np.searchsorted(nl.row_ptr, ks, side="right") - 1])
        return int(np.count_nonzero(touching(self, np.full(j.shape, i), j)))

    def contact_history(self) -> ContactHistory:
        nl = self.neighbours
        rows, cols = nl.pairs()
        nz = np.any(nl.hist != 0.0, axis=1)
        fz = np.any(nl.floor_hist != 0.0, axis=1)
        return ContactHistory(
            np.stack([self.ids[rows[nz]], self.ids[cols[nz]]], axis=1),
            nl.hist[nz].copy(),
            self.ids[nl.floor_idx[fz]],
            nl.floor_hist[fz].copy(),
        )

    def contact_stats(self) -> dict:
        """Touching pairs and floor contacts, and the largest overlaps (fractions of the
        smaller radius) of the last force evaluation."""
        nl = self.neighbours
        frozen = self.frozen_contacts if self.sleep is not None else 0
        return dict(
            contacts=int(self.stats[:, 0].sum()) + frozen,
            floor_contacts=int(np.count_nonzero(nl.floor_overlap)),
            max_overlap_fraction=float(self.stats[:, 1].max()) if self.n else 0.0,
            max_floor_overlap_fraction=(
                float(nl.floor_overlap.max()) if nl.floor_overlap.size else 0.0
            ),
            neighbour_builds=nl.n_builds,
            pairs_listed=int(nl.row_ptr[-1]),
            memory_bytes=self.memory_bytes(),
        )

    def memory_bytes(self) -> int:
        """Bytes the engine's arrays hold (particles, list, histories, spills)."""
        arrays = [getattr(self, k) for k in self._SAVED_ARRAYS]
        nl = self.neighbours
        arrays += [getattr(nl, k) for k in NeighbourList.SAVED_ARRAYS]
        arrays += [nl.spill_f, nl.spill_t, nl.spill_len]
        return int(sum(a.nbytes for a in arrays if a is not None))

    @property
    def n_builds(self) -> int:
        return self.neighbours.n_builds

    # ------------------------------------------------------------ checkpoint
    def exact_state(self) -> dict:
        """Everything needed to continue bit for bit (copies): the arrays in index order,
        the neighbour list and its histories as they are (so that the continued run sums
        forces in the same order), the integrator's history."""
        nl = self.neighbours
        out = {f"sim_{k}": np.array(getattr(self, k)) for k in self._SAVED_ARRAYS}
        out.update({f"sim_{k}": np.array(getattr(nl, k)) for k in NeighbourList.SAVED_ARRAYS})
        s = self.sim
        out["sim_scalars"] = np.array(
            [
                s.step_count,
                s.time_s,
                np.nan if nl.last_sort_step is None else nl.last_sort_step,
                nl.n_builds,
                nl.coord_scale,
            ],
            dtype=np.float64,
        )
        out.update({f"integrator_{k}": np.array(v) for k, v in self.integrator.saved().items()})
        out["sim_worst"] = np.array([self._worst_pair, self._worst_floor], dtype=np.float64)
        if self.sleep is not None:
            out.update(
                {
                    f"sim_sleep_{k}": np.array(getattr(self, k))
                    for k in self._SLEEP_ARRAYS + ("row_skip",)
                }
            )
            out["sim_sleep_row_touch"] = np.array(nl.row_touch)
            out["sim_sleep_thresholds"] = self.sleep.as_array()
            out["sim_sleep_frozen_contacts"] = np.array(self.frozen_contacts, np.int64)
        return out

    def has_exact(self, saved) -> bool:
        return "sim_x" in saved

    def restore_exact(self, saved: dict):
        nl = self.neighbours
        for k in self._SAVED_ARRAYS:
            setattr(self, k, np.array(saved[f"sim_{k}"]))
        for k in NeighbourList.SAVED_ARRAYS:
            setattr(nl, k, np.array(saved[f"sim_{k}"]))
        sc = saved["sim_scalars"]
        nl.last_sort_step = None if np.isnan(sc[2]) else int(sc[2])
        nl.n_builds, nl.coord_scale = int(sc[3]), float(sc[4])
        self.integrator.restore(
            {k[len("integrator_") :]: v for k, v in saved.items() if k.startswith("integrator_")}
        )
        if "sim_worst" in saved:  # the overlaps seen since the last check
            (a, b) = np.asarray(saved["sim_worst"])
            self._worst_pair = (float(a[0]), int(a[1]), int(a[2]), int(a[3]))
            self._worst_floor = (float(b[0]), int(b[1]), int(b[2]), int(b[3]))
        else:
            self._worst_pair = self._worst_floor = (0.0, -1, -1, -1)
        # the saved split is kept (another thread count then sums in the same order)
        nl.size_spills()
        if self.stats.shape[0] != nl.chunk_rows.shape[0]:
            self.stats = np.zeros((nl.chunk_rows.shape[0], 4))
        self._inv = None
        self._uniform = uniform_species(self.species, self.large)
        self.set_sleep(None)
        if "sim_sleep_thresholds" in saved:  # the sleep state as it was, bit for bit
            self._allocate_sleep(SleepThresholds.from_array(saved["sim_sleep_thresholds"]))
            for k in self._SLEEP_ARRAYS + ("row_skip",):
                setattr(self, k, np.array(saved[f"sim_sleep_{k}"]))
            nl.row_touch = np.array(saved["sim_sleep_row_touch"])
            self.frozen_contacts = int(saved["sim_sleep_frozen_contacts"])
            self._transpose()
