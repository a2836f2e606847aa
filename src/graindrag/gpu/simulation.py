"""``CudaSimulation``: the engine's Simulation with its state on a CUDA device.

It is a :class:`graindrag.simulation.Simulation`: the same constructor, checks,
tables, step order (``Simulation.step``), prescribed motions, readers and
diagnostics; only the primitive operations run on the device (``gpu.kernels``):
the neighbour list, the forces (contacts, floor, gravity) and velocity Verlet.
Readers copy from the device when called.  Double precision throughout.

Without a GPU it runs under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``),
which the tests use at tiny sizes.
"""

from __future__ import annotations

import numpy as np

from graindrag.errors import ConfigError, SimulationBlowUp
from graindrag.integrators import VelocityVerlet
from graindrag.simulation import Simulation


def cuda_available() -> bool:
    try:
        from numba import cuda

        return bool(cuda.is_available())
    except Exception:  # noqa: BLE001 - any failure to find a driver means no device
        return False


class _DeviceVerlet(VelocityVerlet):
    """Velocity Verlet with its two kicks (and the drift) on the device."""

    def permute(self, perm):
        raise RuntimeError("the CUDA engine does not re-sort particles")

    def before_forces(self, dt):
        from graindrag.gpu import kernels as G

        s = self.sim
        d = s.dev
        G.k_kick_drift[G.blocks(s.n), G.THREADS](d["x"], d["v"], d["omega"], d["f"], d["tau"],
                                                  d["inv_mass"], d["inv_inertia"], dt)
        s._host_stale = True
        return dt

    def after_forces(self, dt):
        from graindrag.gpu import kernels as G

        s = self.sim
        d = s.dev
        G.k_kick[G.blocks(s.n), G.THREADS](d["v"], d["omega"], d["f"], d["tau"], d["inv_mass"],
                                            d["inv_inertia"], dt)


class CudaSimulation(Simulation):
    """A Simulation whose arrays live on a CUDA device; same API, velocity Verlet only."""

    _DEVICE_ARRAYS = ("x", "v", "omega", "image", "f", "tau", "floor_hist")

    def __init__(self, state, box, materials, dt_s, **kw):
        if kw.get("integrator", "verlet") != "verlet":
            raise ConfigError("integrator", kw["integrator"],
                              "the CUDA engine integrates with velocity Verlet only")
        from numba import cuda

        self._cuda = cuda
        self.dev = None
        self._host_stale = False
        kw["sort_every"] = 10**12  # the device list needs no spatial sort
        super().__init__(state, box, materials, dt_s, **kw)
        self.integrator = _DeviceVerlet()
        self.integrator.attach(self)

    # ------------------------------------------------------------ transfers
    def _upload(self):
        cuda = self._cuda
        n = self.n
        kn, kt, zeta, xt, mu = self.table.arrays()
        self.dev = dict(
            x=cuda.to_device(self.x), v=cuda.to_device(self.v), omega=cuda.to_device(self.omega),
            image=cuda.to_device(self.image), f=cuda.to_device(self.f),
            tau=cuda.to_device(self.tau), radius=cuda.to_device(self.radius),
            mass=cuda.to_device(self.mass), species=cuda.to_device(self.species),
            inv_mass=cuda.to_device(self.inv_mass), inv_inertia=cuda.to_device(self.inv_inertia),
            large=cuda.to_device(self.large.astype(np.int8)),
            large_ids=cuda.to_device(np.flatnonzero(self.large).astype(np.int64)),
            kn=cuda.to_device(kn), kt=cuda.to_device(kt), zeta=cuda.to_device(zeta),
            xt=cuda.to_device(xt), mu=cuda.to_device(mu), meff_t=cuda.to_device(self.meff_t),
            etan_t=cuda.to_device(self.etan_t),
            floor_hist=cuda.to_device(np.zeros((n, 3))),
            floor_force=cuda.device_array((n, 3)), ncontact=cuda.device_array(n, np.int32),
            worst=cuda.device_array(n), partner=cuda.device_array(n, np.int64),
            row_ptr=cuda.to_device(np.zeros(n + 1, np.int64)),
            nbr=cuda.to_device(np.zeros(1, np.int32)), hist=cuda.to_device(np.zeros((1, 3))),
            x_ref=cuda.to_device(self.x.copy()), max_disp=cuda.device_array(1))
        self._host_stale = False

    def _pull(self):
        """Bring the host copies up to date (readers, checkpoints, checks)."""
        if self.dev is None or not self._host_stale:
            return
        for name in self._DEVICE_ARRAYS:
            setattr(self, name, self.dev[name].copy_to_host())
        self._host_stale = False

    # ------------------------------------------------------ step primitives
    def _apply_motions(self, t):
        if not self.motions:
            return
        from graindrag.gpu import kernels as G

        for ids, motion in self.motions:
            pos, vel = motion(t)
            idx = np.ascontiguousarray(ids, dtype=np.int64)  # no re-sort: index = id
            G.k_set_rows[G.blocks(len(idx)), G.THREADS](
                self.dev["x"], self.dev["v"], self.dev["image"], idx,
                np.ascontiguousarray(pos, dtype=np.float64),
                np.ascontiguousarray(vel, dtype=np.float64))
        self._host_stale = True

    def _neighbours_due(self) -> bool:
        from graindrag.gpu import kernels as G

        out = self.dev["max_disp"]
        out.copy_to_device(np.zeros(1))
        G.k_max_displacement[G.blocks(self.n), G.THREADS](self.dev["x"], self.dev["x_ref"], out)
        return float(out.copy_to_host()[0]) > (0.5 * self.skin) ** 2

    def _rebuild(self):
        from graindrag.gpu import kernels as G

        cuda = self._cuda
        if self.dev is None:
            self._upload()
        d = self.dev
        n = self.n
        nb = G.blocks(n)
        lx, lz = self.box.length_x_m, self.box.length_z_m
        G.k_wrap[nb, G.THREADS](d["x"], d["image"], lx, lz)
        yr = cuda.to_device(np.array([np.inf, -np.inf]))
        G.k_yrange[nb, G.THREADS](d["x"], yr)
        ymin, ymax = yr.copy_to_host()
        cutoff = 2 * self.rmax_small + self.skin
        ncx = max(1, int(lx // cutoff))
        ncz = max(1, int(lz // cutoff))
        y0 = float(ymin) - cutoff
        cy = cutoff
        ncy = max(1, int((float(ymax) + cutoff - y0) // cy) + 1)
        limit = 4 * n + 1000
        if ncx * ncy * ncz > limit:
            ncy = max(1, limit // (ncx * ncz))
            cy = (float(ymax) + cutoff - y0) / ncy * (1 + 1e-12)
        cx, cz = lx / ncx, lz / ncz
        ncell = ncx * ncy * ncz
        cell = cuda.device_array(n, np.int64)
        count = cuda.to_device(np.zeros(ncell, np.int64))
        G.k_cell_count[nb, G.THREADS](d["x"], d["large"], y0, cx, cy, cz, ncx, ncy, ncz, cell,
                                       count)
        start = np.zeros(ncell + 1, np.int64)
        np.cumsum(count.copy_to_host(), out=start[1:])
        cell_start = cuda.to_device(start)
        cursor = cuda.to_device(np.zeros(ncell, np.int64))
        cell_atoms = cuda.device_array(max(int(start[-1]), 1), np.int64)
        G.k_cell_fill[nb, G.THREADS](cell, cell_start, cursor, cell_atoms)
        grid = (d["x"], d["radius"], d["large"], d["large_ids"], cell_start, cell_atoms, y0, cx,
                cy, cz, ncx, ncy, ncz, lx, lz, self.skin, self.rmax_small)
        row_len = cuda.device_array(n, np.int64)
        G.k_count_rows[nb, G.THREADS](*grid, row_len, cuda.device_array(1, np.int32))
        row_ptr = np.zeros(n + 1, np.int64)
        np.cumsum(row_len.copy_to_host(), out=row_ptr[1:])
        nnz = int(row_ptr[-1])
        d_row_ptr = cuda.to_device(row_ptr)
        nbr = cuda.device_array(max(nnz, 1), np.int32)
        hist = cuda.device_array((max(nnz, 1), 3))
        G.k_fill_rows[nb, G.THREADS](*grid, d_row_ptr, nbr, hist, d["row_ptr"], d["nbr"],
                                      d["hist"])
        d["row_ptr"], d["nbr"], d["hist"] = d_row_ptr, nbr, hist
        d["x_ref"] = cuda.to_device(d["x"].copy_to_host())
        self.row_ptr = row_ptr
        self.pairs_listed = nnz
        self.n_builds += 1
        self._host_stale = True

    def _compute_forces(self, update: bool):
        from graindrag.gpu import kernels as G

        d = self.dev
        g = self.gravity
        G.k_forces[G.blocks(self.n), G.THREADS](
            d["x"], d["v"], d["omega"], d["radius"], d["mass"], d["species"], d["inv_mass"],
            d["row_ptr"], d["nbr"], d["hist"], self.box.length_x_m, self.box.length_z_m,
            d["kn"], d["kt"], d["zeta"], d["xt"], d["mu"], d["meff_t"], d["etan_t"],
            self.table.floor_species, bool(self.box.floor), self.no_attraction, self.dt, update,
            g[0], g[1], g[2], d["f"], d["tau"], d["floor_hist"], d["floor_force"],
            d["ncontact"], d["worst"], d["partner"])
        self._host_stale = True

    def check(self):
        from graindrag.gpu import kernels as G

        out = self._cuda.to_device(np.array([self.n], np.int64))
        G.k_nonfinite[G.blocks(self.n), G.THREADS](self.dev["x"], self.dev["v"], out)
        bad = int(out.copy_to_host()[0])
        if bad < self.n:
            raise SimulationBlowUp(self.step_count, bad, "non-finite position or velocity")
        worst = self.dev["worst"].copy_to_host()
        i = int(np.argmax(worst)) if self.n else 0
        if self.n and worst[i] > self.max_overlap_fraction:
            j = int(self.dev["partner"].copy_to_host()[i])
            what = "the floor" if j == -2 else f"particle {j}"
            raise SimulationBlowUp(self.step_count, i,
                                   f"overlap {worst[i]:.3g} of the smaller radius with {what} "
                                   f"exceeds max_overlap_fraction {self.max_overlap_fraction}")

    # --------------------------------------------------------------- readers
    def particle(self, particle_id: int) -> dict:
        self._pull()
        return super().particle(particle_id)

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None):
        self._pull()
        return super().count_moving_along(direction, speeds_m_per_s, exclude_id)

    def contacts_of(self, particle_id: int) -> int:
        return int(self.dev["ncontact"][int(particle_id):int(particle_id) + 1].copy_to_host()[0])

    def _listed_pairs(self):
        """Each pair once (i < j) from the device's full list."""
        nbr = self.dev["nbr"].copy_to_host()[: self.pairs_listed].astype(np.int64)
        rows = np.repeat(np.arange(self.n), np.diff(self.row_ptr))
        keep = rows < nbr
        self._pair_slots = np.flatnonzero(keep)
        return rows[keep], nbr[keep]

    def contact_forces(self):
        self._pull()
        hist_full = self.dev["hist"].copy_to_host()[: self.pairs_listed]
        rows, j = self._listed_pairs()
        self.hist = hist_full[self._pair_slots]  # the (i, j) copies, i < j
        return super().contact_forces()

    @property
    def floor_force_N(self):
        return self.dev["floor_force"].copy_to_host()

    def diagnostics(self) -> dict:
        self._pull()
        from graindrag.kernels import forces as KF

        et, er = KF.kinetic_energy(self.v, self.omega, self.inv_mass, self.inv_inertia)
        nc = self.dev["ncontact"].copy_to_host()
        worst = self.dev["worst"].copy_to_host()
        return dict(step=self.step_count, time_s=self.time_s, kinetic_translational_J=float(et),
                    kinetic_rotational_J=float(er), contacts=int(nc.sum()) // 2,
                    max_overlap_fraction=float(worst.max()) if self.n else 0.0,
                    neighbour_builds=self.n_builds, pairs_listed=self.pairs_listed // 2,
                    device="cuda")

    def checkpoint(self) -> dict:
        self._pull()
        d = self.dev
        return dict(sim_x=self.x.copy(), sim_v=self.v.copy(), sim_omega=self.omega.copy(),
                    sim_image=self.image.copy(), sim_f=self.f.copy(), sim_tau=self.tau.copy(),
                    sim_floor_hist=d["floor_hist"].copy_to_host(), sim_row_ptr=self.row_ptr.copy(),
                    sim_nbr=d["nbr"].copy_to_host(), sim_hist=d["hist"].copy_to_host(),
                    sim_x_ref=d["x_ref"].copy_to_host(),
                    sim_scalars=np.array([self.step_count, self.time_s, self.n_builds,
                                          self.pairs_listed], dtype=np.float64))

    def restore(self, saved: dict):
        cuda = self._cuda
        for name in ("x", "v", "omega", "image", "f", "tau"):
            setattr(self, name, np.array(saved[f"sim_{name}"]))
            self.dev[name] = cuda.to_device(getattr(self, name))
        self.dev["floor_hist"] = cuda.to_device(np.array(saved["sim_floor_hist"]))
        self.row_ptr = np.array(saved["sim_row_ptr"])
        self.dev["row_ptr"] = cuda.to_device(self.row_ptr)
        self.dev["nbr"] = cuda.to_device(np.array(saved["sim_nbr"]))
        self.dev["hist"] = cuda.to_device(np.array(saved["sim_hist"]))
        self.dev["x_ref"] = cuda.to_device(np.array(saved["sim_x_ref"]))
        sc = saved["sim_scalars"]
        self.step_count, self.time_s = int(sc[0]), float(sc[1])
        self.n_builds, self.pairs_listed = int(sc[2]), int(sc[3])
        self._host_stale = False


def _pulling(name):
    base = getattr(Simulation, name)

    def get(self):
        self._pull()
        return base.fget(self)

    return property(get, doc=base.__doc__)


for _name in ("position_m", "unwrapped_position_m", "velocity_m_per_s", "omega_rad_per_s",
              "force_N", "torque_N_m", "state"):
    setattr(CudaSimulation, _name, _pulling(_name))
