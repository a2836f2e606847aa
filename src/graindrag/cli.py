"""Command line: ``graindrag demo | run | study | report | bed | info | bench``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import typer

app = typer.Typer(add_completion=False, help="graindrag: DEM simulations of granular drag.")


def _load(scenario: str):
    """The scenario of a preset name or a TOML file; bad input ends with one clear message."""
    import pydantic

    from graindrag.errors import ConfigError
    from graindrag.scenario import PRESETS, Scenario, preset

    try:
        if scenario in PRESETS:
            return preset(scenario)
        return Scenario.load(scenario)
    except (pydantic.ValidationError, ConfigError, OSError, ValueError) as exc:
        typer.echo(f"error in scenario {scenario}: {exc}", err=True)
        raise typer.Exit(2)


def _with_device(sc, device):
    if device is None:
        return sc
    if device not in ("cpu", "cuda"):
        typer.echo(f"error: device = {device!r}: must be 'cpu' or 'cuda'", err=True)
        raise typer.Exit(2)
    return sc.with_changes(numerics={"device": device})


def _bars():
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("{task.description}"), BarColumn(),
                    TextColumn("{task.fields[info]}"), TimeRemainingColumn())


def _bed_progress(bar, task):
    def cb(sim, ke, vmax):
        bar.update(task, advance=1, info=f"t = {sim.time_s:.2f} s  KE/(m g d) = {ke:.1e}  "
                                         f"v_max = {vmax:.1e} m/s")
    return cb


def _run_progress(bar, label):
    from graindrag.results import COLUMNS

    col = {name: c for c, (name, _, _) in enumerate(COLUMNS)}
    state = {}

    def make(lbl=label):
        def cb(sim, rec, done, total):
            if "task" not in state:
                state["task"] = bar.add_task(lbl, total=total, info="")
                state["t0"], state["s0"] = time.perf_counter(), done
            row = rec.rows[-1]
            rate = (done - state["s0"]) / max(time.perf_counter() - state["t0"], 1e-9)
            bar.update(state["task"], completed=done,
                       info=f"t = {row[col['time_s']]:.3f} s  Fr = {row[col['froude']]:.3g}  "
                            f"F* = {row[col['drag_star']]:.1f}  "
                            f"{rate:.0f} steps/s")
        return cb
    return make


@app.command()
def demo(out: Path = typer.Option(Path("graindrag-demo"), help="output folder"),
         preset_name: str = typer.Option("tiny", "--preset", help="scenario preset"),
         scenario: Optional[str] = typer.Option(None, help="base scenario TOML (overrides --preset)"),
         travel_d: Optional[float] = typer.Option(None, help="travel, grain diameters")):
    """A small drag study: steady runs at a few Froude numbers and one accelerating run."""
    from graindrag import demo as D

    base = _load(scenario or preset_name)
    travel = travel_d * base.grains.diameter_m if travel_d else None
    typer.echo(f"scenario '{base.name}': ~{base.n_grains_estimate()} grains, intruder "
               f"{base.intruder.diameter_m * 1e3:g} mm; results -> {out}/")
    with _bars() as bar:
        bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
        mk = lambda label: _run_progress(bar, label)()  # noqa: E731
        results, png = D.run(out, base, travel, progress=mk,
                             bed_progress=_bed_progress(bar, bed_task))
    for label, res in results:
        mean, err = res.steady_mean()
        typer.echo(f"  {label:18s} F* = {mean:8.1f} +- {err:.1f} (second half of the run)")
    typer.echo(f"figure: {png}")


@app.command()
def run(scenario: str = typer.Argument(..., help="scenario TOML file or preset name"),
        out: Path = typer.Option(Path("graindrag-runs"), help="output folder"),
        resume: bool = typer.Option(False, help="continue from the run's checkpoint"),
        backend: str = typer.Option("graindrag", help="graindrag | lammps"),
        ranks: int = typer.Option(1, min=1, help="LAMMPS: MPI ranks (1: in this process)"),
        deck_only: bool = typer.Option(False, help="LAMMPS: write the data file and input "
                                       "deck, print the command, and stop"),
        device: Optional[str] = typer.Option(None, help="cpu | cuda (overrides "
                                             "numerics.device)")):
    """Run one drag experiment and write its results (netCDF); checkpoints as it goes."""
    from graindrag import experiment

    sc = _with_device(_load(scenario), device)
    if backend not in ("graindrag", "lammps"):
        typer.echo(f"error: backend = {backend!r}: must be 'graindrag' or 'lammps'", err=True)
        raise typer.Exit(2)
    if backend == "lammps":
        _run_lammps(sc.with_changes(numerics={"damping": "lammps_gran"}), out, ranks, deck_only)
        return
    stem = out / f"{sc.name}-{sc.digest()}"
    ckpt = stem.with_suffix(".ckpt.npz")
    with _bars() as bar:
        bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
        res = experiment.run(sc, progress=_run_progress(bar, sc.name)(),
                             bed_progress=_bed_progress(bar, bed_task), checkpoint_path=ckpt,
                             resume=resume, snapshot_dir=Path(f"{stem}-snapshots"))
    path = res.write(stem.with_suffix(".nc"))
    ckpt.unlink(missing_ok=True)
    mean, err = res.steady_mean()
    typer.echo(f"F* = {mean:.2f} +- {err:.2f} over the second half; results: {path}")


def _run_lammps(sc, out: Path, ranks: int, deck_only: bool):
    from graindrag import lammps_backend as LBk
    from graindrag import lammps_bridge

    if not lammps_bridge.lammps_available():
        typer.echo(f"error: {lammps_bridge.INSTALL_HINT}", err=True)
        raise typer.Exit(2)
    stem = out / f"{sc.name}-{sc.digest()}"
    work = Path(f"{stem}-lammps")
    typer.echo("LAMMPS backend: numerics.damping = 'lammps_gran' (one gamma_n for all pairs)")
    with _bars() as bar:
        bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
        prep = LBk.prepare(sc, work, ranks, bed_progress=_bed_progress(bar, bed_task))
    import shlex

    typer.echo(f"deck: {prep['deck']}\nrun it with:  cd {work} && {shlex.join(prep['command'])}")
    if deck_only:
        typer.echo(f"then read the results back with:  graindrag collect {work}")
        return
    t0 = time.perf_counter()
    LBk.execute(prep, ranks)
    res = LBk.collect(work, sc)
    res.dataset.attrs["lammps_ranks"] = ranks
    path = res.write(stem.with_suffix(".nc"))
    mean, err = res.steady_mean()
    typer.echo(f"LAMMPS ({ranks} rank{'s' if ranks > 1 else ''}) ran in "
               f"{time.perf_counter() - t0:.1f} s; F* = {mean:.2f} +- {err:.2f} over the second "
               f"half; results: {path}")


@app.command()
def collect(workdir: Path = typer.Argument(..., help="folder of a LAMMPS run that "
                                          "'graindrag run --backend lammps' prepared")):
    """Read a finished LAMMPS run (e.g. from a cluster) back into graindrag results."""
    from graindrag import lammps_backend as LBk

    if not (workdir / "graindrag.toml").exists():
        typer.echo(f"error: {workdir} holds no run prepared by graindrag", err=True)
        raise typer.Exit(2)
    res = LBk.collect(workdir)
    path = res.write(workdir.with_name(workdir.name.removesuffix("-lammps") + ".nc"))
    mean, err = res.steady_mean()
    typer.echo(f"F* = {mean:.2f} +- {err:.2f} over the second half; results: {path}")


@app.command()
def study(name: str = typer.Argument(..., help="steady | vertical | unsteady | parametric | thesis"),
          scale: str = typer.Option("tiny", help="tiny | small | thesis"),
          out: Optional[Path] = typer.Option(None, help="study folder (default "
                                             "graindrag-studies/NAME-SCALE)"),
          scheduler: str = typer.Option("local", help="'local' (a Dask cluster on this "
                                        "machine), 'serial', or a Dask scheduler address"),
          workers: Optional[int] = typer.Option(None, help="local Dask workers (default: "
                                                "one per core)"),
          threads: Optional[int] = typer.Option(None, help="Numba threads per run (LAMMPS: "
                                                "MPI ranks)"),
          backend: str = typer.Option("graindrag", help="graindrag | lammps"),
          device: Optional[str] = typer.Option(None, help="graindrag backend: cpu | cuda"),
          lead_in: float = typer.Option(0.0, min=0.0, help="accelerating runs first move this "
                                        "many intruder diameters at the initial speed"),
          report: bool = typer.Option(True, help="write report.html at the end")):
    """Run a study of the thesis (a sweep of drag runs on Dask) and write its report.

    A re-run skips the runs already finished; a killed sweep resumes.
    """
    from graindrag.errors import ConfigError
    from graindrag.studies import plan, sweep

    try:
        runs = plan.for_backend(plan.plan(name, scale, lead_in_D=lead_in), backend)
        if device is not None:
            runs = plan.on_device(runs, device)
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2)
    folder = out or Path("graindrag-studies") / f"{name}-{scale}"
    uniq = sweep.unique_runs(runs)
    typer.echo(f"study '{name}' at scale '{scale}': {len(uniq)} runs -> {folder}/")
    t0 = time.perf_counter()
    with _bars() as bar:
        task = bar.add_task("runs", total=len(uniq), info="")

        def progress(run, status, wall):
            bar.update(task, advance=1, info=f"{run.study}/{run.variant}/{run.label}: "
                                             f"{status} ({wall:.0f} s)")

        status = sweep.execute(runs, folder, scheduler=scheduler, workers=workers,
                               threads_per_run=threads, backend=backend, progress=progress,
                               name=name, scale_name=scale)
    failed = {k: v for k, v in status.items() if v not in ("done", "skipped")}
    typer.echo(f"{sum(v == 'done' for v in status.values())} runs done, "
               f"{sum(v == 'skipped' for v in status.values())} already there, {len(failed)} "
               f"failed, in {(time.perf_counter() - t0) / 60:.1f} min")
    for k, v in failed.items():
        typer.echo(f"  FAILED {k}: {v}", err=True)
    if report:
        from graindrag.studies.report import write_report

        typer.echo(f"report: {write_report(folder)}")
    if failed:
        raise typer.Exit(1)


@app.command("report")
def report_cmd(study_dir: Path = typer.Argument(..., help="a study folder")):
    """Write STUDY_DIR/report.html: figures, fits and the thesis's numbers beside ours."""
    from graindrag.studies.report import write_report

    if not (study_dir / "study.json").exists():
        typer.echo(f"error: {study_dir} is not a study folder (no study.json)", err=True)
        raise typer.Exit(2)
    typer.echo(f"report: {write_report(study_dir)}")


@app.command()
def bed(scenario: str = typer.Argument(..., help="scenario TOML file or preset name")):
    """Pour and settle a scenario's bed (or take it from the cache) and report it."""
    from graindrag import bed as B

    sc = _load(scenario)
    with _bars() as bar:
        task = bar.add_task("bed (pour + settle)", total=None, info="")
        _, rep = B.bed(sc, progress=_bed_progress(bar, task))
    d = sc.grains.diameter_m
    typer.echo(f"{rep['n_grains']} grains{' (cached)' if rep.get('cached') else ''}; free surface "
               f"{rep['free_surface_m'] / d:.2f} d_p; bulk packing fraction "
               f"{rep['packing_fraction_bulk']:.3f}; coordination number "
               f"{rep['coordination_number']:.2f}; floor load / weight "
               f"{rep['floor_load_over_weight']:.5f}")


@app.command()
def info(scenario: Optional[str] = typer.Argument(None, help="scenario TOML file or preset")):
    """What a scenario implies (grains, memory, contact time, steps, time here) or what is installed."""
    import numba

    import graindrag as gd
    from graindrag import lammps_bridge

    typer.echo(f"graindrag {gd.__version__}, numba {numba.__version__}, "
               f"{numba.get_num_threads()} threads")
    typer.echo("LAMMPS: " + ("available" if lammps_bridge.lammps_available()
                             else lammps_bridge.INSTALL_HINT))
    if scenario is None:
        return
    sc = _load(scenario)
    n = sc.n_grains_estimate()
    rep = sc.check_time_step()
    # measured: the 10 d_p tiny bed settles in ~0.6 s; deeper beds fall and settle longer
    pour_s = 0.6 * (sc.bed.height_m / (10 * sc.grains.diameter_m)) ** 0.5
    pour_steps = int(pour_s / sc.numerics.dt_s)
    run_steps = int(sc.motion.duration_s() / sc.numerics.dt_s)
    rate = _measured_rate()
    mem = 520 * n + 150 * n  # engine ~500 B/particle (bench/README.md) + the state
    typer.echo(f"scenario '{sc.name}': ~{n:,} grains, {mem / 1e9:.2f} GB")
    typer.echo(f"contact time {rep['contact_time_s']:.3g} s ({rep['pair']}), "
               f"{rep['steps_per_contact']:.1f} steps per contact; dt limit {rep['dt_limit_s']:.3g} s "
               f"({rep['dt_limit_mode']})")
    typer.echo(f"pour ~{pour_steps:,} steps (estimate), run {run_steps:,} steps "
               f"({sc.motion.duration_s():.3g} s of {sc.motion.kind} motion)")
    est = n * (pour_steps + run_steps) / rate
    typer.echo(f"at {rate:.3g} particle-steps/s (measured now on this machine, 4,600 grains; "
               f"beds of 10^5+ run 20-40 % slower per grain, bench/README.md): "
               f"~{est / 3600:.1f} h for the pour and the run")


def _measured_rate() -> float:
    import numpy as np

    import graindrag as gd

    d = 1.2e-3
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=24 * d, length_z_m=24 * d)
    pos = gd.cubic_lattice(box, d / 2, 1.0 * d, 8)
    st = gd.State.spheres(pos, d / 2, [m], velocity_m_per_s=np.zeros_like(pos))
    sim = gd.Simulation(st, box, [m], 1e-5)
    sim.run(50)
    t = time.perf_counter()
    sim.run(300)
    return sim.n * 300 / (time.perf_counter() - t)


@app.command()
def bench(sizes: List[int] = typer.Option([20000, 150000, 500000], help="bed sizes (grains)"),
          out: Path = typer.Option(Path("bench/results/engine.json"), help="JSON results"),
          particle_steps: float = typer.Option(5e7, help="timed particle-steps per run"),
          repeats: int = typer.Option(2, help="interleaved repetitions"),
          device: str = typer.Option("cpu", help="cuda: the CUDA engine beside the CPU "
                                     "engine (no LAMMPS)")):
    """Time graindrag against LAMMPS (1 and 2 MPI ranks) on identical beds."""
    from graindrag.benchmark import main

    main(["--sizes", *map(str, sizes), "--out", str(out), "--particle-steps",
          str(particle_steps), "--repeats", str(repeats), "--device", device])


if __name__ == "__main__":
    app()
