"""The README's main job: a small drag study on an embedded default scenario.

Steady runs at a few Froude numbers and one accelerating run (a = 1 m/s^2 from
Fr = 0.01) through the ``tiny`` bed, then a figure of F* against Fr and against the
intruder's displacement.

Every run records at least ``SAMPLES_PER_RUN`` samples over its path: its
``output.record_every_steps`` is the preset's (100) or less, from the run's number of
steps (``record_every_steps``), so a fast run (Fr = 3 is ~2,300 steps) draws a curve as
a slow one does.  A sample reads the intruder and the bed's sums, O(N) and cheap beside
the steps between samples.

Every run starts from rest in a settled bed, and its drag first rises over a start-up
length before it is steady (the bed in front of the intruder being mobilised).  The
figure shades that start-up (``startup_m``: where the slowest steady run's drag becomes
steady by the MSER-5 rule, ``graindrag.steady_state``), in the accelerating run too,
whose rise over it is the start-up transient and not the acceleration's effect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graindrag import experiment
from graindrag.results import Results
from graindrag.scenario import Scenario, preset
from graindrag.steady_state import mser_start

STEADY_FROUDE = (0.1, 0.3, 1.0, 3.0)
ACCELERATION_M_PER_S2 = 1.0
INITIAL_FROUDE = 0.01
SAMPLES_PER_RUN = 200  # the fewest samples over each run's path
FIGURE_NAME = "drag_demo.png"
STARTUP_LABEL = "start-up from rest (transient)"


def record_every_steps(sc: Scenario, samples: int = SAMPLES_PER_RUN) -> int:
    """Steps between samples so that the run's motion gives at least ``samples``
    samples: the scenario's own interval, or less for a short (fast) run."""
    n = experiment.motion_steps(sc)
    return max(1, min(sc.output.record_every_steps, n // samples))


def _sampled(sc: Scenario, samples: int) -> Scenario:
    return sc.with_changes(output={"record_every_steps": record_every_steps(sc, samples)})


def scenarios(
    base: Scenario | None = None, travel_m: float | None = None, samples: int = SAMPLES_PER_RUN
):
    """The demo's runs as (label, scenario): the steady runs at ``STEADY_FROUDE``, then
    the accelerating run; each over ``travel_m`` (default one intruder diameter) with at
    least ``samples`` samples."""
    base = base or preset("tiny")
    travel = travel_m or base.intruder.diameter_m
    runs = []
    for fr in STEADY_FROUDE:
        runs.append(
            (
                f"steady Fr={fr:g}",
                _sampled(
                    base.with_changes(
                        name=f"steady-Fr{fr:g}",
                        motion={
                            "kind": "steady",
                            "velocity_m_per_s": base.velocity_for_froude(fr),
                            "travel_m": travel,
                        },
                    ),
                    samples,
                ),
            )
        )
    runs.append(
        (
            f"a = {ACCELERATION_M_PER_S2:g} m/s^2",
            _sampled(
                base.with_changes(
                    name="accelerating",
                    motion={
                        "kind": "accelerating",
                        "initial_velocity_m_per_s": base.velocity_for_froude(INITIAL_FROUDE),
                        "acceleration_m_per_s2": ACCELERATION_M_PER_S2,
                        "travel_m": travel,
                    },
                ),
                samples,
            ),
        )
    )
    return runs


def _is_steady(res: Results) -> bool:
    return res.dataset.attrs.get("motion", "steady") == "steady"


def startup_m(results, slowest: bool = False) -> float:
    """The start-up length (m): the displacement at which the steady runs' F* becomes
    steady (each run's MSER-5 truncation point), the longest of them (a fast run's
    impulsive start decays over the longest), or with ``slowest`` the slowest run's (the
    start-up of a run that starts slowly, as the accelerating one does); 0 without a
    steady run."""
    steady = [res for _, res in results if _is_steady(res)]
    if not steady:
        return 0.0

    def start(r):
        ds = r.dataset
        return float(ds["displacement_m"].values[mser_start(ds["drag_star"].values)])

    if slowest:
        return start(min(steady, key=lambda r: float(np.median(r.dataset["froude"].values))))
    return max(start(r) for r in steady)


def _mathtext_label(label: str) -> str:
    if label.startswith("steady"):
        return rf"steady, $\mathrm{{Fr}} = {label.split('=')[1]}$"
    return rf"accelerating, $a = {ACCELERATION_M_PER_S2:g}\ \mathrm{{m\,s^{{-2}}}}$"


def figure(results, title: str | None = None):
    """The figure (a matplotlib Figure): (a) F* against Fr, the steady runs' means with
    their standard errors and the accelerating run's samples; (b) every run's F* against
    its displacement.  The start-up from rest (``startup_m``) shaded in both."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazily: the [studies] extra

    s0, s_slow = startup_m(results), startup_m(results, slowest=True)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12.5, 4.6), constrained_layout=True)
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(results)))
    shade = dict(color="0.85", alpha=0.6, lw=0, zorder=0)
    for (label, res), c in zip(results, colors):
        ds = res.dataset
        s = ds["displacement_m"].values
        fs = ds["drag_star"].values
        if _is_steady(res):
            mean, err = res.steady_mean()
            a1.errorbar(
                float(np.median(ds["froude"].values)),
                mean,
                yerr=err,
                fmt="o",
                color=c,
                ms=6,
                capsize=3,
                zorder=3,
            )
        else:
            fr = ds["froude"].values
            k = int(np.sum(s < s_slow))  # the samples of the start-up (s increases)
            if k:
                a1.axvspan(fr[:k].min(), fr[:k].max(), **shade, label=STARTUP_LABEL)
                a1.plot(fr[: k + 1], fs[: k + 1], color=c, lw=1, ls=(0, (2, 1.5)), alpha=0.8)
                a1.text(
                    np.sqrt(fr[:k].min() * fr[:k].max()),
                    0.97,
                    STARTUP_LABEL.replace(" (", "\n("),
                    transform=a1.get_xaxis_transform(),
                    ha="center",
                    va="top",
                    fontsize=8,
                    color="0.3",
                )
            a1.plot(fr[k:], fs[k:], "-", color=c, lw=1.2, label=_mathtext_label(label))
        a2.plot(s * 1e3, fs, color=c, lw=1, label=_mathtext_label(label))
    if s0 > 0:
        a2.axvspan(0, s0 * 1e3, **shade, label=STARTUP_LABEL)
    # one legend entry for the steady runs' points (their colours are named in (b))
    a1.errorbar(
        [np.nan],
        [np.nan],
        yerr=[1.0],
        fmt="o",
        color="0.45",
        ms=6,
        capsize=3,
        label=r"steady runs: mean of the second half $\pm$ 1 s.e.",
    )
    a1.set_xscale("log")
    a1.set_xlabel(r"Froude number $\mathrm{Fr} = 2v/\sqrt{gR}$")
    a1.set_ylabel(r"drag $F^* = F/(m_p g)$")
    a1.set_title("(a) drag against Froude number")
    a2.set_xlabel(r"intruder displacement $s$ (mm)")
    a2.set_ylabel(r"drag $F^* = F/(m_p g)$")
    a2.set_title("(b) drag along the path")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.set_ylim(bottom=0)
    # (b) to the scale of the runs after their start-up; a higher start-up peak named
    after = [
        res.dataset["drag_star"].values[res.dataset["displacement_m"].values >= s0]
        for _, res in results
    ]
    top = 1.15 * max((float(a.max()) for a in after if len(a)), default=0.0)
    peak, s_peak = max(
        (
            float(r.dataset["drag_star"].values.max()),
            float(r.dataset["displacement_m"].values[np.argmax(r.dataset["drag_star"].values)]),
        )
        for _, r in results
    )
    if top > 0 and peak > top:
        a2.set_ylim(0, top)
        a2.annotate(
            f"start-up peak off scale: $F^* = {peak:.0f}$",
            xy=(s_peak * 1e3, 1.0),
            xycoords=a2.get_xaxis_transform(),
            xytext=(0.08, 0.93),
            textcoords="axes fraction",
            fontsize=8,
            color="0.3",
            va="top",
            arrowprops=dict(arrowstyle="->", color="0.3", lw=0.8),
        )
    a1.legend(fontsize=8, loc="lower right")
    a2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot(results, path: Path, title: str | None = None) -> Path:
    """``figure`` written to ``path`` (PNG)."""
    import matplotlib.pyplot as plt

    fig = figure(results, title)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return Path(path)


def summary_lines(results) -> list:
    """One line per run for the terminal: a steady run's mean F* (second half) and its
    standard error, the accelerating run's F* and Fr after the start-up; with the
    number of samples."""
    s0 = startup_m(results, slowest=True)
    out = []
    for label, res in results:
        ds = res.dataset
        n = ds.sizes["time"]
        if _is_steady(res):
            mean, err = res.steady_mean()
            out.append(
                f"  {label:18s} F* = {mean:8.1f} +- {err:.1f} (second half of the run; {n} samples)"
            )
        else:
            s, fs, fr = (ds[k].values for k in ("displacement_m", "drag_star", "froude"))
            i = min(int(np.searchsorted(s, s0)), n - 1)
            out.append(
                f"  {label:18s} F* = {fs[i]:.0f} -> {fs[-1]:.0f} over Fr = "
                f"{fr[i]:.2g} -> {fr[-1]:.2g} (after the start-up from rest, "
                f"{s0 * 1e3:.1f} mm; {n} samples)"
            )
    return out


def _title(base: Scenario) -> str:
    return (
        f"graindrag demo: the '{base.name}' bed (~{base.n_grains_estimate():,} grains), "
        f"intruder $D$ = {base.intruder.diameter_m * 1e3:g} mm"
    )


def run(
    out_dir: Path,
    base: Scenario | None = None,
    travel_m: float | None = None,
    progress=None,
    bed_progress=None,
):
    """Each run of ``scenarios`` written to ``out_dir`` and the figure; ``progress(label)``
    gives an operation on each run's motion (a progress bar: ``graindrag.operations``)."""
    base = base or preset("tiny")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for label, sc in scenarios(base, travel_m):
        res = experiment.run(
            sc, bed_progress=bed_progress, operations=[progress(label)] if progress else ()
        )
        res.write(out_dir / f"{sc.name}.nc")
        results.append((label, res))
    png = out_dir / FIGURE_NAME
    plot(results, png, _title(base))
    return results, png


def replot(out_dir: Path, base: Scenario | None = None):
    """The figure again from the run files ``run`` wrote to ``out_dir`` (no simulation)."""
    base = base or preset("tiny")
    out_dir = Path(out_dir)
    results = []
    for label, sc in scenarios(base):
        f = out_dir / f"{sc.name}.nc"
        if not f.exists():
            raise FileNotFoundError(f"{f}: no run file to re-plot (run the demo first)")
        results.append((label, Results.read(f)))
    png = out_dir / FIGURE_NAME
    plot(results, png, _title(base))
    return results, png
