"""`graindrag study thesis --scale tiny` end to end (issue 4's CI check): every study of the
thesis runs through a local Dask cluster, the report renders with every figure and the
comparison with the thesis, and a second invocation skips every finished run."""

import json
import re

import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.studies import plan, registry
from helpers import shared_bed_cache

FIGURES = (
    "fig3_2_contact_law",
    "fig3_6_setup",
    "fig3_9_velocity_slice",
    "fig3_10_velocity_profiles",
    "fig3_11_steady_drag",
    "fig3_12_vertical_setup",
    "fig3_13_vertical",
    "fig4_1_unsteady",
    "fig4_2_density",
    "fig4_3_stiffness",
    "fig4_4_restitution",
    "fig4_5_friction",
    "fig4_6_comoving",
    "fig4_7_fit",
    "extra_f_prime_vs_displacement",
    "extra_force_chains",
)


def _num(text):
    m = re.fullmatch(r"\s*([-+0-9.eE]+|n/a)(?:\s*\+-\s*([-+0-9.eE]+|n/a))?\s*", text)
    if not m:
        return None, None
    val = None if m.group(1) == "n/a" else float(m.group(1))
    se = None if m.group(2) in (None, "n/a") else float(m.group(2))
    return val, se


def check_verdicts(html: str) -> int:
    """Recompute every verdict of the comparison and reduction tables from the numbers
    the report shows beside it (the rules stated in the report: within 2 SE where an SE
    is given, else 10 %; reductions within 1 point or 25 %); returns rows checked."""
    checked = 0
    comp = re.findall(
        r'<tr><td class="l">([^<]*)</td><td>([^<]*)</td><td>([^<]*)</td>\s*'
        r'<td class="l (\w*)">([^<]*)</td></tr>',
        html,
    )
    assert len(comp) >= 4
    for what, thesis, ours, cls, verdict in comp:
        val, se = _num(ours)
        theirs, _ = _num(thesis)
        if "linear increase" in thesis:
            assert (verdict == "increases") == (val is not None and val > 0), what
            checked += 1
            continue
        if theirs is None:  # no thesis value to compare with
            assert verdict == "-", what
            continue
        if val is None:
            assert verdict == "not measured" and cls == "bad", what
            checked += 1
            continue
        tol = 2 * se if se else 0.1 * abs(theirs)
        diff = val - theirs
        if abs(abs(diff) - tol) < 0.02 * tol + 1e-3:  # too close to call from rounded text
            continue
        agrees = abs(diff) <= tol
        assert verdict.startswith("agrees") == agrees and (cls == "ok") == agrees, (
            what,
            thesis,
            ours,
            verdict,
        )
        if not agrees:
            shown = float(re.match(r"DISAGREES by ([-+0-9.eE]+)", verdict).group(1))
            assert shown == pytest.approx(diff, rel=0.02, abs=2e-3), (what, verdict)
        checked += 1
    red = re.findall(
        r'<tr><td class="l">([^<]*)</td><td>([^<]*)</td>\s*<td>([^<]*)</td>'
        r'<td>([^<]*)</td><td class="l">[^<]*</td>\s*<td class="l (\w*)">([^<]*)'
        r"</td></tr>",
        html,
    )
    assert red, "no reduction rows"
    for change, acc, thesis, ours, cls, verdict in red:
        theirs, val = float(thesis), _num(ours)[0]
        if val is None:
            assert verdict == "not measured", change
        else:
            agrees = abs(val - theirs) <= max(1.0, 0.25 * abs(theirs)) + 0.051
            if abs(abs(val - theirs) - max(1.0, 0.25 * abs(theirs))) > 0.1:
                assert verdict.startswith("agrees") == agrees, (change, acc, thesis, ours, verdict)
        checked += 1
    return checked


def test_the_verdict_rules_are_checked_on_a_hand_made_report():
    """The checker itself catches a wrong verdict (so it can fail)."""
    row = '<tr><td class="l">x</td><td>1.3</td><td>2.0 +- 0.1</td>\n<td class="l {c}">{v}</td></tr>'
    good = "".join(row.format(c="bad", v="DISAGREES by +0.7 (+54 %)") for _ in range(4))
    red = (
        '<tr><td class="l">density</td><td>1</td>\n<td>17.6</td><td>{o}</td>'
        '<td class="l">fit</td>\n<td class="l {c}">{v}</td></tr>'
    )
    assert check_verdicts(good + red.format(o="17.0", c="ok", v="agrees")) == 5
    bad = row.format(c="ok", v="agrees within 2 SE") + good
    with pytest.raises(AssertionError):
        check_verdicts(bad + red.format(o="17.0", c="ok", v="agrees"))
    with pytest.raises(AssertionError):
        check_verdicts(good + red.format(o="5.0", c="ok", v="agrees"))


@pytest.mark.slow
def test_study_thesis_tiny_runs_and_its_report_renders(tmp_path, monkeypatch, tmp_path_factory):
    # the shared cache: its baseline bed is the LAMMPS steady study's
    # (tests/lammps/test_lammps_backend.py, later in the session)
    monkeypatch.setenv("GRAINDRAG_CACHE", str(shared_bed_cache(tmp_path_factory)))
    out = tmp_path / "thesis-tiny"
    r = CliRunner().invoke(app, ["study", "thesis", "--scale", "tiny", "--out", str(out)])
    assert r.exit_code == 0, r.output
    n = len({x.key for x in registry.runs("thesis", "tiny")})
    assert f"{n} runs done, 0 already there, 0 failed" in r.output
    assert len(list((out / "runs").glob("*.nc"))) == n
    assert not list((out / "runs").glob("*.ckpt.npz"))
    html = (out / "report.html").read_text()
    assert "Our numbers beside the thesis" in html
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").exists(), name
        assert (out / "figures" / f"{name}.pdf").exists(), name
        assert f"({name}).</b>" in html, name
    assert len(re.findall(r"data:image/png;base64,", html)) == len(FIGURES)
    # every thesis number appears beside one of ours, with a verdict
    for thesis_value in ("1.3", "0.850", "0.820", "17.6", "4.4"):
        assert f">{thesis_value}<" in html, thesis_value
    assert check_verdicts(html) >= 5
    summary = json.loads((out / "summary.json").read_text())  # the report's numbers
    assert summary["steady"]["rows"] and summary["reductions"]
    assert set(summary["variants"]) == set(plan.VARIANTS)
    man = json.loads((out / "study.json").read_text())
    assert len(man["timings"]) == n and all("wall_s" in t for t in man["timings"].values())
    again = CliRunner().invoke(
        app, ["study", "thesis", "--scale", "tiny", "--out", str(out), "--no-report"]
    )
    assert again.exit_code == 0, again.output
    assert f"0 runs done, {n} already there" in again.output
