"""Where the course installs: environment.txt, the student bundle's environment and Gradescope's requirements resolve
with pip, wheels only, for Python 3.10-3.14 on Linux x86_64, macOS arm64 and Windows x86_64 (tools/matrix.py).

The resolution tests ask the package registry (nothing is installed); without a connection to it they are skipped,
saying so. The marker logic is tested offline."""

from __future__ import annotations

import concurrent.futures
import socket
import urllib.parse

import pytest
from packaging.requirements import Requirement

from tools import gradescope, matrix, release


def _registry_reachable() -> bool:
    host = urllib.parse.urlsplit("https://pypi.org/simple/").hostname
    try:
        socket.create_connection((host, 443), timeout=5).close()
    except OSError:
        return False
    return True


network = pytest.mark.skipif(not _registry_reachable(), reason="the package registry (pypi.org) cannot be reached")


# ---- markers, offline ------------------------------------------------------------------------------------------------

def test_each_cell_gets_exactly_one_pin_of_each_package():
    lines = matrix.requirement_lines(matrix.ENVIRONMENT.read_text())
    names = {Requirement(line).name.lower() for line in lines}
    for cell in matrix.cells():
        chosen = matrix.for_cell(lines, cell)
        assert {Requirement(r).name.lower() for r in chosen} == names, cell
        assert all(";" not in r for r in chosen), "markers are evaluated and removed"
    numpy = {cell.python: next(r for r in matrix.for_cell(lines, cell) if r.startswith("numpy"))
             for cell in matrix.cells(platforms=["windows"])}
    assert numpy["3.10"] == "numpy==2.2.6" and numpy["3.11"] == "numpy==2.4.6", numpy


def test_markers_are_evaluated_for_the_cell_not_for_this_interpreter():
    lines = ['colorama==0.4.6; sys_platform == "win32"', 'uvloop==0.21.0; sys_platform != "win32"']
    assert matrix.for_cell(lines, matrix.Cell("3.12", "windows")) == ["colorama==0.4.6"]
    assert matrix.for_cell(lines, matrix.Cell("3.12", "macos")) == ["uvloop==0.21.0"]
    gap = ['numpy==2.4.6; python_version >= "3.12"', 'numpy==2.2.6; python_version < "3.11"']
    assert matrix.for_cell(gap, matrix.Cell("3.10", "linux")) == ["numpy==2.2.6"]
    with pytest.raises(ValueError, match=r"Python 3\.11 on macos: no line applies to numpy"):
        matrix.for_cell(gap, matrix.Cell("3.11", "macos"))


def test_overlapping_markers_name_the_package_and_the_cell():
    lines = ['numpy==2.4.6; python_version >= "3.10"', 'numpy==2.2.6; python_version < "3.11"']
    with pytest.raises(ValueError, match=r"Python 3\.10 on linux: two lines apply to numpy"):
        matrix.for_cell(lines, matrix.Cell("3.10", "linux"))


def test_the_bundle_and_gradescope_pin_what_environment_txt_pins():
    course = matrix.requirement_lines(matrix.ENVIRONMENT.read_text())
    assert matrix.requirement_lines(release.environment_text()) == course
    torch, grader = gradescope.grader_requirements()
    assert torch in course and set(grader) <= set(course)
    assert {Requirement(line).name for line in grader} == set(gradescope.GRADING_PACKAGES)


def test_lowest_requirements_put_the_package_dependencies_at_their_floors():
    lowest = matrix.lowest_requirements()
    assert "numpy==1.26.0" in lowest and "gymnasium==1.0.0" in lowest
    assert not any(line.startswith(("numpy", "matplotlib", "pillow")) and ";" in line for line in lowest)
    assert len(matrix.for_cell(lowest, matrix.Cell("3.11", "linux"))) == len(
        matrix.for_cell(matrix.requirement_lines(matrix.ENVIRONMENT.read_text()), matrix.Cell("3.11", "linux")))
    assert any(line.startswith("torch==2.13.0") for line in lowest), "torch stays at its pin"
    assert "pytest==9.2.0" in lowest, "the course's own tools keep their pins"


# ---- resolution against the registry ---------------------------------------------------------------------------------

@network
def test_a_missing_wheel_fails_naming_the_package_and_the_cell():
    broken = matrix.RequirementSet("broken", ("numpy==2.4.6",), ("3.10",), ("windows",))
    results, problems = matrix.check([broken])
    assert [r.ok for r in results] == [False]
    assert len(problems) == 1 and problems[0].startswith(
        "broken: Python 3.10 on windows: no wheel of numpy==2.4.6 (wheels here for: "), problems
    assert "2.2.6" in problems[0], "the newest numpy for Python 3.10 is named"


@network
def test_markers_of_dependencies_follow_the_cell():
    """torch's CUDA packages are Linux-only: they must not be asked for on Windows (pip, left alone, would)."""
    results, problems = matrix.check([matrix.RequirementSet("torch", ("torch==2.13.0",), ("3.12",),
                                                            ("windows", "linux"))])
    assert not problems, problems
    by_platform = {r.cell.platform: r.versions for r in results}
    assert not any(name.startswith("nvidia-") for name in by_platform["windows"]), by_platform["windows"]
    assert any(name.startswith("nvidia-") for name in by_platform["linux"])


_every_cell: concurrent.futures.Future | None = None


def start_resolving_every_cell() -> concurrent.futures.Future | None:
    """Start the whole matrix in a background thread (conftest.py calls this at collection), once."""
    global _every_cell
    if _every_cell is None and _registry_reachable():
        _every_cell = concurrent.futures.ThreadPoolExecutor(1).submit(matrix.check, matrix.requirement_sets(), jobs=4)
    return _every_cell


@network
def test_every_requirement_set_resolves_in_every_cell():
    results, problems = start_resolving_every_cell().result()
    assert not problems, "\n".join(problems)
    assert len({(r.cell.python, r.cell.platform) for r in results}) == 15
