"""pytest's hooks and fixtures for the whole suite (tests/README.md: what each folder
checks): the order the files run in, the simulated CUDA checks started in the background,
the threads per worker and the shared bed cache.  The functions and constants the tests
share are in helpers.py, never here: a test imports neither conftest nor another test
file (tests/project/test_tests_layout.py checks)."""

import os
from pathlib import Path

import numpy as np
import pytest

import graindrag as gd
from helpers import SHARED_BEDS_ENV, D, R, hertz_grain

# --------------------------------------------- the simulated CUDA checks, in the background
# tests/engine/test_gpu_backend.py's checks run the CUDA engine under Numba's simulator: about a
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
GPU_TESTS = Path("engine", "test_gpu_backend.py")  # under tests/
_gpu_checks = {}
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
    here = Path(__file__).parent.resolve()
    gpu = here / GPU_TESTS
    start = Path(config.invocation_params.dir)
    for arg in config.args or [str(here)]:
        p = (start / str(arg).split("::")[0]).resolve()
        if p == gpu or (p.is_dir() and p in gpu.parents):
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
# By file name (unique in the suite, whatever its folder: see tests/README.md).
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
    gpu = [it for it in items if it.fspath.basename == GPU_TESTS.name]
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


@pytest.fixture(scope="session")
def simulated_cuda_checks():
    """The simulated CUDA checks' results (tests/engine/test_gpu_backend.py's ``checks``):
    the state they are kept in is this module's."""
    return gpu_checks()


@pytest.fixture
def grain():
    return gd.thesis_grain()


@pytest.fixture(scope="module")
def hertz_settling_state():
    """About 1000 Hertz-Mindlin grains falling, colliding and resting on the floor (the
    tests of Hertz-Mindlin, its tangential variants and polydisperse beds)."""
    m = hertz_grain()
    box = gd.Box(length_x_m=10 * D, length_z_m=10 * D)
    rng = np.random.default_rng(5)
    pos = gd.cubic_lattice(box, R, 1.01 * D, 10)
    pos += rng.uniform(-0.01 * D, 0.01 * D, pos.shape)
    st = gd.State.spheres(
        pos,
        R,
        [m],
        velocity_m_per_s=rng.normal(0, 0.05, pos.shape),
        omega_rad_per_s=rng.normal(0, 50, pos.shape),
    )
    pre = gd.Simulation(st, box, [m], 1e-5, contact_model="hertz_mindlin")
    pre.run(5000)
    st = pre.state
    st.history = None  # a LAMMPS data file carries no pair history: both start without
    return st, box, m
