"""Command line: ``graindrag bench``, ``graindrag demo``, ``graindrag info``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import typer

app = typer.Typer(add_completion=False, help="graindrag: DEM simulations of granular drag.")


@app.command()
def bench(sizes: List[int] = typer.Option([20000, 150000, 500000], help="bed sizes (grains)"),
          out: Path = typer.Option(Path("bench/results/engine.json"), help="JSON results"),
          particle_steps: float = typer.Option(5e7, help="timed particle-steps per run")):
    """Time graindrag against LAMMPS (1 and 2 MPI ranks) on identical beds."""
    from graindrag.benchmark import main

    argv = ["--sizes", *map(str, sizes), "--out", str(out), "--particle-steps", str(particle_steps)]
    main(argv)


@app.command()
def info():
    """What this installation has: threads, Numba, LAMMPS."""
    import numba

    import graindrag as gd
    from graindrag import lammps_bridge

    typer.echo(f"graindrag {gd.__version__}, numba {numba.__version__}, "
               f"{numba.get_num_threads()} threads")
    typer.echo(f"LAMMPS: {'available' if lammps_bridge.lammps_available() else lammps_bridge.INSTALL_HINT}")


@app.command()
def demo(layers: int = typer.Option(8, help="lattice layers poured"),
         width_d: int = typer.Option(16, help="box width in grain diameters"),
         seed: int = typer.Option(0)):
    """Pour and settle a small bed of thesis grains and report it (engine demo)."""
    import numpy as np
    from rich.progress import Progress

    import graindrag as gd

    d = 1.2e-3
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * d, length_z_m=width_d * d)
    rng = np.random.default_rng(seed)
    pos = gd.cubic_lattice(box, d / 2, 1.1 * d, layers)
    st = gd.State.spheres(pos, d / 2, [m], velocity_m_per_s=rng.normal(0, 0.05, pos.shape))
    sim = gd.Simulation(st, box, [m], 1e-5)
    typer.echo(f"{sim.n} grains, dt = 1e-5 s, contact time {sim.contact_report['contact_time_s']:.3g} s")
    t0 = time.perf_counter()
    mg_d = st.mass_kg[0] * 9.81 * d
    settled = False
    with Progress() as bar:
        task = bar.add_task("pouring", total=60)
        for _ in range(60):
            sim.run(1000)
            ke = sim.diagnostics()["kinetic_translational_J"] / sim.n
            bar.update(task, advance=1, description=f"t = {sim.time_s:.2f} s, KE/(m g d) = {ke / mg_d:.1e}")
            if ke < 1e-7 * mg_d:
                settled = True
                break
    el = time.perf_counter() - t0
    diag = sim.diagnostics()
    weight = st.mass_kg.sum() * 9.81
    top = np.percentile(sim.position_m[:, 1], 99) + d / 2
    word = "settled (KE per grain < 1e-7 m g d)" if settled else "not settled"
    typer.echo(f"{word} after {sim.time_s:.2f} s simulated ({el:.1f} s wall, "
               f"{sim.n * sim.step_count / el:.3g} particle-steps/s)")
    typer.echo(f"free surface ~ {top / d:.1f} d, contacts per grain {2 * diag['contacts'] / sim.n:.2f}, "
               f"floor load / weight = {sim.floor_force_N[:, 1].sum() / weight:.6f}")


if __name__ == "__main__":
    app()
