"""The gain of sleeping grains on a loaded machine, measured within one process (issue 38).

Usage:

    PYTHONPATH=src NUMBA_NUM_THREADS=1 .venv/bin/python scripts/sleep_gain.py STATE.npz
        [--froude 0.3] [--warmup 2000] [--steps 4000] [--block 200]

STATE.npz: the drag run's state (``graindrag.benchmark.drag_state``).  Two Simulations of
the same drag run, one without and one with sleep, step in alternate blocks of
``--block`` steps (both at the same step of the run when each block pair is timed), each
block timed by the process's CPU time: a machine whose load comes and goes slows both
alike, where runs one after the other (``graindrag bench``) differ by 20-50 % under a
load of 5-10 on 2 cores.  Prints one JSON line: particle-steps per CPU second of each, the
gain (the totals' ratio and the median of the block pairs' ratios), the share asleep per
block.  Run it with another checkout's ``src`` on PYTHONPATH to measure that code's gain
on the same run.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("state")
    ap.add_argument("--froude", type=float, default=0.3)
    ap.add_argument("--warmup", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--block", type=int, default=200)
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
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
