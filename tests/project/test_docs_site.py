"""The documentation site builds, its scenario reference is current, and what it shows runs.

- ``mkdocs build --strict`` (mkdocs.yml: every page in the nav, no broken link or anchor)
  into a temporary folder; skipped, saying why, where mkdocs, its Material theme or
  mkdocstrings is not installed (``pip install -e '.[docs]'``; the ``test`` extra has them);
- docs/reference/scenario.md equals what scripts/gen_scenario_reference.py writes from the
  scenario's models now;
- every Python snippet of the site runs (the tutorial's reads the results of the tutorial's
  own scenario, run first at a small size), and every TOML scenario of the site and the
  README validates;
- every committed study's report is linked from its page.
"""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from graindrag.scenario import Scenario
from helpers import ROOT, shrink


def nav_pages() -> list[Path]:
    """The site's pages, as mkdocs.yml's nav lists them (not the notes in the studies' data
    folders, whose code is theirs to run)."""
    import yaml

    def walk(node):
        if isinstance(node, str):
            yield node
        elif isinstance(node, dict):
            for v in node.values():
                yield from walk(v)
        elif isinstance(node, list):
            for v in node:
                yield from walk(v)

    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]
    return [ROOT / "docs" / page for page in walk(nav)]


PAGES = nav_pages()


def code_blocks(path: Path, lang: str) -> list[str]:
    """The fenced code blocks of one language (snippet includes left out)."""
    blocks = re.findall(rf"^```{lang}\n(.*?)^```", path.read_text(), flags=re.S | re.M)
    return [b for b in blocks if "--8<--" not in b]


def _generator():
    spec = importlib.util.spec_from_file_location(
        "gen_scenario_reference", ROOT / "scripts" / "gen_scenario_reference.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_scenario_reference_is_current():
    gen = _generator()
    assert gen.OUT.read_text() == gen.render(), (
        "docs/reference/scenario.md is out of date with src/graindrag/scenario.py: run "
        ".venv/bin/python scripts/gen_scenario_reference.py and commit the page"
    )


def test_scenario_reference_has_every_section_and_field():
    from graindrag import scenario

    text = (ROOT / "docs" / "reference" / "scenario.md").read_text()
    for section in ("grains", "intruder", "bed", "motion", "numerics", "output", "floor", "gas"):
        assert f"## `[{section}]`" in text
        cls = type(getattr(scenario.preset("tiny"), section))
        for name, field in cls.model_fields.items():
            if "Spec" in str(field.annotation):  # a section in a section: its own heading
                assert f"### `[{section}.{name}]`" in text
            else:
                assert f"| `{name}` |" in text, f"{section}.{name}"
    assert "## `[[companions]]`" in text and "### `[bed.pour_material]`" in text
    assert "| `velocity_m_per_s` | float | m/s | `0.1` | ≥ 0, finite |" in text
    assert '`"linear_history"`, `"hertz_mindlin"`' in text  # allowed values


@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    for module, package in (
        ("mkdocs", "mkdocs"),
        ("material", "mkdocs-material"),
        ("mkdocstrings", "mkdocstrings[python]"),
        ("mkdocstrings_handlers.python", "mkdocstrings[python]"),
    ):
        if importlib.util.find_spec(module.split(".")[0]) is None or (
            "." in module and importlib.util.find_spec(module) is None
        ):
            pytest.skip(
                f"{package} is not installed (pip install -e '.[docs]'): the "
                "documentation site is not built"
            )
    site = tmp_path / "site"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(site),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for page in (
        "index.html",
        "tutorial/index.html",
        "reference/scenario/index.html",
        "reference/api/index.html",
        "studies/answer/index.html",
        "verification/index.html",
        "benchmarks/index.html",
        "changelog/index.html",
    ):
        assert (site / page).is_file(), page
    api = (site / "reference" / "api" / "index.html").read_text()
    assert "graindrag.experiment.run" in api and "graindrag.scenario.Scenario" in api
    # the included files are on the site: bench/README.md, CHANGELOG.md, the examples
    assert "graindrag against LAMMPS" in (site / "benchmarks" / "index.html").read_text()
    assert "measured times" in (site / "changelog" / "index.html").read_text()
    assert "steady_error_fraction" in (site / "examples" / "index.html").read_text()
    assert not list(site.rglob("*.nc")), "the studies' run files are not part of the site"


@pytest.mark.parametrize(
    "path", [ROOT / "README.md", *PAGES], ids=lambda p: str(p.relative_to(ROOT))
)
def test_documented_scenarios_validate(path):
    for block in code_blocks(path, "toml"):
        Scenario.from_toml(block)


def test_every_committed_study_report_is_linked_from_its_page():
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "studies").glob("*.md"))
    for report in sorted((ROOT / "docs" / "studies").glob("*/report.html")):
        assert f"]({report.parent.name}/report.html)" in pages, (
            f"docs/studies/{report.parent.name}/report.html is linked from no page: give the "
            "study a page (or a section) in docs/studies/*.md that links to it"
        )


@pytest.fixture
def small_runs_cache(tmp_path_factory, monkeypatch):
    # the folder tests/project/test_examples.py pours its small beds into (same process: shared)
    path = tmp_path_factory.getbasetemp() / "small-examples-cache"
    path.mkdir(exist_ok=True)
    monkeypatch.setenv("GRAINDRAG_CACHE", str(path))
    return path


PYTHON_PAGES = [p for p in PAGES if code_blocks(p, "python")]


def test_every_page_of_the_nav_exists():
    assert len(PAGES) >= 25
    for page in PAGES:
        assert page.is_file(), page


def test_the_site_has_python_snippets():
    names = {p.relative_to(ROOT / "docs").as_posix() for p in PYTHON_PAGES}
    assert {"guide/python.md", "tutorial.md"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("path", PYTHON_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_snippets_run(path, tmp_path, monkeypatch, capsys, small_runs_cache):
    from graindrag import experiment

    monkeypatch.chdir(tmp_path)
    # a page's snippets read the results of the page's own scenarios: run each first, at
    # the examples' small size, under the name and digest graindrag run gives it
    python = code_blocks(path, "python")
    for block in code_blocks(path, "toml"):
        sc = Scenario.from_toml(block)
        if f'"{sc.name}-' in "\n".join(python):
            experiment.run(shrink(sc)).write(Path("graindrag-runs") / f"{sc.name}-{sc.digest()}.nc")
    namespace = {"__name__": "__docs__"}
    for block in python:  # in order, one namespace, as a reader would
        exec(compile(block, str(path.relative_to(ROOT)), "exec"), namespace)
    out = capsys.readouterr().out
    if path.name == "python.md":
        assert "kinetic_translational_J" in out
    if path.name == "tutorial.md":
        assert re.search(r"F\* = \d+ \+- \d+ at Fr = ", out)
        assert (tmp_path / "my-intruder.png").is_file()
