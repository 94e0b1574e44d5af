"""The grading process: `python -m autograder.worker JOBS.json EVENTS.jsonl`, started by autograder.runner.

JOBS.json: {"jobs": [{"key": ..., "submission": DIR, "tests": [test ids]}], "timeout": seconds or null}.
For each job it loads the submission fresh, imports each exercise module once (under a time limit), runs the tests
one by one with a per-test time limit (SIGALRM) and stdout/stderr captured, and appends one JSON line per event to
EVENTS.jsonl: {"event": "start", ...} before a test (or an import) and {"event": "result", ...} after it. The parent
watches those lines: if this process hangs or dies, it knows which test was running.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import signal
import sys
import time
import traceback
from pathlib import Path

sys.dont_write_bytecode = True  # never leave __pycache__ in a student's folder

import numpy as np  # noqa: E402
import torch  # noqa: E402

from autograder.loader import Submission  # noqa: E402
from autograder.registry import EXERCISES, GradedTest, load_tests  # noqa: E402

IMPORT_TIMEOUT = 30.0
MAX_OUTPUT = 4000  # characters of captured printing kept per test


class TimeLimitExceeded(BaseException):
    """Raised by the alarm; a BaseException so that a student's `except Exception` does not swallow it."""


@contextlib.contextmanager
def time_limit(seconds: float):
    if not hasattr(signal, "setitimer"):  # no SIGALRM (Windows): only the parent's watchdog applies
        yield
        return

    def on_alarm(signum, frame):
        raise TimeLimitExceeded()

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _not_implemented(exc: BaseException) -> NotImplementedError | None:
    """The NotImplementedError behind exc (itself, its cause or its context), if there is one."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, NotImplementedError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _where(exc: BaseException, submission: Submission) -> str:
    """' (in ex02_replay_buffer.py, line 57, in sample: `code`)' for the last traceback frame in student code."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if submission.owns(f.filename)]
    if isinstance(exc, SyntaxError) and exc.filename and submission.owns(exc.filename):
        return f" (in {Path(exc.filename).name}, line {exc.lineno})"
    if not frames:
        return ""
    f = frames[-1]
    code = f": `{f.line.strip()}`" if f.line else ""
    return f" (in {Path(f.filename).name}, line {f.lineno}, in {f.name}{code})"


def describe(exc: BaseException, submission: Submission, limit: float) -> tuple[str, str]:
    """(status, message) for an exception that ended a test."""
    if isinstance(exc, TimeLimitExceeded):
        return "failed", (f"time limit: the test did not finish within {limit:g} s{_where(exc, submission)}. "
                          "Is there an infinite loop, or a loop that never reaches its end condition?")
    nie = _not_implemented(exc)
    if nie is not None:
        return "not_attempted", f"not attempted yet ({nie})" if str(nie) else "not attempted yet"
    if isinstance(exc, AssertionError):
        where = _where(exc, submission)
        if where:  # an assert in the student's own code
            return "failed", f"an assert in your code failed{where}" + (f": {exc}" if str(exc) else "")
        return "failed", str(exc) or "assertion failed"
    return "failed", f"{type(exc).__name__}: {exc}{_where(exc, submission)}"


def _reset_global_state() -> None:
    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    torch.set_grad_enabled(True)


def _capture(buffer: io.StringIO) -> str:
    text = buffer.getvalue()
    return text if len(text) <= MAX_OUTPUT else text[:MAX_OUTPUT] + f"\n... ({len(text) - MAX_OUTPUT} more characters)"


def import_exercise(submission: Submission, module: str) -> tuple[object | None, str, str, str]:
    """(module or None, status, message, output) of importing one exercise module under a time limit."""
    if not submission.has(module):
        return None, "failed", f"{module}.py is missing from the submission folder {submission.directory}", ""
    out = io.StringIO()
    try:
        with time_limit(IMPORT_TIMEOUT), contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            return submission.import_module(module), "passed", "", _capture(out)
    except BaseException as exc:  # noqa: BLE001  (anything a student's module does at import time)
        status, message = describe(exc, submission, IMPORT_TIMEOUT)
        if status == "failed":
            message = f"could not import {module}.py: {message}"
        return None, status, message, _capture(out)


def run_test(test: GradedTest, module, submission: Submission, limit: float) -> dict:
    _reset_global_state()
    out = io.StringIO()
    status, message = "passed", ""
    started = time.perf_counter()
    try:
        with time_limit(limit), contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            test.func(module)
    except BaseException as exc:  # noqa: BLE001  (a student's error of any kind fails this test only)
        status, message = describe(exc, submission, limit)
    return {"status": status, "message": message, "output": _capture(out),
            "seconds": round(time.perf_counter() - started, 3)}


def main(argv: list[str]) -> int:
    jobs_path, events_path = argv
    spec = json.loads(Path(jobs_path).read_text())
    timeout = spec.get("timeout")
    tests = load_tests()
    torch.set_num_threads(1)  # tiny networks: one thread is fastest, and results do not depend on the core count
    with open(events_path, "a", buffering=1) as events:

        def emit(**event) -> None:
            events.write(json.dumps(event) + "\n")
            events.flush()

        for job in spec["jobs"]:
            submission = Submission(job["submission"])
            modules: dict[str, tuple] = {}
            for test_id in job["tests"]:
                test = tests[test_id]
                if test.exercise not in modules:
                    emit(event="start", key=job["key"], test=f"import:{test.exercise}", limit=IMPORT_TIMEOUT)
                    modules[test.exercise] = import_exercise(submission, EXERCISES[test.exercise])
                module, status, message, output = modules[test.exercise]
                limit = float(timeout or test.timeout)
                emit(event="start", key=job["key"], test=test_id, limit=limit)
                if module is None:
                    result = {"status": status, "message": message, "output": output, "seconds": 0.0}
                else:
                    result = run_test(test, module, submission, limit)
                emit(event="result", key=job["key"], test=test_id, **result)
            submission.unload()
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # do not wait for threads or atexit handlers a student's code may have left behind
