"""``CudaEngine``: the engine a :class:`graindrag.Simulation` holds for ``device="cuda"``.

The same protocol as the CPU engine (``cpu.engine``): the Simulation keeps the step
order, the motions, the checks of its input, the readers, the checkpoint format and the
diagnostics; this engine runs the primitive operations on the device
(``kernels.cuda``): the neighbour list, the forces (contacts, floor, gravity) and
velocity Verlet.  Its host copies (``host()``) are brought up to date when read; the
drag recorder's per-sample reads (one body's rows, its contact count, the co-moving
counts) copy a few numbers, not the arrays.  Double precision by default;
``precision="single"`` stores velocities, spins, forces and histories in float32 and
keeps positions in float64.  It never re-sorts: index = particle id.

Without a GPU it runs under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``),
which the tests use at tiny sizes.
"""

from __future__ import annotations

import numpy as np

from graindrag.cpu.engine import particle_arrays
from graindrag.cpu.neighbour_list import cell_grid
from graindrag.errors import ConfigError, SimulationBlowUp
from graindrag.gas import EPS_MIN, LAWS
from graindrag.integrators import VelocityVerlet
from graindrag.state import ContactHistory


def cuda_available() -> bool:
    try:
        from numba import cuda  # lazily: the [cuda] extra

        return bool(cuda.is_available())
    except Exception:  # noqa: BLE001 - any failure to find a driver means no device
        return False


class _DeviceVerlet:
    """Velocity Verlet (the scheme of ``integrators.VelocityVerlet``, whose stability
    analysis it shares) with its two kicks and the drift on the device."""

    name = VelocityVerlet.name
    amplification = staticmethod(VelocityVerlet.amplification)

    def attach(self, engine):
        self.sim = engine

    def permute(self, perm):
        raise RuntimeError("the CUDA engine does not re-sort particles")

    def saved(self):
        return {}

    def restore(self, saved):
        pass

    def restart(self, idx):
        pass

    def before_forces(self, dt):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        s = self.sim
        d = s.dev
        kernels.k_kick_drift[kernels.blocks(s.n), kernels.THREADS](
            d["x"], d["v"], d["omega"], d["f"], d["tau"], d["inv_mass"], d["inv_inertia"], dt
        )
        s._host_stale = True
        return dt

    def after_forces(self, dt):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        s = self.sim
        d = s.dev
        kernels.k_kick[kernels.blocks(s.n), kernels.THREADS](
            d["v"], d["omega"], d["f"], d["tau"], d["inv_mass"], d["inv_inertia"], dt
        )


PRECISIONS = {"double": np.float64, "single": np.float32}


class CudaEngine:
    """The particles of a Simulation on a CUDA device; velocity Verlet only.

    ``precision``: ``"double"`` (default) or ``"single"``: velocities, spins, forces,
    torques and tangential histories stored in float32 (a third less device memory on a
    settled bed, counting both neighbour lists: about 540 against 840 bytes per grain;
    less memory traffic).  Positions (and the list's reference positions) stay float64
    in both: at x ~ 0.19 m float32 resolves 1.5e-8 m, and a drift dt v below that, any
    |v| < 7.5e-4 m/s at dt = 1e-5 s, would be lost.  Particle properties and tables stay
    double, and each pair's arithmetic is carried in double.  Its error on the
    verification cases is measured in tests/engine/test_gpu_backend.py and docs/verification.md.
    """

    device = "cuda"
    _DEVICE_ARRAYS = ("x", "v", "omega", "image", "f", "tau")
    # bodies up to this many per prescribed motion are set by scalar kernel arguments
    # (no copy); more go through one host-to-device copy
    SCALAR_BODIES = 4

    def __init__(self, sim, state, *, precision: str = "double", large, rmax_small):
        if precision not in PRECISIONS:
            raise ConfigError("precision", precision, f"must be one of {sorted(PRECISIONS)}")
        from numba import cuda  # lazily: the [cuda] extra

        self._cuda = cuda
        self.sim = sim  # the configuration it runs: box, dt, model, params, gravity
        self.precision = precision
        self.real = PRECISIONS[precision]
        self.width = sim.model.history_width  # floats of history per contact
        if self.width > 3 and precision == "single":
            # the 4th float is a_old, compared with this step's a: stored in float32 it
            # reads as above a half the time and shrinks a resting contact's spring by
            # ~3e-8 a step
            raise ConfigError(
                "precision",
                precision,
                "the mindlin_rescale tangential histories need precision 'double'",
            )
        self.n = state.n
        # host copies (index = id), brought up to date from the device when read
        self.__dict__.update(particle_arrays(state))
        self.hold_ids, self.hold_mask = np.zeros(0, np.int64), np.zeros((0, 3), bool)
        self.large = np.asarray(large, bool).copy()
        self.rmax_small = rmax_small
        self.skin = sim.skin
        self.n_builds = 0
        self.pairs_listed = 0
        self.dev = None
        self._host_stale = False
        self._motion_idx = {}
        self.integrator = _DeviceVerlet()
        self.integrator.attach(self)
        self._upload()

    # ------------------------------------------------------------ transfers
    def _upload(self):
        cuda = self._cuda
        n = self.n
        real = self.real
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        n_small = int(n - np.count_nonzero(self.large))

        def put(a, dtype=None):
            return cuda.to_device(np.ascontiguousarray(a if dtype is None else a.astype(dtype)))

        self.dev = dict(
            x=put(self.x, np.float64),
            v=put(self.v, real),
            omega=put(self.omega, real),
            image=put(self.image),
            f=put(self.f, real),
            tau=put(self.tau, real),
            radius=put(self.radius),
            mass=put(self.mass),
            species=put(self.species),
            inv_mass=put(self.inv_mass),
            inv_inertia=put(self.inv_inertia),
            large=put(self.large, np.int8),
            large_ids=put(np.flatnonzero(self.large).astype(np.int64)),
            params=put(self.sim.params),
            floor_hist=put(np.zeros((n, self.width), real)),
            floor_force=put(np.zeros((n, 3), real)),
            ncontact=put(np.zeros(n, np.int32)),
            worst=put(np.zeros(n)),
            partner=put(np.full(n, -1, np.int64)),
            row_ptr=put(np.zeros(n + 1, np.int64)),
            nbr=put(np.zeros(1, np.int32)),
            hist=put(np.zeros((1, self.width), real)),
            spare_row_ptr=put(np.zeros(n + 1, np.int64)),
            spare_nbr=put(np.zeros(1, np.int32)),
            spare_hist=put(np.zeros((1, self.width), real)),
            row_len=put(np.zeros(n, np.int64)),
            cell=put(np.zeros(n, np.int64)),
            cell_atoms=put(np.zeros(max(n_small, 1), np.int64)),
            count=put(np.zeros(1, np.int64)),
            cursor=put(np.zeros(1, np.int64)),
            cell_start=put(np.zeros(2, np.int64)),
            ylo=put(np.zeros(kernels.chunks(n))),
            yhi=put(np.zeros(kernels.chunks(n))),
            x_ref=put(self.x, np.float64),
            flag=put(np.zeros(1, np.int32)),
            bad=put(np.zeros(1, np.int64)),
            no_nbr=put(np.zeros(1, np.int32)),
            body=put(np.zeros(15)),
        )
        self._flag_host = np.zeros(1, np.int32)
        self._host_stale = False

    def device_bytes(self) -> int:
        """Bytes of device memory the engine's arrays hold (the neighbour list twice: the
        current one and the one the next rebuild fills).  Per grain 301 bytes in double,
        229 in single (positions and reference positions stay float64), plus 28 (16) per
        entry of each list and its quarter of headroom; the cells' counts on top."""
        return int(sum(a.nbytes for a in self.dev.values())) if self.dev else 0

    def _pull(self):
        """Bring the host copies up to date (readers, checkpoints, checks)."""
        if self.dev is None or not self._host_stale:
            return
        for name in self._DEVICE_ARRAYS + (("gas_force",) if "gas_force" in self.dev else ()):
            a = self.dev[name].copy_to_host()
            setattr(self, name, a if a.dtype == np.int32 else a.astype(np.float64))
        self._host_stale = False

    def stop_grains(self, skip_ids=()):
        self._pull()
        free = self.inv_mass > 0
        free[np.asarray(skip_ids, np.int64)] = False  # index = id
        self.v[free] = 0.0
        self.omega[free] = 0.0
        self.dev["v"].copy_to_device(np.ascontiguousarray(self.v.astype(self.real)))
        self.dev["omega"].copy_to_device(np.ascontiguousarray(self.omega.astype(self.real)))

    def set_radius(self, particle_id: int, radius_m: float):
        """A driven body's new radius (checked by the Simulation) on the host and the
        device, then the device's neighbour list rebuilt."""
        self._pull()
        self.radius[int(particle_id)] = float(radius_m)  # index = id: no re-sort
        self.dev["radius"].copy_to_device(np.ascontiguousarray(self.radius))
        self.rebuild()

    def set_free(self, ids, inv_mass, inv_inertia):
        """Released bodies (by id = index): their inverse masses and inertias on the host
        and the device (the force kernel's gravity and floor, the kicks read them)."""
        ids = np.asarray(ids, np.int64)
        self.inv_mass[ids] = inv_mass
        self.inv_inertia[ids] = inv_inertia
        self.driven[ids] = False
        self.dev["inv_mass"].copy_to_device(np.ascontiguousarray(self.inv_mass))
        self.dev["inv_inertia"].copy_to_device(np.ascontiguousarray(self.inv_inertia))

    def set_velocity(self, ids, vel):
        self._pull()
        self.v[np.asarray(ids, np.int64)] = vel
        self.dev["v"].copy_to_device(np.ascontiguousarray(self.v.astype(self.real)))

    def add_forces(self, ids, forces):
        """Applied forces (k, 3) added on the device, body by body (scalar arguments)."""
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        forces = np.asarray(forces, np.float64).reshape(-1, 3)
        for i, f in zip(np.asarray(ids, np.int64).tolist(), forces):
            kernels.k_add_body_force[1, 1](
                self.dev["f"], int(i), float(f[0]), float(f[1]), float(f[2])
            )
        self._host_stale = True

    def set_holds(self, ids, mask, hold=None):
        """Bodies (by id = index) whose translation is held along the axes of ``mask``
        (k, 3), with the force each hold supplies now (``hold`` (k, 3), default 0), kept
        on the device; no ids: none held."""
        self.hold_ids = np.asarray(ids, np.int64).reshape(-1)
        self.hold_mask = np.asarray(mask, bool).reshape(-1, 3)
        k = self.hold_ids.size
        if not k:
            self.dev.pop("hold", None)
            return
        h = np.zeros((k, 3)) if hold is None else np.asarray(hold, np.float64).reshape(k, 3)
        self.dev["hold"] = self._cuda.to_device(np.ascontiguousarray(h))

    def apply_holds(self, fresh: bool):
        """The held components of the held bodies' forces set to 0 on the device, what
        that took kept as the hold's force (``kernels.cuda.k_hold_body_axes``): no copy,
        no synchronisation."""
        if not self.hold_ids.size:
            return
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        for q, (i, m) in enumerate(zip(self.hold_ids.tolist(), self.hold_mask.tolist())):
            hx, hy, hz = (int(c) for c in m)
            kernels.k_hold_body_axes[1, 3](d["f"], int(i), q, hx, hy, hz, int(fresh), d["hold"])
        self._host_stale = True

    def hold_forces(self):
        """The held bodies' ids and the force each hold supplies now (k, 3), N (one copy)."""
        k = self.hold_ids.size
        h = self.dev["hold"].copy_to_host()[:k] if k else np.zeros((0, 3))
        return self.hold_ids.copy(), np.asarray(h, np.float64)

    def set_forces(self, f_by_id, tau_by_id):
        """The forces and torques of the last step (by id), as a continued run needs."""
        self._pull()
        self.f[:] = f_by_id
        self.tau[:] = tau_by_id
        self.dev["f"].copy_to_device(np.ascontiguousarray(self.f.astype(self.real)))
        self.dev["tau"].copy_to_device(np.ascontiguousarray(self.tau.astype(self.real)))

    # ------------------------------------------------------ step primitives
    def set_bodies(self, ids, pos, vel):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        # positions in the frame of the last build (x = p - image L, the image that build
        # gave): an unwrapped one past x = L would be a rebuild every step
        lx, lz = self.sim.box.length_x_m, self.sim.box.length_z_m
        pos = np.asarray(pos, np.float64).reshape(-1, 3)
        vel = np.asarray(vel, np.float64).reshape(-1, 3)
        if len(ids) <= self.SCALAR_BODIES:  # index = id: the device never re-sorts
            for b, i in enumerate(ids):
                kernels.k_set_body[1, 1](
                    d["x"],
                    d["v"],
                    d["image"],
                    int(i),
                    pos[b, 0],
                    pos[b, 1],
                    pos[b, 2],
                    vel[b, 0],
                    vel[b, 1],
                    vel[b, 2],
                    lx,
                    lz,
                )
        else:
            key = (id(ids), len(ids))
            if key not in self._motion_idx:
                self._motion_idx[key] = (
                    ids,
                    self._cuda.to_device(np.ascontiguousarray(ids, dtype=np.int64)),
                )
            idx = self._motion_idx[key][1]
            posvel = self._cuda.to_device(np.ascontiguousarray(np.hstack([pos, vel])))
            kernels.k_set_rows[kernels.blocks(len(ids)), kernels.THREADS](
                d["x"], d["v"], d["image"], idx, posvel, lx, lz
            )
        self._host_stale = True

    def neighbours_due(self) -> bool:
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        kernels.k_moved_too_far[kernels.blocks(self.n), kernels.THREADS](
            d["x"], d["x_ref"], (0.5 * self.skin) ** 2, d["flag"]
        )
        d["flag"].copy_to_host(self._flag_host)  # the step's one wait on the device
        return bool(self._flag_host[0])

    def _room(self, name, size, shape_tail=(), dtype=np.int64):
        """The device buffer ``name`` with at least ``size`` rows (grown by a quarter)."""
        a = self.dev[name]
        if a.shape[0] < size:
            a = self._cuda.device_array((int(size * 1.25) + 64, *shape_tail), dtype)
            self.dev[name] = a
        return a

    def rebuild(self):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        n = self.n
        nb = kernels.blocks(n)
        T = kernels.THREADS
        lx, lz = self.sim.box.length_x_m, self.sim.box.length_z_m
        kernels.k_wrap[nb, T](d["x"], d["image"], lx, lz)
        kernels.k_yrange_chunks[kernels.blocks(kernels.chunks(n)), T](
            d["x"], kernels.SCAN_CHUNK, d["ylo"], d["yhi"]
        )
        ymin = float(d["ylo"].copy_to_host().min())
        ymax = float(d["yhi"].copy_to_host().max())
        y0, cx, cy, cz, ncx, ncy, ncz = cell_grid(
            n, ymin, ymax, 2 * self.rmax_small + self.skin, lx, lz
        )
        ncell = ncx * ncy * ncz
        count = self._room("count", ncell)[:ncell]
        cursor = self._room("cursor", ncell)[:ncell]
        cell_start = self._room("cell_start", ncell + 1)[: ncell + 1]
        kernels.k_fill[kernels.blocks(ncell), T](count, 0)
        kernels.k_fill[kernels.blocks(ncell), T](cursor, 0)
        kernels.k_cell_count[nb, T](
            d["x"], d["large"], y0, cx, cy, cz, ncx, ncy, ncz, d["cell"], count
        )
        kernels.exclusive_scan(count, ncell, cell_start)
        kernels.k_cell_fill[nb, T](d["cell"], cell_start, cursor, d["cell_atoms"])
        grid = (
            d["x"],
            d["radius"],
            d["large"],
            d["large_ids"],
            cell_start,
            d["cell_atoms"],
            y0,
            cx,
            cy,
            cz,
            ncx,
            ncy,
            ncz,
            lx,
            lz,
            self.skin,
            self.rmax_small,
        )
        kernels.k_count_rows[nb, T](*grid, d["row_len"], d["no_nbr"])
        row_ptr = d["spare_row_ptr"]
        kernels.exclusive_scan(d["row_len"], n, row_ptr)
        nnz = int(row_ptr[n : n + 1].copy_to_host()[0])
        nbr = self._room("spare_nbr", nnz, (), np.int32)
        hist = self._room("spare_hist", nnz, (self.width,), self.real)
        kernels.k_fill_rows[nb, T](*grid, row_ptr, nbr, hist, d["row_ptr"], d["nbr"], d["hist"])
        d["spare_row_ptr"], d["spare_nbr"], d["spare_hist"] = d["row_ptr"], d["nbr"], d["hist"]
        d["row_ptr"], d["nbr"], d["hist"] = row_ptr, nbr, hist
        d["x_ref"].copy_to_device(d["x"])  # device to device
        kernels.k_fill[1, T](d["flag"], 0)
        self.pairs_listed = nnz
        self.n_builds += 1
        self._host_stale = True

    def compute_forces(self, update: bool, step: int = 0):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        s = self.sim
        d = self.dev
        g = s.gravity
        kernels.k_forces[kernels.blocks(self.n), kernels.THREADS](
            d["x"],
            d["v"],
            d["omega"],
            d["radius"],
            d["mass"],
            d["species"],
            d["inv_mass"],
            d["row_ptr"],
            d["nbr"],
            d["hist"],
            s.model.kernel_id,
            d["params"],
            s.box.length_x_m,
            s.box.length_z_m,
            s.floor_species,
            bool(s.box.floor),
            s.no_attraction,
            s.dt,
            update,
            g[0],
            g[1],
            g[2],
            d["f"],
            d["tau"],
            d["floor_hist"],
            d["floor_force"],
            d["ncontact"],
            d["worst"],
            d["partner"],
            *s.floor_state,
        )
        self._host_stale = True

    def add_gas_forces(self, gas, grid, u_m_per_s):
        """Add the gas flow's force on every free grain (``kernels.gas``'s functions
        compiled for the device): the cells' voidage from this step's positions (the
        grid's rows up to the highest particle, as ``gas.VoidageGrid.update``; summed with
        atomics, so in no fixed order), then each grain's force; kept per grain in the
        device array ``gas_force``."""
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        m = kernels.chunks(self.n)
        if "gas_ylo" not in d or d["gas_ylo"].shape[0] != m:
            d["gas_ylo"] = self._cuda.device_array(m)
            d["gas_yhi"] = self._cuda.device_array(m)
            d["gas_force"] = self._cuda.device_array((self.n, 3), d["f"].dtype)
        kernels.k_yrange_chunks[kernels.blocks(m), kernels.THREADS](
            d["x"], kernels.SCAN_CHUNK, d["gas_ylo"], d["gas_yhi"]
        )
        ncell = grid.fit_rows(float(d["gas_yhi"].copy_to_host().max()) if self.n else 0.0)
        if "gas_eps" not in d or d["gas_eps"].shape[0] != ncell:
            d["gas_eps"] = self._cuda.device_array(ncell)
        kernels.k_fill[kernels.blocks(ncell), kernels.THREADS](d["gas_eps"], 0.0)
        geom = (grid.y0, grid.cx, grid.cy, grid.cz, grid.ncx, grid.ncy, grid.ncz)
        kernels.k_voidage_add[kernels.blocks(self.n), kernels.THREADS](
            d["x"], d["radius"], d["inv_mass"], *geom, d["gas_eps"]
        )
        kernels.k_voidage_finish[kernels.blocks(ncell), kernels.THREADS](
            d["gas_eps"], grid.cx * grid.cy * grid.cz, EPS_MIN
        )
        g = self.sim.gravity
        kernels.k_gas_forces[kernels.blocks(self.n), kernels.THREADS](
            d["x"],
            d["v"],
            d["radius"],
            d["inv_mass"],
            d["f"],
            d["gas_eps"],
            *geom,
            LAWS[gas.drag_law],
            float(u_m_per_s),
            gas.density_kg_per_m3,
            gas.viscosity_pa_s,
            g[0],
            g[1],
            g[2],
            d["gas_force"],
        )
        self._host_stale = True

    def check(self, step: int, max_overlap_fraction: float):
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        kernels.k_fill[1, kernels.THREADS](d["bad"], self.n)
        kernels.k_nonfinite[kernels.blocks(self.n), kernels.THREADS](d["x"], d["v"], d["bad"])
        bad = int(d["bad"].copy_to_host()[0])
        if bad < self.n:
            raise SimulationBlowUp(step, bad, "non-finite position or velocity")
        worst = d["worst"].copy_to_host()
        # the next interval's
        kernels.k_fill[kernels.blocks(self.n), kernels.THREADS](d["worst"], 0.0)
        i = int(np.argmax(worst)) if self.n else 0
        if self.n and worst[i] > max_overlap_fraction:
            j = int(d["partner"][i : i + 1].copy_to_host()[0])
            what = "the floor" if j == -2 else f"particle {j}"
            raise SimulationBlowUp(
                step,
                i,
                f"overlap {worst[i]:.3g} of the smaller radius with {what} "
                f"since the last check exceeds max_overlap_fraction "
                f"{max_overlap_fraction}",
            )

    # --------------------------------------------------------------- readers
    def index_of(self):
        return self.ids

    def host(self):
        """The host copies (index = id), brought up to date."""
        self._pull()
        return self

    def particle(self, particle_id: int) -> dict:
        """One body's rows, gathered on the device and copied at once (the recorder's
        per-sample read)."""
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        d = self.dev
        kernels.k_body_rows[1, kernels.THREADS](
            d["x"], d["v"], d["f"], d["tau"], d["image"], int(particle_id), d["body"]
        )  # index = id: no re-sort
        r = d["body"].copy_to_host()
        i = int(particle_id)
        w = d["omega"][i : i + 1].copy_to_host()[0].astype(np.float64)
        lx, lz = self.sim.box.length_x_m, self.sim.box.length_z_m
        return dict(
            position_m=r[0:3] + r[12:15] * np.array([lx, 0.0, lz]),
            velocity_m_per_s=r[3:6],
            omega_rad_per_s=w,
            force_N=r[6:9],
            torque_N_m=r[9:12],
        )

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None):
        """As the CPU engine's, counted on the device (only the counts come back)."""
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        e = np.asarray(direction, np.float64)
        speeds = np.ascontiguousarray(speeds_m_per_s, np.float64)
        cached = getattr(self, "_speeds", None)
        if cached is None or not np.array_equal(cached[0], speeds):  # uploaded once per run
            cached = (
                speeds.copy(),
                self._cuda.to_device(speeds),
                self._cuda.device_array(len(speeds), np.int64),
            )
            self._speeds = cached
        _, d_speeds, counts = cached
        kernels.k_fill[kernels.blocks(len(speeds)), kernels.THREADS](counts, 0)
        skip = -1 if exclude_id is None else int(exclude_id)
        kernels.k_count_faster[kernels.blocks(self.n), kernels.THREADS](
            self.dev["v"], e[0], e[1], e[2], d_speeds, skip, counts
        )
        return counts.copy_to_host()

    def contacts_of(self, particle_id: int, touching=None) -> int:
        """Counted by the force kernel on the device (one number comes back)."""
        return int(self.dev["ncontact"][int(particle_id) : int(particle_id) + 1].copy_to_host()[0])

    def _host_list(self):
        """(row_ptr, nbr, hist) of the current full list, copied from the device."""
        d = self.dev
        nnz = self.pairs_listed
        return (
            d["row_ptr"].copy_to_host(),
            d["nbr"][: max(nnz, 1)].copy_to_host()[:nnz],
            d["hist"][: max(nnz, 1)].copy_to_host()[:nnz],
        )

    def pairs(self):
        """(rows, cols, hist): each pair once (i < j) from the device's full list (where
        row i holds xi of the pair and row j -xi), with its spring in double."""
        row_ptr, nbr, hist = self._host_list()
        nbr = nbr.astype(np.int64)
        rows = np.repeat(np.arange(self.n), np.diff(row_ptr))
        keep = rows < nbr
        return rows[keep], nbr[keep], hist[keep].astype(np.float64)

    def floor_force_by_index(self):
        return self.dev["floor_force"].copy_to_host().astype(np.float64)

    def seed_history(self, h):
        """The springs of ``h`` into the device's full list (row i of the pair (i, j) holds
        xi, row j holds -xi) and its per-particle floor history (index = id here: the
        device never re-sorts)."""
        row_ptr, nbr, _ = self._host_list()
        h = h.with_width(self.width)
        n, nnz = self.n, self.pairs_listed
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(row_ptr))
        cols = nbr.astype(np.int64)
        if h.pair_ids.shape[0] and nnz:
            hist = h.pair_springs(rows, cols, n)
            self.dev["hist"][:nnz].copy_to_device(np.ascontiguousarray(hist, self.real))
        if self.sim.box.floor and h.floor_ids.size:
            fh = np.zeros((n, self.width))
            fh[h.floor_ids] = h.floor_xi_m
            self.dev["floor_hist"].copy_to_device(np.ascontiguousarray(fh, self.real))

    def contact_history(self):
        rows, cols, hist = self.pairs()
        keep = np.any(hist != 0.0, axis=1)
        fh = self.dev["floor_hist"].copy_to_host().astype(np.float64)
        fz = np.flatnonzero(np.any(fh != 0.0, axis=1))
        return ContactHistory(np.stack([rows[keep], cols[keep]], axis=1), hist[keep], fz, fh[fz])

    def contact_stats(self) -> dict:
        """As the CPU engine's (touching pairs and floor contacts, the largest overlaps of
        the current positions), measured on the host copies; and the device's memory."""
        self._pull()
        rows, cols, _ = self.pairs()
        box = self.sim.box
        d = box.minimum_image(self.x[rows] - self.x[cols])
        gap = self.radius[rows] + self.radius[cols] - np.sqrt(np.einsum("ij,ij->i", d, d))
        touch = gap > 0
        frac = gap[touch] / np.minimum(self.radius[rows], self.radius[cols])[touch]
        gap = self.x[:, 1] - self.sim.floor_state[0]
        on_floor = (gap < self.radius) & (self.inv_mass > 0) & bool(box.floor)
        ffrac = (self.radius - gap)[on_floor] / self.radius[on_floor]
        return dict(
            contacts=int(np.count_nonzero(touch)),
            floor_contacts=int(np.count_nonzero(on_floor)),
            max_overlap_fraction=float(frac.max()) if frac.size else 0.0,
            max_floor_overlap_fraction=float(ffrac.max()) if ffrac.size else 0.0,
            neighbour_builds=self.n_builds,
            pairs_listed=self.pairs_listed // 2,
            memory_bytes=self.device_bytes(),
        )

    # ------------------------------------------------------------ checkpoint
    def has_exact(self, saved) -> bool:
        return "cuda_x" in saved and str(saved.get("cuda_precision", "")) == self.precision

    def exact_state(self) -> dict:
        self._pull()
        d = self.dev
        row_ptr, nbr, hist = self._host_list()
        return dict(
            cuda_x=self.x.copy(),
            cuda_v=self.v.copy(),
            cuda_omega=self.omega.copy(),
            cuda_image=self.image.copy(),
            cuda_f=self.f.copy(),
            cuda_tau=self.tau.copy(),
            cuda_radius=self.radius.copy(),
            cuda_floor_hist=d["floor_hist"].copy_to_host(),
            cuda_row_ptr=row_ptr,
            cuda_nbr=nbr,
            cuda_hist=hist,
            cuda_x_ref=d["x_ref"].copy_to_host(),
            cuda_precision=np.array(self.precision),
            cuda_counters=np.array([self.n_builds, self.pairs_listed], np.int64),
        )

    def restore_exact(self, saved: dict):
        cuda = self._cuda
        d = self.dev
        for name in ("x", "v", "omega", "image", "f", "tau", "radius"):
            setattr(self, name, np.array(saved[f"cuda_{name}"]))
            a = getattr(self, name)
            d[name] = cuda.to_device(
                a
                if name == "image"
                else a.astype(np.float64 if name in ("x", "radius") else self.real)
            )
        d["floor_hist"] = cuda.to_device(np.array(saved["cuda_floor_hist"], self.real))
        d["row_ptr"] = cuda.to_device(np.array(saved["cuda_row_ptr"], np.int64))
        nbr = np.array(saved["cuda_nbr"], np.int32)
        hist = np.array(saved["cuda_hist"], self.real).reshape(-1, self.width)
        d["nbr"] = cuda.to_device(np.concatenate([nbr, np.zeros(1, np.int32)]))
        d["hist"] = cuda.to_device(np.concatenate([hist, np.zeros((1, self.width), self.real)]))
        d["x_ref"] = cuda.to_device(np.array(saved["cuda_x_ref"], np.float64))
        self.n_builds, self.pairs_listed = (int(c) for c in saved["cuda_counters"])
        # the readers of the restored state (contact counts, floor forces): one force
        # evaluation without history update, then the saved forces back
        self.compute_forces(update=False)
        # that evaluation caps a sliding contact's spring: the saved springs back
        d["floor_hist"] = cuda.to_device(np.array(saved["cuda_floor_hist"], self.real))
        d["hist"] = cuda.to_device(np.concatenate([hist, np.zeros((1, self.width), self.real)]))
        d["f"] = cuda.to_device(np.asarray(saved["cuda_f"]).astype(self.real))
        d["tau"] = cuda.to_device(np.asarray(saved["cuda_tau"]).astype(self.real))
        self.f, self.tau = np.array(saved["cuda_f"]), np.array(saved["cuda_tau"])
        # the overlaps since the last check start again (not those of the run before)
        from graindrag.kernels import cuda as kernels  # lazily: numba.cuda is optional

        kernels.k_fill[kernels.blocks(self.n), kernels.THREADS](d["worst"], 0.0)
        kernels.k_fill[kernels.blocks(self.n), kernels.THREADS](d["partner"], -1)
        self._host_stale = False
