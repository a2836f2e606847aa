import contextlib
import os
import warnings

import numpy as np
import pytest

import graindrag as gd

D = 1.2e-3  # thesis grain diameter, m
R = 0.5 * D

# --------------------------------------------- the simulated CUDA checks, in the background
# tests/test_gpu_backend.py's checks run the CUDA engine under Numba's simulator: about a
# quarter hour of one core in one process.  They start when the suite is collected, in a
# child process beside the other tests, and their tests run last, so that the two cores
# share the work instead of the suite waiting for the simulator at the end.
#
# Under pytest-xdist (scripts/test.sh runs ``-n 2``) the controller compiles the CPU
# kernels once before the workers start (two workers compiling the same kernels into one
# cache at once would each pay ~2 min of one core) and then starts the child itself (it
# lives for the whole session, as no worker does); whichever worker runs the CUDA tests
# reads the child's result from the files it writes, in a folder named in the workers'
# environment.
GPU_CHECK_ARGS = ("ci", 150, 100, 100)
GPU_DIR_ENV = "GRAINDRAG_TEST_GPU_CHECKS"
GPU_TESTS = "test_gpu_backend.py"
_gpu_checks = {}
# the bed cache the tiny studies' tests share (the controller's folder, named in the
# workers' environment): see shared_bed_cache
SHARED_BEDS_ENV = "GRAINDRAG_TEST_SHARED_BEDS"
_shared_beds = {}


def _slow_deselected(config) -> bool:
    """Whether ``-m`` leaves the slow tests out (the fast tier): then the tests that wait
    for the simulated CUDA checks (marked slow) do not run, and their child is not started."""
    expr = config.getoption("markexpr", "") or ""
    if not expr:
        return False
    try:
        from _pytest.mark.expression import Expression

        return not Expression.compile(expr).evaluate(lambda name, **kw: name == "slow")
    except Exception:  # another pytest's internals: the plain reading
        return "not slow" in expr


def _gpu_tests_asked_for(config) -> bool:
    """Whether the command's paths hold the CUDA tests (the controller collects nothing)."""
    from pathlib import Path

    here = Path(__file__).parent.resolve()
    start = Path(config.invocation_params.dir)
    for arg in config.args or [str(here)]:
        p = (start / str(arg).split("::")[0]).resolve()
        if p == here / GPU_TESTS or (p.is_dir() and (here == p or p in here.parents)):
            return True
    return False


def _one_thread_per_core(workers: int) -> None:
    """NUMBA_NUM_THREADS = cores / workers (at least 1) for the workers, the CUDA child and
    every process they start, unless the user set it: the workers, the child and the tiny
    studies' Dask workers already fill the cores, and a parallel region whose threads wait
    for a descheduled partner runs several times slower (two small test files on two
    cores with a study beside them: 23-75 s on 2 threads, 5-7 s on 1).  Set before this
    process's first kernel launches Numba's threads (Numba refuses a change after that);
    the workers inherit it."""
    threads = str(max(1, (os.cpu_count() or 1) // max(workers, 1)))
    # the same for the BLAS library's threads (NumPy's OpenBLAS, read when a process
    # loads it: the workers and their children): its waiting threads spin, and the
    # stability check's Lanczos ran 4x slower on 2 threads per worker (8.6 s a tiny run)
    from graindrag.studies.sweep import BLAS_THREADS_ENV

    for name in BLAS_THREADS_ENV:
        os.environ.setdefault(name, threads)
    if "NUMBA_NUM_THREADS" not in os.environ:
        os.environ["NUMBA_NUM_THREADS"] = threads
        # numba read the environment when graindrag imported it: read it again now, before
        # the first launch (a later compile's reload would otherwise refuse the change)
        from numba.core import config

        config.reload_config()


def pytest_configure(config):
    if (
        hasattr(config, "workerinput")
        or config.option.collectonly
        or getattr(config.option, "numprocesses", None) in (None, 0)
    ):
        return
    import tempfile

    from graindrag.cli import _warm_kernels

    n = config.option.numprocesses
    _one_thread_per_core(n if isinstance(n, int) else os.cpu_count() or 1)
    _warm_kernels()
    if SHARED_BEDS_ENV not in os.environ:
        _shared_beds["dir"] = tempfile.mkdtemp(prefix="graindrag-test-beds-")
        os.environ[SHARED_BEDS_ENV] = _shared_beds["dir"]  # the workers inherit it
    shared = tempfile.mkdtemp(prefix="graindrag-gpu-checks-")
    os.environ[GPU_DIR_ENV] = shared  # the workers inherit it
    if _gpu_tests_asked_for(config) and not _slow_deselected(config):
        start_gpu_checks(shared)
    else:
        os.rmdir(shared)


# The longest files first (measured on two workers, 2026-12-18: 1.5-6 min each): each
# file runs on one worker, and in alphabetical order these came last, leaving one worker
# alone with the thesis and finite-size studies for the last 5 min.  pytest-xdist gives
# each worker two files to start with (1 and 3 to the first, 2 and 4 to the second):
# the finite-size study pours the beds the intruders study (after it on its worker) and
# the fluidised study (later) find in the shared bed cache (shared_bed_cache).
LONGEST_FIRST = (
    "test_study_thesis_tiny.py",
    "test_study_finite_size_tiny.py",
    "test_sweep_cluster.py",
    "test_study_intruders_tiny.py",
    "test_study_depth_tiny.py",
    "test_study_fluidised_tiny.py",
    "test_study_impact_tiny.py",
    "test_cli.py",
    "test_several_intruders.py",
    "test_lammps_backend.py",
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda it: rank.get(it.fspath.basename, len(rank)))  # stable
    gpu = [it for it in items if it.fspath.basename == GPU_TESTS]
    if not gpu:
        return
    items[:] = [it for it in items if it not in gpu] + gpu
    if (
        any("checks" in getattr(it, "fixturenames", ()) for it in gpu)
        and not _gpu_checks
        and not config.option.collectonly
        and GPU_DIR_ENV not in os.environ
    ):
        # the CPU kernels first, here: the child compares against the CPU engine and would
        # otherwise compile the same kernels at the same time (a fresh machine: ~2 min of
        # one core twice); it then loads them from the shared cache
        from graindrag.cli import _warm_kernels

        _warm_kernels()
        start_gpu_checks()


def pytest_sessionfinish(session, exitstatus):
    if "dir" in _shared_beds:  # the controller's (a worker's session ends first)
        import shutil

        shutil.rmtree(_shared_beds.pop("dir"), ignore_errors=True)
    proc = _gpu_checks.get("proc")
    if proc is not None and proc.poll() is None:  # a session stopped early: no orphan
        proc.kill()
    shared = _gpu_checks.get("shared")
    if shared:  # the controller's folder for the workers, gone with the session
        import shutil

        for f in ("out", "err"):
            _gpu_checks[f].close()
        shutil.rmtree(shared, ignore_errors=True)


def start_gpu_checks(shared=None):
    """The child, its output in files: in ``shared`` (another worker may read them) or in
    temporary ones."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    if shared:
        out = open(os.path.join(shared, "out.txt"), "w+")
        err = open(os.path.join(shared, "err.txt"), "w+")
    else:
        out, err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    script = Path(__file__).resolve().parents[1] / "bench" / "cuda" / "gpu_check.py"
    _gpu_checks.update(
        proc=subprocess.Popen(
            [sys.executable, str(script), *map(str, GPU_CHECK_ARGS)],
            stdout=out,
            stderr=err,
            text=True,
            env=env,
        ),
        out=out,
        err=err,
        shared=shared,
    )
    if shared:  # the exit status, for a worker that did not start it
        import threading

        def wait_and_record(proc=_gpu_checks["proc"]):
            rc = proc.wait()
            out.flush()
            err.flush()
            tmp = os.path.join(shared, "rc.tmp")
            with open(tmp, "w") as f:
                f.write(str(rc))
            os.replace(tmp, os.path.join(shared, "rc"))

        threading.Thread(target=wait_and_record, daemon=True).start()


def _shared_result(shared, timeout_s):
    """The child's exit status and output from the shared folder, waiting for them."""
    import time

    rc_file = os.path.join(shared, "rc")
    t0 = time.monotonic()
    while not os.path.exists(rc_file):
        if time.monotonic() - t0 > timeout_s:
            raise TimeoutError(
                f"the simulated CUDA checks wrote no result in {timeout_s} s ({shared})"
            )
        time.sleep(1.0)
    with open(rc_file) as f:
        rc = int(f.read())
    with open(os.path.join(shared, "out.txt")) as f:
        text = f.read()
    with open(os.path.join(shared, "err.txt")) as f:
        errors = f.read()
    return rc, text, errors


def gpu_checks(timeout_s=2400):
    """The simulated CUDA checks' results (started at collection, here or by another
    worker, or now), waiting for them; the child's output in the assertion message if it
    failed."""
    import json

    c = _gpu_checks
    shared = os.environ.get(GPU_DIR_ENV)
    if "result" not in c:
        if shared and os.path.exists(os.path.join(shared, "out.txt")):
            rc, text, errors = _shared_result(shared, timeout_s)
        else:
            if "proc" not in c:
                start_gpu_checks()
            rc = c["proc"].wait(timeout=timeout_s)
            c["out"].seek(0)
            c["err"].seek(0)
            text, errors = c["out"].read(), c["err"].read()
        assert rc == 0, text + errors
        c["result"] = json.loads(text.strip().splitlines()[-1])
    return c["result"]


@pytest.fixture
def grain():
    return gd.thesis_grain()


def intruder_force_in_both(sim, tmp_path, steps=1000):
    """The force on the last particle (a driven intruder moving on at its velocity) at
    every step of ``steps`` in graindrag and in LAMMPS (``fix move linear``, ``compute
    reduce``) from the same state: (ours (steps, 3), LAMMPS's (steps, 3), LAMMPS's
    final positions by id)."""
    from graindrag.lammps import bridge as lammps_bridge

    out = tmp_path / "force.txt"
    x_l, _, _ = lammps_bridge.run_inprocess(sim, tmp_path, steps, force_file=str(out))
    ours = []
    for _ in range(steps):
        sim.step()
        ours.append(sim.force_N[-1])
    theirs = np.loadtxt(out)[:, 1:4][-steps:]  # LAMMPS also writes the set-up step 0
    return np.array(ours), theirs, x_l


def two_body_dt(material, meff, fraction=50):
    """dt = t_c / fraction for a contact of this effective mass."""
    zeta = gd.damping_ratio(material.restitution)
    return gd.contact_time(material.stiffness_normal_N_per_m, meff, zeta) / fraction


def poured_bed(n_layers=6, width_d=8, seed=0, steps=20000, material=None, dt=1e-5):
    """A small bed poured from a jittered cubic lattice and left to settle."""
    m = material or gd.thesis_grain()
    box = gd.Box(length_x_m=width_d * D, length_z_m=width_d * D)
    rng = np.random.default_rng(seed)
    pos = gd.cubic_lattice(box, R, 1.05 * D, n_layers)
    pos += rng.uniform(-0.02 * D, 0.02 * D, pos.shape)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.02, pos.shape))
    sim = gd.Simulation(st, box, [m], dt)
    sim.run(steps)
    return sim


def shared_bed_cache(tmp_path_factory):
    """The bed cache of the tiny studies' tests, one for the session (every worker): the
    finite-size, fluidised and intruders studies at tiny scale share their beds
    (``plan.BED_RULES["tiny"]``), and the thesis study's baseline bed is the LAMMPS
    steady study's (tests/test_lammps_backend.py), so whichever test comes first pours
    them (the files are ordered so that the finite-size and thesis studies do:
    ``LONGEST_FIRST``).  Two workers pouring one bed at once is safe: ``bed._poured``
    writes the .npz and its .json atomically (each replaced whole), and the sharers pour
    on one Numba thread count on any machine (the three run ``--workers 2``; the thesis
    and the LAMMPS steady study a worker per core, one thread each): the same bits."""
    from pathlib import Path

    path = os.environ.get(SHARED_BEDS_ENV)
    if path:
        return Path(path)
    path = tmp_path_factory.getbasetemp() / "shared-beds"  # one process: its own
    path.mkdir(exist_ok=True)
    return path


@contextlib.contextmanager
def cache_at(path):
    """Beds cached under ``path`` (``$GRAINDRAG_CACHE``) for the duration; restored after."""
    old = os.environ.get("GRAINDRAG_CACHE")
    os.environ["GRAINDRAG_CACHE"] = str(path)
    try:
        yield path
    finally:
        if old is None:
            del os.environ["GRAINDRAG_CACHE"]
        else:
            os.environ["GRAINDRAG_CACHE"] = old


def sheared_floor_grain(integrator, dt, steps=300, allow=True):
    """A grain resting on the floor (friction 1000: it sticks), started at 1e-4 m/s
    along x: its tangential spring-and-spin mode, omega_t = sqrt(3.5 k_t / m), run with
    the real law.  Returns (simulation, |xi| at each step)."""
    m = gd.thesis_grain(friction=1e3)
    mass = gd.State.spheres(np.zeros((1, 3)), R, [m]).mass_kg[0]
    st = gd.State.spheres(
        np.array([[10 * D, R - mass * 9.81 / 800, 10 * D]]),
        R,
        [m],
        velocity_m_per_s=np.array([[1e-4, 0.0, 0.0]]),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fewer than 10 steps per contact
        sim = gd.Simulation(
            st,
            gd.Box(length_x_m=20 * D, length_z_m=20 * D),
            [m],
            dt,
            integrator=integrator,
            allow_unstable_dt=allow,
            max_overlap_fraction=1.0,
        )
    amp = []
    for _ in range(steps):
        sim.step()
        amp.append(float(np.linalg.norm(sim.engine.neighbours.floor_hist[0])))
    return sim, np.array(amp)
