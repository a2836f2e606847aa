"""Sweeps on a real Dask scheduler with a worker killed (issue 12, item 9).

The path a user with a cluster takes (``graindrag study --scheduler tcp://...``, i.e.
``sweep.execute(..., scheduler=address)``): a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1, a sweep of three short runs through the scheduler's address, one
worker SIGKILLed while it is executing a run; the sweep must finish and give the serial
sweep's numbers bit for bit (one Numba thread per run: the same operations in the same
order wherever a run is done).

Workers run without a nanny, so the process killed is the worker itself and nothing
restarts it: the survivor has to finish the killed worker's run.  Every process is
stopped by the test (terminate, then kill), and every wait is bounded.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

from graindrag.studies import plan, sweep
from helpers import cache_at, micro

D = 1.2e-3

START_S = 90  # scheduler file written, both workers connected
KILL_BY_S = 120  # a run seen executing long enough to be killed mid-run
SWEEP_S = 600  # the whole sweep through the scheduler: a hang guard (240 s was not enough
#                   with the suite on two workers and two study sweeps beside it)
STOP_S = 10  # after terminate, before kill


def cluster_runs():
    """Three runs of ~5000 steps each on the micro bed of test_studies (a few seconds on
    one thread), long enough to kill a worker in the middle of one; they share one bed."""
    a = micro(velocity_m_per_s=0.05, travel_m=2 * D)
    b = micro(velocity_m_per_s=0.08, travel_m=3 * D)
    c = micro(
        kind="accelerating",
        initial_velocity_m_per_s=0.02,
        acceleration_m_per_s2=2.0,
        velocity_m_per_s=0.1,
        travel_m=2 * D,
    )
    return [
        plan.Run("steady", "baseline", "v = 0.05", a, {}),
        plan.Run("steady", "baseline", "v = 0.08", b, {}),
        plan.Run("unsteady", "baseline", "a = 2", c, {}),
    ]


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=STOP_S)


def _tail(path, n=3000):
    try:
        return path.read_text(errors="replace")[-n:]
    except OSError:
        return ""


@pytest.mark.slow
def test_a_sweep_through_a_scheduler_survives_a_killed_worker(tmp_path):
    from distributed import Client

    runs = cluster_runs()
    assert len({r.scenario.bed_digest() for r in runs}) == 1
    assert len({r.key for r in runs}) == len(runs)
    with cache_at(tmp_path / "cache"):
        # the bed poured once, on one thread; the serial sweep and the workers find it
        sweep.bed_task(runs[0].scenario.to_toml(), 1)
        t0 = time.perf_counter()
        serial = sweep.execute(runs, tmp_path / "serial", scheduler="serial", threads_per_run=1)
        serial_s = time.perf_counter() - t0
        assert set(serial.values()) == {"done"}

        env = dict(os.environ)  # GRAINDRAG_CACHE included: workers read the same beds
        sched_file = tmp_path / "scheduler.json"
        logs = {}
        procs = []
        monitor = None

        def spawn(name, args):
            logs[name] = tmp_path / f"{name}.log"
            with open(logs[name], "wb") as log:
                p = subprocess.Popen(
                    [sys.executable, "-m", *args],
                    env=env,
                    cwd=tmp_path,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                )
            procs.append(p)
            return p

        def logs_text():
            return "\n".join(f"--- {k}\n{_tail(v)}" for k, v in logs.items())

        try:
            spawn(
                "scheduler",
                [
                    "distributed.cli.dask_scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--scheduler-file",
                    str(sched_file),
                    "--no-dashboard",
                    "--idle-timeout",
                    "600s",
                ],
            )
            deadline = time.monotonic() + START_S
            address = None
            while address is None:
                assert procs[0].poll() is None, f"scheduler exited\n{logs_text()}"
                assert time.monotonic() < deadline, f"no scheduler file\n{logs_text()}"
                try:
                    address = json.loads(sched_file.read_text())["address"]
                except (OSError, ValueError, KeyError):
                    time.sleep(0.2)
            assert address.startswith("tcp://127.0.0.1:")
            workers = [
                spawn(
                    f"worker{i}",
                    [
                        "distributed.cli.dask_worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--death-timeout",
                        "60",
                        "--local-directory",
                        str(tmp_path / f"w{i}"),
                    ],
                )
                for i in range(2)
            ]
            monitor = Client(address, timeout=START_S, set_as_default=False)
            monitor.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
            by_pid = {p.pid: p for p in workers}
            pid_of = monitor.run(os.getpid)  # {worker address: its process id}
            assert sorted(pid_of.values()) == sorted(by_pid), pid_of

            # the sweep as `graindrag study --scheduler tcp://...` runs it
            outcome = {}

            def run_sweep():
                try:
                    outcome["status"] = sweep.execute(
                        runs, tmp_path / "cluster", scheduler=address, threads_per_run=1
                    )
                except BaseException as exc:  # reported by the test thread
                    outcome["error"] = exc

            t0 = time.perf_counter()
            thread = threading.Thread(target=run_sweep, daemon=True)
            thread.start()

            # kill a worker once it has been seen executing a run for a second (into the
            # run, not at its start), and check that the run's result does not exist yet
            seen = {}
            killed = None

            def executing(dask_worker):
                """The keys a worker is executing (a local function travels to the workers
                by value; a module-level one would need tests/ importable there)."""
                return [str(ts.key) for ts in dask_worker.state.executing]

            deadline = time.monotonic() + KILL_BY_S
            while killed is None:
                assert thread.is_alive(), f"the sweep ended before a worker was killed: {outcome}"
                assert time.monotonic() < deadline, f"no run seen executing\n{logs_text()}"
                now = time.monotonic()
                for addr, keys in monitor.run(executing).items():
                    for k in keys:
                        if not k.startswith("run-"):
                            continue
                        seen.setdefault((addr, k), now)
                        if now - seen[(addr, k)] >= 1.0:
                            killed = addr, k
                            break
                    if killed:
                        break
                else:
                    time.sleep(0.2)
            addr, task = killed
            key = task.removeprefix("run-")
            victim = by_pid[pid_of[addr]]
            os.kill(victim.pid, signal.SIGKILL)
            killed_at = time.perf_counter() - t0
            victim.wait(timeout=STOP_S)
            # genuinely mid-run: its result not written, the sweep still going
            assert not sweep.result_path(tmp_path / "cluster", key).exists()
            assert thread.is_alive()
            assert victim.returncode == -signal.SIGKILL

            thread.join(timeout=SWEEP_S)
            assert not thread.is_alive(), f"the sweep did not finish\n{logs_text()}"
            sweep_s = time.perf_counter() - t0
            assert "error" not in outcome, f"{outcome['error']!r}\n{logs_text()}"
            status = outcome["status"]
            assert status == {r.key: "done" for r in runs}, status

            # the scheduler saw the worker go, and the killed run processed twice: once on
            # the killed worker, then again on the survivor
            assert (
                list(monitor.scheduler_info()["workers"]) != []
                and addr not in monitor.scheduler_info()["workers"]
            )
            story = monitor.run_on_scheduler(
                lambda dask_scheduler: [tuple(t[:3]) for t in dask_scheduler.story(task)]
            )
            assert sum(finish == "processing" for _, _, finish, *_ in story) >= 2, story
            assert workers[0].poll() is None or workers[1].poll() is None  # a survivor
        finally:
            if monitor is not None:
                monitor.close(timeout=STOP_S)
            _stop(procs)
        assert all(p.poll() is not None for p in procs)

    print(
        f"\nserial sweep {serial_s:.1f} s; through the scheduler {sweep_s:.1f} s, "
        f"{key} killed on {addr} at {killed_at:.1f} s"
    )
    # the same numbers, bit for bit: each run on one Numba thread does the same
    # floating-point operations in the same order in this process and in a worker
    man = json.loads((tmp_path / "cluster" / "study.json").read_text())
    for r in runs:
        assert man["timings"][r.key]["numba_threads"] == 1
        with (
            xr.open_dataset(sweep.result_path(tmp_path / "serial", r.key), engine="h5netcdf") as a,
            xr.open_dataset(sweep.result_path(tmp_path / "cluster", r.key), engine="h5netcdf") as b,
        ):
            assert a.sizes["time"] > 100
            assert a.attrs["scenario_digest"] == b.attrs["scenario_digest"] == r.key
            for name in ("drag_N", "fx_N", "fy_N", "contacts", "grains_comoving_50"):
                np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert not list((tmp_path / "cluster" / "runs").glob("*.ckpt.npz"))
    assert not list((tmp_path / "cluster" / "runs").glob("*.tmp"))


def test_a_local_sweep_has_no_heartbeat_deadline_to_restart_a_stopped_worker():
    """A local sweep stopped (SIGSTOP, a suspended laptop) for longer than Dask's default
    5-minute worker heartbeat deadline must not come back to find its workers restarted
    and its running runs sent back to their checkpoints (seen on the standard answer
    study): the local cluster's scheduler has no deadline, Dask's default has one."""
    from distributed import LocalCluster

    with sweep.local_cluster(1) as cluster:
        assert cluster.scheduler.worker_ttl is None
    with LocalCluster(n_workers=0, dashboard_address=":0") as plain:
        assert plain.scheduler.worker_ttl is not None  # the deadline the sweep removes
