"""Reporting: what a submission's children sent (supervise.Outcome), judged here against the reference values and
assembled into its GradeReport. A test passes only if its judge says so."""

from __future__ import annotations

from autograder.protocol import FAILED, OK
from autograder.registry import GradedTest
from autograder.report import GradeReport, TestResult
from autograder.supervise import Job, Outcome


def assemble(job: Job, tests: dict[str, GradedTest], refs: dict, outcome: Outcome, seconds: float) -> GradeReport:
    """The report of one job: a TestResult per test, with the flags and problems of its submission."""
    results = []
    flags = list(outcome.flags.get(job.key, []))
    import_failed: dict[str, str] = {}  # exercise -> the test that reports its module could not be imported
    for test_id in job.tests:
        test = tests[test_id]
        raw = outcome.results.get((job.key, test_id)) or {"status": FAILED, "message": "grader error: no result"}
        status, message, data = raw["status"], raw.get("message", ""), {}
        same_as = ""
        if raw.get("import_failed") and status == FAILED:  # one failure, one message: the first test carries it
            first = import_failed.setdefault(test.exercise, test_id)
            same_as = first if first != test_id else ""
        if status == OK and raw.get("decode_error"):
            status, message = "failed", raw["decode_error"]
        elif status == OK:
            given, expected = refs[test_id]
            status, message, data = judge(test, raw.get("got"), given, expected)
        test_flags = [f.detail for f in flags if f.test == test_id]
        # no hint where the student's code is not what failed the test (not imported, not graded)
        silent = raw.get("import_failed") or message.startswith("not graded")
        results.append(
            TestResult(
                id=test.id,
                exercise=test.exercise,
                name=test.name,
                points=test.points,
                score=test.points if status == "passed" else 0.0,
                status=status,
                message=message,
                hint="" if silent else test.hint,
                code_hint="" if silent else test.code_hint,
                output=raw.get("output", ""),
                seconds=raw.get("seconds", 0.0),
                visibility=test.visibility,
                hidden=test.hidden,
                flags=test_flags,
                same_as=same_as,
                data=data,
            )
        )
    return GradeReport(
        str(job.submission), results, seconds, flags=flags, problems=list(outcome.problems.get(job.key, []))
    )


def judge(test: GradedTest, got, given, expected) -> tuple[str, str, dict]:
    """(status, message, data): a judge fails by raising AssertionError; one that passes may return a dict, whose
    "message" is shown and whose "leaderboard" entries go to Gradescope (the leaderboard test)."""
    try:
        said = test.judge(got, given, expected)
    except AssertionError as e:
        return "failed", str(e) or "assertion failed", {}
    except Exception as e:  # noqa: BLE001  (data from the student's process that the judge cannot read)
        return "failed", f"the grader could not read what your code returned ({type(e).__name__}: {e})", {}
    said = said if isinstance(said, dict) else {}
    return "passed", str(said.get("message", "")), {k: v for k, v in said.items() if k != "message"}
