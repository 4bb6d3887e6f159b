"""tests/ mirrors muscle_ros/ (tests/README.md): every module of the package has a test file at
its mirrored place (``muscle_ros/a/b.py`` -> ``tests/a/test_b.py``) or a line of tests/README.md
saying where it is exercised; a line names modules and test files that exist; every test file
sits at the top of tests/ or in a folder that mirrors one of the package."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import muscle_ros

PACKAGE = Path(muscle_ros.__file__).resolve().parent
TESTS = Path(__file__).resolve().parent
HELPERS = {"support", "hosts", "js"}           # folders of tests/ that are not test folders


def _needs_a_test(path: Path) -> bool:
    """A module with code of its own: all but a package ``__init__.py`` that only re-exports."""
    if path.name != "__init__.py":
        return True
    body = ast.parse(path.read_text(encoding="utf-8")).body
    return any(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) for n in body)


def readme_lines(text: str, package: str = "muscle_ros") -> dict[str, list[str]]:
    """Module (``muscle_ros/a/b.py``) -> the ``tests/...`` paths its README line names; a line is
    ``- `muscle_ros/a/b.py`[, `...`][ and `...`]: where``."""
    mod = f"`{re.escape(package)}/[^`]+`"
    line_re = re.compile(rf"^- ({mod}(?:(?:, | and ){mod})*): (.+)$")
    out: dict[str, list[str]] = {}
    for line in text.splitlines():
        m = line_re.match(line)
        if m:
            where = re.findall(r"`(tests/[^`]+)`", m.group(2))
            for name in re.findall(r"`([^`]+)`", m.group(1)):
                out[name] = where
    return out


def layout_problems(package: Path, tests: Path, readme: str) -> list[str]:
    """What is out of place: modules with neither a test file nor a README line, README lines
    for modules that are gone or have a test file, test files a line names that do not exist,
    test files in folders that mirror no folder of the package."""
    repo = tests.parent
    lines = readme_lines(readme, package.name)
    problems = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package)
        mod = f"{package.name}/{rel.as_posix()}"
        own = tests / rel.parent / f"test_{path.stem}.py"
        if not _needs_a_test(path):
            continue
        if own.is_file() and mod in lines:
            problems.append(f"{mod}: has {own.relative_to(repo)}, and a line in tests/README.md too")
        elif not own.is_file() and mod not in lines:
            problems.append(f"{mod}: no {own.relative_to(repo)} and no line in tests/README.md")
    for mod, where in sorted(lines.items()):
        if not (repo / mod).is_file():
            problems.append(f"tests/README.md names {mod}, which does not exist")
        problems += [f"tests/README.md, line of {mod}: {w} does not exist" for w in where
                     if not (repo / w).exists()]
    for test in sorted(tests.rglob("test_*.py")):
        folder = test.parent.relative_to(tests)
        if folder.parts and (folder.parts[0] in HELPERS or not (package / folder).is_dir()):
            problems.append(f"{test.relative_to(repo)}: tests/{folder.as_posix()} mirrors no folder of {package.name}/")
    return problems


def test_every_module_has_a_test_file_or_a_line_in_tests_readme():
    assert layout_problems(PACKAGE, TESTS, (TESTS / "README.md").read_text(encoding="utf-8")) == []


def test_the_layout_check_sees_what_is_out_of_place(tmp_path):
    pkg, tests = tmp_path / "pkg", tmp_path / "tests"
    for f in ("__init__.py", "a/__init__.py", "a/tested.py", "a/listed.py", "a/forgotten.py", "b/__init__.py"):
        (pkg / f).parent.mkdir(parents=True, exist_ok=True)
        (pkg / f).write_text("def f():\n    pass\n" if f == "b/__init__.py" else "X = 1\n")
    for f in ("a/test_tested.py", "a/test_other.py", "c/test_c.py", "support/test_named_like_a_test.py"):
        (tests / f).parent.mkdir(parents=True, exist_ok=True)
        (tests / f).write_text("")
    readme = "\n".join(["- `pkg/a/listed.py`: `tests/a/test_other.py`",
                        "- `pkg/a/tested.py` and `pkg/a/gone.py`: `tests/a/test_missing.py`",
                        "a line that is no entry: `pkg/a/forgotten.py`"])
    assert layout_problems(pkg, tests, readme) == [
        "pkg/a/forgotten.py: no tests/a/test_forgotten.py and no line in tests/README.md",
        "pkg/a/tested.py: has tests/a/test_tested.py, and a line in tests/README.md too",
        "pkg/b/__init__.py: no tests/b/test___init__.py and no line in tests/README.md",
        "tests/README.md names pkg/a/gone.py, which does not exist",
        "tests/README.md, line of pkg/a/gone.py: tests/a/test_missing.py does not exist",
        "tests/README.md, line of pkg/a/tested.py: tests/a/test_missing.py does not exist",
        "tests/c/test_c.py: tests/c mirrors no folder of pkg/",
        "tests/support/test_named_like_a_test.py: tests/support mirrors no folder of pkg/",
    ]
