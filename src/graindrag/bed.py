"""Beds: poured from a cubic lattice, settled by a stated criterion, reported, cached.

Settled means: kinetic energy per grain below ``bed.settle_kinetic_fraction`` x
m_p g d_p *and* every grain slower than ``bed.settle_speed_m_per_s``, checked every
1000 steps; a bed that has not settled after ``bed.max_settle_time_s`` is an error.
Once the kinetic criterion holds, grains still faster than the limit are rattlers
(the contact law has no rolling resistance: a grain rolling on the flat floor keeps
its speed): every grain's velocity and spin are then zeroed (the quench,
``settle_check``) and the criterion checked again 1000 steps later; the report
counts the quenches.

Beds are cached under ``$GRAINDRAG_CACHE`` (default ``~/.cache/graindrag``) keyed by
``Scenario.bed_digest()`` (grains, bed, numerics, graindrag version and the engine's
``kernels.PHYSICS_VERSION``), as an .npz of the state with its contact history (the
tangential springs of every grain pair and floor contact) and a .json of the report,
the provenance and the .npz's SHA-256, both written atomically.  A cached bed that
fails its checksum or cannot be read is reported in one line and poured again.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from graindrag import __version__, kernels
from graindrag._files import atomic_write, file_sha256, load_arrays, save_arrays
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError, CorruptFile, NotSettled
from graindrag.lammps import bridge as lammps_bridge
from graindrag.scenario import Scenario
from graindrag.simulation import Simulation
from graindrag.stability import check_bed
from graindrag.state import Box, ContactHistory, State, cubic_lattice

G = STANDARD_GRAVITY_M_PER_S2


def cache_dir() -> Path:
    return Path(os.environ.get("GRAINDRAG_CACHE", Path.home() / ".cache" / "graindrag"))


def box_of(sc: Scenario) -> Box:
    return Box(length_x_m=sc.bed.length_x_m, length_z_m=sc.bed.length_z_m)


def make_simulation(sc: Scenario, state: State, materials=None) -> Simulation:
    """The engine of the scenario's ``numerics.device`` for this state
    (:meth:`Simulation.from_scenario`, the one factory; kept under this name)."""
    return Simulation.from_scenario(sc, state, materials)


def settled(
    sim: Simulation, sc: Scenario, speed_limit_m_per_s: float | None = None
) -> tuple[bool, float, float]:
    """(criterion met, kinetic energy per grain / (m_p g d_p), largest grain speed m/s);
    the speed limit is ``bed.settle_speed_m_per_s`` unless given."""
    free = ~sim.driven_by_id
    v = sim.velocity_m_per_s  # by id (from the device for the CUDA engine)
    ke = 0.5 * np.sum(sim.mass_kg[free, None] * v[free] ** 2) / max(free.sum(), 1)
    ke_ratio = ke / (sc.grain_mass_kg * G * sc.grains.diameter_m)
    vmax = float(np.sqrt((v[free] ** 2).sum(axis=1)).max()) if free.any() else 0.0
    limit = sc.bed.settle_speed_m_per_s if speed_limit_m_per_s is None else speed_limit_m_per_s
    ok = ke_ratio < sc.bed.settle_kinetic_fraction and vmax < limit
    return ok, float(ke_ratio), vmax


def settle_check(sim: Simulation, sc: Scenario, speed_limit_m_per_s: float | None = None):
    """One check of the settle criterion, with the quench: once the kinetic criterion is
    met but some grains are still faster than the limit (rattlers rolling on the floor or
    in a cage: the contact law has no rolling resistance, so they never stop), the free
    grains' velocities and spins are zeroed (``Simulation.stop_grains``; the springs and
    forces stay) and the criterion is checked again at the next check.
    Returns (settled, ke ratio, vmax, quenched)."""
    ok, ke, vmax = settled(sim, sc, speed_limit_m_per_s)
    if not ok and ke < sc.bed.settle_kinetic_fraction:
        sim.stop_grains()
        return False, ke, vmax, True
    return ok, ke, vmax, False


def settle(
    sim: Simulation,
    sc: Scenario,
    max_time_s: float,
    progress=None,
    what="bed",
    speed_limit_m_per_s: float | None = None,
    checkpoint=None,
) -> dict:
    """Run until settled (checked every 1000 steps, with the quench of
    :func:`settle_check`); returns dict(settle_time_s, kinetic_ratio, max_speed_m_per_s,
    quenches, speed_limit_m_per_s).

    ``checkpoint = (path, every_s, key)``: the settling so far is saved there (atomically,
    with a checksum) at a check at least ``every_s`` of wall time after the last save, and
    a settle that finds a checkpoint of the same ``key`` there goes on from it, to the
    same state, bit for bit, as one never stopped (with the same threads).  A damaged
    checkpoint is reported and the settle starts afresh."""
    import time

    t0 = sim.time_s
    quenches = 0
    limit = sc.bed.settle_speed_m_per_s if speed_limit_m_per_s is None else speed_limit_m_per_s
    last_save = time.perf_counter()
    if checkpoint is not None and Path(checkpoint[0]).exists():
        try:
            saved = load_arrays(checkpoint[0], "pour checkpoint")
            if str(saved.get("key")) != checkpoint[2]:
                raise CorruptFile(checkpoint[0], "belongs to another bed")
            t0, quenches = float(saved.pop("settle_t0")), int(saved.pop("settle_quenches"))
            saved.pop("key")
            sim.restore(saved)
            print(
                f"{checkpoint[0]}: resuming the {what} at t = {sim.time_s:.4g} s",
                file=sys.stderr,
                flush=True,
            )
        except (CorruptFile, KeyError, ValueError) as e:
            # damaged, or written by a version whose engine saves other arrays
            Path(checkpoint[0]).unlink(missing_ok=True)
            if not isinstance(e, CorruptFile):
                e = CorruptFile(checkpoint[0], f"not this engine's ({type(e).__name__}: {e})")
            print(f"{e}; settling the {what} afresh", file=sys.stderr, flush=True)
    while True:
        sim.run(1000)
        ok, ke, vmax, quenched = settle_check(sim, sc, limit)
        quenches += quenched
        if checkpoint is not None and not ok and time.perf_counter() - last_save >= checkpoint[1]:
            save_arrays(
                checkpoint[0],
                dict(
                    **sim.checkpoint(),
                    key=np.array(checkpoint[2]),
                    settle_t0=np.array(t0),
                    settle_quenches=np.array(quenches),
                ),
            )
            last_save = time.perf_counter()
        if progress is not None:
            progress(sim, ke, vmax)
        if ok:
            return dict(
                settle_time_s=sim.time_s - t0,
                kinetic_ratio=ke,
                max_speed_m_per_s=vmax,
                quenches=quenches,
                speed_limit_m_per_s=limit,
            )
        if sim.time_s - t0 > max_time_s:
            not_settled(sim, sc, what, max_time_s, ke, vmax, limit)


def not_settled(sim, sc, what, max_time_s, ke, vmax, limit):
    # a dt beyond the bed's stability limit never settles: say so first
    check_bed(sim)
    raise NotSettled(
        f"the {what} did not settle within {max_time_s} s: kinetic energy "
        f"per grain {ke:.2e} m g d (limit {sc.bed.settle_kinetic_fraction:g}),"
        f" fastest grain {vmax:.2e} m/s (limit {limit:g}); raise "
        "the max settle time or loosen the criterion"
    )


def pour(sc: Scenario, progress=None, checkpoint=None) -> tuple[State, dict]:
    """Pour the scenario's bed from a cubic lattice with random velocities and settle it
    (``checkpoint``: as :func:`settle`'s)."""
    return _pour(sc, progress, checkpoint=checkpoint)


def _pour(sc: Scenario, progress=None, intruder=None, checkpoint=None) -> tuple[State, dict]:
    """The pour; ``intruder = (centre, radius, IntruderSpec)``: held there while the bed
    is poured around it (lattice sites it overlaps left out, as many grains fewer as it
    displaces at the random packing fraction; it is the last particle)."""
    d = sc.grains.largest_diameter_m  # the lattice is spaced for the largest grain
    box = box_of(sc)
    spacing = sc.bed.lattice_spacing_factor * d
    per_layer = int(box.length_x_m // spacing) * int(box.length_z_m // spacing)
    if per_layer < 1:
        raise ConfigError("bed.length_x_m", box.length_x_m, "too small for one grain")
    want = sc.n_grains_estimate()
    if intruder is not None:
        centre, R, spec = intruder
        want -= int(0.6 * (R / (0.5 * d)) ** 3)  # the grains it displaces
        layers = max(1, math.ceil(want / per_layer)) + int(math.ceil(2 * R / spacing)) + 1
        pos = cubic_lattice(box, 0.5 * d, spacing, layers)
        far = np.linalg.norm(pos - centre, axis=1) > R + 0.5 * d + 0.05 * d
        pos = pos[far][:want]  # the lattice fills layer by layer from the floor up
    else:
        layers = max(1, math.ceil(want / per_layer))
        pos = cubic_lattice(box, 0.5 * d, spacing, layers)
    rng = np.random.default_rng(sc.bed.seed)
    vel = rng.normal(0.0, sc.bed.initial_speed_m_per_s / math.sqrt(3), pos.shape)
    mats = [sc.grains.material()]
    # sizes from their own stream: a mono bed's velocities are those it always had
    radius = 0.5 * sc.grains.diameters(pos.shape[0], np.random.default_rng([sc.bed.seed, 1]))
    state = State.spheres(pos, radius, mats, velocity_m_per_s=vel)
    if intruder is not None:
        mats = [sc.grains.material(), spec.material()]
        mass = spec.density_kg_per_m3 * 4 / 3 * math.pi * R**3
        n = state.n
        state = State(
            np.vstack([state.position_m, centre]),
            np.vstack([state.velocity_m_per_s, np.zeros(3)]),
            np.vstack([state.omega_rad_per_s, np.zeros(3)]),
            np.append(state.radius_m, R),
            np.append(state.mass_kg, mass),
            np.append(np.zeros(n, np.int64), 1),
            np.append(np.zeros(n, bool), True),
        )
    sim = Simulation.from_scenario(sc, state, mats)
    how = settle(sim, sc, sc.bed.max_settle_time_s, progress, checkpoint=checkpoint)
    rep = report(sim, sc)
    rep.update(how, lattice_layers=layers, stability=bed_stability(sim))
    return sim.state, rep


def bed_stability(sim) -> dict:
    """The time step against the fastest mode of the bed's contact network
    (:func:`graindrag.stability.check_bed`: refuses beyond the integrator's limit naming
    the mode and the largest stable dt, warns within 10 %); its report, JSON-ready."""
    rep = check_bed(sim)
    return {k: (v if isinstance(v, (str, int)) else float(v)) for k, v in rep.items()}


def imported(sc: Scenario) -> tuple[State, dict]:
    """A bed from a LAMMPS data file or dump (``bed.import_file``), checked against the
    scenario (box lengths, one grain size) and reported like a poured one."""
    path = sc.bed.import_file
    rho = [sc.grains.density_kg_per_m3, sc.intruder.density_kg_per_m3]
    if str(path).endswith(".data"):
        st, (lx, lz), _ = lammps_bridge.read_data_file(path)
    else:
        st, (lx, lz), _ = lammps_bridge.read_dump(path, densities_kg_per_m3=rho)
    for field, want, got in (
        ("bed.length_x_m", sc.bed.length_x_m, lx),
        ("bed.length_z_m", sc.bed.length_z_m, lz),
    ):
        if abs(got - want) > 1e-9 * want:
            raise ConfigError(field, want, f"{path} has a box {got!r} m long in this direction")
    if np.any(st.species != 0) or not np.allclose(
        st.radius_m, 0.5 * sc.grains.diameter_m, rtol=1e-9
    ):
        raise ConfigError(
            "bed.import_file",
            path,
            "must hold grains of type 1 only, of "
            f"diameter grains.diameter_m = {sc.grains.diameter_m}",
        )
    mass = sc.grains.density_kg_per_m3 * (4.0 / 3.0) * math.pi * st.radius_m**3
    st = State(
        st.position_m, st.velocity_m_per_s, st.omega_rad_per_s, st.radius_m, mass, st.species
    )
    sim = Simulation.from_scenario(sc, st, [sc.grains.material()])
    rep = report(sim, sc)
    _, ke, vmax = settled(sim, sc)
    rep.update(imported_from=str(path), kinetic_ratio=ke, max_speed_m_per_s=vmax)
    return sim.state, rep


def free_surface_m(x: np.ndarray, radius: np.ndarray, box: Box, column_m: float) -> float:
    """Mean over columns (column_m wide in x and z) of the highest grain top."""
    nx = max(1, int(box.length_x_m // column_m))
    nz = max(1, int(box.length_z_m // column_m))
    ix = np.minimum((x[:, 0] % box.length_x_m) / box.length_x_m * nx, nx - 1).astype(int)
    iz = np.minimum((x[:, 2] % box.length_z_m) / box.length_z_m * nz, nz - 1).astype(int)
    top = np.full(nx * nz, np.nan)
    np.fmax.at(top, ix * nz + iz, x[:, 1] + radius)
    return float(np.nanmean(top))


def packing_profile(x, radius, box: Box, slab_m: float, y_max_m: float):
    """Packing fraction in horizontal slabs (exact sphere-slab volumes)."""
    nslab = max(1, int(math.ceil(y_max_m / slab_m)))
    vol = np.zeros(nslab)

    def prim(t, r):  # integral of pi (r^2 - s^2) ds from 0 to t
        return math.pi * (r * r * t - t**3 / 3)

    for off in range(int(math.ceil(2 * radius.max() / slab_m)) + 1):
        k = np.floor((x[:, 1] - radius) / slab_m).astype(int) + off
        lo = k * slab_m - x[:, 1]
        hi = lo + slab_m
        a = np.clip(lo, -radius, radius)
        b = np.clip(hi, -radius, radius)
        v = prim(b, radius) - prim(a, radius)
        ok = (k >= 0) & (k < nslab) & (v > 0)
        np.add.at(vol, k[ok], v[ok])
    centers = (np.arange(nslab) + 0.5) * slab_m
    return centers, vol / (box.length_x_m * box.length_z_m * slab_m)


def report(sim: Simulation, sc: Scenario) -> dict:
    d = sc.grains.diameter_m
    x = sim.position_m
    free = ~sim.driven_by_id
    r = sim.radius_m
    surface = free_surface_m(x[free], r[free], sim.box, 2 * d)
    y, phi = packing_profile(x[free], r[free], sim.box, 0.5 * d, surface + d)
    bulk = phi[(y > 0.2 * surface) & (y < 0.8 * surface)]
    diag = sim.diagnostics()
    return dict(
        n_grains=int(free.sum()),
        free_surface_m=surface,
        packing_fraction_bulk=float(bulk.mean()) if bulk.size else float("nan"),
        packing_profile_y_m=y.tolist(),
        packing_profile=phi.tolist(),
        coordination_number=2.0 * diag["contacts"] / max(int(free.sum()), 1),
        floor_load_over_weight=float(sim.floor_force_N[:, 1].sum() / (sim.mass_kg[free].sum() * G)),
    )


def bed(sc: Scenario, progress=None, use_cache: bool = True) -> tuple[State, dict]:
    """The settled bed of this scenario, from the cache if it was poured before.

    With ``bed.pour_material`` the bed is the one poured with that material (shared
    with every scenario poured the same way); the grains then get their own density.
    """
    root = cache_dir() / "beds"
    key = sc.bed_digest()
    st, rep = _poured(sc.pour_scenario(), progress, use_cache, root, key)
    if sc.bed.pour_material is not None:  # the grains take their own density
        mass = sc.grains.density_kg_per_m3 * (4.0 / 3.0) * math.pi * st.radius_m**3
        st = State(
            st.position_m,
            st.velocity_m_per_s,
            st.omega_rad_per_s,
            st.radius_m,
            mass,
            st.species,
            history=st.history,
        )
    return st, rep


def cached(sc: Scenario):
    """The scenario's bed (State, report) if it is in the cache, else None (never pours)."""
    root = cache_dir() / "beds"
    key = sc.bed_digest()
    if not ((root / f"{key}.npz").exists() and (root / f"{key}.json").exists()):
        return None
    return bed(sc)


def _load_cached(npz: Path, meta: Path) -> tuple[State, dict]:
    """A cached bed, checked against the checksum its JSON records; raises
    :class:`CorruptFile` (one line: which file, what is wrong) on any damage."""
    try:
        prov = json.loads(meta.read_text())
        want = prov["npz_sha256"]
        rep = prov["report"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise CorruptFile(meta, f"unreadable or incomplete ({type(e).__name__})") from None
    got = file_sha256(npz)
    if got != want:
        raise CorruptFile(npz, f"checksum {got[:12]}... differs from the recorded {want[:12]}...")
    try:
        with np.load(npz) as data:
            hist = ContactHistory(
                data["hist_pairs"], data["hist_pair_xi"], data["hist_floor"], data["hist_floor_xi"]
            )
            driven = data["driven"] if "driven" in data.files else None
            st = State(
                data["x"],
                data["v"],
                data["w"],
                data["r"],
                data["m"],
                data["s"],
                driven,
                history=hist,
            )
    except Exception as e:  # a file that passes its checksum but not its layout
        raise CorruptFile(npz, f"unreadable ({type(e).__name__}: {e})") from None
    return st, rep


def around_intruder(
    sc: Scenario, progress=None, use_cache: bool = True
) -> tuple[State, np.ndarray, dict]:
    """The bed poured around the held intruder (``intruder.insertion = "pour_around"``):
    grains (the last particle is the intruder, driven, at rest) with their contact
    history, the intruder's centre, and the report (``intruder_depth_m``: the depth
    actually reached below the settled surface).  Cached like a bed, keyed by the bed's
    digest and the intruder."""
    import hashlib

    R = sc.intruder_radius_m
    centre = np.array(
        [0.25 * sc.bed.length_x_m, sc.bed.height_m - sc.intruder.depth_m, 0.5 * sc.bed.length_z_m]
    )
    ident = json.dumps(
        dict(
            bed=sc.bed_digest(),
            intruder=sc.intruder.model_dump(
                mode="json",
                exclude={"insertion", "grow_time_s", "grow_from_fraction"},
                exclude_none=True,
            ),  # fields added later as None leave the keys alone
            centre=centre.tolist(),
        ),
        sort_keys=True,
    )
    key = "around-" + hashlib.sha256(ident.encode()).hexdigest()[:16]
    ps = sc.pour_scenario()

    def make(_sc, prog, checkpoint):
        return _pour(ps, prog, intruder=(centre, R, sc.intruder), checkpoint=checkpoint)

    st, rep = _poured(ps, progress, use_cache, cache_dir() / "beds", key, make=make)
    rep["intruder_depth_m"] = float(rep["free_surface_m"] - centre[1])
    if sc.bed.pour_material is not None:  # the grains take their own density
        mass = st.mass_kg.copy()
        g = st.species == 0
        mass[g] = sc.grains.density_kg_per_m3 * (4.0 / 3.0) * math.pi * st.radius_m[g] ** 3
        st = State(
            st.position_m,
            st.velocity_m_per_s,
            st.omega_rad_per_s,
            st.radius_m,
            mass,
            st.species,
            st.driven,
            history=st.history,
        )
    return st, centre, rep


def state_fingerprint(st: State) -> str:
    """SHA-256 (16 hex digits) of a packing's state: positions, velocities, spins, radii and
    tangential springs, bit for bit. Two beds of one digest poured by builds that round
    differently (another CPU's code generation under fastmath, another Numba thread
    count, another Numba or LLVM) are different packings; this tells them apart where
    the digest, which hashes only the inputs, cannot."""
    h = hashlib.sha256()
    hist = st.history if st.history is not None else ContactHistory.empty()
    for a in (
        st.position_m,
        st.velocity_m_per_s,
        st.omega_rad_per_s,
        st.radius_m,
        hist.pair_ids,
        hist.pair_xi_m,
        hist.floor_ids,
        hist.floor_xi_m,
    ):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _poured(sc: Scenario, progress, use_cache, root, key, make=None):
    npz, meta = root / f"{key}.npz", root / f"{key}.json"
    if use_cache and npz.exists() and meta.exists():
        try:
            st, rep = _load_cached(npz, meta)
            rep["cached"] = True
            rep["state_sha256"] = state_fingerprint(st)
            return st, rep
        except CorruptFile as e:
            print(f"{e}; pouring the bed again", file=sys.stderr, flush=True)
    root.mkdir(parents=True, exist_ok=True)
    # a long pour is checkpointed beside the cache entry it makes and resumed from there
    ckpt = root / f"{key}.pour.ckpt.npz"
    checkpoint = (ckpt, sc.output.checkpoint_every_s, key)
    if make is not None:
        st, rep = make(sc, progress, checkpoint)
    else:
        st, rep = imported(sc) if sc.bed.import_file else pour(sc, progress, checkpoint)
    h = st.history if st.history is not None else ContactHistory.empty()

    def save(tmp):
        with open(tmp, "wb") as fh:
            np.savez(
                fh,
                x=st.position_m,
                v=st.velocity_m_per_s,
                w=st.omega_rad_per_s,
                r=st.radius_m,
                m=st.mass_kg,
                s=st.species,
                driven=st.driven,
                hist_pairs=h.pair_ids,
                hist_pair_xi=h.pair_xi_m,
                hist_floor=h.floor_ids,
                hist_floor_xi=h.floor_xi_m,
            )

    atomic_write(npz, save)
    prov = dict(
        report=rep,
        digest=key,
        graindrag=__version__,
        physics=kernels.PHYSICS_VERSION,
        seed=sc.bed.seed,
        npz_sha256=file_sha256(npz),
        scenario=sc.model_dump(mode="json"),
    )
    atomic_write(meta, lambda tmp: tmp.write_text(json.dumps(prov, indent=1)))
    ckpt.unlink(missing_ok=True)
    rep["cached"] = False
    rep["state_sha256"] = state_fingerprint(st)
    return st, rep
