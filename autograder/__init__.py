"""The course autograder: graded tests that compare a submission with ddpg_ref, run safely in child processes.

    python -m autograder                          grade exercises/ (all exercises), print the tables, write results.json
    python -m autograder --submission solutions   grade another folder with the same module names
    python -m autograder --exercise ex02 ex03     only some exercises

In a notebook:  from autograder import check;  check("ex02")
"""

_EXPORTS = {
    "check": "autograder.notebook",
    "GradeReport": "autograder.report",
    "TestResult": "autograder.report",
    "Flag": "autograder.report",
    "GraderError": "autograder.runner",
    "Limits": "autograder.runner",
    "grade": "autograder.runner",
    "grade_many": "autograder.runner",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):  # imported on first use, so that `python -m autograder.<module>` starts clean
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'autograder' has no attribute {name!r}")
