"""The README is one screen, and what it shows works as written.

Its scenario TOML validates, and its six lines of Python run as they stand, in a folder
whose ``examples/steady.toml`` is the repository's example made small (tests/helpers.py's
``shrink``, as tests/project/test_examples.py runs the examples: a 12 x 12 x 5 d_p bed, a
short travel), so that the pour and the run take seconds.
"""

import ast
import math
import re

import pytest

from graindrag.scenario import Scenario
from helpers import ROOT, shrink

README = ROOT / "README.md"


def blocks(lang):
    return re.findall(rf"^```{lang}\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_readme_is_one_screen_with_what_it_promises():
    text = README.read_text()
    assert len(text.splitlines()) < 150
    assert "docs/drag_demo.png" in text
    cmds = blocks("bash")
    assert cmds[0].strip() == (
        "python3 -m venv .venv && .venv/bin/pip install -e '.[studies]' && .venv/bin/graindrag demo"
    )
    assert cmds[1].strip() == "bash scripts/test.sh"
    assert len(re.findall(r"\*\*\d+ min \d+ s\*\*", text)) == 2  # each one's measured time
    assert len(blocks("toml")[0].strip().splitlines()) == 12
    assert len(blocks("python")[0].strip().splitlines()) == 6
    for link in re.findall(r"\]\(([^)#]+)", text):  # every link leads somewhere
        assert (ROOT / link).exists(), link


def test_readme_scenario_validates():
    sc = Scenario.from_toml(blocks("toml")[0])
    assert sc.name == "my-intruder" and sc.motion.kind == "steady"
    fr = 2 * sc.motion.velocity_m_per_s / math.sqrt(9.81 * sc.intruder.diameter_m / 2)
    assert fr == pytest.approx(1.0, rel=0.01)  # as its comment says


def test_readme_python_runs(tmp_path, monkeypatch, capsys, tmp_path_factory):
    cache = tmp_path_factory.getbasetemp() / "small-examples-cache"  # shared small beds
    cache.mkdir(exist_ok=True)
    monkeypatch.setenv("GRAINDRAG_CACHE", str(cache))
    (tmp_path / "examples").mkdir()
    small = shrink(Scenario.load(ROOT / "examples" / "steady.toml"))
    (tmp_path / "examples" / "steady.toml").write_text(small.to_toml())
    monkeypatch.chdir(tmp_path)
    code = blocks("python")[0]
    exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    mean, err = ast.literal_eval(capsys.readouterr().out.strip())
    assert mean > 0 and err >= 0
    assert (tmp_path / "graindrag-runs" / "steady-Fr0.3.nc").is_file()
