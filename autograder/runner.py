"""Run graded tests in child processes and watch over them.

Each child (`python -m autograder.worker`) grades a list of jobs (a submission folder and test ids) and reports one
event per line in a file. This process is the watchdog: if a test runs past its limit by more than GRACE seconds (a
hang the child's own alarm cannot break, e.g. in C code or with signals blocked) the child is killed; if the child
dies, the test it was running fails with a message. Either way a fresh child carries on with the remaining tests,
so one bad function never costs more than its own test (or, at import, its own exercise).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from autograder.registry import EXERCISES, GradedTest, load_tests, resolve_exercises
from autograder.report import GradeReport, TestResult

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the folder that holds autograder/
GRACE = 5.0  # seconds past a test's limit before the watchdog kills the child
STARTUP_LIMIT = 120.0  # seconds a child may take to start (import torch, ...) before its first event


class GraderError(Exception):
    """The grader cannot run as asked (bad submission folder, unknown exercise)."""


@dataclass
class Job:
    key: str
    submission: Path
    tests: list[str]


def check_submission(path: str | Path) -> Path:
    directory = Path(path).expanduser().resolve()
    if not directory.is_dir():
        raise GraderError(f"submission folder {path} does not exist (or is not a folder)")
    if not any((directory / f"{m}.py").is_file() for m in EXERCISES.values()):
        expected = ", ".join(f"{m}.py" for m in EXERCISES.values())
        raise GraderError(f"{path} holds none of the exercise modules ({expected})")
    return directory


def grade(submission: str | Path, exercises: list[str] | None = None, timeout: float | None = None,
          workers: int = 1) -> GradeReport:
    """Grade one submission folder (all exercises, or the given ones) and return the report."""
    return grade_many({"submission": submission}, exercises, timeout=timeout, workers=workers)["submission"]


def grade_many(submissions: dict[str, str | Path], exercises: list[str] | None = None, timeout: float | None = None,
               workers: int = 1, per_submission_exercises: dict[str, list[str]] | None = None
               ) -> dict[str, GradeReport]:
    """Grade several submissions ({key: folder}) in as few child processes as possible, `workers` at a time.

    per_submission_exercises restricts some submissions to some exercises (e.g. a mutant only to the one it breaks).
    """
    try:
        default = resolve_exercises(exercises)
        wanted = {key: resolve_exercises((per_submission_exercises or {}).get(key)) if
                  (per_submission_exercises or {}).get(key) else default for key in submissions}
    except ValueError as e:
        raise GraderError(str(e)) from None
    folders = {key: check_submission(path) for key, path in submissions.items()}
    tests = load_tests()
    jobs = [Job(key, folders[key], [t.id for t in tests.values() if t.exercise in wanted[key]]) for key in submissions]
    started = time.perf_counter()
    raw = run_jobs(jobs, tests, workers=workers, timeout=timeout)
    seconds = time.perf_counter() - started
    reports = {}
    for job in jobs:
        results = [_result(tests[t], raw[(job.key, t)]) for t in job.tests]
        reports[job.key] = GradeReport(str(job.submission), results, seconds)
    return reports


def _result(test: GradedTest, raw: dict) -> TestResult:
    status = raw["status"]
    return TestResult(
        id=test.id, exercise=test.exercise, name=test.name, points=test.points,
        score=test.points if status == "passed" else 0.0, status=status, message=raw.get("message", ""),
        hint=test.hint, output=raw.get("output", ""), seconds=raw.get("seconds", 0.0), visibility=test.visibility,
    )


def run_jobs(jobs: list[Job], tests: dict[str, GradedTest], workers: int = 1,
             timeout: float | None = None) -> dict[tuple[str, str], dict]:
    """Raw results {(job key, test id): {"status", "message", "output", "seconds"}} for every test of every job."""
    groups: list[list[Job]] = [[] for _ in range(max(1, min(workers, len(jobs))))]
    for i, job in enumerate(sorted(jobs, key=lambda j: -len(j.tests))):  # spread the big jobs over the groups
        groups[i % len(groups)].append(job)
    results: dict[tuple[str, str], dict] = {}
    threads = [threading.Thread(target=_supervise, args=(g, tests, timeout, results)) for g in groups if g]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MKL_NUM_THREADS", "1")
    return env


def _kill(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)  # the child runs in its own session: this ends it and anything it started
    proc.wait()


def _supervise(jobs: list[Job], tests: dict[str, GradedTest], timeout: float | None,
               results: dict[tuple[str, str], dict]) -> None:
    pending = {job.key: list(job.tests) for job in jobs}
    submissions = {job.key: job.submission for job in jobs}
    while any(pending.values()):
        with tempfile.TemporaryDirectory(prefix="autograder-") as tmp:
            spec_path, events_path, log_path = (Path(tmp) / n for n in ("jobs.json", "events.jsonl", "child.log"))
            todo = [{"key": k, "submission": str(submissions[k]), "tests": t} for k, t in pending.items() if t]
            spec = {"timeout": timeout, "jobs": todo}
            spec_path.write_text(json.dumps(spec))
            events_path.touch()
            with open(log_path, "wb") as log:
                proc = subprocess.Popen([sys.executable, "-m", "autograder.worker", str(spec_path), str(events_path)],
                                        cwd=tmp, env=_child_env(), stdout=log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True)
                inflight, why = _watch(proc, events_path, pending, results)
            if why is None:
                continue  # the child finished normally (every test reported)
            log_tail = log_path.read_text(errors="replace")[-1500:].strip()
            if inflight is None:  # died or stalled outside any test: nothing to blame, fail what is left
                for key, left in pending.items():
                    for test_id in left:
                        results[(key, test_id)] = {"status": "failed", "message": f"grader error: {why}" + (
                            f"\n{log_tail}" if log_tail else ""), "output": "", "seconds": 0.0}
                    left.clear()
                break
            key, test_id, limit = inflight
            if test_id.startswith("import:"):  # the exercise's module never finished importing
                exercise = test_id.split(":", 1)[1]
                blamed = [t for t in pending[key] if tests[t].exercise == exercise]
                text = f"could not import {EXERCISES[exercise]}.py: {why}"
            else:
                blamed, text = [test_id], why
            if "died" in why and log_tail:
                text += f"\nlast lines the process wrote:\n{log_tail}"
            for t in blamed:
                results[(key, t)] = {"status": "failed", "message": text, "output": "", "seconds": limit}
                pending[key].remove(t)


def _watch(proc: subprocess.Popen, events_path: Path, pending: dict[str, list[str]],
           results: dict[tuple[str, str], dict]) -> tuple[tuple | None, str | None]:
    """Follow the child's events until it exits or must be killed. Returns (the test in flight, why it stopped)."""
    inflight: tuple | None = None
    started_at = time.monotonic()
    position, partial = 0, ""
    while True:
        exited = proc.poll() is not None
        with open(events_path) as f:
            f.seek(position)
            chunk = f.read()
            position = f.tell()
        lines = (partial + chunk).split("\n")
        partial = lines.pop()  # an incomplete last line waits for the next read
        for line in lines:
            if not line.strip():
                continue
            event = json.loads(line)
            if event["event"] == "start":
                inflight = (event["key"], event["test"], float(event["limit"]))
                started_at = time.monotonic()
            elif event["event"] == "result":
                key, test_id = event["key"], event["test"]
                results[(key, test_id)] = {k: event[k] for k in ("status", "message", "output", "seconds")}
                if test_id in pending[key]:
                    pending[key].remove(test_id)
                inflight = None
                started_at = time.monotonic()
        if not any(pending.values()):  # every test has reported: the child has nothing left to do
            if not exited:
                _kill(proc)
            return None, None
        if exited:
            code = proc.returncode
            how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            return inflight, (f"the grading process died while this test ran ({how}): os._exit, a crash inside "
                              "a C extension, or running out of memory?")
        now = time.monotonic()
        if inflight is not None and now - started_at > inflight[2] + GRACE:
            _kill(proc)
            return inflight, (f"time limit: the test did not finish within {inflight[2]:g} s and had to be "
                              "stopped from outside (an infinite loop that ignores the time limit?)")
        if inflight is None and now - started_at > STARTUP_LIMIT:
            _kill(proc)
            return None, f"the grading process sent nothing for {STARTUP_LIMIT:g} s"
        time.sleep(0.02)
