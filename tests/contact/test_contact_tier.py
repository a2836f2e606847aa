"""The contact-model tier owns its model (issue 36, item 3).

Nothing outside ``graindrag.contact_models`` tests a model's name: the rest of the code
asks the model object (``contact_models.ContactModel``).  A model owns its scenario
fields (the ``[grains.contact]`` table, stored as the flat ``[grains]`` fields, so that
old and new spellings give one scenario and one digest) and its time-step modes; the
time-step check is assembled in one place (``ContactModelBase.time_step_report``); the
linear law written as LAMMPS ``pair granular`` is a class of its own
(``LinearHistoryPairGranular``); the engines implement ``engines.Engine``.
"""

import ast
import math
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

import graindrag as gd
from graindrag import contact_models as CM
from graindrag.contact_models import (
    ContactModel,
    ContactModelBase,
    HertzMindlin,
    LinearHistory,
    LinearHistoryPairGranular,
)
from graindrag.engines import Engine
from graindrag.errors import ConfigError
from graindrag.kernels import contact as KC
from graindrag.kernels import hertz_mindlin as KH
from graindrag.scenario import Scenario
from helpers import ROOT

PKG = ROOT / "src" / "graindrag"
# every name a model or a style goes by in a scenario
NAMES = set(CM.MODEL_NAMES) | set(LinearHistory.STYLES)


def _code_strings(source: str):
    """(line, value) of every string constant of the code: docstrings and other bare
    string statements left out, f-strings' literal parts kept."""
    tree = ast.parse(source)
    bare = {
        id(n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)
    }
    return [
        (n.lineno, n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in bare
    ]


def test_no_contact_model_name_is_a_string_outside_contact_models():
    """The issue's done-when: ``grep`` for the models' names as string constants finds
    none outside ``src/graindrag/contact_models/`` (comments and docstrings may name
    them)."""
    hits = []
    for path in sorted(PKG.rglob("*.py")):
        if "contact_models" in path.relative_to(PKG).parts:
            continue
        hits += [
            f"{path.relative_to(PKG)}:{line}: {value!r}"
            for line, value in _code_strings(path.read_text())
            if value in NAMES
        ]
    assert hits == []


def test_the_name_check_sees_a_name_in_code_but_not_in_a_docstring():
    assert {"linear_history", "hertz_mindlin", "gran_hooke_history", "pair_granular"} <= NAMES
    src = (
        '"""hertz_mindlin in a docstring"""\n'
        'def f(m):\n    """linear_history here too"""\n'
        '    # "pair_granular" in a comment\n'
        '    return m == "hertz_mindlin" or m.style == f"{m}" "pair_granular"\n'
    )
    assert sorted(v for _, v in _code_strings(src) if v in NAMES) == [
        "hertz_mindlin",
        "pair_granular",
    ]


# --------------------------------------------------------------- the interface
@pytest.mark.parametrize(
    "model",
    [
        LinearHistory(),
        LinearHistory(style="pair_granular"),
        HertzMindlin(),
        HertzMindlin(tangential="mindlin/force"),
    ],
    ids=["linear", "linear-pair-granular", "hertz", "hertz-force"],
)
def test_every_model_provides_the_interface(model):
    assert isinstance(model, ContactModelBase) and isinstance(model, ContactModel)
    assert CM.MODELS[model.name] in type(model).__mro__
    assert model.lammps_damping in (CM.PER_PAIR, CM.ONE_GAMMA_N)
    assert model.describe().startswith(model.name)
    # its options rebuild it, through the scenario's flat fields
    options = {type(model).scenario_fields[k]: v for k, v in model.scenario_options().items()}
    assert CM.model_of(model.name, options) == model
    assert pickle.loads(pickle.dumps(model)) == model
    assert type(pickle.loads(pickle.dumps(model))) is type(model)


def test_a_model_without_pack_or_modes_cannot_be_made():
    class NoModes(ContactModelBase):
        name = "no_modes"

        def pack(self, materials, floor, mass_of_species, *, damping="per_pair", clamped=False):
            return np.zeros((1, 1, 1))

    with pytest.raises(TypeError, match="modes"):
        NoModes()


def test_the_report_line_of_each_model_is_what_the_cli_printed():
    assert LinearHistory().describe() == "linear_history (gran_hooke_history)"
    assert LinearHistory(style="pair_granular").describe() == "linear_history (pair_granular)"
    assert HertzMindlin(damping="tsuji").describe() == "hertz_mindlin (damping tsuji)"


def test_only_the_linear_model_has_one_gamma_n_and_a_table():
    m = gd.thesis_grain()
    assert LinearHistory().lammps_damping == CM.ONE_GAMMA_N
    assert LinearHistory().table([m], None) is not None
    assert LinearHistoryPairGranular().lammps_damping == CM.PER_PAIR
    assert HertzMindlin().lammps_damping == CM.PER_PAIR
    hertz = gd.Material(
        density_kg_per_m3=2500.0,
        youngs_modulus_Pa=5e6,
        poisson_ratio=0.3,
        restitution=0.7,
        friction=0.2,
    )
    assert HertzMindlin().table([hertz], None) is None


# ------------------------------------------- the linear law in pair granular style
def test_the_pair_granular_style_is_a_class_that_says_so():
    """``LinearHistory(style="pair_granular")`` (the old spelling) makes the class whose
    name says what it runs: the linear law on the Hertz-Mindlin kernel (P_NORMAL = 1),
    damped per pair only."""
    old = LinearHistory(style="pair_granular")
    assert type(old) is LinearHistoryPairGranular and old == LinearHistoryPairGranular()
    assert old.style == "pair_granular" and old.name == LinearHistory.name
    assert old != LinearHistory() and type(LinearHistory()) is LinearHistory
    assert old.kernel_id == KC.HERTZ_MINDLIN and LinearHistory().kernel_id == KC.LINEAR_HISTORY
    m = gd.thesis_grain()
    p = old.pack([m], None, {0: 1e-6})
    assert p.shape[-1] == KH.HERTZ_MINDLIN_PARAMS and np.all(p[..., KH.P_NORMAL] == 1.0)
    assert LinearHistory().pack([m], None, {0: 1e-6}).shape[-1] == KC.LINEAR_HISTORY_PARAMS
    with pytest.raises(ConfigError, match="damping"):
        old.pack([m], None, {0: 1e-6}, damping="lammps_gran")
    with pytest.raises(ConfigError, match="style"):
        LinearHistory(style="hooke")
    with pytest.raises(ConfigError, match="style"):
        LinearHistoryPairGranular(style="gran_hooke_history")


# ------------------------------------------------------------ the TOML section
OLD_HERTZ = """
[grains]
contact_model = "hertz_mindlin"
hertz_damping = "tsuji"
hertz_tangential = "mindlin/force"
youngs_modulus_Pa = 5e6
poisson_ratio = 0.3

[intruder]
youngs_modulus_Pa = 5e6
poisson_ratio = 0.3
"""
NEW_HERTZ = """
[grains]
youngs_modulus_Pa = 5e6
poisson_ratio = 0.3

[grains.contact]
model = "hertz_mindlin"
damping = "tsuji"
tangential = "mindlin/force"

[intruder]
youngs_modulus_Pa = 5e6
poisson_ratio = 0.3
"""
OLD_LINEAR = """
[grains]
linear_history_style = "pair_granular"
"""
NEW_LINEAR = """
[grains.contact]
model = "linear_history"
style = "pair_granular"
"""
BED = """
[bed]
length_x_m = 0.0312
length_z_m = 0.0312
height_m = 0.012

[intruder]
diameter_m = 0.006
depth_m = 0.006
"""


def _scenario(text: str) -> Scenario:
    # [intruder] may come twice (the bed's size, the material): merge by hand
    import tomllib

    data = tomllib.loads(BED)
    for sec, vals in tomllib.loads(text).items():
        data[sec] = {**data.get(sec, {}), **vals}
    return Scenario.model_validate(data)


@pytest.mark.parametrize(
    "old,new",
    [(OLD_HERTZ, NEW_HERTZ), (OLD_LINEAR, NEW_LINEAR)],
    ids=["hertz_mindlin", "linear_pair_granular"],
)
def test_the_contact_table_and_the_flat_fields_give_one_scenario_and_one_digest(old, new):
    a, b = _scenario(old), _scenario(new)
    assert a == b
    assert a.digest() == b.digest() and a.bed_digest() == b.bed_digest()
    assert a.to_toml() == b.to_toml()  # one written form: the table
    assert "[grains.contact]" in b.to_toml() and "contact_model" not in b.to_toml()
    assert Scenario.from_toml(b.to_toml()) == a
    assert a.contact_model() == b.contact_model()


def test_the_contact_table_gives_the_model_it_names():
    sc = _scenario(NEW_HERTZ)
    model = sc.contact_model()
    assert type(model) is HertzMindlin
    assert (model.damping, model.tangential) == ("tsuji", "mindlin/force")
    assert model.reference_speed_m_per_s == sc.impact_speed_m_per_s()
    assert type(_scenario(NEW_LINEAR).contact_model()) is LinearHistoryPairGranular
    assert type(_scenario("").contact_model()) is LinearHistory


@pytest.mark.parametrize(
    "text,field",
    [
        ('[grains.contact]\nmodel = "hertz_mindlin"\nspring = 3\n', "grains.contact.spring"),
        (
            '[grains.contact]\nmodel = "linear_history"\ndamping = "tsuji"\n',
            "grains.contact.damping",
        ),
        ('[grains.contact]\nmodel = "hooke"\n', "grains.contact.model"),
        (
            '[grains]\ncontact_model = "linear_history"\n'
            '[grains.contact]\nmodel = "hertz_mindlin"\n',
            "grains.contact_model",
        ),
        (
            '[grains.contact]\nmodel = "linear_history"\nstyle = "hooke"\n',
            "grains.linear_history_style",
        ),
        ("[grains]\ncontact = 3\n", "grains.contact"),
        ('[grains]\nhertz_damping = "tsuji"\n', "grains.hertz_damping"),
        (
            '[grains]\ncontact_model = "hertz_mindlin"\nlinear_history_style = "pair_granular"\n'
            "youngs_modulus_Pa = 5e6\npoisson_ratio = 0.3\n",
            "grains.linear_history_style",
        ),
    ],
    ids=[
        "unknown-key",
        "other-models-key",
        "unknown-model",
        "model-twice",
        "bad-style",
        "not-a-table",
        "hertz-option-on-linear",
        "linear-option-on-hertz",
    ],
)
def test_bad_contact_input_is_one_line_naming_the_field(text, field):
    with pytest.raises(ConfigError) as exc:
        _scenario(text)
    line = str(exc.value)
    assert line.startswith(f"{field}:") and "\n" not in line, line


def test_the_scenario_reference_documents_the_contact_table():
    from graindrag.scenario import GrainSpec

    for cls in CM.MODELS.values():
        for key, field in cls.scenario_fields.items():
            assert f"`{key}` (`{field}`)" in GrainSpec.__doc__
    page = (ROOT / "docs" / "reference" / "scenario.md").read_text()
    assert "[grains.contact]" in page


# ------------------------------------------------------------------ the LAMMPS deck
def test_the_lammps_deck_takes_its_damping_from_the_model():
    from graindrag.lammps.backend import as_lammps_runs_it

    assert as_lammps_runs_it(_scenario("")).numerics.damping == "lammps_gran"
    assert as_lammps_runs_it(_scenario(OLD_HERTZ)).numerics.damping == "per_pair"
    assert as_lammps_runs_it(_scenario(NEW_LINEAR)).numerics.damping == "per_pair"


def test_the_linear_law_in_pair_granular_style_maps_to_a_pair_granular_deck():
    """The LAMMPS backend builds its Simulation with the model's damping: the linear law
    in pair granular style per pair (one gamma_n is refused by the model), and writes
    ``pair_style granular`` with the linear ``hooke`` law for it."""
    from graindrag.lammps.backend import _simulation, as_lammps_runs_it

    sc = as_lammps_runs_it(_scenario(NEW_LINEAR))
    d = sc.grains.diameter_m
    pos = np.array([[5 * d, 3 * d, 5 * d], [7 * d, 3 * d, 5 * d]])
    m = sc.grains.material()
    sim = _simulation(sc, gd.State.spheres(pos, 0.5 * d, [m]))
    assert sim.damping == "per_pair" and type(sim.model) is LinearHistoryPairGranular
    pair, wall = sim.model.lammps_contact(sim)
    assert pair[0] == "pair_style granular" and "hooke" in pair[1]
    assert "damping coeff_restitution tangential linear_history" in wall


def test_one_gamma_n_is_refused_for_a_law_damped_per_pair():
    for text in (OLD_HERTZ, NEW_LINEAR):
        with pytest.raises(ConfigError, match=r"^numerics.damping: .*damps per pair"):
            _scenario(text + '\n[numerics]\ndamping = "lammps_gran"\n')
    assert _scenario('[numerics]\ndamping = "lammps_gran"\n').numerics.damping == "lammps_gran"


# ------------------------------------------------------------------ the time step
def test_the_time_step_check_is_the_models_for_scenario_and_simulation(monkeypatch):
    """The Scenario's check and the Simulation's both go through
    ``ContactModelBase.time_step_report`` (and nothing else calls the integrators'
    check): the same modes, the same limit for the same pair."""
    calls = []
    real = ContactModelBase.time_step_report

    def spy(self, dt_s, integrator, params, pairs, **kw):
        calls.append([p[0] for p in pairs])
        return real(self, dt_s, integrator, params, pairs, **kw)

    monkeypatch.setattr(ContactModelBase, "time_step_report", spy)
    sc = _scenario("")
    assert calls and calls[-1] == ["grain-grain", "grain-floor", "grain-intruder"]
    rep_sc = sc.check_time_step()
    m = sc.grains.material()
    d = sc.grains.diameter_m
    box = gd.Box(length_x_m=20 * d, length_z_m=20 * d)
    pos = np.array([[5 * d, 3 * d, 5 * d], [7 * d, 3 * d, 5 * d]])
    calls.clear()
    sim = gd.Simulation(gd.State.spheres(pos, 0.5 * d, [m]), box, [m], sc.numerics.dt_s)
    assert calls == [["species 0-0", "species 0-floor"]]
    # the binding pair mode is the grain pair's (or the floor's) in both
    assert sim.contact_report["dt_limit_s"] == pytest.approx(rep_sc["dt_limit_s"], rel=1e-12)


def test_only_the_contact_tier_calls_the_integrators_time_step_check():
    users = []
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module == "graindrag.integrators"
                and any(a.name == "check_time_step" for a in node.names)
            ):
                users.append(str(path.relative_to(PKG)))
    assert users == ["contact_models/base.py"]


def test_hertz_warns_of_the_rayleigh_time_at_the_callers_line():
    """Hertz-Mindlin's own time scale (``check_time_scales``): a time step above 0.2 of
    the Rayleigh time is warned of, the warning pointing at the line that built the
    Simulation."""
    m = gd.Material(
        density_kg_per_m3=2500.0,
        youngs_modulus_Pa=5e6,
        poisson_ratio=0.3,
        restitution=0.7,
        friction=0.2,
    )
    r = 0.6e-3
    t_r = math.pi * r * math.sqrt(2500.0 * 2 * 1.3 / 5e6) / (0.1631 * 0.3 + 0.8766)
    box = gd.Box(length_x_m=40 * r, length_z_m=40 * r)
    pos = np.array([[10 * r, 3 * r, 10 * r], [13 * r, 3 * r, 10 * r]])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        gd.Simulation(
            gd.State.spheres(pos, r, [m]),
            box,
            [m],
            0.3 * t_r,
            contact_model=HertzMindlin(),
            allow_unstable_dt=True,
        )
    rayleigh = [w for w in rec if "Rayleigh" in str(w.message)]
    assert len(rayleigh) == 1 and rayleigh[0].filename == __file__
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        gd.Simulation(
            gd.State.spheres(pos, r, [m]), box, [m], 0.1 * t_r, contact_model=HertzMindlin()
        )
    assert not [w for w in rec if "Rayleigh" in str(w.message)]


def test_a_short_contact_is_warned_of_at_the_callers_line():
    """Fewer than 10 steps a contact: the warning points at the line that built the
    Simulation (the check goes through the model's ``time_step_report``)."""
    m = gd.thesis_grain()
    d = 1.2e-3
    box = gd.Box(length_x_m=20 * d, length_z_m=20 * d)
    pos = np.array([[5 * d, 3 * d, 5 * d], [7 * d, 3 * d, 5 * d]])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        gd.Simulation(gd.State.spheres(pos, 0.5 * d, [m]), box, [m], 1.5e-5)
    short = [w for w in rec if "steps (< 10)" in str(w.message)]
    assert len(short) == 1 and short[0].filename == __file__, [w.filename for w in short]


# ------------------------------------------------------------------ the engines
def _members(proto):
    return {n for n in dir(proto) if not n.startswith("_")} | set(proto.__annotations__)


def test_both_engines_implement_the_engine_protocol():
    from graindrag.cpu.engine import CpuEngine
    from graindrag.cuda.engine import CudaEngine

    need = _members(Engine)
    assert {"compute_forces", "rebuild", "pairs", "exact_state", "device"} <= need
    for cls in (CpuEngine, CudaEngine):
        src = Path(__import__(cls.__module__, fromlist=["x"]).__file__).read_text()
        missing = sorted(n for n in need if not hasattr(cls, n) and f"self.{n} =" not in src)
        assert missing == [], (cls.__name__, missing)


def test_a_cpu_simulation_holds_an_engine():
    m = gd.thesis_grain()
    d = 1.2e-3
    box = gd.Box(length_x_m=20 * d, length_z_m=20 * d)
    sim = gd.Simulation(
        gd.State.spheres(np.array([[5 * d, 3 * d, 5 * d]]), 0.5 * d, [m]), box, [m], 1e-5
    )
    assert isinstance(sim.engine, Engine)
