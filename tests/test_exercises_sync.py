"""tools/make_exercises.py: markers become placeholders, bad markers are errors that name the file and line,
edited exercise files are protected, and the committed exercises/ is exactly a fresh generation of solutions/."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tools import make_exercises as tool

ROOT = Path(__file__).resolve().parent.parent


SOURCE = '''"""A module."""


def add(a, b):
    """a + b, both (B,)."""
    # Hint: kept.
    # BEGIN SOLUTION: return "the sum"
    total = a + b
    return total
    # END SOLUTION


class Thing:
    def method(self):
        if True:
            # BEGIN SOLUTION
            return 1
            # END SOLUTION
'''

EXPECTED = '''"""A module."""


def add(a, b):
    """a + b, both (B,)."""
    # Hint: kept.
    raise NotImplementedError("Exercise 4.1: return \\"the sum\\"")


class Thing:
    def method(self):
        if True:
            raise NotImplementedError("Exercise 4.2: write this part")
'''


def test_markers_become_numbered_placeholders():
    out = tool.strip_solutions(SOURCE, "ex04_demo.py", 4)
    assert out == EXPECTED
    tree = ast.parse(out)
    messages = [n.exc.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Raise)]
    assert messages == ['Exercise 4.1: return "the sum"', "Exercise 4.2: write this part"]


def test_nested_begin_is_an_error():
    src = "def f():\n    # BEGIN SOLUTION: a\n    # BEGIN SOLUTION: b\n    pass\n    # END SOLUTION\n"
    with pytest.raises(tool.MarkerError, match=r"ex01_x\.py:3: nested BEGIN SOLUTION .*line 2"):
        tool.strip_solutions(src, "ex01_x.py", 1)


def test_unterminated_block_is_an_error():
    src = "def f():\n    x = 1\n    # BEGIN SOLUTION: a\n    return x\n"
    with pytest.raises(tool.MarkerError, match=r"ex01_x\.py:3: BEGIN SOLUTION is never closed"):
        tool.strip_solutions(src, "ex01_x.py", 1)


def test_stray_end_is_an_error():
    src = "def f():\n    return 1\n    # END SOLUTION\n"
    with pytest.raises(tool.MarkerError, match=r"ex01_x\.py:3: END SOLUTION without a BEGIN"):
        tool.strip_solutions(src, "ex01_x.py", 1)


@pytest.mark.parametrize("line", ["### BEGIN SOLUTION", "# begin solution: x", "# END_SOLUTION"])
def test_malformed_marker_is_an_error(line):
    src = f"def f():\n    {line}\n    return 1\n"
    with pytest.raises(tool.MarkerError, match=r"ex01_x\.py:2: malformed marker"):
        tool.strip_solutions(src, "ex01_x.py", 1)


def test_block_outside_a_function_is_an_error():
    src = "class A:\n    # BEGIN SOLUTION: the body\n    x = 1\n    # END SOLUTION\n"
    with pytest.raises(tool.MarkerError, match="not inside a function"):
        tool.strip_solutions(src, "ex01_x.py", 1)


def test_blocks_need_a_numbered_module():
    with pytest.raises(tool.MarkerError, match="exNN_"):
        tool.strip_solutions("def f():\n    # BEGIN SOLUTION\n    pass\n    # END SOLUTION\n", "helpers.py", None)


def test_prose_mentioning_markers_is_kept():
    src = '"""Blocks sit between `# BEGIN SOLUTION` and `# END SOLUTION`."""\n'
    assert tool.strip_solutions(src, "__init__.py", None) == src


def _folders(tmp_path: Path, body: str = "def f():\n    # BEGIN SOLUTION: one\n    return 1\n    # END SOLUTION\n"):
    solutions, exercises = tmp_path / "solutions", tmp_path / "exercises"
    solutions.mkdir()
    (solutions / "ex03_demo.py").write_text(body)
    (solutions / "__init__.py").write_text('"""Package."""\n')
    return solutions, exercises


def _run(solutions: Path, exercises: Path, *flags: str) -> int:
    return tool.main(["--solutions", str(solutions), "--exercises", str(exercises), *flags])


def test_generate_check_and_protect_edits(tmp_path, capsys):
    solutions, exercises = _folders(tmp_path)
    assert _run(solutions, exercises, "--check") == 1  # nothing generated yet
    assert _run(solutions, exercises) == 0
    text = (exercises / "ex03_demo.py").read_text()
    assert text.startswith("# GENERATED from solutions/ex03_demo.py by `make exercises`")
    assert 'raise NotImplementedError("Exercise 3.1: one")' in text and "return 1" not in text
    assert (exercises / "__init__.py").exists()
    assert _run(solutions, exercises, "--check") == 0

    # A newer solution replaces an untouched exercise file silently.
    (solutions / "ex03_demo.py").write_text("def f():\n    # BEGIN SOLUTION: two\n    return 2\n    # END SOLUTION\n")
    assert _run(solutions, exercises, "--check") == 1
    assert "ex03_demo.py: differs from a fresh generation" in capsys.readouterr().out
    assert _run(solutions, exercises) == 0
    assert "Exercise 3.1: two" in (exercises / "ex03_demo.py").read_text()

    # A student's edit is never overwritten without --force, and the tool says which file it kept.
    edited = (exercises / "ex03_demo.py").read_text().replace('raise NotImplementedError("Exercise 3.1: two")',
                                                             "return 2  # my answer")
    (exercises / "ex03_demo.py").write_text(edited)
    capsys.readouterr()
    assert _run(solutions, exercises) == 1
    out = capsys.readouterr().out
    assert "NOT overwritten" in out and "ex03_demo.py" in out
    assert (exercises / "ex03_demo.py").read_text() == edited
    assert _run(solutions, exercises, "--check") == 1
    assert _run(solutions, exercises, "--force", "--only", "ex03_demo") == 0
    assert "Exercise 3.1: two" in (exercises / "ex03_demo.py").read_text()
    assert _run(solutions, exercises, "--check") == 0


def test_check_reports_extra_files(tmp_path, capsys):
    solutions, exercises = _folders(tmp_path)
    assert _run(solutions, exercises) == 0
    (exercises / "ex99_stale.py").write_text("x = 1\n")
    assert _run(solutions, exercises, "--check") == 1
    assert "ex99_stale.py: has no source" in capsys.readouterr().out


def test_marker_errors_stop_the_tool(tmp_path, capsys):
    solutions, exercises = _folders(tmp_path, "def f():\n    # BEGIN SOLUTION: one\n    return 1\n")
    assert _run(solutions, exercises) == 2
    assert "ex03_demo.py:2: BEGIN SOLUTION is never closed" in capsys.readouterr().err
    assert not exercises.exists()


def test_every_solution_module_has_blocks_and_numbers():
    modules = sorted((ROOT / "solutions").glob("ex*.py"))
    assert [p.stem[:4] for p in modules] == [f"ex{i:02d}" for i in range(1, 11)]
    for path in modules:
        text = path.read_text()
        assert text.count("# BEGIN SOLUTION") >= 1, path
        assert "BEGIN SOLUTION:" in text, f"{path.name}: give each block a description"


def test_committed_exercises_are_in_sync(capsys):
    assert tool.main(["--check"]) == 0, capsys.readouterr().out


# ---- no answer outside solutions/ ----------------------------------------------------------------------------------

def _leaks():
    from tools import release

    return release.solution_lines(), release.leaked_lines


def test_the_leak_finder_finds_a_pasted_line():
    secrets, leaked = _leaks()
    line = next(iter(secrets))
    assert leaked(f"some prose, then {line} pasted", secrets)
    assert not leaked("prose that gives nothing away", secrets)


def test_no_hint_holds_a_solution_line():
    """A hint of either tier (public or hidden) never holds a line of a solution block, nor its right-hand side."""
    from autograder.registry import load_tests

    secrets, leaked = _leaks()
    bad = {t.id: leaked(f"{t.name}\n{t.hint}\n{t.code_hint}", secrets) for t in load_tests().values()}
    assert not {k: v for k, v in bad.items() if v}


def test_exercise_files_hold_no_solution_line():
    """The exercise files' comments and docstrings (hints, pitfalls, pseudocode) give no solution line away."""
    secrets, leaked = _leaks()
    bad = {p.name: leaked(p.read_text(), secrets) for p in sorted((ROOT / "exercises").glob("*.py"))}
    assert not {k: v for k, v in bad.items() if v}


def test_notebooks_hold_no_solution_line():
    """No notebook, in either edition, holds a solution line: the "Build it" sections give the math, the shapes and
    pseudocode in math notation, and the code cells call the student's functions or compute other things."""
    from tools import build_notebooks

    secrets, leaked = _leaks()
    bad = {}
    for path in sorted((ROOT / "notebooks" / "src").glob("*.md")):
        for edition in build_notebooks.EDITIONS:
            text = build_notebooks.select_edition(path.read_text(), edition, path.name)
            if leaked(text, secrets):
                bad[f"{path.name} ({edition})"] = leaked(text, secrets)
    assert not bad
