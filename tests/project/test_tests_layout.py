"""The tests' layout says what they check (docs/getting-started.md, "Where the tests are"):
every test file sits in a folder of that page's table and every folder of the table
holds test files; a test file's name is unique across the folders (pytest's default
import mode imports each by its name); no test imports another test file or conftest.py
(what tests share is in helpers.py); and every test file the documentation, the code,
the benches and the scripts name exists (CHANGELOG.md's entries keep the names they had)."""

import ast
import re

from helpers import ROOT

TESTS = ROOT / "tests"
TEST_FILES = sorted(TESTS.rglob("test_*.py"))


def table_folders() -> set[str]:
    page = (ROOT / "docs" / "getting-started.md").read_text()
    return set(re.findall(r"^\| `tests/(\w+)/` \|", page, re.M))


def test_every_test_file_is_in_a_folder_of_the_table_and_every_folder_has_tests():
    folders = table_folders()
    assert folders, "docs/getting-started.md has no table of the tests' folders"
    where = {p.relative_to(TESTS).parts[0] if p.parent != TESTS else "" for p in TEST_FILES}
    assert "" not in where, "a test file directly in tests/: put it in the folder of its kind"
    assert where == folders, (sorted(where - folders), sorted(folders - where))


def test_test_file_names_are_unique_across_the_folders():
    seen = {}
    for p in TEST_FILES:
        assert p.name not in seen, f"{p} and {seen[p.name]}: one name, two files"
        seen[p.name] = p


def test_no_test_imports_another_test_file_or_conftest():
    for p in [*TESTS.rglob("*.py"), *(ROOT / "bench").rglob("*.py")]:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                assert top != "conftest" and not top.startswith("test_"), (
                    f"{p.relative_to(ROOT)}:{node.lineno} imports {name} (helpers.py holds "
                    "what tests share)"
                )


def named_files():
    """(file, line number, name) of every test file named in the docs, README.md, the code,
    the benches, the scripts, the tests and the configuration."""
    paths = [ROOT / "README.md", ROOT / "mkdocs.yml", ROOT / "pyproject.toml"]
    paths += sorted((ROOT / "docs").rglob("*.md"))
    for folder in ("src", "bench", "scripts", "tests"):
        paths += sorted(
            p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".md", ".sh", ".toml")
        )
    for p in paths:
        for i, line in enumerate(p.read_text().splitlines(), 1):
            for m in re.finditer(r"(?<![\w/])((?:tests/[\w/]*)?test_\w+\.py)\b", line):
                yield p.relative_to(ROOT), i, m.group(1)


def test_every_test_file_named_in_the_docs_and_the_code_exists():
    names = {p.name for p in TEST_FILES}
    checked = 0
    for where, line, name in named_files():
        if "/" in name:  # a path from the repository's root (NAME: a placeholder)
            ok = any(TESTS.parent.glob(name.replace("NAME", "*")))
        else:  # a file's name alone
            ok = name in names
        assert ok, f"{where}:{line} names {name}, which is not there"
        checked += 1
    assert checked > 50  # the pattern still finds the docs' references
