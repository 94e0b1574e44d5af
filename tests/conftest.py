"""Shared pytest set-up: the repository root on sys.path (solutions/, exercises/ and autograder/ are imported from
it, not installed), and a terminal-summary section that tests can add tables to (the autograder's mutation table)."""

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
