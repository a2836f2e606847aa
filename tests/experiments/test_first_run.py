"""A first run says what it is doing (issue 12, item 8): Numba compiling the kernels is
announced with its elapsed time, and progress reaches a log file as lines."""

import io
import time

import pytest
import typer
from numba import njit

from graindrag import cli


@pytest.fixture
def echoed(monkeypatch):
    """What the command line writes (typer.echo), as one string."""
    out = io.StringIO()
    monkeypatch.setattr(
        typer, "echo", lambda msg="", nl=True, **kw: out.write(str(msg) + ("\n" if nl else ""))
    )
    return out


def test_compiling_is_announced_with_its_time(echoed):
    def f(x):
        return x + 1

    with cli._CompileNotice(tick_s=0.01):
        njit(f)(1)  # a fresh function: Numba compiles (no cache)
    text = echoed.getvalue()
    assert text.startswith("compiling kernels (first run only) ...")
    assert text.rstrip().endswith(" s") and " done in " in text and text.endswith("\n")
    assert text.count("\n") == 1  # one line, in a log too


def test_nothing_is_said_when_nothing_compiles(echoed):
    g = njit(lambda x: 2 * x)
    g(1)
    with cli._CompileNotice(tick_s=0.01):
        g(2)  # compiled already
        time.sleep(0.05)
    assert echoed.getvalue() == ""


def test_a_failed_compile_says_so(echoed):
    with pytest.raises(Exception):
        with cli._CompileNotice(tick_s=10):
            njit(lambda x: x.no_such_attribute)(1)
    assert " failed in " in echoed.getvalue()


def test_progress_in_a_log_is_lines_at_most_every_interval(echoed):
    with cli._ProgressLines(every_s=3600) as bar:
        bed = bar.add_task("bed (pour + settle)", total=None, info="")
        run = bar.add_task("steady", total=10, info="")
        for i in range(5):
            bar.update(bed, advance=1, info=f"t = {i / 10:.2f} s")
        bar.update(run, completed=4, info="F* = 3.0")
        quiet = bar.add_task("never updated", total=None, info="")
        assert quiet is not None
    assert echoed.getvalue().splitlines() == [
        "bed (pour + settle):  t = 0.00 s",  # the first update at once
        "steady:  40 %  F* = 3.0",
        "bed (pour + settle):  t = 0.40 s",  # the last one at the end
    ]


def test_spread_values():
    f = cli._spread_values
    assert f(["--sizes", "1", "2", "--out", "x"], ["--sizes"]) == [
        "--sizes",
        "1",
        "--sizes",
        "2",
        "--out",
        "x",
    ]
    assert f(["--sizes=1,2", "3"], ["--sizes"]) == ["--sizes", "1", "--sizes", "2", "--sizes", "3"]
    assert f(["--sizes"], ["--sizes"]) == ["--sizes"]
    assert f(["--out", "1", "2"], ["--sizes"]) == ["--out", "1", "2"]


def test_the_kernel_cache_is_renewed_by_an_edit_of_any_kernel_source(tmp_path):
    """Numba checks a cached kernel against its own file only; the pair loop inlines the
    law of kernels/contact.py, so the cache directory is named after every kernel source:
    an edit of contact.py alone must give a new directory (and so fresh machine code)."""
    import shutil
    from pathlib import Path

    import graindrag
    from graindrag._numba_cache import cache_dir

    pkg = tmp_path / "graindrag"
    shutil.copytree(
        Path(graindrag.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__")
    )
    before = cache_dir(pkg)
    assert before == cache_dir(pkg)  # stable
    law = pkg / "kernels" / "contact.py"
    law.write_text(law.read_text() + "\n# an edit of the law alone\n")
    assert cache_dir(pkg) != before
