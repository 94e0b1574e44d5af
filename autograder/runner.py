"""Grade submissions: reference values here, student code in child processes, verdicts here.

For every submission this grading process
1. computes the reference values of the selected tests (references.py: from ddpg_ref, or from fixtures), before
   any student code runs; the inputs go to the child, the expected values never do;
2. scans its source for what exercise code never needs (guard.scan_source: flagged, for a person to look at);
3. makes a private sandbox (sandbox.py): a copy of the submission, of the grader's code with its public tests and
   of the student edition of ddpg_ref, which the child may not change without being noticed;
4. starts a child (`autograder.worker`) that runs each test's `run` on the submission behind the walls of an audit
   hook (confine.py: no reading the course's files, no writing outside its working folder, no processes, no
   ctypes) and sends back plain data on a pipe only this process reads, each line carrying a random per-run nonce
   (protocol.py); the public tests first, then the hidden ones, in a child of their own that receives their source.
   supervise.py watches each child under its limits (time, memory, a budget per submission, another user) and
   flags what looks like tampering;
5. judges that data against the expected values (verdicts.py): a test passes only if its judge says so.

Submissions are graded `workers` at a time (pool.py).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

from autograder import limits as platform_limits
from autograder import pool, verdicts
from autograder.guard import scan_source
from autograder.references import MissingReference, references
from autograder.registry import EXERCISES, load_tests, resolve_exercises
from autograder.report import GradeReport
from autograder.sandbox import GRADER_PACKAGE, SourceGuard, TamperedCourse, Template
from autograder.supervise import DEFAULT_MEMORY_MB, Grading, Job, Limits, Outcome, grade_group

__all__ = ["DEFAULT_MEMORY_MB", "PACKAGE_ROOT", "GraderError", "Limits", "check_submission", "grade", "grade_many"]

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the folder that holds autograder/


class GraderError(Exception):
    """The grader cannot run as asked (bad submission folder, unknown exercise, missing fixtures)."""


def check_submission(path: str | Path) -> Path:
    directory = Path(path).expanduser().resolve()
    if not directory.is_dir():
        raise GraderError(f"submission folder {path} does not exist (or is not a folder)")
    if not any((directory / f"{m}.py").is_file() for m in EXERCISES.values()):
        expected = ", ".join(f"{m}.py" for m in EXERCISES.values())
        raise GraderError(f"{path} holds none of the exercise modules ({expected})")
    return directory


def grade(
    submission: str | Path,
    exercises: list[str] | None = None,
    timeout: float | None = None,
    workers: int = 1,
    limits: Limits | None = None,
    reference: str | None = None,
    include_hidden: bool = True,
    optional: tuple[str, ...] = (),
) -> GradeReport:
    """Grade one submission folder (all exercises, or the given ones) and return the report.

    optional: ids of optional tests (registry.OPTIONAL_TESTS, e.g. the leaderboard) to run after the others."""
    return grade_many(
        {"submission": submission},
        exercises,
        timeout=timeout,
        workers=workers,
        limits=limits,
        reference=reference,
        include_hidden=include_hidden,
        optional=optional,
    )["submission"]


def grade_many(
    submissions: dict[str, str | Path],
    exercises: list[str] | None = None,
    timeout: float | None = None,
    workers: int = 1,
    per_submission_exercises: dict[str, list[str]] | None = None,
    limits: Limits | None = None,
    reference: str | None = None,
    include_hidden: bool = True,
    isolate: bool = True,
    progress=None,
    optional: tuple[str, ...] = (),
) -> dict[str, GradeReport]:
    """Grade several submissions ({key: folder}), `workers` at a time; {key: report}.

    isolate=True (the default) gives every submission its own sandbox and processes. isolate=False lets trusted
    submissions (the course's own mutants) share them, which is faster. per_submission_exercises restricts some
    submissions to some exercises. progress(key, report) is called as each submission is done (isolate=True).
    """
    limits = limits or Limits()
    if timeout is not None:
        limits = Limits(timeout, limits.memory_mb, limits.submission_seconds, limits.user)
    per = per_submission_exercises or {}
    try:
        default = resolve_exercises(exercises)
        wanted = {key: resolve_exercises(per[key]) if per.get(key) else default for key in submissions}
    except ValueError as e:
        raise GraderError(str(e)) from None
    folders = {key: check_submission(path) for key, path in submissions.items()}
    selected = sorted(set().union(*wanted.values())) if wanted else []
    try:
        loaded = load_tests(selected, optional)
    except ValueError as e:
        raise GraderError(str(e)) from None
    tests = {i: t for i, t in loaded.items() if t.exercise in selected and (include_hidden or not t.hidden)}
    jobs = [Job(key, folders[key], [t.id for t in tests.values() if t.exercise in wanted[key]]) for key in submissions]
    needed = [tests[i] for i in dict.fromkeys(t for job in jobs for t in job.tests)]
    try:
        refs = references(needed, reference)
    except MissingReference as e:
        raise GraderError(str(e)) from None
    owner = _user(limits.user)
    _say_what_is_not_enforced(limits)
    outcome = Outcome()
    _flag_suspicious_code(jobs, outcome)
    template = Template()
    try:
        guard = SourceGuard([GRADER_PACKAGE, template.ddpg_ref_source])
    except TamperedCourse as e:
        template.close()
        raise GraderError(str(e)) from None
    try:
        started = time.perf_counter()
        grading = Grading(template, tests, refs, limits, owner, guard, outcome)
        reports: dict[str, GradeReport] = {}
        lock = threading.Lock()

        def work(group: list[Job]) -> None:
            seconds = grade_group(group, grading)
            for job in group:
                report = verdicts.assemble(job, tests, refs, outcome, seconds)
                with lock:
                    reports[job.key] = report
                if progress is not None:
                    progress(job.key, report)

        pool.run([[job] for job in jobs] if isolate else pool.spread(jobs, workers), workers, work)
        total = time.perf_counter() - started
        for report in reports.values():
            report.seconds = report.seconds or total
        return {key: reports[key] for key in submissions}
    finally:
        template.close()


def _flag_suspicious_code(jobs: list[Job], outcome: Outcome) -> None:
    for job in jobs:
        found = scan_source(job.submission)
        if found:
            outcome.flag(job.key, "suspicious-code", "; ".join(found[:6]) + (" ..." if len(found) > 6 else ""))


def _user(name: str | None) -> tuple[int, int] | None:
    if not name or not platform_limits.is_root() or not platform_limits.can_switch_user():
        return None
    import pwd

    try:
        entry = pwd.getpwnam(name)
    except KeyError:
        raise GraderError(f"no user {name!r} to run submissions as (create it, e.g. `useradd -M {name}`)") from None
    return entry.pw_uid, entry.pw_gid


_noted: set[str] = set()


def _say_what_is_not_enforced(limits: Limits) -> None:
    """Once per process: what this computer does not let the grader enforce (nothing, on Linux)."""
    for note in platform_limits.notes(memory_limited=bool(limits.memory_mb)):
        if note not in _noted:
            _noted.add(note)
            print(f"autograder: {note}", file=sys.stderr)
