"""LAMMPS side by side: the same state and physics as a LAMMPS data file and input deck.

The PyPI ``lammps`` wheel links against ``libmpi.so.12``, which the ``mpich``
wheel installs under the environment's ``lib/``; :func:`import_lammps` loads it
first, so no user ever sets ``LD_LIBRARY_PATH`` by hand.

Physics mapping (our contact law is LAMMPS ``gran/hooke/history`` term by term):

* grains: ``pair_style gran/hooke/history kn kt gamma_n gamma_t mu 1`` with
  ``gamma_n = 2 zeta sqrt(kn / meff)`` for the grain-grain meff (m/2 for one grain
  size: LAMMPS has one global gamma_n, so this mapping is exact only for a single
  grain size and material) and ``gamma_t = xt gamma_n``;
* floor: ``fix wall/gran granular hooke kn gamma_n damping mass_velocity tangential
  linear_history kt xt mu yplane 0 NULL`` with meff = m (classic
  ``fix wall/gran hooke/history`` did not accumulate tangential history for a
  flat wall in the 22 Jul 2025 build; the granular form does);
* ``fix gravity``, ``fix nve/sphere`` (velocity Verlet), periodic x and z.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from graindrag.errors import ConfigError
from graindrag.state import State

INSTALL_HINT = "LAMMPS is not installed: pip install 'graindrag[lammps]' (brings lammps and mpich)"


def mpi_library_dir() -> Path | None:
    """The folder holding the mpich wheel's libmpi.so.12, if there is one."""
    for base in (sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(sys.executable))):
        d = Path(base) / "lib"
        if (d / "libmpi.so.12").exists():
            return d
    return None


def import_lammps():
    """Import the ``lammps`` module after loading the MPI library it links to."""
    d = mpi_library_dir()
    if d is not None:
        ctypes.CDLL(str(d / "libmpi.so.12"), mode=ctypes.RTLD_GLOBAL)
    try:
        import lammps  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(INSTALL_HINT) from exc
    return lammps


def lammps_available() -> bool:
    try:
        import_lammps()
        return True
    except (ImportError, OSError):
        return False


def write_data_file(path, sim, y_top_m: float | None = None):
    """Write the simulation's current state as a LAMMPS ``atom_style sphere`` data file.

    Atom ids are particle ids + 1; atom types are species + 1.
    """
    st = sim.state
    lx, lz = sim.box.length_x_m, sim.box.length_z_m
    x = st.position_m.copy()
    x[:, 0] %= lx
    x[:, 2] %= lz
    ntypes = len(sim.materials)
    ytop = y_top_m if y_top_m is not None else float((x[:, 1] + st.radius_m).max()) * 1.5
    vol = 4.0 / 3.0 * math.pi * st.radius_m**3
    dens = st.mass_kg / vol
    lines = [
        "graindrag state",
        "",
        f"{st.n} atoms",
        f"{ntypes} atom types",
        "",
        f"0 {lx:.17g} xlo xhi",
        f"{min(0.0, float(x[:, 1].min()) - 1e-3):.17g} {ytop:.17g} ylo yhi",
        f"0 {lz:.17g} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    r17 = lambda a: " ".join(f"{float(t):.17g}" for t in a)  # noqa: E731
    for i in range(st.n):
        lines.append(
            f"{i + 1} {st.species[i] + 1} {r17((2 * st.radius_m[i], dens[i]))} {r17(x[i])}"
        )
    lines += ["", "Velocities", ""]
    v, w = st.velocity_m_per_s, st.omega_rad_per_s
    for i in range(st.n):
        lines.append(f"{i + 1} {r17(v[i])} {r17(w[i])}")
    Path(path).write_text("\n".join(lines) + "\n")


def physics_commands(sim, data_file: str) -> list[str]:
    """LAMMPS commands for the physics of ``sim``: units, the data file, the contact
    law, the floor, gravity and ``nve/sphere`` on the grains (driven bodies, species 1
    = type 2, form the group ``driven``; no fix moves them yet).

    Grains are species 0 (type 1).  The contact law is the model's
    (``model.lammps_contact``): for the linear model ``gran/hooke/history``, which needs
    grains of one size and one set of contact coefficients, and with a driven body
    ``damping="lammps_gran"`` (it has one gamma_n); for Hertz-Mindlin ``pair granular``
    with every type pair's coefficients.
    """
    free = ~sim.driven_by_id
    if np.any(sim.species_by_id[free] != 0) or np.any(sim.species_by_id[sim.driven_by_id] != 1):
        raise ValueError("grains must be species 0 and driven bodies species 1")
    pair, wall = sim.model.lammps_contact(sim)  # the contact model's own mapping
    g = sim.gravity
    gmag = float(np.linalg.norm(g))
    grains = "grains" if sim.driven_by_id.any() else "all"
    cmds = [
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        f"boundary p {'fm' if sim.box.floor else 'm'} p",
        # ranks split the periodic x-z footprint, never the height: the grains lie in the
        # bottom of a box whose top is left open, so a cut in y would idle a rank
        "processors * 1 *",
        "comm_modify vel yes",
        f"read_data {data_file}",
        *pair,
        f"neighbor {sim.skin!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"timestep {sim.dt!r}",
    ]
    if sim.driven_by_id.any():
        cmds += ["group grains type 1", "group driven type 2"]
    cmds.append(f"fix integrate {grains} nve/sphere")
    if gmag > 0:
        d = [float(t) for t in g / gmag]
        cmds.append(f"fix gravity {grains} gravity {gmag!r} vector {d[0]!r} {d[1]!r} {d[2]!r}")
    if sim.box.floor:
        wiggle = ""
        vib = sim.floor_motion
        if vib is not None:
            # wiggle counts its time from the step the fix is defined: here, now
            if abs(vib.start_time_s - sim.time_s) > 0.5 * sim.dt:
                raise ConfigError(
                    "floor.start_time_s",
                    vib.start_time_s,
                    f"LAMMPS's wiggle starts when its fix is defined (t = "
                    f"{sim.time_s:g} s here): start the vibration then",
                )
            wiggle = " " + vib.lammps_keyword()
        cmds.append(f"fix floor {grains} wall/gran granular {wall} yplane 0.0 NULL{wiggle}")
    return cmds


def input_deck(
    sim, data_file: str, n_steps: int, thermo_every: int = 0, force_file: str | None = None
) -> list[str]:
    """LAMMPS commands for the same physics as ``sim`` (``physics_commands``), driven
    bodies moving on with their current velocity (``fix move linear``), and a run.

    With ``force_file`` the total force on the driven bodies is written there every
    step (``fix ave/time``, full precision: the default %g loses digits).
    """
    cmds = physics_commands(sim, data_file)
    if sim.driven_by_id.any():
        v = [float(t) for t in sim.velocity_m_per_s[sim.driven_by_id][0]]
        cmds.append(f"fix drive driven move linear {v[0]!r} {v[1]!r} {v[2]!r}")
    if force_file and sim.driven_by_id.any():
        cmds += [
            "compute fdrv driven reduce sum fx fy fz",
            f"fix fout all ave/time 1 1 1 c_fdrv[1] c_fdrv[2] c_fdrv[3] file {force_file} "
            'format " %.17g"',
        ]
    if thermo_every:
        cmds.append(f"thermo {thermo_every}")
    cmds.append(f"run {n_steps}")
    return cmds


def run_inprocess(sim, workdir, n_steps: int, force_file: str | None = None):
    """Run the same state for n_steps in LAMMPS (one process); returns x, v, omega by id."""
    lammps = import_lammps()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    data = workdir / "state.data"
    write_data_file(data, sim)
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        for c in input_deck(sim, str(data), n_steps, force_file=force_file):
            lmp.command(c)
        nlocal = lmp.extract_global("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:nlocal]).astype(np.int64) - 1
        order = np.argsort(ids)
        x = np.array(lmp.numpy.extract_atom("x")[:nlocal])[order]
        v = np.array(lmp.numpy.extract_atom("v")[:nlocal])[order]
        w = np.array(lmp.numpy.extract_atom("omega")[:nlocal])[order]
    finally:
        lmp.close()
    return x, v, w


def lmp_executable() -> Path:
    lammps = import_lammps()
    return Path(lammps.__file__).parent / "lmp"


def lammps_environment(environ, threads: int, mpi_lib_dir=None) -> dict:
    """The environment an ``mpirun`` of LAMMPS gets: ``environ`` with the mpich wheel's
    library directory first on LD_LIBRARY_PATH; OMP_NUM_THREADS = ``threads`` (OpenMP
    runs) or 1 unless set; and without the OMP_WAIT_POLICY graindrag set for itself at
    import (marked by GRAINDRAG_SET_OMP_WAIT_POLICY), so LAMMPS's OpenMP threads run under
    their own default; a policy the user set is passed on."""
    env = dict(environ)
    if mpi_lib_dir is not None:
        env["LD_LIBRARY_PATH"] = f"{mpi_lib_dir}:{env.get('LD_LIBRARY_PATH', '')}"
    if env.pop("GRAINDRAG_SET_OMP_WAIT_POLICY", None):  # graindrag's default, not the user's
        env.pop("OMP_WAIT_POLICY", None)
    if threads > 0:
        env["OMP_NUM_THREADS"] = str(threads)
    else:
        env.setdefault("OMP_NUM_THREADS", "1")
    return env


def run_mpi(
    deck_path, ranks: int, log_path, timeout_s: float = 3600, threads: int = 0
) -> list[dict]:
    """Run an input deck with ``mpirun -np ranks``; returns each run's loop time parsed from
    the log.  ``threads`` > 0: LAMMPS's OPENMP package, ``-sf omp -pk omp threads`` with
    that many OpenMP threads per rank (every style of the deck that has an ``/omp``
    variant uses it); 0: the plain styles with one thread per rank."""
    mpirun = Path(sys.prefix) / "bin" / "mpirun"
    cmd = [
        str(mpirun),
        "-np",
        str(ranks),
        str(lmp_executable()),
        "-in",
        str(deck_path),
        "-log",
        str(log_path),
        "-screen",
        "none",
        "-nocite",
    ]
    if threads > 0:
        cmd += ["-sf", "omp", "-pk", "omp", str(threads)]
    subprocess.run(
        cmd,
        check=True,
        env=lammps_environment(os.environ, threads, mpi_library_dir()),
        timeout=timeout_s,
    )
    text = Path(log_path).read_text()
    # "Loop time of T on P procs for S steps with N atoms", with OpenMP threads
    # "... on P procs (R MPI x T OpenMP) for ..."
    loops = re.findall(
        r"Loop time of ([0-9.eE+-]+) on (\d+) procs(?: \([^)]*\))? for (\d+) "
        r"steps with (\d+) atoms",
        text,
    )
    return [
        dict(seconds=float(a), procs=int(b), steps=int(c), atoms=int(d)) for a, b, c, d in loops
    ]


def read_data_file(path):
    """Read a LAMMPS ``atom_style sphere`` data file (as ``write_data_file`` or LAMMPS's
    ``write_data`` produce) into (State, box lengths (lx, lz), y bounds).

    Atom ids become particle order (sorted by id); types become species (type - 1);
    mass = density * 4/3 pi r^3.
    """
    lines = Path(path).read_text().splitlines()
    n = None
    bounds = {}
    sections = {}
    i = 0
    while i < len(lines):
        t = lines[i].split("#")[0].strip()
        if t.endswith(" atoms"):
            n = int(t.split()[0])
        for ax in ("x", "y", "z"):
            if t.endswith(f"{ax}lo {ax}hi"):
                lo, hi = (float(v) for v in t.split()[:2])
                bounds[ax] = (lo, hi)
        head = t.split()[0] if t else ""
        if head in ("Atoms", "Velocities"):
            rows = []
            i += 1
            while i < len(lines) and not lines[i].strip():
                i += 1
            while i < len(lines) and lines[i].strip():
                rows.append([float(v) for v in lines[i].split("#")[0].split()])
                i += 1
            sections[head] = np.array(rows)
            continue
        i += 1
    atoms = sections["Atoms"]
    order = np.argsort(atoms[:, 0])
    atoms = atoms[order]
    if atoms.shape[0] != n:
        raise ValueError(f"{path}: header says {n} atoms, Atoms section has {atoms.shape[0]}")
    radius = 0.5 * atoms[:, 2]
    mass = atoms[:, 3] * 4.0 / 3.0 * math.pi * radius**3
    v = np.zeros((n, 3))
    w = np.zeros((n, 3))
    if "Velocities" in sections:
        vel = sections["Velocities"]
        vel = vel[np.argsort(vel[:, 0])]
        v, w = vel[:, 1:4], vel[:, 4:7]
    st = State(atoms[:, 4:7], v, w, radius, mass, atoms[:, 1].astype(np.int64) - 1)
    lx = bounds["x"][1] - bounds["x"][0]
    lz = bounds["z"][1] - bounds["z"][0]
    return st, (lx, lz), bounds["y"]


def read_dump(path, densities_kg_per_m3=None):
    """Read the last frame of a LAMMPS text dump (``dump custom``) into (State, (lx, lz),
    timestep).

    Columns are found by name: ``id``, ``type``, positions ``x y z`` (or ``xu yu zu``,
    or scaled ``xs ys zs``), optional ``vx vy vz``, ``omegax omegay omegaz``,
    ``radius`` (or ``diameter``) and ``mass``.  Without ``mass`` the mass is
    density x 4/3 pi r^3 with ``densities_kg_per_m3[type - 1]``.  Atom ids become the
    particle order; types become species (type - 1).
    """
    lines = Path(path).read_text().splitlines()
    starts = [i for i, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise ValueError(f"{path}: not a LAMMPS text dump (no 'ITEM: TIMESTEP')")
    i0 = starts[-1]
    timestep = int(lines[i0 + 1])
    n = int(lines[i0 + 3])
    bounds = [[float(v) for v in lines[i0 + 5 + k].split()[:2]] for k in range(3)]
    cols = lines[i0 + 8].split()[2:]
    data = np.array([ln.split() for ln in lines[i0 + 9 : i0 + 9 + n]], dtype=float)
    if data.shape[0] != n:
        raise ValueError(f"{path}: {n} atoms announced, {data.shape[0]} read")
    col = {c: k for k, c in enumerate(cols)}

    def get(names, default=None):
        if all(c in col for c in names):
            return data[:, [col[c] for c in names]]
        if default is not None:
            return np.full((n, len(names)), default)
        raise ValueError(f"{path}: dump has no columns {' '.join(names)} (has {' '.join(cols)})")

    for need in ("id", "type"):
        if need not in col:
            raise ValueError(f"{path}: dump has no '{need}' column")
    order = np.argsort(data[:, col["id"]])
    data = data[order]
    if all(c in col for c in ("x", "y", "z")):
        x = get(("x", "y", "z"))
    elif all(c in col for c in ("xu", "yu", "zu")):
        x = get(("xu", "yu", "zu"))
    else:
        s = get(("xs", "ys", "zs"))
        x = np.column_stack([b[0] + s[:, k] * (b[1] - b[0]) for k, b in enumerate(bounds)])
    if "radius" in col:
        r = data[:, col["radius"]]
    elif "diameter" in col:
        r = 0.5 * data[:, col["diameter"]]
    else:
        raise ValueError(f"{path}: dump has no 'radius' or 'diameter' column")
    species = data[:, col["type"]].astype(np.int64) - 1
    if "mass" in col:
        m = data[:, col["mass"]]
    else:
        if densities_kg_per_m3 is None:
            raise ValueError(f"{path}: dump has no 'mass' column; give densities_kg_per_m3")
        m = np.asarray(densities_kg_per_m3, float)[species] * 4.0 / 3.0 * math.pi * r**3
    st = State(
        x, get(("vx", "vy", "vz"), 0.0), get(("omegax", "omegay", "omegaz"), 0.0), r, m, species
    )
    return st, (bounds[0][1] - bounds[0][0], bounds[2][1] - bounds[2][0]), timestep
