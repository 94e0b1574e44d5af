"""check("ex02"): grade one exercise from a notebook and show the table inline."""

from __future__ import annotations

from pathlib import Path

from autograder.report import GradeReport
from autograder.runner import PACKAGE_ROOT, grade

DEFAULT_SUBMISSION = PACKAGE_ROOT / "exercises"


def _in_notebook() -> bool:
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


_failed_before: set[tuple[str, str]] = set()  # (submission, test id) of the tests that failed in an earlier check


def check(exercise: str, submission: str | Path | None = None, timeout: float | None = None,
          show: bool = True, hints: int | None = None) -> GradeReport:
    """Run the public tests of one exercise on your code (exercises/ by default), show the table, return the report.

    Your files are read again from disk each time (the tests run in a fresh process), so saved edits count at once.
    submission: another folder with the same module names, e.g. "../solutions". timeout: seconds per test.
    hints: 1 shows, under a failure, what was expected and the idea behind it; 2 also points into the code. By
    default a test shows the second hint when it fails again in a later check.
    The hidden tests are an instructor's (`python -m autograder` runs them where they exist); a student's check
    shows what the student bundle can show, the public tests.
    """
    if hints not in (None, 1, 2):
        raise ValueError(f"hints must be 1 or 2, got {hints!r}")
    where = str(Path(submission if submission is not None else DEFAULT_SUBMISSION).resolve())
    report = grade(where, [exercise], timeout=timeout, include_hidden=False)
    report.hints = hints or {r.id: 2 for r in report.results if (where, r.id) in _failed_before}
    for r in report.results:
        (_failed_before.add if r.status == "failed" else _failed_before.discard)((where, r.id))
    if show:
        if _in_notebook():
            report.show()
        else:
            print(report.table())
    return report
