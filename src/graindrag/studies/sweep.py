"""Run a study's scenarios: serially, on a local Dask cluster, or on a Dask scheduler.

Layout of a study folder::

    study.json            the plan: every run (key, study, variant, scenario TOML),
                          provenance, and after each run its wall time
    runs/<key>.nc         results of one run (key = scenario digest), written
                          atomically when the run has finished
    runs/<key>.ckpt.npz   checkpoint of a run in progress (removed when done)

A re-run skips every run whose ``runs/<key>.nc`` exists; a run killed part-way
continues from its checkpoint.  Beds are poured first (one task per distinct bed
digest, cached in ``$GRAINDRAG_CACHE``) so that no two workers pour the same bed.

Workers return each result as a dataset and the client writes it, so a remote
cluster needs no shared file system for results (checkpoints stay on the worker).
Each task sets the Numba thread count it was given: with ``threads_per_run`` = 1 a
run gives the same numbers bit for bit wherever it runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

from graindrag import __version__, bed, experiment
from graindrag._files import atomic_write
from graindrag.errors import ConfigError
from graindrag.experiment import immersion_digest, settle_speed_limit
from graindrag.lammps import backend as lammps_backend
from graindrag.results import Results
from graindrag.scenario import Scenario
from graindrag.studies.plan import Run


def result_path(study_dir, key: str) -> Path:
    return Path(study_dir) / "runs" / f"{key}.nc"


def _atomic_write_bytes(path: Path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _atomic_write_json(path: Path, obj):
    _atomic_write_bytes(path, json.dumps(obj, indent=1, default=str).encode())


# the variables that set the BLAS/OpenMP libraries' thread counts at their start
BLAS_THREADS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


# ------------------------------------------------------------------ tasks
# top-level functions of plain arguments: they travel to Dask workers by pickle


@contextlib.contextmanager
def _threads(threads):
    """Numba threads for one task, the caller's count restored afterwards (a serial sweep
    runs its tasks in the caller's process)."""
    import numba

    before = numba.get_num_threads()
    if threads:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def bed_task(scenario_toml: str, threads: int | None = None) -> str:
    """Pour (or find in the cache) the bed of a scenario; returns its digest."""
    sc = Scenario.from_toml(scenario_toml)
    with _threads(threads):
        bed.bed(sc)
    return sc.bed_digest()


def run_task(
    scenario_toml: str,
    scratch: str | None,
    threads: int | None = None,
    backend: str = "graindrag",
    *_after,
) -> tuple[object, float, dict]:
    """One drag experiment; returns (its xarray Dataset, wall seconds, where it ran).

    ``scratch``: the checkpoint file (graindrag) or the folder of the LAMMPS deck,
    data file and log (lammps, with ``threads`` MPI ranks).

    The dataset travels back by pickle and the client writes the netCDF file
    (xarray's netCDF writer inside a Dask worker would take a cluster-wide lock).
    """
    sc = Scenario.from_toml(scenario_toml)
    t0 = time.perf_counter()
    with _threads(threads):
        import numba

        where = dict(host=platform.node(), numba_threads=numba.get_num_threads(), backend=backend)
        if backend == "lammps":
            res = lammps_backend.run(sc, ranks=int(threads or 1), workdir=scratch)
        else:
            res = experiment.run(sc, checkpoint_path=scratch, resume=True)
            if scratch:
                Path(scratch).unlink(missing_ok=True)
    wall = time.perf_counter() - t0
    return res.dataset, wall, where


# --------------------------------------------------------------- execution


def unique_runs(runs: list[Run]) -> list[Run]:
    seen, out = set(), []
    for r in runs:
        if r.key not in seen:
            seen.add(r.key)
            out.append(r)
    return out


def write_manifest(study_dir, name: str, scale_name: str, runs: list[Run], extra=None):
    path = Path(study_dir) / "study.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    man = dict(
        study=name,
        scale=scale_name,
        graindrag_version=__version__,
        created=old.get("created", datetime.now(timezone.utc).isoformat()),
        machine=dict(
            platform=platform.platform(), processor=platform.processor(), cpus=os.cpu_count()
        ),
        runs=[r.describe() for r in runs],
        timings=old.get("timings", {}),
        sweeps=old.get("sweeps", []),
    )
    man.update(extra or {})
    _atomic_write_json(path, man)
    return man


ORDERS = {"longest": -1.0, "shortest": 1.0, "grouped": 1.0}


def immersion_group(r: Run) -> str | None:
    """Which cached immersion a run starts from (``experiment.immersion_digest`` without
    the packing's fingerprint: the runs of one bed and intruder placement that settle to
    one ``motion.settle_reference_speed_m_per_s``); None where the run settles for
    itself."""
    m = r.scenario.motion
    if not m.settle_reference_speed_m_per_s > 0:
        return None
    # the reference speed is set: the starting speed does not enter the limit
    return immersion_digest(r.scenario, settle_speed_limit(r.scenario, 0.0), None)


def order_runs(
    todo: list[Run], order: str, done: list[Run] = (), partial: set = frozenset(), workers: int = 1
) -> list[Run]:
    """``todo`` in the sweep's order: by planned cost (``shortest`` or ``longest``
    first), or ``grouped``: the runs of one cached immersion one after another, the
    shortest first, so that at most the group in progress has settled without its runs
    finished when a session ends (a fresh machine has no cache; each group cut part way
    settles again there). Groups with runs already finished (whose settle this machine
    may have cached) first, a group with a run stopped part way (its key in ``partial``:
    it has a checkpoint) before them and that run first in it, then by planned cost.
    With ``workers`` > 1 the groups are taken ``workers`` at a time and their runs
    interleaved (the first run of each, then the second of each, ...): the workers start
    on different groups, and a group's later runs start once its first has settled and
    cached, instead of every worker settling the same group at once."""
    if order != "grouped":
        return sorted(todo, key=lambda r: ORDERS[order] * run_cost(r))
    groups: dict = {}
    for r in todo:
        groups.setdefault(immersion_group(r) or r.key, []).append(r)
    started = {immersion_group(r) for r in done} - {None}
    resumed = {g for g, rs in groups.items() if any(r.key in partial for r in rs)}
    ranked = sorted(
        groups.items(),
        key=lambda kv: (
            kv[0] not in resumed,
            kv[0] not in started,
            sum(run_cost(r) for r in kv[1]),
        ),
    )
    lists = [sorted(g, key=lambda r: (r.key not in partial, run_cost(r))) for _, g in ranked]
    w = max(1, int(workers))
    out = []
    for c in range(0, len(lists), w):
        chunk = lists[c : c + w]
        out += [g[i] for i in range(max(map(len, chunk))) for g in chunk if i < len(g)]
    return out


def run_cost(r: Run) -> float:
    """A run's planned particle-steps: its motion at full travel, its settle and, for an
    intruder grown in place, the growth (the sweep's order and ``graindrag study
    --dry-run``'s estimate both use it)."""
    sc = r.scenario
    grow = sc.intruder.grow_time_s if sc.insertion_method == "grow" else 0.0
    return (
        sc.n_grains_estimate()
        * (sc.motion.duration_s() + sc.motion.settle_time_s + grow)
        / sc.numerics.dt_s
    )


def execute(
    runs: list[Run],
    study_dir,
    scheduler: str | None = "local",
    workers: int | None = None,
    threads_per_run: int | None = None,
    backend: str = "graindrag",
    progress=None,
    name: str = "study",
    scale_name: str = "?",
    reuse_from=(),
    order: str = "longest",
) -> dict:
    """Run every run not finished yet; returns {key: "done" | "skipped" | error text}.

    ``scheduler``: ``"serial"`` (in this process), ``"local"`` (a local Dask cluster of
    ``workers`` processes, default one per core, each run on ``cores // workers``
    Numba threads unless ``threads_per_run`` is given), or the
    address of a running Dask scheduler (``tcp://host:8786``).
    ``progress(run, status, wall_s)`` is called as runs finish.
    ``reuse_from``: other study folders whose finished runs of the same scenarios (the
    same keys) are taken over, files and timings, instead of being run again.
    ``order``: ``"longest"`` first (the sweep does not end waiting on one long run),
    ``"shortest"`` first (a sweep stopped part way has finished the most runs: for a
    study spread over several sessions) or ``"grouped"`` (``order_runs``: the runs of
    one cached immersion together; with one worker no two of them settle at once).
    """
    if order not in ORDERS:
        raise ConfigError("order", order, f"must be one of {list(ORDERS)}")
    study_dir = Path(study_dir)
    (study_dir / "runs").mkdir(parents=True, exist_ok=True)
    man = write_manifest(study_dir, name, scale_name, runs)
    if reuse_from:
        adopt(study_dir, man, runs, reuse_from)
    todo = [r for r in unique_runs(runs) if not result_path(study_dir, r.key).exists()]
    todo_keys = {r.key for r in todo}
    done = [r for r in unique_runs(runs) if r.key not in todo_keys]
    partial = {r.key for r in todo if Path(_ckpt(study_dir, r, backend)).exists()}

    def ordered(width: int) -> list[Run]:
        """``todo`` in the sweep's order for ``width`` workers running at once."""
        return order_runs(todo, order, done, partial, workers=width)

    status = {r.key: "skipped" for r in unique_runs(runs) if r.key not in todo_keys}
    # this sweep's entry, written now and brought up to date as each run finishes, so a
    # sweep stopped part way (a session's end) still records its wall time to its last
    # finished run
    man["sweeps"].append(
        dict(
            started=datetime.now(timezone.utc).isoformat(),
            finished=None,
            wall_s=0.0,
            scheduler=scheduler,
            workers=workers,
            backend=backend,
            runs_done=0,
            runs_skipped=len(status),
        )
    )
    _atomic_write_json(study_dir / "study.json", man)
    cores = os.cpu_count() or 1
    if scheduler == "serial":
        threads = threads_per_run or cores
        beds_done = set()
        for r in ordered(1):

            def call(r=r, toml=r.scenario.to_toml()):
                if r.scenario.bed_digest() not in beds_done:
                    beds_done.add(bed_task(toml, threads))
                return run_task(toml, _ckpt(study_dir, r, backend), threads, backend)

            status[r.key] = _finish(study_dir, man, r, call, progress)
    else:
        status.update(
            _execute_dask(
                ordered,
                study_dir,
                man,
                scheduler,
                workers,
                threads_per_run,
                backend,
                progress,
                cores,
            )
        )
    _sweep_progress(man)
    man["sweeps"][-1].update(
        finished=datetime.now(timezone.utc).isoformat(),
        runs_done=sum(v == "done" for v in status.values()),
    )
    _atomic_write_json(study_dir / "study.json", man)
    return status


def adopt(study_dir, man, runs: list[Run], others) -> int:
    """Copy the finished run files (and their timings) of ``runs`` that ``others`` (study
    folders) hold and this one does not; returns how many."""
    import shutil

    n = 0
    for other in others:
        other = Path(other)
        try:
            timings = json.loads((other / "study.json").read_text()).get("timings", {})
        except (OSError, ValueError):
            timings = {}
        for r in unique_runs(runs):
            src, dst = result_path(other, r.key), result_path(study_dir, r.key)
            if src.exists() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                atomic_write(dst, lambda tmp, src=src: shutil.copyfile(src, tmp))
                man["timings"][r.key] = dict(timings.get(r.key, {}), adopted_from=str(other))
                n += 1
    _atomic_write_json(Path(study_dir) / "study.json", man)
    return n


def _ckpt(study_dir, r: Run, backend):
    if backend == "lammps":
        return str(Path(study_dir) / "lammps" / r.key)
    return str(Path(study_dir) / "runs" / f"{r.key}.ckpt.npz")


def _sweep_progress(man, done: int = 0):
    """This sweep's entry (the manifest's last, while running) brought up to date: its
    wall time so far, from its start (one clock, the UTC wall clock, for the entry's
    every update and its end), and ``done`` more finished runs."""
    sweep = man["sweeps"][-1] if man.get("sweeps") else {}
    if sweep.get("started") and not sweep.get("finished"):
        now = datetime.now(timezone.utc)
        sweep["wall_s"] = (now - datetime.fromisoformat(sweep["started"])).total_seconds()
        sweep["runs_done"] = sweep.get("runs_done", 0) + done


def _finish(study_dir, man, r: Run, call, progress):
    try:
        data, wall, where = call()
    except Exception as exc:  # a failed run is reported; the others go on
        msg = f"{type(exc).__name__}: {exc}"
        man["timings"][r.key] = dict(error=msg)
        _sweep_progress(man)
        _atomic_write_json(Path(study_dir) / "study.json", man)
        if progress:
            progress(r, msg, 0.0)
        return msg
    Results(data).write(result_path(study_dir, r.key))
    man["timings"][r.key] = dict(wall_s=wall, **where)
    _sweep_progress(man, done=1)
    _atomic_write_json(Path(study_dir) / "study.json", man)
    if progress:
        progress(r, "done", wall)
    return "done"


def local_cluster(workers: int):
    """A Dask cluster of ``workers`` processes on this machine, one thread each.

    Its workers are this machine's own processes, whose nanny sees one die: the
    scheduler is given no heartbeat deadline (Dask's default restarts a worker silent for
    5 minutes), so that a sweep whose machine was suspended, or which was stopped
    (SIGSTOP) for longer, goes on where it was; with the deadline, a 5-minute stop of the
    standard answer study restarted both workers and sent their runs back to their last
    checkpoints."""
    import dask  # lazily: the [studies] extra
    from distributed import LocalCluster  # lazily: the [studies] extra

    # one BLAS thread per worker process (the stability check's Lanczos): OpenBLAS's
    # threads spin while they wait, and two workers' pairs on two cores ran it 4x slower
    blas = {k: os.environ.get(k, "1") for k in BLAS_THREADS_ENV}
    with dask.config.set({"distributed.scheduler.worker-ttl": None}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            env=blas,
        )


def _execute_dask(
    ordered, study_dir, man, scheduler, workers, threads_per_run, backend, progress, cores
):
    """The runs on a Dask cluster, in ``ordered(width)``'s order for the cluster's width:
    ``workers``, or for a running scheduler given none the workers it has now."""
    from distributed import Client, as_completed  # lazily: the [studies] extra

    cluster = None
    if scheduler in (None, "local"):
        workers = workers or max(1, cores)
        threads = threads_per_run or max(1, cores // workers)
        cluster = local_cluster(workers)
        client = Client(cluster)
    else:
        client = Client(scheduler)
        threads = threads_per_run
    status = {}
    todo = ordered(workers or len(client.scheduler_info().get("workers", {})) or 1)
    try:
        beds = {}  # both backends start from graindrag's poured beds
        futures = {}
        for i, r in enumerate(todo):  # in the order execute chose
            # explicit priorities (higher first): submits batched into one graph update
            # all get the same one, and Dask then runs them in no particular order; each
            # bed ranks with its first run, so a bed poured late does not hold up the
            # runs before it
            rank = 2 * (len(todo) - i)
            dg = r.scenario.bed_digest()
            if dg not in beds:
                beds[dg] = client.submit(
                    bed_task,
                    r.scenario.to_toml(),
                    threads,
                    key=f"bed-{dg}",
                    pure=False,
                    priority=rank + 1,
                )
            after = [beds[dg]]
            fut = client.submit(
                run_task,
                r.scenario.to_toml(),
                _ckpt(study_dir, r, backend),
                threads,
                backend,
                *after,
                key=f"run-{r.key}",
                pure=False,
                retries=0,
                priority=rank,
            )
            futures[fut] = r
        for fut in as_completed(list(futures)):
            r = futures[fut]
            status[r.key] = _finish(study_dir, man, r, fut.result, progress)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return status
