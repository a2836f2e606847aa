"""The error of sleeping grains, measured (issue 38, item 2): standard-bed runs with and
without ``numerics.sleep`` on the same beds, compared run by run.

Usage (resumable: finished runs are kept, a killed run continues from its checkpoint):

    PYTHONPATH=src .venv/bin/python scripts/sleep_comparison.py [FOLDER] [--beds 3]
        [--rerun-reference] [--workers 1]

The runs are the answer study's at standard scale (``studies.plan.answer_runs``), on
its first ``--beds`` beds: steady Fr 0.3 and Fr 3 and the +-10 m/s^2 ramps, each
as committed (sleep off; its finished file is taken over from docs/studies/answer-standard
unless ``--rerun-reference``) and again with ``numerics.sleep = true`` at the scenario's
default thresholds (the same bed and the same settled immersion: sleep acts in the
motion only, and is not part of either digest; one Numba thread a run, as the committed
runs were made, so that the settle repeats theirs bit for bit and a pair differs by what
sleep does and the chaos that follows).  ``--workers 2``: two runs at once.  Writes
FOLDER/runs/*.nc (the sweep's layout) and FOLDER/summary.json:

* steady: per bed the MSER steady F* with and without sleep, the difference and its SE
  (the two runs' block errors), and over the beds the mean difference against its SE
  (``passes``: |mean difference| <= its SE);
* ramps: per bed the change in the added mass that sleep makes,
  dm_a = sum a (F_sleep - F_ref) / sum a^2 (the steady model cancels), in units of the
  displaced mass, and the committed added mass moved by it against the committed 95 %
  interval (``passes``: inside it);
* every pair: the floor's mean load (``passes``: within 0.5 %), the kinetic energy of
  the free particles (mean over the motion, where both runs recorded it), the share of
  grains asleep (mean and at the end), the momentum residual, and the wall time of each.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent
COMMITTED = HERE / "docs" / "studies" / "answer-standard"


def comparison_runs(beds: int):
    """(reference, sleeping) run pairs: steady Fr 0.3 and 3, ramps of +-10 m/s^2."""
    from graindrag.studies.plan import Run, answer_runs

    pairs = []
    for r in answer_runs("standard"):
        p = r.params
        if r.study != "answer" or r.variant != "baseline" or p.get("replica", 0) >= beds:
            continue
        steady = p.get("kind") == "steady" and p.get("froude") in (0.3, 3.0)
        ramp = (
            p.get("kind") in ("accelerating", "decelerating")
            and abs(p.get("acceleration", 0.0)) == 10.0
        )
        if not (steady or ramp):
            continue
        twin = Run(
            "sleep-comparison",
            "sleep",
            f"{r.label} [sleep]",
            r.scenario.with_changes(name=f"{r.scenario.name}-sleep", numerics={"sleep": True}),
            dict(p, sleep=True),
        )
        pairs.append((r, twin))
    return pairs


def _floor_load(ds) -> float:
    return float(np.nanmean(ds["floor_force_N"].values[:, 1]))


def _kinetic(ds):
    if "kinetic_energy_J" not in ds:
        return None
    return float(np.nanmean(ds["kinetic_energy_J"].values.sum(axis=1)))


def compare_pair(ref_ds, slp_ds, run) -> dict:
    from graindrag.studies import answer

    out = dict(label=run.label, replica=run.params.get("replica"), kind=run.params["kind"])
    fr, fs = _floor_load(ref_ds), _floor_load(slp_ds)
    out["floor_load_N"] = dict(
        reference=fr,
        sleep=fs,
        relative_difference=(fs - fr) / fr,
        passes=bool(abs(fs - fr) <= 0.005 * abs(fr)),
    )
    out["kinetic_energy_J"] = dict(reference=_kinetic(ref_ds), sleep=_kinetic(slp_ds))
    asleep = slp_ds["grains_asleep"].values if "grains_asleep" in slp_ds else np.array([np.nan])
    out["asleep"] = dict(mean=float(np.nanmean(asleep)), last=float(asleep[-1]))
    out["momentum_residual_worst"] = dict(
        reference=ref_ds.attrs.get("momentum_residual_worst"),
        sleep=slp_ds.attrs.get("momentum_residual_worst"),
    )
    if out["kind"] == "steady":
        a, b = answer.steady_of(ref_ds), answer.steady_of(slp_ds)
        out["steady"] = dict(
            reference=a["mean"],
            reference_se=a["se"],
            sleep=b["mean"],
            sleep_se=b["se"],
            difference=b["mean"] - a["mean"],
            difference_se=math.hypot(a["se"], b["se"]),
            both_steady=bool(a["steady"] and b["steady"]),
        )
    else:
        ra, rb = answer.ramp_samples(ref_ds), answer.ramp_samples(slp_ds)
        n = min(len(ra["a"]), len(rb["a"]))
        da = ra["a"][:n]
        d_f = rb["drag_N"][:n] - ra["drag_N"][:n]
        out["ramp"] = dict(
            samples=int(n),
            delta_added_mass_kg=float(np.sum(da * d_f) / np.sum(da**2)),
            mean_drag_difference_N=float(np.mean(d_f)),
            rms_drag_difference_N=float(np.sqrt(np.mean(d_f**2))),
        )
    return out


def summarise(results: list[dict]) -> dict:
    committed = json.loads((COMMITTED / "summary.json").read_text())["added_mass"]
    out = dict(
        steady={}, ramps={}, floor_load_passes=all(r["floor_load_N"]["passes"] for r in results)
    )
    for fr in ("0.3", "3"):
        rows = [
            r
            for r in results
            if r["kind"] == "steady" and r["label"].startswith(f"steady Fr = {fr}")
        ]
        if not rows:
            continue
        d = np.array([r["steady"]["difference"] for r in rows])
        se = math.sqrt(sum(r["steady"]["difference_se"] ** 2 for r in rows)) / len(rows)
        scatter = float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
        out["steady"][f"Fr {fr}"] = dict(
            beds=len(rows),
            mean_difference=float(d.mean()),
            difference_se=se,
            bed_scatter_se=scatter,
            passes=bool(abs(d.mean()) <= se),
        )
    ramps = [r for r in results if r["kind"] != "steady"]
    if ramps:
        disp = committed["displaced_mass_kg"]
        dm = float(np.mean([r["ramp"]["delta_added_mass_kg"] for r in ramps])) / disp
        moved = committed["value"] + dm
        lo, hi = committed["ci95"]
        out["ramps"] = dict(
            runs=len(ramps),
            delta_added_mass_displaced=dm,
            committed_added_mass=committed["value"],
            committed_ci95=[lo, hi],
            with_sleep=moved,
            passes=bool(lo <= moved <= hi),
        )
    out["passes"] = bool(
        out["floor_load_passes"]
        and all(v["passes"] for v in out["steady"].values())
        and (not ramps or out["ramps"]["passes"])
    )
    return out


def main(argv=None):
    from graindrag.results import Results
    from graindrag.scenario import preset
    from graindrag.studies import sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=Path("sleep-comparison"))
    ap.add_argument("--beds", type=int, default=3)
    ap.add_argument(
        "--rerun-reference",
        action="store_true",
        help="run the reference (sleep off) runs here too, not taken over",
    )
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    pairs = comparison_runs(args.beds)
    runs = [r for pair in pairs for r in pair]
    print(f"{len(pairs)} pairs, {len(runs)} runs into {args.folder}", flush=True)

    def progress(run, status, wall):
        print(
            f"{run.variant}/{run.label} (bed {run.params.get('replica')}): {status} ({wall:.0f} s)",
            flush=True,
        )

    st = sweep.execute(
        runs,
        args.folder,
        scheduler="serial" if args.workers == 1 else "local",
        workers=args.workers,
        threads_per_run=1,
        progress=progress,
        name="sleep-comparison",
        scale_name="standard",
        reuse_from=() if args.rerun_reference else (COMMITTED,),
        order="grouped",
    )
    results = []
    for ref, slp in pairs:
        a, b = sweep.result_path(args.folder, ref.key), sweep.result_path(args.folder, slp.key)
        if a.exists() and b.exists():
            results.append(compare_pair(Results.read(a).dataset, Results.read(b).dataset, ref))
    th = preset("standard").with_changes(numerics={"sleep": True}).numerics
    summary = dict(
        thresholds={
            k: getattr(th, k)
            for k in (
                "sleep_speed_fraction",
                "sleep_spin_fraction",
                "sleep_force_fraction",
                "sleep_wake_force_fraction",
                "sleep_steps",
                "sleep_every_steps",
            )
        },
        pairs_finished=len(results),
        pairs=len(pairs),
        status={k: v for k, v in st.items() if v != "done"},
        **(summarise(results) if results else {}),
        runs=results,
    )
    path = args.folder / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=float))
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=2, default=float))
    return 0 if summary.get("passes") else 1


if __name__ == "__main__":
    sys.exit(main())
