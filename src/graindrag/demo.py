"""The README's main job: a small drag study on an embedded default scenario.

Steady runs at a few Froude numbers and one accelerating run (a = 1 m/s^2 from
Fr = 0.01) through the ``tiny`` bed, then a figure of F* against Fr and against the
intruder's displacement.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graindrag import experiment
from graindrag.scenario import Scenario, preset

STEADY_FROUDE = (0.1, 0.3, 1.0, 3.0)
ACCELERATION_M_PER_S2 = 1.0


def scenarios(base: Scenario | None = None, travel_m: float | None = None):
    base = base or preset("tiny")
    travel = travel_m or base.intruder.diameter_m
    runs = []
    for fr in STEADY_FROUDE:
        runs.append((f"steady Fr={fr:g}", base.with_changes(
            name=f"steady-Fr{fr:g}",
            motion={"kind": "steady", "velocity_m_per_s": base.velocity_for_froude(fr),
                    "travel_m": travel})))
    runs.append((f"a = {ACCELERATION_M_PER_S2:g} m/s2", base.with_changes(
        name="accelerating",
        motion={"kind": "accelerating", "initial_velocity_m_per_s": base.velocity_for_froude(0.01),
                "acceleration_m_per_s2": ACCELERATION_M_PER_S2, "travel_m": travel})))
    return runs


def plot(results, path: Path):
    import matplotlib  # lazily: the [studies] extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazily: the [studies] extra

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(results)))
    for (label, res), c in zip(results, colors):
        ds = res.dataset
        if label.startswith("steady"):
            mean, err = res.steady_mean()
            a1.errorbar(float(ds["froude"].values[-1]), mean, yerr=err, fmt="o", color=c,
                        capsize=3, label=label)
        else:
            a1.plot(ds["froude"].values, ds["drag_star"].values, "-", color=c, lw=1, label=label)
        a2.plot(ds["displacement_m"].values * 1e3, ds["drag_star"].values, color=c, lw=1,
                label=label)
    a1.set_xscale("log")
    a1.set_xlabel("Froude number  Fr = 2v / sqrt(gR)")
    a1.set_ylabel("F* = drag / (m_p g)")
    a1.set_title("Drag against Froude number")
    a1.legend(fontsize=8)
    a2.set_xlabel("intruder displacement (mm)")
    a2.set_ylabel("F*")
    a2.set_title("Drag along the path")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run(out_dir: Path, base: Scenario | None = None, travel_m: float | None = None,
        progress=None, bed_progress=None):
    """Each run of ``scenarios`` written to ``out_dir`` and the figure; ``progress(label)``
    gives an operation on each run's motion (a progress bar: ``graindrag.operations``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for label, sc in scenarios(base, travel_m):
        res = experiment.run(sc, bed_progress=bed_progress,
                             operations=[progress(label)] if progress else ())
        res.write(out_dir / f"{sc.name}.nc")
        results.append((label, res))
    png = out_dir / "drag_demo.png"
    plot(results, png)
    return results, png
