"""Every ``graindrag ...`` command the documentation quotes parses (issue 12, item 7).

The command lines of README.md, every page of the documentation site (docs/**/*.md),
bench/README.md, bench/*.sh and the comments of examples/*.toml (code blocks, inline code,
shell lines, the backquoted commands of shell comments and the command lines of the
examples' comments; ``graindrag``, ``.venv/bin/graindrag``, ``$PY -m graindrag.cli``) go
through the real command line's argument parsing, subcommand included, without running
anything.
"""

import re
import shlex
from pathlib import Path

import pytest
import typer

from graindrag.cli import app
from helpers import ROOT

SOURCES = ["README.md", "docs/**/*.md", "bench/README.md", "bench/*.sh", "examples/*.toml"]
WRAPPERS = {"time", "nohup", "exec", "env", "command"}  # words that run the next one
SHELLS = {"bash", "sh", "shell", "console", "zsh"}  # code blocks of commands
PROGRAM = re.compile(r"(\S*/bin/|\./)?graindrag")  # graindrag, .venv/bin/graindrag


def _expand(word: str) -> str:
    """Shell variables: ``${X:-default}`` is its default, any other ``$X`` stands for 1."""
    word = re.sub(r"\$\{\w+:-([^}]*)\}", r"\1", word)
    return re.sub(r"\$\{\w+\}|\$\w+", "1", word)


def _simple_commands(line: str):
    """The simple commands of a shell line (split at && || ; |, redirections dropped)."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    try:
        tokens = list(lex)
    except ValueError:  # unbalanced quotes: prose, not a command
        return
    cmd, skip = [], False
    for tok in tokens:
        if skip:
            skip = False
            continue
        if tok and set(tok) <= set("();<>|&"):
            if tok[0] in "<>":  # a redirection: drop its target (and the 2 of 2>)
                if cmd and cmd[-1].isdigit():
                    cmd.pop()
                skip = True
                continue
            yield cmd
            cmd = []
            continue
        cmd.append(tok)
    yield cmd


def _invocation(words):
    """The arguments after ``graindrag`` if this simple command runs it, else None."""
    i = 0
    while i < len(words) and re.fullmatch(r"\w+=.*", words[i]):  # VAR=value
        i += 1
    while i < len(words) and words[i] in WRAPPERS | {"timeout"}:
        i += 2 if words[i] == "timeout" else 1
    if i >= len(words):
        return None
    if PROGRAM.fullmatch(words[i]):
        return [_expand(w) for w in words[i + 1 :]]
    rest = words[i + 1 :]
    for j in range(len(rest) - 1):
        if rest[j] == "-m" and rest[j + 1] in ("graindrag", "graindrag.cli"):
            return [_expand(w) for w in rest[j + 2 :]]
    return None


def _lines(path: Path):
    """(line number, text, inline) of each place a command can be quoted."""
    text = path.read_text().splitlines()
    if path.suffix == ".md":
        fence = None  # the open code block's language
        prose = []  # the text outside code blocks, line for line
        for n, line in enumerate(text, 1):
            if line.lstrip().startswith("```"):
                fence = None if fence is not None else line.strip()[3:].strip()
                prose.append("")
            elif fence is not None:
                prose.append("")
                if fence in SHELLS:  # (not a layout tree or Python)
                    yield n, line, False
            else:
                prose.append(line)
        joined = "\n".join(prose)
        for m in re.finditer(r"`([^`]+)`", joined):  # inline code, across a line break too
            yield joined.count("\n", 0, m.start()) + 1, m.group(1).replace("\n", " "), True
        return
    if path.suffix == ".toml":  # a scenario: the commands its comments give
        for n, line in enumerate(text, 1):
            if line.lstrip().startswith("#"):
                yield n, line.lstrip()[1:].strip(), False
        return
    n, joined, start = 0, "", 0
    for n, line in enumerate(text, 1):  # shell: continuation lines joined
        if line.lstrip().startswith("#"):
            for span in re.findall(r"`([^`]+)`", line):
                yield n, span, True
            continue
        if not joined:
            start = n
        if line.endswith("\\"):
            joined += line[:-1] + " "
            continue
        yield start, joined + line, False
        joined = ""


def documented_commands():
    found = []
    for pattern in SOURCES:
        for path in sorted(ROOT.glob(pattern)):
            for n, line, inline in _lines(path):
                for words in _simple_commands(line):
                    args = _invocation(words)
                    if args is not None:
                        found.append((f"{path.relative_to(ROOT)}:{n}", line.strip(), args, inline))
    return found


COMMANDS = documented_commands()


def parse(args, name_only=False):
    """Parse ``graindrag ARGS`` as the installed command would, down to the subcommand's
    options; returns the innermost context (nothing is run)."""
    cmd = typer.main.get_command(app)
    ctx = cmd.make_context("graindrag", list(args), resilient_parsing=False)
    rest = list(args)
    while hasattr(cmd, "resolve_command") and rest:
        name, sub, rest = cmd.resolve_command(ctx, rest)
        if name_only and not rest:
            return ctx
        ctx = sub.make_context(name, list(rest), parent=ctx, resilient_parsing=False)
        cmd = sub
    return ctx


def test_the_documentation_is_read():
    where = {w.split(":")[0] for w, *_ in COMMANDS}
    assert {
        "README.md",
        "bench/README.md",
        "bench/gpu_check.sh",
        "docs/getting-started.md",
        "docs/tutorial.md",
        "docs/guide/studies.md",
        "examples/steady.toml",
    } <= where
    lines = [" ".join(a) for _, _, a, _ in COMMANDS]
    assert "demo" in lines  # the README's first command, after its && chain
    assert "run my_intruder.toml" in lines and "run examples/steady.toml" in lines
    assert "bench --device cuda --sizes 150000 500000" in lines
    assert any(
        a.startswith("bench --device cuda --sizes 150000 500000 --repeats 1 --out ") for a in lines
    )  # bench/gpu_check.sh: "$PY" -m graindrag.cli, continued


@pytest.mark.parametrize(
    "where,line,args,inline", COMMANDS, ids=[f"{w} {' '.join(a)}" for w, _, a, _ in COMMANDS]
)
def test_documented_command_parses(where, line, args, inline):
    # inline prose may name a command without its arguments (`graindrag study`)
    try:
        parse(args, name_only=inline and len(args) == 1)
    except typer.Exit as e:  # --help
        assert e.exit_code == 0
    except Exception as e:
        pytest.fail(
            f"{where}: `{line}` does not parse: {type(e).__name__}: {getattr(e, 'message', e)}"
        )


@pytest.mark.parametrize(
    "args,sizes",
    [
        (["--sizes", "150000", "500000"], [150000, 500000]),
        (["--device", "cuda", "--sizes", "150000", "500000", "--repeats", "1"], [150000, 500000]),
        (["--sizes", "150000", "--sizes", "500000"], [150000, 500000]),
        (["--sizes", "150000,500000"], [150000, 500000]),
        (["--sizes=20000", "150000"], [20000, 150000]),
        ([], [20000, 150000, 500000]),
    ],
)
def test_bench_sizes_space_separated_repeated_or_commas(args, sizes):
    assert parse(["bench", *args]).params["sizes"] == sizes


@pytest.mark.parametrize("args", [["--sizes"], ["--sizes", "many"], ["--sizes", "1", "x"]])
def test_bench_bad_sizes_are_usage_errors(args):
    with pytest.raises(Exception) as e:
        parse(["bench", *args])
    assert type(e.value).__name__ in (
        "BadParameter",
        "BadOptionUsage",
        "MissingParameter",
        "UsageError",
        "NoSuchOption",
    )
