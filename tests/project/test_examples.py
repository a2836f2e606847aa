"""The scenarios of examples/ validate as written, and each runs at a small size.

``shrink`` (tests/helpers.py) keeps an example's physics and kind of experiment (its
grains and contact law, its motion's kind and speeds, its floor, gas and companions) and
makes it small: a 12 x 12 x 5 d_p bed (~800 grains), an intruder of 2 d_p, a short
insertion, settle and travel. The two beds (mono and polydisperse) pour once per worker;
each run then takes 1-3 s here (the gas run up to ~6 s with the gas kernels loaded).
"""

import numpy as np
import pytest

from graindrag import experiment
from graindrag.scenario import Scenario
from helpers import ROOT, shrink

EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
KINDS = {
    "steady",
    "accelerating",
    "decelerating",
    "vertical",
    "table",
    "companions",
    "vibrated_floor",
    "gas_flow",
    "hertz_mindlin_polydisperse",
    "impact",
    "constant_force",
    "spring_pull",
}
# the free intruders' examples: their motion kinds
FREE = {"impact": "free", "constant_force": "force", "spring_pull": "spring"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory, monkeypatch_module):
    # one folder per worker, shared with tests/project/test_docs_site.py and
    # tests/project/test_readme_example.py when they run in the same process (the same small beds)
    path = tmp_path_factory.getbasetemp() / "small-examples-cache"
    path.mkdir(exist_ok=True)
    monkeypatch_module.setenv("GRAINDRAG_CACHE", str(path))
    return path


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_there_is_an_example_of_each_kind():
    assert KINDS <= {p.stem for p in EXAMPLES}


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_validates_and_round_trips(path):
    text = path.read_text()
    sc = Scenario.from_toml(text)
    assert sc.name.replace("-", "_") == path.stem
    assert Scenario.from_toml(sc.to_toml()) == sc
    assert sum(line.lstrip().startswith("#") for line in text.splitlines()) >= 3  # commented
    kind = {"decelerating": "accelerating", "companions": "steady", **FREE}.get(
        path.stem, path.stem
    )
    if kind in ("steady", "accelerating", "vertical", "table", *FREE.values()):
        assert sc.motion.kind == kind
    if path.stem == "decelerating":
        assert sc.motion.acceleration_m_per_s2 < 0 and sc.motion.lead_in_m > 0
    if path.stem == "accelerating":
        assert sc.motion.acceleration_m_per_s2 > 0 and sc.motion.lead_in_m > 0
    assert bool(sc.companions) == (path.stem == "companions")
    assert sc.floor.vibrated == (path.stem == "vibrated_floor")
    assert sc.gas.on == (path.stem == "gas_flow")
    if path.stem == "hertz_mindlin_polydisperse":
        assert sc.grains.contact_model == "hertz_mindlin"
        assert sc.grains.size_distribution != "mono"


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_at_a_small_size(path, cache):
    sc = shrink(Scenario.load(path))
    ds = experiment.run(sc).dataset
    assert len(ds["time"]) >= 5
    assert np.all(np.isfinite(ds["drag_star"].values))
    if sc.motion.is_free:  # it moved (down, or along the force or the spring)
        assert ds["displacement_m"].values[-1] > 0
    else:
        assert ds["displacement_m"].values[-1] >= sc.motion.travel_m - 1e-9
    if sc.companions:
        assert ds["intruder_drag_N"].sizes["intruder"] == 1 + len(sc.companions)
