"""Particle snapshots: VTK (.vtu, ParaView) via meshio, and LAMMPS text dumps (OVITO).

Each snapshot carries, per particle: id, species, radius, velocity, force (total,
gravity included) and the number of touching neighbours.
"""

from __future__ import annotations

import os
from pathlib import Path

import meshio
import numpy as np


def particle_fields(sim) -> dict:
    return dict(
        id=np.arange(sim.n),
        species=sim.species_by_id.astype(np.int64),
        radius=sim.radius_m,
        velocity=sim.velocity_m_per_s,
        force=sim.force_N,
        contacts=sim.contact_counts(),
    )


def write_vtu(path, sim):
    """Points with point data; open in ParaView (Glyph filter, scale by radius)."""
    f = particle_fields(sim)
    mesh = meshio.Mesh(
        sim.position_m,
        [("vertex", np.arange(sim.n).reshape(-1, 1))],
        point_data={k: v for k, v in f.items()},
    )
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.vtu")
    mesh.write(tmp)
    os.replace(tmp, path)


def write_lammps_dump(path, sim, timestep: int):
    """A LAMMPS text dump (``ITEM: ATOMS id type radius x y z vx vy vz fx fy fz contacts``)."""
    f = particle_fields(sim)
    x = sim.position_m
    lx, lz = sim.box.length_x_m, sim.box.length_z_m
    ytop = float((x[:, 1] + f["radius"]).max()) if sim.n else 1.0
    cols = np.column_stack(
        [f["id"] + 1, f["species"] + 1, f["radius"], x, f["velocity"], f["force"], f["contacts"]]
    )
    head = (
        f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{sim.n}\n"
        f"ITEM: BOX BOUNDS pp ff pp\n0 {lx!r}\n0 {ytop!r}\n0 {lz!r}\n"
        "ITEM: ATOMS id type radius x y z vx vy vz fx fy fz contacts\n"
    )
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(head)
        np.savetxt(fh, cols, fmt=["%d", "%d"] + ["%.10g"] * 10 + ["%d"])
    os.replace(tmp, path)


def write_snapshot(directory, sim, timestep: int):
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    write_vtu(d / f"particles_{timestep:09d}.vtu", sim)
    write_lammps_dump(d / f"particles_{timestep:09d}.dump", sim, timestep)
