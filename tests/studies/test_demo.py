"""The demo's plan and figure (issue 36, item 5), cheap: the plan from the scenarios
alone, the figure from synthetic run series (the demo itself runs in test_cli)."""

import numpy as np
import pytest
import xarray as xr

from graindrag import demo, experiment
from graindrag.results import Results
from graindrag.scenario import preset


@pytest.mark.parametrize("label_sc", demo.scenarios(), ids=lambda r: r[0])
def test_every_run_of_the_demo_samples_its_path_at_least_150_times(label_sc):
    """Fr = 3 had 24 samples over its path and Fr = 1 70 at the preset's interval of 100
    steps: each run's interval now comes from its number of steps."""
    _, sc = label_sc
    n = experiment.motion_steps(sc)
    samples = experiment.sample_steps(sc, n)
    assert len(samples) >= 150, (sc.name, sc.output.record_every_steps, n)
    assert samples[-1] == n  # the last sample at the end of the path
    # never sparser than the preset's interval (the slow runs keep theirs)
    assert sc.output.record_every_steps <= preset("tiny").output.record_every_steps


def test_the_demo_s_slow_runs_keep_the_preset_s_interval_and_the_fast_ones_shorten_it():
    every = {sc.name: sc.output.record_every_steps for _, sc in demo.scenarios()}
    assert every["steady-Fr0.1"] == every["steady-Fr0.3"] == 100
    assert every["steady-Fr3"] < every["steady-Fr1"] < 100
    assert every["accelerating"] < 100


def _series(motion, s_m, fr, fs):
    ds = xr.Dataset(
        {"displacement_m": ("time", s_m), "froude": ("time", fr), "drag_star": ("time", fs)},
        coords={"time": np.arange(len(s_m))},
    )
    ds.attrs["motion"] = motion
    return Results(ds)


def _synthetic_results(s_startup=2e-3, travel=6e-3, n=300):
    """Runs whose F* rises linearly from 0 over ``s_startup`` to a plateau (with noise):
    the demo's steady runs and an accelerating one through the same start-up."""
    rng = np.random.default_rng(3)
    s = np.linspace(0, travel, n)
    rise = np.minimum(s / s_startup, 1.0)
    out = []
    for fr in demo.STEADY_FROUDE:
        fs = 500 * (1 + 0.1 * fr) * rise + rng.normal(0, 10, n)
        out.append((f"steady Fr={fr:g}", _series("steady", s, np.full(n, fr), fs)))
    fr_acc = np.sqrt(0.01**2 + 2 * s)  # v^2 = v_i^2 + 2 a s, in Froude's units
    out.append(
        (
            "a = 1 m/s^2",
            _series(
                "accelerating", s, fr_acc, 500 * rise * (1 + 0.2 * fr_acc) + rng.normal(0, 10, n)
            ),
        )
    )
    return out


def test_the_start_up_from_rest_is_where_the_slowest_steady_run_becomes_steady():
    results = _synthetic_results(s_startup=2e-3)
    for slowest in (False, True):
        assert 1.6e-3 < demo.startup_m(results, slowest) < 2.6e-3


def test_the_figure_s_labels_are_mathtext_with_units_and_its_legends_name_what_is_drawn():
    import matplotlib.pyplot as plt

    results = _synthetic_results()
    fig = demo.figure(results, "title")
    try:
        a1, a2 = fig.axes
        for ax in (a1, a2):
            assert "$" in ax.get_xlabel() and "$" in ax.get_ylabel()
            assert "F/(m_p g)" in ax.get_ylabel()
        assert r"\mathrm{Fr}" in a1.get_xlabel() and "(mm)" in a2.get_xlabel()
        legend1 = [t.get_text() for t in a1.get_legend().get_texts()]
        legend2 = [t.get_text() for t in a2.get_legend().get_texts()]
        # the error bars say what they are; the acceleration in mathtext with its unit
        assert any("s.e." in t for t in legend1)
        assert any(r"\mathrm{m\,s^{-2}}" in t for t in legend1)
        # every run named in (b), in mathtext
        assert sum("$" in t for t in legend2) == len(results)
        # the start-up from rest marked in both panels, in (a) over the accelerating
        # run's Froude numbers up to the start-up length
        assert demo.STARTUP_LABEL in legend1 and demo.STARTUP_LABEL in legend2
        span = [p for p in a1.patches if p.get_label() == demo.STARTUP_LABEL]
        assert len(span) == 1
        s0 = demo.startup_m(results, slowest=True)
        ds = results[-1][1].dataset
        fr_end = ds["froude"].values[ds["displacement_m"].values < s0].max()
        x0, x1 = span[0].get_x(), span[0].get_x() + span[0].get_width()  # a Rectangle
        assert np.isclose(x0, ds["froude"].values[0]) and np.isclose(x1, fr_end)
    finally:
        plt.close(fig)


def test_the_demo_s_summary_says_each_run_s_samples_and_the_start_up():
    lines = demo.summary_lines(_synthetic_results())
    assert len(lines) == len(demo.STEADY_FROUDE) + 1
    assert all("300 samples" in ln for ln in lines)
    assert "start-up from rest" in lines[-1]
