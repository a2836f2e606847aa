"""Scenario errors a person can read (issue 12, item 6): one line per problem,
``section.field: what is wrong (got VALUE)``, the same from Python and from the command
line (stderr, exit code 2, no traceback); no URL, no dump of the input."""

import os
import pickle
import subprocess
import sys

import pydantic
import pytest
from typer.testing import CliRunner

from graindrag.cli import app
from graindrag.errors import ConfigError, ScenarioError
from graindrag.scenario import GrainSpec, Scenario, preset
from helpers import ROOT

D = 1.2e-3
BED = """name = "bad"
[bed]
length_x_m = 0.0312
length_z_m = 0.0312
height_m = 0.03
"""

# (TOML replacing or extending the bed above, the exact line)
CASES = {
    "unknown key": (
        BED.replace("length_z_m", "lenght_z_m"),
        [
            "bed.length_z_m: missing (required)",
            "bed.lenght_z_m: unknown key, did you mean length_z_m? (got 0.0312)",
        ],
    ),
    "negative value": (
        BED + "[grains]\nrestitution = -0.7\n",
        ["grains.restitution: must be greater than 0 (got -0.7)"],
    ),
    "NaN": (
        BED + "[grains]\ndensity_kg_per_m3 = nan\n",
        ["grains.density_kg_per_m3: must be a finite number (got nan)"],
    ),
    "intruder above the surface": (
        BED + "[intruder]\ndepth_m = 0.001\n",
        [
            "intruder.depth_m: the intruder (diameter 0.006 m) would stick out of the surface "
            "(got 0.001)"
        ],
    ),
    "intruder below the bed's surface": (
        BED + "[intruder]\ndepth_m = 0.03\n",
        [
            "intruder.depth_m: the intruder does not fit under the free surface of a 0.03 m bed "
            "(needs depth + D/2 <= height - d_p) (got 0.03)"
        ],
    ),
    "wrong word": (
        BED + '[numerics]\ndevice = "gpu"\n',
        ["numerics.device: must be 'cpu' or 'cuda' (got 'gpu')"],
    ),
    "unknown section": (
        BED + "[grain]\nfriction = 0.3\n",
        ["grain: unknown key, did you mean grains? (got {'friction': 0.3})"],
    ),
}
DT_TOO_LARGE = BED + "[numerics]\ndt_s = 1e-3\n"


def lines_of(exc) -> list[str]:
    return str(exc).splitlines()


def assert_readable(text: str):
    for bad in (
        "http",
        "pydantic",
        "input_value",
        "For further information",
        "Traceback",
        "validation error",
    ):
        assert bad not in text, text


@pytest.mark.parametrize("case", list(CASES))
def test_python_api_gives_one_exact_line_per_problem(case):
    toml, want = CASES[case]
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(toml)
    assert lines_of(e.value) == want
    assert e.value.lines == want
    assert_readable(str(e.value))


def test_dt_too_large_names_field_and_value():
    """The wording of the stability limit is the integrator's; the line's frame is ours."""
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(DT_TOO_LARGE)
    (line,) = lines_of(e.value)
    assert line.startswith("numerics.dt_s: ") and line.endswith(" (got 0.001)"), line
    assert "stability limit" in line
    assert (e.value.field, e.value.value) == ("numerics.dt_s", 0.001)


def test_every_problem_of_a_section_is_listed_and_consistency_problems_too():
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(BED + "[grains]\nrestitution = -0.7\nfriction = -1\n")
    assert lines_of(e.value) == [
        "grains.restitution: must be greater than 0 (got -0.7)",
        "grains.friction: must be greater than or equal to 0 (got -1)",
    ]
    with pytest.raises(ScenarioError) as e:  # two checks across sections, both reported
        Scenario.from_toml(BED.replace("0.0312", "0.02", 1) + "[intruder]\ndepth_m = 0.001\n")
    assert lines_of(e.value) == [
        "bed.length_x_m: narrower than 5 intruder diameters (0.03 m) (got 0.02)",
        "intruder.depth_m: the intruder (diameter 0.006 m) would stick out of the surface "
        "(got 0.001)",
    ]


def test_every_way_in_gives_the_same_lines(tmp_path):
    want = ["grains.restitution: must be greater than 0 (got -0.7)"]
    p = tmp_path / "bad.toml"
    p.write_text(CASES["negative value"][0])
    data = preset("tiny").model_dump()
    data["grains"]["restitution"] = -0.7
    ways = [
        lambda: Scenario.load(p),
        lambda: Scenario.model_validate(data),
        lambda: Scenario(**data),
        lambda: GrainSpec(restitution=-0.7),
        lambda: preset("tiny").with_changes(grains={"restitution": -0.7}),
    ]
    for way in ways:
        with pytest.raises(ConfigError) as e:
            way()
        assert lines_of(e.value) == want


def test_the_error_is_a_config_error_and_still_a_pydantic_error():
    with pytest.raises(pydantic.ValidationError) as e:
        preset("tiny").with_changes(bed={"lenght_x_m": 1.0})
    assert isinstance(e.value, ConfigError) and isinstance(e.value, ValueError)
    assert e.value.errors()[0]["type"] == "extra_forbidden"  # pydantic's view is kept
    again = pickle.loads(pickle.dumps(e.value))  # a Dask worker can send it back
    assert type(again) is ScenarioError and lines_of(again) == lines_of(e.value)
    for err in (
        ConfigError("bed.seed", 1.5, "must be an integer"),
        ConfigError.of([("a", 1, "x"), ("b", 2, "y")]),
    ):
        assert str(pickle.loads(pickle.dumps(err))) == str(err)
    assert ConfigError.of([("a", 1, "x"), ("b", "z", "y")]).lines == [
        "a: x (got 1)",
        "b: y (got 'z')",
    ]


def test_a_long_value_is_cut():
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(BED + "[grains]\nfriction = '" + "x" * 200 + "'\n")
    (line,) = lines_of(e.value)
    assert line.endswith("...)") and len(line) < 160, line


@pytest.mark.parametrize(
    "case", ["unknown key", "negative value", "NaN", "intruder above the surface"]
)
def test_cli_prints_the_lines_and_exits_2(case, tmp_path):
    toml, want = CASES[case]
    p = tmp_path / "bad.toml"
    p.write_text(toml)
    out = CliRunner().invoke(app, ["run", str(p)])
    assert out.exit_code == 2, out.output
    assert isinstance(out.exception, SystemExit)  # no traceback
    assert out.output.splitlines() == [
        f"error in scenario {p}:" if len(want) > 1 else f"error in scenario {p}: {want[0]}",
        *(f"  {w}" for w in want if len(want) > 1),
    ]
    assert_readable(out.output)


def test_cli_dt_too_large(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(DT_TOO_LARGE)
    out = CliRunner().invoke(app, ["bed", str(p)])
    assert out.exit_code == 2 and isinstance(out.exception, SystemExit)
    (line,) = out.output.splitlines()
    assert line.startswith(f"error in scenario {p}: numerics.dt_s: ")
    assert line.endswith(" (got 0.001)")


def test_cli_config_error_inside_a_command_is_its_line_not_a_traceback(tmp_path):
    p = tmp_path / "ab4.toml"
    p.write_text(BED + '[numerics]\nintegrator = "ab4"\ndt_s = 2e-6\n')
    out = CliRunner().invoke(app, ["run", str(p), "--device", "cuda"])
    assert out.exit_code == 2 and isinstance(out.exception, SystemExit), out.output
    assert out.output.splitlines() == [
        "error: numerics.integrator: the CUDA engine integrates with velocity Verlet only "
        "(got 'ab4')"
    ]
    out = CliRunner().invoke(app, ["study", "steady", "--scale", "huge"])
    assert out.exit_code == 2
    assert out.output.splitlines()[0].startswith("error: scale: must be one of ")
    assert out.output.splitlines()[0].endswith(" (got 'huge')")


def test_cli_missing_file_and_bad_toml(tmp_path):
    out = CliRunner().invoke(app, ["run", str(tmp_path / "nosuch.toml")])
    assert out.exit_code == 2
    assert out.output.strip() == (
        f"error: scenario {tmp_path / 'nosuch.toml'}: no such file, "
        "and not a preset (thesis, small, tiny, standard)"
    )
    p = tmp_path / "syntax.toml"
    p.write_text("[bed\n")
    out = CliRunner().invoke(app, ["run", str(p)])
    assert out.exit_code == 2
    assert out.output.startswith(f"error in scenario {p}: not valid TOML: ")


def test_the_installed_command_writes_the_lines_to_stderr(tmp_path):
    """As a person runs it: a real process, its stderr, its exit status."""
    p = tmp_path / "bad.toml"
    p.write_text(CASES["unknown key"][0])
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    r = subprocess.run(
        [sys.executable, "-m", "graindrag.cli", "run", str(p)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr.splitlines() == [
        f"error in scenario {p}:",
        *(f"  {w}" for w in CASES["unknown key"][1]),
    ]
