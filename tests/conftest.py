"""Shared pytest set-up: the repository root on sys.path (solutions/, exercises/ and autograder/ are imported from
it, not installed), a terminal-summary section that tests can add tables to (the autograder's mutation table), and
an early start for the slow, mostly waiting, resolution of every pin by tests/test_matrix.py."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

_SECTIONS: list[tuple[str, str]] = []


@pytest.fixture(scope="session")
def terminal_summary():
    """add(title, text): print `text` under `title` in pytest's terminal summary, after the test results."""

    def add(title: str, text: str) -> None:
        _SECTIONS.append((title, text))

    return add


def pytest_terminal_summary(terminalreporter):
    for title, text in _SECTIONS:
        terminalreporter.write_sep("=", title)
        terminalreporter.write_line(text)


def pytest_collection_modifyitems(session, config, items):
    """When the whole-matrix resolution is among the tests, start it now, in the background: it is pip waiting on
    the package registry for two minutes, which the rest of the suite can use."""
    for item in items:
        start = getattr(item.module, "start_resolving_every_cell", None)
        if start is not None and item.name == "test_every_requirement_set_resolves_in_every_cell":
            start()
            break
