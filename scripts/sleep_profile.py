"""Where a drag-run step's time goes, with and without sleeping grains (issue 38).

Usage:

    PYTHONPATH=src NUMBA_NUM_THREADS=1 .venv/bin/python scripts/sleep_profile.py STATE.npz
        [--froude 0.3] [--sleep 1] [--warmup 3000] [--steps 1000]

STATE.npz: the drag run's state (``graindrag.benchmark.drag_state``: the standard bed with
the intruder held in it and resettled).  After ``--warmup`` steps of the motion, the
``--steps`` timed ones are split by part: every kernel the engine calls from Python
(``kernels.forces``, ``kernels.sleep``, ``kernels.neighbours``, ``kernels.integrate``) is
wrapped by a timer of the process's CPU time (on a loaded machine the time it ran, not
the time it waited: run it with one Numba thread), and what is left of the step is the
Python between them (the engine's and the Simulation's glue: the motions, the checks,
the list builds' NumPy).  Prints one JSON line: CPU ms a step in all and per part, the
share asleep, the rows skipped and the pairs the pair loop computes at the end, and a
digest of the end state (two codes that ran the same run bit for bit print the same).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from collections import defaultdict


def wrap_kernels(acc, modules):
    """Replace every dispatcher of ``modules`` by a timed call (module attributes: the
    engine looks them up at each call)."""
    for mod in modules:
        for name in dir(mod):
            f = getattr(mod, name)
            if not hasattr(f, "py_func"):
                continue
            key = f"{mod.__name__.rsplit('.', 1)[-1]}.{name}"

            def timed(*a, _f=f, _k=key, **k):
                t = time.process_time()
                r = _f(*a, **k)
                acc[_k] += time.process_time() - t
                return r

            setattr(mod, name, timed)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("state")
    ap.add_argument("--froude", type=float, default=0.3)
    ap.add_argument("--sleep", type=int, default=1)
    ap.add_argument("--warmup", type=int, default=3000)
    ap.add_argument("--steps", type=int, default=1000)
    a = ap.parse_args(argv)

    import numba
    import numpy as np

    from graindrag.benchmark import drag_simulation
    from graindrag.kernels import forces, integrate, neighbours, sleep

    sim = drag_simulation(a.state, a.froude, bool(a.sleep))
    sim.run(a.warmup)
    acc = defaultdict(float)
    wrap_kernels(acc, (forces, sleep, neighbours, integrate))
    t0 = time.process_time()
    shares = []
    for _ in range(10):
        sim.run(a.steps // 10)
        shares.append(sim.asleep_count / sim.n)
    el = time.process_time() - t0
    steps = 10 * (a.steps // 10)
    parts = {k: 1e3 * v / steps for k, v in sorted(acc.items(), key=lambda kv: -kv[1])}
    parts["python (the rest)"] = 1e3 * el / steps - sum(parts.values())
    ms = 1e3 * el / steps
    out = dict(
        threads=numba.get_num_threads(),
        froude=a.froude,
        sleep=bool(a.sleep),
        n=sim.n,
        warmup=a.warmup,
        steps=steps,
        cpu_ms_per_step=ms,
        pstep_per_cpu_s=sim.n * steps / el,
        asleep=[round(s, 3) for s in shares],
        parts_cpu_ms_per_step={k: round(v, 3) for k, v in parts.items()},
        parts_percent={k: round(100 * v / ms, 1) for k, v in parts.items()},
    )
    eng = sim.engine
    if a.sleep and hasattr(eng, "row_skip"):
        out["rows_skipped"] = float(np.mean(eng.row_skip))
        # at the end: the listed pairs the pair loop computes (one grain awake at least)
        rows, cols = eng.neighbours.pairs()
        asleep = eng.asleep != 0
        out["pairs_live_share_at_end"] = float(np.mean(~(asleep[rows] & asleep[cols])))
        out["asleep_at_end"] = float(np.mean(asleep))
    end = hashlib.sha256()
    for arr in (sim.position_m, sim.velocity_m_per_s, sim.omega_rad_per_s):
        end.update(np.ascontiguousarray(arr).tobytes())
    out["end_state_sha256"] = end.hexdigest()
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
