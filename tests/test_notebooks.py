"""The course notebooks: built from their sources, committed clean, in the course's shape, and runnable.

The run tests execute every notebook on the CI budget (tools/run_notebooks.py --budget ci), two at a time:
- against the solutions, every cell must succeed and every check("exNN") cell must report full marks;
- against blank exercises (generated afresh from solutions/), the only errors allowed are NotImplementedError from
  exercise code, and the welcome notebook must have none at all.
One session fixture runs all the notebooks the selected tests need, once per kind of run.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import nbformat
import pytest

from autograder import edition
from tools import build_notebooks as builder
from tools import run_notebooks as runner

ROOT = Path(__file__).resolve().parent.parent


pytestmark = pytest.mark.notebooks
NOTEBOOKS = runner.notebook_names()
LESSONS = [n for n in NOTEBOOKS if n not in runner.NO_EXERCISE_CODE]  # 01 ... 10, one exercise each
SECTIONS = ("Learning goals", "Theory", "Build it", "Check it", "See it", "Summary", "Going further")


def read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)


def code_cells(nb: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [c for c in nb.cells if c.cell_type == "code"]


def assigned_names(source: str) -> set[str]:
    return {t.id for node in ast.parse(source).body if isinstance(node, ast.Assign)
            for t in node.targets if isinstance(t, ast.Name)}


# ---- the notebooks as committed ---------------------------------------------------------------------------------


def test_there_is_a_notebook_per_exercise():
    assert NOTEBOOKS[0] == "00_welcome"
    exercises = sorted(p.stem for p in (ROOT / "solutions").glob("ex[0-9][0-9]_*.py"))
    assert [n.split("_", 1)[0] for n in LESSONS] == [e[2:4] for e in exercises]


def test_notebooks_are_built_from_their_sources():
    assert builder.main(["--check"]) == 0, "run python tools/build_notebooks.py"


def test_an_edition_block_is_read_by_its_edition_only():
    text = "# T\n\n::: full\nthe repository\n:::\n::: student\nthe bundle\n```python\nx = 1\n```\n:::\n\nboth\n"
    full, student = (builder.parse(text, edition=e).cells[1:] for e in ("full", "student"))  # [0]: the title
    assert [c.source for c in builder.parse(text, edition="full").cells if c.cell_type == "markdown"] == [
        "# T\n\nthe repository\n\nboth"]
    assert [c.source for c in student if c.cell_type == "code"][-1] == "x = 1" and "x = 1" not in str(full)
    for bad, says in (("::: full\nx\n", "never closed"), (":::\n", "closes no block"),
                      ("::: full\n::: student\n:::\n", "do not nest"), ("::: teacher\n:::\n", "unknown edition")):
        with pytest.raises(builder.SourceError, match=says):
            builder.parse(bad, "x.md")


def test_a_code_block_the_builder_cannot_read_is_a_source_error():
    for bad, says in (
        ("# T\n\n```python\nx = 1\n", r"x\.md:3: the fence ```python is never closed"),
        ("```python paramters\nX = 1\n```\n", r"a block ```python paramters \(valid: "),
        ("```python parameters\nX = 1\n```\n\n```python ci\nX = 2\n```\n", r"a block ```python ci \(valid: "),
    ):
        with pytest.raises(builder.SourceError, match=says):
            builder.parse(bad, "x.md")


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_a_source_opens_in_jupyter_as_its_notebook(name):
    """Jupyter with jupytext opens notebooks/src/NN.md itself: its header names jupytext's Markdown format (from the
    ::: lines jupytext would guess Pandoc's), the full edition's code cells are there in order (the other edition's
    too, and the ::: lines as Markdown), and the CI budget is a raw cell, never run."""
    import jupytext  # here: `make test-lowest` runs a test of this module in a venv without it

    opened = jupytext.read(ROOT / "notebooks" / "src" / f"{name}.md")  # the format guessed, as Jupyter does
    assert opened.metadata["jupytext"]["text_representation"]["format_name"] == "markdown"
    assert opened.metadata["kernelspec"] == builder.KERNELSPEC
    built = read(name)
    in_jupyter = iter(c.source for c in opened.cells if c.cell_type == "code")
    missing = [c.source for c in code_cells(built)[1:] if c.source not in in_jupyter]  # [0]: the set-up cell
    assert not missing, f"{name}: Jupyter does not show these code cells of the built notebook in order: {missing}"
    ci = built.metadata[runner.METADATA_KEY]["ci_parameters"]
    assert [c.source for c in opened.cells if c.cell_type == "raw"] == [ci]


# Words that belong to one edition: the bundle's notebooks never speak of the repository (or of files that are
# stubs in the bundle), the repository's never explain the bundle.
STUDENT_EDITION_NEVER = re.compile(r"full course|course repository|make test|student bundle|\btools/"
                                   r"|ddpg_ref/(?:" + "|".join(edition.WITHHELD) + r")\.py", re.IGNORECASE)
FULL_EDITION_NEVER = re.compile(r"student bundle|student edition|in the bundle", re.IGNORECASE)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_each_edition_speaks_of_itself(name):
    source = (ROOT / "notebooks" / "src" / f"{name}.md").read_text()
    for kind, never in (("student", STUDENT_EDITION_NEVER), ("full", FULL_EDITION_NEVER)):
        nb = builder.parse(source, edition=kind)
        said = [m.group(0) for c in nb.cells if "setup" not in c.metadata.get("tags", [])
                for m in never.finditer(c.source)]
        assert not said, f"the {kind} edition of {name} says {sorted(set(said))}"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_committed_without_outputs_or_execution_counts(name):
    for i, cell in enumerate(code_cells(read(name))):
        assert cell.outputs == [] and cell.execution_count is None, f"{name}: code cell {i} has outputs"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_the_set_up_cell_comes_first_then_the_imports(name):
    cells = code_cells(read(name))
    setup, imports = cells[0], cells[1].source
    assert setup.source == builder.SETUP_CELL.read_text().strip("\n") and setup.metadata["tags"] == ["setup"]
    assert not any("setup" in c.metadata.get("tags", []) for c in cells[1:])
    assert "cwd()" not in "".join(c.source for c in cells[1:]), "no notebook depends on the working directory"
    if name in LESSONS:
        number = name[:2]
        assert re.search(rf"^from exercises import ex{number}_\w+ as ex$", imports, re.M), "imports its exercise as ex"
        assert "from autograder import check" in imports


@pytest.mark.parametrize("name", LESSONS)
def test_lessons_have_the_course_sections_and_a_check_cell(name):
    nb = read(name)
    headings = [line.lstrip("#").strip() for c in nb.cells if c.cell_type == "markdown"
                for line in c.source.splitlines() if line.startswith("## ")]
    for section in SECTIONS:
        assert any(h.startswith(section) for h in headings), f"{name} has no '## {section}' section"
    checks = [c.source.strip() for c in code_cells(nb) if c.source.strip().startswith("check(")]
    assert checks == [f'check("ex{name[:2]}")'], checks


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_parameters_cell_and_ci_overrides(name):
    nb = read(name)
    tagged = [c for c in code_cells(nb) if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{name}: exactly one cell tagged 'parameters'"
    overrides = nb.metadata.get(runner.METADATA_KEY, {}).get("ci_parameters")
    assert overrides, f"{name}: no CI budget (a ```python ci block in its source)"
    unknown = assigned_names(overrides) - assigned_names(tagged[0].source)
    assert not unknown, f"{name}: the CI budget sets {unknown}, which the parameters cell does not define"


def test_ci_overrides_are_injected_right_after_the_parameters_cell():
    nb = read("07_ddpg")
    index = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    assert runner.inject_ci_parameters(nb)
    injected = nb.cells[index + 1]
    assert injected.metadata["tags"] == ["injected-parameters"]
    assert "TRAIN_STEPS" in assigned_names(injected.source)


# ---- running them -------------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def outcomes(request, tmp_path_factory):
    """outcomes(against, name): how that notebook ran; each kind of run executes all the notebooks it is asked for."""
    done: dict[str, dict] = {}

    def wanted(test_name: str) -> list[str]:
        names = {item.callspec.params["name"] for item in request.session.items
                 if getattr(item, "originalname", None) == test_name and hasattr(item, "callspec")}
        return [n for n in NOTEBOOKS if n in names]

    def get(against: str, name: str, test_name: str):
        if against not in done:
            out = tmp_path_factory.mktemp(f"notebooks-{against}")
            ran = runner.run(wanted(test_name) or [name], against=against, budget="ci", out=out, jobs=2,
                             timeout=300, echo=lambda line: print(line, file=sys.stderr))
            done[against] = {o.name: o for o in ran}
        return done[against][name]

    return get


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_runs_against_the_solutions(outcomes, name):
    outcome = outcomes("solutions", name, "test_runs_against_the_solutions")
    assert outcome.ok, f"{name}: {outcome.failure}"
    if name in LESSONS:
        assert outcome.scores, f"{name}: its check cell reported no score"
        for score in outcome.scores:
            assert score["max_score"] > 0 and score["score"] == score["max_score"], score


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_blank_exercises_raise_only_not_implemented(outcomes, name):
    outcome = outcomes("blank", name, "test_blank_exercises_raise_only_not_implemented")
    assert outcome.ok, f"{name}: {outcome.failure}"
    if name in LESSONS:  # the notebook really uses the student's code ...
        assert any(e.ename == runner.ALLOWED_ERROR for e in outcome.errors), f"{name} never calls exercise code"
        for score in outcome.scores:  # ... and the check cell grades it as not done yet
            assert score["score"] == 0, score
    else:
        assert outcome.errors == []
