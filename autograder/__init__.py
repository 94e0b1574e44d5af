"""The course autograder: graded tests that compare a submission with ddpg_ref, run safely in child processes.

    python -m autograder                          grade exercises/ (all exercises), print the tables, write results.json
    python -m autograder --submission solutions   grade another folder with the same module names
    python -m autograder --exercise ex02 ex03     only some exercises

In a notebook:  from autograder import check;  check("ex02")
"""

from autograder.notebook import check
from autograder.report import GradeReport, TestResult
from autograder.runner import GraderError, grade, grade_many

__all__ = ["GradeReport", "GraderError", "TestResult", "check", "grade", "grade_many"]
