"""The gain of sleeping grains on a loaded machine, measured within one process (issue 38).

Usage:

    PYTHONPATH=src NUMBA_NUM_THREADS=1 .venv/bin/python scripts/sleep_gain.py STATE.npz
        [--froude 0.3] [--warmup 2000] [--steps 4000] [--block 200] [--passes]

STATE.npz: the drag run's state (``graindrag.benchmark.drag_state``).  Two Simulations of
the same drag run, one without and one with sleep, step in alternate blocks of
``--block`` steps (both at the same step of the run when each block pair is timed), each
block timed by the process's CPU time: a machine whose load comes and goes slows both
alike, where runs one after the other (``graindrag bench``) differ by 20-50 % under a
load of 5-10 on 2 cores.  Prints one JSON line: particle-steps per CPU second of each, the
gain (the totals' ratio and the median of the block pairs' ratios), the share asleep per
block.  Run it with another checkout's ``src`` on PYTHONPATH to measure that code's gain
on the same run.

``--passes`` also times, on the sleeping run's arrays at the end, each per-grain pass in
both forms: over every grain under the ``asleep`` mask (the engine's form before the
awake list) and over the list ``order[:n_awake]`` (``kernels.sleep``), both as written
here (the engine keeps the faster of each; see ``kernels.sleep``): CPU microseconds a
call, the two interleaved call by call.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def masked_passes():
    """The per-grain passes as they were before the awake list (every grain, a mask)."""
    from numba import njit, prange

    from graindrag.kernels.integrate import _drift, _kick

    @njit(parallel=True)
    def kick_drift(x, v, omega, f, tau, inv_mass, inv_inertia, dt, asleep):
        for i in prange(x.shape[0]):
            if asleep[i] == 0:
                _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
                _drift(i, x, v, dt)

    @njit(parallel=True)
    def kick(v, omega, f, tau, inv_mass, inv_inertia, dt, asleep):
        for i in prange(v.shape[0]):
            if asleep[i] == 0:
                _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)

    @njit(parallel=True)
    def count_calm(v, omega, f, mass, inv_mass, large, asleep, calm, v2, w2, fg2):
        for i in prange(v.shape[0]):
            if asleep[i] or large[i] or inv_mass[i] == 0.0:
                calm[i] = 0
                continue
            vv = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
            ww = omega[i, 0] * omega[i, 0] + omega[i, 1] * omega[i, 1] + omega[i, 2] * omega[i, 2]
            ff = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
            m = mass[i]
            if vv < v2 and ww < w2 and ff < fg2 * m * m:
                calm[i] += 1
            else:
                calm[i] = 0

    @njit
    def wake_test(f, mass, asleep, wake, fg2):  # the scan of wake_grains, nobody woken
        n = 0
        for i in range(f.shape[0]):
            if asleep[i]:
                ff = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
                m = mass[i]
                if wake[i] or not (ff <= fg2 * m * m):
                    n += 1
            wake[i] = 0
        return n

    return kick_drift, kick, count_calm, wake_test


def listed_kicks():
    """The kicks over the awake list (``order[:n_awake]``)."""
    from numba import njit, prange

    from graindrag.kernels.integrate import _drift, _kick

    @njit(parallel=True)
    def kick_drift(order, n_awake, x, v, omega, f, tau, inv_mass, inv_inertia, dt):
        for q in prange(n_awake):
            i = order[q]
            _kick(i, v, omega, f, tau, inv_mass, inv_inertia, dt)
            _drift(i, x, v, dt)

    @njit(parallel=True)
    def kick(order, n_awake, v, omega, f, tau, inv_mass, inv_inertia, dt):
        for q in prange(n_awake):
            _kick(order[q], v, omega, f, tau, inv_mass, inv_inertia, dt)

    return kick_drift, kick


def time_passes(eng, repeats=300) -> dict:
    """CPU microseconds a call of each per-grain pass, masked (before) and listed (now),
    on copies of the engine's arrays."""
    from graindrag.kernels import neighbours as KN
    from graindrag.kernels import sleep as KS

    kick_drift, kick, count_calm, wake_test = masked_passes()
    kick_drift_listed, kick_listed = listed_kicks()
    x, v, om = eng.x.copy(), eng.v.copy(), eng.omega.copy()
    calm = eng.calm.copy()
    f = eng.f.copy()
    wake = np.zeros_like(eng.wake)
    order, na, dt = eng.order, eng.n_awake, eng.sim.dt
    asleep = eng.asleep
    # a wake test that wakes nobody: the thresholds at infinity (the scan is the cost)
    big = np.inf
    changed, idx = np.zeros_like(eng.changed), np.zeros_like(eng.changed_idx)
    cases = {
        "kick + drift": (
            lambda: kick_drift(x, v, om, f, eng.tau, eng.inv_mass, eng.inv_inertia, dt, asleep),
            lambda: kick_drift_listed(
                order, na, x, v, om, f, eng.tau, eng.inv_mass, eng.inv_inertia, dt
            ),
        ),
        "kick": (
            lambda: kick(v, om, f, eng.tau, eng.inv_mass, eng.inv_inertia, dt, asleep),
            lambda: kick_listed(order, na, v, om, f, eng.tau, eng.inv_mass, eng.inv_inertia, dt),
        ),
        "calm counts": (
            lambda: count_calm(
                v, om, f, eng.mass, eng.inv_mass, eng.large, asleep, calm, 0.0, 0.0, 0.0
            ),
            lambda: KS.count_calm_awake(
                order, na, v, om, f, eng.mass, eng.inv_mass, eng.large, calm, 0.0, 0.0, 0.0
            ),
        ),
        "wake test": (
            lambda: wake_test(f, eng.mass, asleep, wake, big),
            lambda: KS.wake_asleep(
                order, na, f, eng.mass, asleep, wake, calm, changed, idx, big, False
            ),
        ),
        "displacement check": (
            lambda: KN.max_displacement_sq(x, eng.neighbours.x_ref, 1),
            lambda: KS.max_displacement_sq_awake(order, na, x, eng.neighbours.x_ref, 1),
        ),
    }
    out = {}
    for name, (old, new) in cases.items():
        old(), new()  # compiled
        t = {"masked": 0.0, "listed": 0.0}
        for _ in range(repeats):  # interleaved call by call
            for key, fn in (("masked", old), ("listed", new)):
                c = time.process_time()
                fn()
                t[key] += time.process_time() - c
        out[name] = {k: round(1e6 * s / repeats, 1) for k, s in t.items()}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("state")
    ap.add_argument("--froude", type=float, default=0.3)
    ap.add_argument("--warmup", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--block", type=int, default=200)
    ap.add_argument("--passes", action="store_true")
    a = ap.parse_args(argv)

    import numba

    import graindrag
    from graindrag.benchmark import drag_simulation

    off = drag_simulation(a.state, a.froude, False)
    on = drag_simulation(a.state, a.froude, True)
    off.run(a.warmup)
    on.run(a.warmup)
    t = {"off": [], "on": []}
    share = []
    for _ in range(a.steps // a.block):
        for key, sim in (("off", off), ("on", on)):
            c = time.process_time()
            sim.run(a.block)
            t[key].append(time.process_time() - c)
        share.append(round(on.asleep_count / on.n, 3))
    n, steps = on.n, a.block * len(share)
    ratios = np.array(t["off"]) / np.array(t["on"])
    out = dict(
        code=graindrag.__file__,
        threads=numba.get_num_threads(),
        froude=a.froude,
        n=n,
        warmup=a.warmup,
        steps=steps,
        block=a.block,
        off_pstep_per_cpu_s=n * steps / sum(t["off"]),
        on_pstep_per_cpu_s=n * steps / sum(t["on"]),
        gain=sum(t["off"]) / sum(t["on"]),
        gain_median_of_blocks=float(np.median(ratios)),
        gain_blocks_quartiles=[float(q) for q in np.percentile(ratios, [25, 75])],
        asleep_mean=float(np.mean(share)),
        asleep=share,
    )
    if a.passes and hasattr(on.engine, "order"):
        out["passes_cpu_us_per_call"] = time_passes(on.engine)
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
