"""Command line: ``graindrag demo | run | study | report | bed | info | bench``.

Bad input ends with exit code 2 and one line per problem on stderr
(``section.field: what is wrong (got VALUE)``), never a traceback.  On a cold Numba
cache the commands that compute first compile the kernels on a tiny simulation and
say so (``compiling kernels (first run only) ... done in 74 s``); progress goes to a
terminal as bars and to a log (any other output) as a line every 15 s.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import List, Optional

import typer
from typer.core import TyperCommand, TyperGroup

import graindrag as gd
from graindrag import benchmark, cost, experiment, repose, warmup
from graindrag.bed import bed as settled_bed
from graindrag.cost import RATE_LATTICE_MAX  # noqa: F401 (the study cost's lattice)
from graindrag.cost import measured_rate as _measured_rate
from graindrag.cuda import engine as cuda_engine
from graindrag.demo import replot as replot_demo
from graindrag.demo import run as run_demo
from graindrag.demo import summary_lines as demo_summary_lines
from graindrag.errors import ConfigError, CorruptFile, MissingExtra, NotSettled, SimulationBlowUp
from graindrag.extras import require
from graindrag.lammps import backend as lammps_backend
from graindrag.lammps import bridge as lammps_bridge
from graindrag.lammps.backend import as_lammps_runs_it
from graindrag.operations import After, Operation
from graindrag.scenario import PRESETS, Scenario, preset
from graindrag.studies import plan, sweep


def _echo_config_error(exc, header: str = "error") -> None:
    """A ConfigError on stderr: one line per problem."""
    lines = getattr(exc, "lines", None) or [str(exc)]
    if len(lines) == 1:
        typer.echo(f"{header}: {lines[0]}", err=True)
    else:
        typer.echo(f"{header}:", err=True)
        for line in lines:
            typer.echo(f"  {line}", err=True)


class _Commands(TyperGroup):
    """The app's group: a ConfigError from any command is printed as its lines (exit 2),
    not as a traceback; so is a damaged file (CorruptFile: which file, what to do) and a
    run that blew up (SimulationBlowUp: the step and the particle)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except ConfigError as exc:
            _echo_config_error(exc)
            raise typer.Exit(2)
        except (CorruptFile, MissingExtra) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2)
        except (SimulationBlowUp, NotSettled) as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(3)


class _SpreadCommand(TyperCommand):
    """A command whose list options (``spread``) also take several values after one flag,
    ``--sizes 150000 500000``, or comma-separated, ``--sizes 150000,500000``, besides
    the repeated ``--sizes 150000 --sizes 500000`` of Typer.  Only for commands without
    positional arguments (the values after the flag are all taken)."""

    spread = ("--sizes", "--cases", "--froude")

    def parse_args(self, ctx, args):
        return super().parse_args(ctx, _spread_values(list(args), self.spread))


def _spread_values(args: list, names) -> list:
    """``--name a b,c`` -> ``--name a --name b --name c`` (up to the next option)."""
    out, i = [], 0
    while i < len(args):
        arg = args[i]
        if arg == "--":
            out += args[i:]
            break
        name, eq, first = arg.partition("=")
        if name not in names:
            out.append(arg)
            i += 1
            continue
        values = [first] if eq else []
        i += 1
        while i < len(args) and not args[i].startswith("-"):
            values.append(args[i])
            i += 1
        values = [v for chunk in values for v in chunk.split(",") if v.strip()]
        if not values:
            out.append(arg)  # the parser says what is missing
        for v in values:
            out += [name, v.strip()]
    return out


app = typer.Typer(
    add_completion=False, cls=_Commands, help="graindrag: DEM simulations of granular drag."
)


def _load(scenario: str):
    """The scenario of a preset name or a TOML file; bad input ends with one line per
    problem on stderr and exit code 2."""
    import tomllib

    try:
        if scenario in PRESETS:
            return preset(scenario)
        return Scenario.load(scenario)
    except ConfigError as exc:
        _echo_config_error(exc, f"error in scenario {scenario}")
    except tomllib.TOMLDecodeError as exc:
        typer.echo(f"error in scenario {scenario}: not valid TOML: {exc}", err=True)
    except FileNotFoundError:
        typer.echo(
            f"error: scenario {scenario}: no such file, and not a preset ({', '.join(PRESETS)})",
            err=True,
        )
    except (OSError, ValueError) as exc:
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
    """Progress bars on a terminal; elsewhere (a log, a pipe) lines every 15 s."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    if not Console().is_terminal:
        return _ProgressLines()
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeRemainingColumn(),
    )


class _ProgressLines:
    """The part of rich's Progress the commands use, written as plain lines (flushed):
    each task's first update, then at most one line per task every ``every_s``, and
    each task's last state at the end."""

    def __init__(self, every_s: float = 15.0):
        self.every_s = every_s
        self.tasks = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for task in self.tasks.values():
            if task["dirty"]:
                self._print(task)
        return False

    def add_task(self, description, total=None, info="", **_):
        key = len(self.tasks)
        self.tasks[key] = dict(
            description=description, total=total, completed=0, info=info, last=None, dirty=False
        )
        return key

    def update(self, key, advance=None, completed=None, info=None, **_):
        task = self.tasks[key]
        if advance is not None:
            task["completed"] += advance
        if completed is not None:
            task["completed"] = completed
        if info is not None:
            task["info"] = info
        task["dirty"] = True
        if task["last"] is None or time.monotonic() - task["last"] >= self.every_s:
            self._print(task)

    def _print(self, task):
        done = ""
        if task["total"]:
            done = f" {100 * task['completed'] / task['total']:3.0f} %"
        typer.echo(f"{task['description']}:{done}  {task['info']}".rstrip())
        task["last"], task["dirty"] = time.monotonic(), False


class _CompileNotice:
    """While Numba compiles (its ``numba:compile`` events), ``compiling kernels (first
    run only) ...`` with the elapsed time every ``tick_s``, then ``done in N s``; silent
    when every kernel comes from the cache.  Flushed: a log shows it as it happens."""

    def __init__(self, tick_s: float = 10.0):
        from numba.core import event

        self.tick_s, self.t0, self._stop = tick_s, None, threading.Event()
        notice = self

        class Listener(event.Listener):
            def on_start(self, ev):
                if notice.t0 is None:
                    notice.t0 = time.perf_counter()
                    typer.echo("compiling kernels (first run only) ...", nl=False)
                    threading.Thread(target=notice._tick, daemon=True).start()

            def on_end(self, ev):
                pass

        self.listener = Listener()

    def _tick(self):
        while not self._stop.wait(self.tick_s):
            typer.echo(f" {time.perf_counter() - self.t0:.0f} s ...", nl=False)

    def __enter__(self):
        from numba.core import event

        event.register("numba:compile", self.listener)
        return self

    def __exit__(self, kind, exc, tb):
        from numba.core import event

        event.unregister("numba:compile", self.listener)
        self._stop.set()
        if self.t0 is not None:
            end = "failed" if kind is not None else "done"
            typer.echo(f" {end} in {time.perf_counter() - self.t0:.0f} s")
        return False


def _warm_kernels(sc=None, run: bool = True):
    """Compile the CPU engine's kernels (or load them from Numba's cache, one for every
    command and process: ``graindrag._numba_cache``, or ``$NUMBA_CACHE_DIR``) before the
    real work (``graindrag.warmup``), announced by :class:`_CompileNotice`.  ``run``: also
    what a drag run uses beyond a pour.  Nothing for ``device = cuda``."""
    if sc is not None and sc.numerics.device != "cpu":
        return
    with _CompileNotice():
        warmup.compile_kernels(sc, run)


def _bed_progress(bar, task):
    def cb(sim, ke, vmax):
        bar.update(
            task,
            advance=1,
            info=f"t = {sim.time_s:.2f} s  KE/(m g d) = {ke:.1e}  v_max = {vmax:.1e} m/s",
        )

    return cb


def _progress_bar(bar, label):
    """A run's progress bar, as an operation on its motion (at every stop: the latest
    sample's time, Fr and F*, and the steps per second)."""
    state = {}

    def show(exp):
        if "task" not in state:
            state["task"] = bar.add_task(label, total=exp.n_motion, info="")
            state["t0"], state["s0"] = time.perf_counter(), exp.step
        last = exp.recorder.latest()
        if last is None:
            return
        rate = (exp.step - state["s0"]) / max(time.perf_counter() - state["t0"], 1e-9)
        bar.update(
            state["task"],
            completed=exp.step,
            info=f"t = {last['time_s']:.3f} s  Fr = {last['froude']:.3g}  "
            f"F* = {last['drag_star']:.1f}  {rate:.0f} steps/s",
        )

    return Operation(show, After(0), "progress bar")


@app.command()
def demo(
    out: Path = typer.Option(Path("graindrag-demo"), help="output folder"),
    preset_name: str = typer.Option("tiny", "--preset", help="scenario preset"),
    scenario: Optional[str] = typer.Option(None, help="base scenario TOML (overrides --preset)"),
    travel_d: Optional[float] = typer.Option(None, help="travel, grain diameters"),
    replot: bool = typer.Option(
        False,
        help="only draw the figure again, from the run files already in --out (no simulation)",
    ),
):
    """A small drag study: steady runs at a few Froude numbers and one accelerating run."""
    require("studies", "graindrag demo (its figure)")
    base = _load(scenario or preset_name)
    if replot:
        try:
            results, png = replot_demo(out, base)
        except FileNotFoundError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2)
    else:
        travel = travel_d * base.grains.diameter_m if travel_d else None
        typer.echo(
            f"scenario '{base.name}': ~{base.n_grains_estimate()} grains, intruder "
            f"{base.intruder.diameter_m * 1e3:g} mm; results -> {out}/"
        )
        _warm_kernels(base)
        with _bars() as bar:
            bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
            results, png = run_demo(
                out,
                base,
                travel,
                progress=lambda lbl: _progress_bar(bar, lbl),
                bed_progress=_bed_progress(bar, bed_task),
            )
    for line in demo_summary_lines(results):
        typer.echo(line)
    typer.echo(f"figure: {png}")


@app.command()
def run(
    scenario: str = typer.Argument(..., help="scenario TOML file or preset name"),
    out: Path = typer.Option(Path("graindrag-runs"), help="output folder"),
    resume: bool = typer.Option(False, help="continue from the run's checkpoint"),
    backend: str = typer.Option("graindrag", help="graindrag | lammps"),
    ranks: int = typer.Option(1, min=1, help="LAMMPS: MPI ranks (1: in this process)"),
    deck_only: bool = typer.Option(
        False, help="LAMMPS: write the data file and input deck, print the command, and stop"
    ),
    device: Optional[str] = typer.Option(None, help="cpu | cuda (overrides numerics.device)"),
):
    """Run one drag experiment and write its results (netCDF); checkpoints as it goes."""
    sc = _with_device(_load(scenario), device)
    if backend not in ("graindrag", "lammps"):
        typer.echo(f"error: backend = {backend!r}: must be 'graindrag' or 'lammps'", err=True)
        raise typer.Exit(2)
    if backend == "lammps":
        _run_lammps(as_lammps_runs_it(sc), out, ranks, deck_only)
        return
    stem = out / f"{sc.name}-{sc.digest()}"
    ckpt = stem.with_suffix(".ckpt.npz")
    _warm_kernels(sc)
    with _bars() as bar:
        bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
        res = experiment.run(
            sc,
            bed_progress=_bed_progress(bar, bed_task),
            checkpoint_path=ckpt,
            resume=resume,
            snapshot_dir=Path(f"{stem}-snapshots"),
            operations=[_progress_bar(bar, sc.name)],
        )
    path = res.write(stem.with_suffix(".nc"))
    ckpt.unlink(missing_ok=True)
    mean, err = res.steady_mean()
    typer.echo(f"F* = {mean:.2f} +- {err:.2f} over the second half; results: {path}")


def _run_lammps(sc, out: Path, ranks: int, deck_only: bool):
    if not lammps_bridge.lammps_available():
        typer.echo(f"error: {lammps_bridge.INSTALL_HINT}", err=True)
        raise typer.Exit(2)
    stem = out / f"{sc.name}-{sc.digest()}"
    work = Path(f"{stem}-lammps")
    typer.echo(lammps_backend.LAMMPS_NOTE)
    _warm_kernels(sc, run=False)  # graindrag pours the bed
    with _bars() as bar:
        bed_task = bar.add_task("bed (pour + settle)", total=None, info="")
        prep = lammps_backend.prepare(sc, work, ranks, bed_progress=_bed_progress(bar, bed_task))
    import shlex

    typer.echo(f"deck: {prep['deck']}\nrun it with:  cd {work} && {shlex.join(prep['command'])}")
    if deck_only:
        typer.echo(f"then read the results back with:  graindrag collect {work}")
        return
    t0 = time.perf_counter()
    lammps_backend.execute(prep, ranks)
    res = lammps_backend.collect(work, sc)
    res.dataset.attrs["lammps_ranks"] = ranks
    path = res.write(stem.with_suffix(".nc"))
    mean, err = res.steady_mean()
    typer.echo(
        f"LAMMPS ({ranks} rank{'s' if ranks > 1 else ''}) ran in "
        f"{time.perf_counter() - t0:.1f} s; F* = {mean:.2f} +- {err:.2f} over the second "
        f"half; results: {path}"
    )


@app.command()
def collect(
    workdir: Path = typer.Argument(
        ..., help="folder of a LAMMPS run that 'graindrag run --backend lammps' prepared"
    ),
):
    """Read a finished LAMMPS run (e.g. from a cluster) back into graindrag results."""
    if not (workdir / "graindrag.toml").exists():
        typer.echo(f"error: {workdir} holds no run prepared by graindrag", err=True)
        raise typer.Exit(2)
    res = lammps_backend.collect(workdir)
    path = res.write(workdir.with_name(workdir.name.removesuffix("-lammps") + ".nc"))
    mean, err = res.steady_mean()
    typer.echo(f"F* = {mean:.2f} +- {err:.2f} over the second half; results: {path}")


@app.command()
def study(
    name: str = typer.Argument(
        ...,
        help="steady | vertical | unsteady | parametric | "
        "thesis; behind the answer: finite-size | insertion | "
        "answer; the thesis's future work: depth | fluidised | "
        "intruders; response; impact (studies/registry.py lists them)",
    ),
    scale: str = typer.Option(
        "tiny",
        help="tiny | small | thesis (thesis studies); "
        "tiny | standard (finite-size, insertion, answer, depth, "
        "fluidised, intruders, response, impact)",
    ),
    out: Optional[Path] = typer.Option(
        None, help="study folder (default graindrag-studies/NAME-SCALE)"
    ),
    scheduler: str = typer.Option(
        "local",
        help="'local' (a Dask cluster on this machine), 'serial', or a Dask scheduler address",
    ),
    workers: Optional[int] = typer.Option(None, help="local Dask workers (default: one per core)"),
    threads: Optional[int] = typer.Option(None, help="Numba threads per run (LAMMPS: MPI ranks)"),
    backend: str = typer.Option("graindrag", help="graindrag | lammps"),
    device: Optional[str] = typer.Option(None, help="graindrag backend: cpu | cuda"),
    lead_in: float = typer.Option(
        0.0,
        min=0.0,
        help="accelerating runs first move this many intruder diameters at the initial speed",
    ),
    replicas: Optional[int] = typer.Option(
        None,
        help="finite-size, insertion, answer: "
        "independent beds (seeds) per run (default: "
        "the scale's, 3 at standard)",
    ),
    reuse_from: List[Path] = typer.Option(
        [],
        help="another study folder whose finished "
        "runs of the same scenarios are taken over "
        "(repeatable)",
    ),
    dry_run: bool = typer.Option(
        False,
        "--dry-run",
        help="print the runs and what they "
        "cost at the rate measured now on this machine; run "
        "nothing",
    ),
    order: str = typer.Option(
        "longest",
        help="longest | shortest | grouped: which "
        "runs go first (shortest: a study spread over several "
        "sessions finishes the most runs in each; grouped: the "
        "runs of one cached immersion one after another, so a "
        "session's end loses at most one group's settle; with several "
        "workers they start on different groups)",
    ),
    report: bool = typer.Option(True, help="write report.html at the end"),
):
    """Run a study of the thesis (a sweep of drag runs on Dask) and write its report.

    A re-run skips the runs already finished; a killed sweep resumes.
    """
    require("studies", "graindrag study")
    # lazily: the registry's reports need jinja2 (the [studies] extra), refused above
    from graindrag.studies import registry

    try:
        if order not in sweep.ORDERS:
            raise ConfigError("order", order, f"must be one of {list(sweep.ORDERS)}")
        runs = plan.for_backend(
            registry.runs(name, scale, lead_in_D=lead_in, replicas=replicas), backend
        )
        if device is not None:
            runs = plan.on_device(runs, device)
    except ConfigError as exc:
        _echo_config_error(exc)
        raise typer.Exit(2)
    folder = out or Path("graindrag-studies") / f"{name}-{scale}"
    uniq = sweep.unique_runs(runs)
    if dry_run:
        _study_cost(uniq, folder)
        return
    typer.echo(f"study '{name}' at scale '{scale}': {len(uniq)} runs -> {folder}/")
    if scheduler in ("local", "serial") and (device or "cpu") == "cpu":
        _warm_kernels(run=backend == "graindrag")  # here, not in every worker at once
    t0 = time.perf_counter()
    with _bars() as bar:
        task = bar.add_task("runs", total=len(uniq), info="")

        def progress(run, status, wall):
            bar.update(
                task,
                advance=1,
                info=f"{run.study}/{run.variant}/{run.label}: {status} ({wall:.0f} s)",
            )

        status = sweep.execute(
            runs,
            folder,
            scheduler=scheduler,
            workers=workers,
            threads_per_run=threads,
            backend=backend,
            progress=progress,
            name=name,
            scale_name=scale,
            reuse_from=reuse_from,
            order=order,
        )
    failed = {k: v for k, v in status.items() if v not in ("done", "skipped")}
    typer.echo(
        f"{sum(v == 'done' for v in status.values())} runs done, "
        f"{sum(v == 'skipped' for v in status.values())} already there, {len(failed)} "
        f"failed, in {(time.perf_counter() - t0) / 60:.1f} min"
    )
    for k, v in failed.items():
        typer.echo(f"  FAILED {k}: {v}", err=True)
    if report:
        from graindrag.studies.registry import write_report  # lazily: jinja2 ([studies])

        typer.echo(f"report: {write_report(folder)}")
    if failed:
        raise typer.Exit(1)


def _study_cost(runs, folder: Path):
    """Each part's particle-steps (pours once per bed, motions at their full travel) and
    the hours they take at the rate measured now (adaptive steady runs may stop sooner);
    and, once runs of the study have finished, at the rate those runs realised (their
    planned particle-steps over their wall times, in this study's own beds: the
    representative size, and adaptive runs' early stops included)."""
    import json

    _warm_kernels(run=False)
    by_size = sorted(runs, key=lambda r: r.scenario.n_grains_estimate())
    mid = by_size[len(by_size) // 2].scenario if by_size else None
    rate, n_rate = _measured_rate(mid)  # the median run's grains, law and size
    parts, beds = {}, {}
    timings = {}
    manifest = folder / "study.json"
    if manifest.exists():
        try:
            timings = json.loads(manifest.read_text()).get("timings", {})
        except ValueError:
            timings = {}
    cal_cost = cal_wall = 0.0
    threads = set()
    for r in runs:
        sc = r.scenario
        n = sc.n_grains_estimate()
        pour = 0.3 * (sc.bed.height_m / (10 * sc.grains.diameter_m)) ** 0.5 / sc.numerics.dt_s
        beds.setdefault(sc.bed_digest(), n * pour)
        done = sweep.result_path(folder, r.key).exists()
        key = (r.study, r.params.get("kind", sc.motion.kind))
        p = parts.setdefault(key, [0, 0, 0.0])
        p[0] += 1
        p[1] += done
        cost = sweep.run_cost(r)
        t = timings.get(r.key, {})
        if done and t.get("wall_s") and t.get("backend", "graindrag") == "graindrag":
            cal_cost += cost
            cal_wall += t["wall_s"]
            threads.add(t.get("numba_threads"))
        if not done:
            p[2] += cost
    typer.echo(
        f"{len(runs)} runs, {len(beds)} beds; rate measured now "
        f"{rate:.3g} particle-steps/s ({n_rate:,}-grain lattice at rest of the median run's "
        f"grains and law, its size up to {RATE_LATTICE_MAX:,}; {numba_threads()} threads;"
        " a lattice lists fewer pairs than a random bed and never rebuilds: optimistic)"
    )
    total = sum(beds.values()) / rate
    left = 0.0
    typer.echo(f"  beds: {sum(beds.values()):.3g} particle-steps, {total / 3600:.2f} h")
    for (study, kind), (n, done, cost) in sorted(parts.items()):
        typer.echo(
            f"  {study:12s} {kind:13s} {n:3d} runs ({done} finished): "
            f"{cost:.3g} particle-steps, {cost / rate / 3600:.2f} h"
        )
        total += cost / rate
        left += cost
    typer.echo(
        f"total ~{total / 3600:.1f} h on this machine (at most: adaptive steady runs "
        "stop when precise enough)"
    )
    if cal_wall > 0:
        import os

        per_run = cal_cost / cal_wall
        workers = max(1, os.cpu_count() or 1)
        th = ", ".join(str(x) for x in sorted(x for x in threads if x is not None)) or "?"
        typer.echo(
            f"at the rate the finished runs realised ({per_run:.3g} planned "
            f"particle-steps per second of a run on {th} thread(s), "
            f"{workers} runs at a time): the runs left ~{left / per_run / workers / 3600:.1f} h"
            " (beds poured first, not included)"
        )


def numba_threads() -> int:
    import numba

    return numba.get_num_threads()


@app.command("report")
def report_cmd(study_dir: Path = typer.Argument(..., help="a study folder")):
    """Write STUDY_DIR/report.html: figures, fits and the thesis's numbers beside ours."""
    require("studies", "graindrag report")
    from graindrag.studies.registry import write_report  # lazily: jinja2 ([studies])

    if not (study_dir / "study.json").exists():
        typer.echo(f"error: {study_dir} is not a study folder (no study.json)", err=True)
        raise typer.Exit(2)
    typer.echo(f"report: {write_report(study_dir)}")


@app.command()
def bed(scenario: str = typer.Argument(..., help="scenario TOML file or preset name")):
    """Pour and settle a scenario's bed (or take it from the cache) and report it."""
    sc = _load(scenario)
    _warm_kernels(sc, run=False)  # (loaded from the cache in a second)
    with _bars() as bar:
        task = bar.add_task("bed (pour + settle)", total=None, info="")
        _, rep = settled_bed(sc, progress=_bed_progress(bar, task))
    d = sc.grains.diameter_m
    typer.echo(
        f"{rep['n_grains']} grains{' (cached)' if rep.get('cached') else ''}; free surface "
        f"{rep['free_surface_m'] / d:.2f} d_p; bulk packing fraction "
        f"{rep['packing_fraction_bulk']:.3f}; coordination number "
        f"{rep['coordination_number']:.2f}; floor load / weight "
        f"{rep['floor_load_over_weight']:.5f}"
    )


@app.command()
def info(scenario: Optional[str] = typer.Argument(None, help="scenario TOML file or preset")):
    """What a scenario implies (its device and whether it is here, grains, memory,
    contact time, steps, time here on that device) or what is installed."""
    import numba

    typer.echo(
        f"graindrag {gd.__version__}, numba {numba.__version__}, {numba.get_num_threads()} threads"
    )
    typer.echo(
        "LAMMPS: "
        + ("available" if lammps_bridge.lammps_available() else lammps_bridge.INSTALL_HINT)
    )
    if scenario is None:
        return
    sc = _load(scenario)
    rep = sc.check_time_step()
    device, rateable = _device_report(sc)
    typer.echo(device)
    if rateable and sc.numerics.device == "cpu":
        _warm_kernels(run=False)  # the measured rate below is the step's, not the compiler's
    est = cost.estimate(sc)
    model = sc.contact_model()
    rate, n_rate = _measured_rate(sc, device=sc.numerics.device) if rateable else (None, 0)
    typer.echo(
        f"scenario '{sc.name}': ~{est['grains']:,} grains, {est['memory_bytes'] / 1e9:.2f} GB"
    )
    g = sc.grains
    typer.echo(
        f"contact model {model.describe()}"
        + f", grains {g.size_distribution}"
        + (
            ""
            if g.size_distribution == "mono"
            else f" in [{g.diameter_min_m:.3g}, {g.diameter_max_m:.3g}] m"
        )
    )
    typer.echo(
        f"contact time {rep['contact_time_s']:.3g} s ({rep['pair']}), "
        f"{rep['steps_per_contact']:.1f} steps per contact; dt limit {rep['dt_limit_s']:.3g} s "
        f"({rep['dt_limit_mode']})"
    )
    typer.echo(
        f"pour ~{est['pour_steps']:,} steps (estimate), run {est['run_steps']:,} steps "
        f"({sc.motion.duration_s():.3g} s of {sc.motion.kind} motion)"
    )
    if rate is None:
        typer.echo(
            f"no time estimate: the scenario's device ({sc.numerics.device}) cannot "
            "be rated on this machine (see above); the CPU's rate is not its rate"
        )
        return
    where = (
        "this machine's CPU"
        if sc.numerics.device == "cpu"
        else f"this machine's CUDA device, {sc.numerics.precision} precision"
    )
    typer.echo(
        f"at {rate:.3g} particle-steps/s (measured now on {where} with this "
        f"contact law, a {n_rate:,}-grain lattice at rest; larger beds run at about "
        f"the same rate per grain, bench/README.md): "
        f"~{cost.hours(est, rate):.1f} h for the pour and the run"
    )


def _device_report(sc) -> tuple[str, bool]:
    """(a line naming the device the scenario asks for (``numerics.device``) and whether
    this machine has it, whether ``info`` can rate the scenario on it): the CPU always;
    a CUDA device when Numba finds one (not Numba's simulator, whose rate is no GPU's).
    ``graindrag run`` refuses a cuda scenario where no device is found
    (``Simulation.from_scenario``)."""
    import numba

    if sc.numerics.device == "cpu":
        return f"device cpu (numerics.device): {numba.get_num_threads()} Numba threads", True
    if not cuda_engine.cuda_available():
        return (
            "device cuda (numerics.device): not available on this machine (no CUDA "
            "device or driver found): `graindrag run` refuses this scenario here, and "
            "its rate cannot be measured here"
        ), False
    if numba.config.ENABLE_CUDASIM:
        return (
            "device cuda (numerics.device): simulated (NUMBA_ENABLE_CUDASIM=1), no GPU: "
            "the simulator's rate is no device's, so it is not rated"
        ), False
    from numba import cuda  # lazily: the [cuda] extra

    name = cuda.get_current_device().name
    name = name.decode() if isinstance(name, bytes) else str(name)
    return (
        f"device cuda (numerics.device): available ({name}), {sc.numerics.precision} precision"
    ), True


@app.command(cls=_SpreadCommand)
def bench(
    sizes: List[int] = typer.Option(
        [20000, 150000, 500000],
        metavar="N [N ...]",
        help="bed sizes (grains): --sizes 150000 500000, 150000,500000 or --sizes repeated",
    ),
    out: Path = typer.Option(Path("bench/results/engine.json"), help="JSON results"),
    particle_steps: float = typer.Option(5e7, help="timed particle-steps per run"),
    repeats: int = typer.Option(2, help="interleaved repetitions"),
    omp: int = typer.Option(
        -1, help="threads of the LAMMPS OPENMP run on 1 rank (-sf omp); -1: all cores, 0: none"
    ),
    device: str = typer.Option(
        "cpu", help="cuda: the CUDA engine beside the CPU engine (no LAMMPS)"
    ),
    cases: List[str] = typer.Option(
        ["rest", "flow", "drag"],
        metavar="CASE [CASE ...]",
        help="rest, flow (the tiled beds) and drag (the "
        "standard bed, the intruder moving, without and "
        "with sleeping grains)",
    ),
    froude: List[float] = typer.Option(
        [0.3, 3.0], metavar="FR [FR ...]", help="the drag case's Froude numbers"
    ),
):
    """Time graindrag against LAMMPS (1 and 2 MPI ranks) on identical beds."""
    require("lammps", "graindrag bench")
    _warm_kernels(run=False)  # the CPU engine's runs (child processes) load them
    benchmark.main(
        [
            "--sizes",
            *map(str, sizes),
            "--out",
            str(out),
            "--particle-steps",
            str(particle_steps),
            "--repeats",
            str(repeats),
            "--device",
            device,
            "--cases",
            *cases,
            "--froude",
            *map(str, froude),
            *(["--omp", str(omp)] if omp >= 0 else []),
        ]
    )


repose_app = typer.Typer(
    help="The bed's angle of repose: a periodic bed tilted until it avalanches (graindrag.repose)."
)
app.add_typer(repose_app, name="repose")


class _SeedsCommand(_SpreadCommand):
    spread = ("--seeds",)


@repose_app.command("run", cls=_SeedsCommand)
def repose_run(
    material: str = typer.Option("thesis-0.2", help="graindrag.repose.MATERIALS"),
    seeds: List[int] = typer.Option([0, 1, 2], help="beds: --seeds 0 1 2"),
    rate: float = typer.Option(10.0, help="tilt rate up, deg/s"),
    down_rate: Optional[float] = typer.Option(
        None, help="down, deg/s (default: a quarter of the rate)"
    ),
    start: Optional[float] = typer.Option(
        None, help="tilt reached first at 50 deg/s (default: the material's)"
    ),
    length_x: float = typer.Option(20.0, help="bed length, d_p"),
    length_z: float = typer.Option(10.0, help="bed width, d_p"),
    height: float = typer.Option(12.0, help="bed depth, d_p"),
    out: Path = typer.Option(Path("docs/studies/repose"), help="study folder"),
):
    """Tilt beds until they avalanche and back until they stop; one runs/*.json each."""
    if start is None:
        start = repose.MATERIALS.get(material, {}).get("start_deg", 0.0)
    protocol = repose.TiltProtocol(
        rate_deg_per_s=rate, start_deg=start, down_rate_deg_per_s=down_rate or rate / 4
    )
    for seed in seeds:
        r = repose.measure(
            material,
            length_x_d=length_x,
            length_z_d=length_z,
            height_d=height,
            seed=seed,
            protocol=protocol,
        )
        path = repose.write_json(out / "runs" / f"{repose.run_name(r)}.json", r)
        typer.echo(
            f"{path}: theta_max {r['theta_max_deg']:.2f} deg, theta_r "
            f"{r['theta_r_deg']:.2f} deg ({r['end']}), {r['cost']['tilt_cpu_s']:.0f} "
            "CPU s"
        )


@repose_app.command("report")
def repose_report(
    folder: Path = typer.Argument(Path("docs/studies/repose"), help="study folder (with runs/)"),
):
    """summary.json (key angle_of_repose) and repose.png from a folder's runs."""
    require("studies", "graindrag repose report (its figure)")
    summary = repose.summarize(folder)
    repose.write_json(folder / "summary.json", summary)
    typer.echo(f"{folder / 'summary.json'}, {repose.figure(folder)}")
    typer.echo(repose.results_table(summary))


if __name__ == "__main__":
    app()
