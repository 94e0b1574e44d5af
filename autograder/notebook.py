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


def check(exercise: str, submission: str | Path | None = None, timeout: float | None = None,
          show: bool = True) -> GradeReport:
    """Run the public tests of one exercise on your code (exercises/ by default), show the table, return the report.

    Your files are read again from disk each time (the tests run in a fresh process), so saved edits count at once.
    submission: another folder with the same module names, e.g. "../solutions". timeout: seconds per test.
    The hidden tests are an instructor's (`python -m autograder` runs them where they exist); a student's check
    shows what the student bundle can show, the public tests.
    """
    report = grade(submission if submission is not None else DEFAULT_SUBMISSION, [exercise], timeout=timeout,
                   include_hidden=False)
    if show:
        if _in_notebook():
            from IPython.display import HTML, display

            display(HTML(report.html()))
        else:
            print(report.table())
    return report
