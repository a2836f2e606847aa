"""One `small` steady drag run on each backend: graindrag (all cores), LAMMPS with 1 and
2 MPI ranks, the same scenario (``numerics.damping = "lammps_gran"``) and the same
cached bed; wall time of the whole experiment (immersion settle + motion) and the
steady drag each backend measured.

    .venv/bin/python bench/backends.py [--froude 1.0] [--out bench/results/backends.json]

The bed is poured once (cached) before any timing; LAMMPS's time includes writing the
data file and reading the results back, graindrag's its whole ``experiment.run``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from graindrag import __version__, bed, experiment
from graindrag.lammps import backend as lammps_backend
from graindrag.studies import analysis, plan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--froude", type=float, default=1.0)
    ap.add_argument("--scale", default="small")
    ap.add_argument("--out", type=Path, default=Path("bench/results/backends.json"))
    args = ap.parse_args(argv)
    (run,) = plan.for_backend(
        plan.steady_runs(plan.scale(args.scale), froude=(args.froude,)), "lammps"
    )
    sc = run.scenario
    bed.bed(sc)  # pour (or load) outside the timings
    n_settle, n_motion = lammps_backend.steps(sc)
    rows = []
    for backend, ranks in (("graindrag", None), ("lammps", 1), ("lammps", 2)):
        t0 = time.perf_counter()
        if backend == "graindrag":
            res = experiment.run(sc)
        else:
            res = lammps_backend.run(sc, ranks=ranks)
        wall = time.perf_counter() - t0
        sv = analysis.steady_value(res.dataset)
        rows.append(
            dict(
                backend=backend,
                ranks=ranks,
                wall_s=wall,
                steady_drag_star=sv["mean"],
                steady_drag_star_se=sv["se"],
            )
        )
        print(
            f"{backend:10s} ranks={ranks!s:4s} {wall:8.1f} s   F* = {sv['mean']:.1f} +- "
            f"{sv['se']:.1f}",
            flush=True,
        )
    ref = rows[0]["wall_s"]
    for r in rows:
        r["graindrag_speedup"] = r["wall_s"] / ref
    out = dict(
        scenario=sc.to_toml(),
        scale=args.scale,
        froude=args.froude,
        steps=n_settle + n_motion,
        grains=bed.bed(sc)[1]["n_grains"],
        rows=rows,
        machine=dict(platform=platform.platform(), processor=platform.processor()),
        graindrag=__version__,
        date=time.strftime("%Y-%m-%d %H:%M"),
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
