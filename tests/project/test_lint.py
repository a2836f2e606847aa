"""ruff, configured in pyproject.toml, finds nothing: the lint (pycodestyle, pyflakes,
import order) and the format, on the code, the tests, the benches and the scripts (CI runs
the tests, so CI runs these)."""

import subprocess
import sys

import pytest

from helpers import ROOT

PATHS = ["src", "tests", "bench", "scripts"]


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]])
def test_ruff_finds_nothing(command):
    out = subprocess.run(
        [sys.executable, "-m", "ruff", *command, *PATHS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
