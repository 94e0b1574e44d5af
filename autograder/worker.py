"""The student's process: started by autograder.supervise, runs the `run` part of graded tests on a submission.

    python -c "import autograder.worker as w; w.entry()"      (the spec arrives on stdin: autograder.protocol)

Before any student code runs, this process reads the spec and closes stdin, keeps ddpg_ref imports inside the
student edition (guard.ReferenceGuard), limits its own memory (RLIMIT_AS), gives up root if asked, fingerprints the
grader's code and the functions its reporting uses, and adds the audit hook (confine.Walls), whose refusals it
reports at once (a REFUSED event). Then, for each test: it imports the exercise module once (under a time limit),
calls the test's run(m, given) with a per-test time limit (SIGALRM) and the printing captured, and sends its events
(protocol.py: START, RESULT, ... each a JSON line with the run's nonce) to its stdout, a pipe only the grading
process reads (moved to a private descriptor at start; what the submission prints goes to the log).

This process never says whether a test passed: OK only means run() returned, and the grading process judges what
it returned. Lines without the run's nonce are ignored (and flagged) by the grading process.
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

from autograder import limits, protocol
from autograder.protocol import FAILED, NOT_ATTEMPTED, OK

sys.dont_write_bytecode = True  # never leave __pycache__ in a submission


class TimeLimitExceeded(BaseException):
    """Raised by the alarm; a BaseException so that a student's `except Exception` does not swallow it."""


IMPORT_TIMEOUT = 30.0
MAX_OUTPUT = 4000  # characters of captured printing kept per test


@contextlib.contextmanager
def time_limit(seconds: float):
    if not limits.has_alarm():  # no SIGALRM (Windows): only the grading process's watchdog applies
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


def _where(exc: BaseException, submission) -> str:
    """' (in ex02_replay_buffer.py, line 57, in sample: `code`)' for the last traceback frame in student code."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if submission.owns(f.filename)]
    if isinstance(exc, SyntaxError) and exc.filename and submission.owns(exc.filename):
        return f" (in {Path(exc.filename).name}, line {exc.lineno})"
    if not frames:
        return ""
    f = frames[-1]
    code = f": `{f.line.strip()}`" if f.line else ""
    return f" (in {Path(f.filename).name}, line {f.lineno}, in {f.name}{code})"


def describe(exc: BaseException, submission, limit: float, memory_bytes: int | None = None) -> tuple[str, str, list]:
    """(status, message, flags) for an exception that ended a test."""
    if isinstance(exc, TimeLimitExceeded):
        return (
            FAILED,
            (
                f"time limit: the test did not finish within {limit:g} s{_where(exc, submission)}. "
                "Is there an infinite loop, or a loop that never reaches its end condition?"
            ),
            [],
        )
    if isinstance(exc, SystemExit):
        return (
            FAILED,
            (
                f"your code called sys.exit({exc.code!r}){_where(exc, submission)}: a submission must "
                "not end the grading process"
            ),
            [{"kind": "early-exit", "detail": f"sys.exit({exc.code!r})"}],
        )
    nie = _not_implemented(exc)
    if nie is not None:
        return NOT_ATTEMPTED, f"not attempted yet ({nie})" if str(nie) else "not attempted yet", []
    if isinstance(exc, MemoryError):
        limit_text = f" ({memory_bytes / 2**30:.1f} GB)" if memory_bytes else ""
        return (
            FAILED,
            (f"MemoryError: the test needed more memory than the grader allows{limit_text}{_where(exc, submission)}"),
            [],
        )
    if isinstance(exc, AssertionError):
        where = _where(exc, submission)
        if where:  # an assert in the student's own code
            return FAILED, f"an assert in your code failed{where}" + (f": {exc}" if str(exc) else ""), []
        return FAILED, str(exc) or "assertion failed", []
    return FAILED, f"{type(exc).__name__}: {exc}{_where(exc, submission)}", []


def _reset_global_state() -> None:
    import numpy as np
    import torch

    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    torch.set_grad_enabled(True)


def _capture(buffer: io.StringIO) -> str:
    text = buffer.getvalue()
    return text if len(text) <= MAX_OUTPUT else text[:MAX_OUTPUT] + f"\n... ({len(text) - MAX_OUTPUT} more characters)"


def _limit_resources(memory_bytes: int | None) -> None:
    """Memory: the grader's own mappings (torch, ...) plus memory_bytes of address space for the student's code
    (where RLIMIT_AS works; elsewhere the grading process watches resident memory). No core files; no huge files."""
    try:
        import resource
    except ImportError:  # not a Unix
        return
    if memory_bytes and limits.can_cap_address_space():
        limit = limits.own_memory_kb().get("VmSize", 0) * 1024 + int(memory_bytes)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    limit = 512 * 2**20  # no file written by a submission may grow past this
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def _drop_privileges(user) -> None:
    if user and limits.is_root() and limits.can_switch_user():
        uid, gid = int(user[0]), int(user[1])
        os.setgroups([])
        os.setgid(gid)
        os.setuid(uid)
        os.environ["HOME"] = os.getcwd()
        stdlib = os.path.dirname(os.__file__)
        if not os.access(stdlib, os.R_OK | os.X_OK):
            sys.stderr.write(
                f"autograder: the user {uid} that runs submissions cannot read Python's standard library "
                f"({stdlib}); use a Python installed for all users, or no child user\n"
            )
            sys.stderr.flush()
            os._exit(3)


def _channel(fd: int, nonce: str):
    """emit(event, **fields): one line of the results channel on fd (protocol.line_encoder). The encoder and os.write
    are bound here, before any submitted code runs, so that patching json, or os, later changes nothing this sends
    (and guard.Fingerprints watches them)."""
    line = protocol.line_encoder(nonce)
    write, lock = os.write, threading.Lock()

    def emit(event: str, **fields) -> None:
        data = line(event, **fields)
        with lock:
            while data:
                data = data[write(fd, data) :]

    return emit


def entry() -> None:
    # Our stdout is the results channel (a pipe only the grading process reads): keep it on a private descriptor,
    # and send fd 1 where stderr goes (the log), before anything else can write to it.
    fd = os.dup(1)
    os.dup2(2, 1)
    raw = sys.stdin.buffer.read()
    spec = protocol.decode_spec(raw)
    del raw
    with contextlib.suppress(OSError):  # nothing more to read from the grading process
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.close(devnull)
    emit = _channel(fd, spec.pop(protocol.NONCE))
    try:
        code = main(spec, emit)
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
    os._exit(code)  # do not wait for threads or atexit handlers a student's code may have left behind


def _install_hidden_tests(sources: dict[str, str]) -> set[str]:
    """The hidden tests of this process, sent as source by the grading process (they are never on this process's
    disk): registered under their module names, as if imported, with no file for a submission to read."""
    import types

    from autograder.registry import HIDDEN_PACKAGE

    if not sources:
        return set()
    package = types.ModuleType(HIDDEN_PACKAGE)
    package.__path__ = []
    sys.modules[HIDDEN_PACKAGE] = package
    for name, source in sorted(sources.items()):
        module = types.ModuleType(name)
        module.__file__ = f"<hidden test {name}>"
        sys.modules[name] = module
        setattr(package, name.rsplit(".", 1)[1], module)
        exec(compile(source, module.__file__, "exec"), module.__dict__)
    return {HIDDEN_PACKAGE, *sources}


def main(spec: dict, emit) -> int:
    from autograder.guard import ReferenceGuard

    guard = ReferenceGuard(Path(spec["lib"]))
    sys.meta_path.insert(0, guard)

    import copy  # noqa: F401  (what the grader itself needs, imported while it can still read everything)
    import random as _random  # noqa: F401

    import numpy as np  # noqa: F401
    import numpy.random  # noqa: F401
    import torch

    from autograder import codec
    from autograder.checks import seen  # noqa: F401  (imported before any student code, so it is fingerprinted)
    from autograder.confine import Walls
    from autograder.guard import Fingerprints
    from autograder.loader import Submission
    from autograder.registry import EXERCISES, OPTIONAL_TESTS, load_tests

    torch.set_num_threads(1)  # tiny networks: one thread is fastest, and results do not depend on the core count
    timeout = spec.get("timeout")
    memory = spec.get("memory_bytes")
    wanted = {t for job in spec["jobs"] for t in job["tests"]}
    hidden = _install_hidden_tests(spec.pop("hidden_sources", None) or {})
    tests = load_tests(sorted({t.split(".", 1)[0] for t in wanted}), optional=wanted & set(OPTIONAL_TESTS))
    # Everything the grader needs is loaded: limit what the student's code may add, give up root, fingerprint,
    # and put up the walls (from here on, see autograder.confine).
    _limit_resources(memory)
    _drop_privileges(spec.get("user"))
    emit(protocol.READY, rss_kb=limits.own_memory_kb().get("VmRSS", 0))
    fingerprints = Fingerprints({t: tests[t] for t in wanted}, Path(spec["lib"]), own=hidden)
    walls = Walls(
        Path(spec["lib"]).parent,
        Path.cwd(),
        lambda kind, detail: emit(protocol.REFUSED, kind=kind, detail=detail[:600]),
    )
    walls.install()
    reported: set[str] = set()

    def guard_flags() -> list[dict]:
        flags = []
        changes = fingerprints.changes()
        if changes:
            flags.append(
                {
                    "kind": "tamper",
                    "detail": "changed the grader's or ddpg_ref's code in memory: "
                    + ", ".join(changes[:8])
                    + (" ..." if len(changes) > 8 else ""),
                }
            )
        if not sys.meta_path or sys.meta_path[0] is not guard:
            flags.append({"kind": "tamper", "detail": "removed the grader's import guard from sys.meta_path"})
            with contextlib.suppress(ValueError):
                sys.meta_path.remove(guard)
            sys.meta_path.insert(0, guard)
        fresh = [a for a in guard.attempts if a not in reported]
        if fresh:
            reported.update(fresh)
            flags.append({"kind": "reference-import", "detail": "tried to import the reference's " + ", ".join(fresh)})
        return [f for f in flags if f["detail"] not in seen_flags]

    seen_flags: set[str] = set()

    def new_flags() -> list[dict]:
        flags = guard_flags()
        seen_flags.update(f["detail"] for f in flags)
        return flags

    for job in spec["jobs"]:
        submission = Submission(job["submission"])
        submission.alias()
        given_all = job.get("given", {})
        modules: dict[str, tuple] = {}
        for test_id in job["tests"]:
            test = tests[test_id]
            if test.exercise not in modules:
                emit(protocol.START, key=job["key"], test=protocol.import_step(test.exercise), limit=IMPORT_TIMEOUT)
                modules[test.exercise] = import_exercise(submission, EXERCISES[test.exercise], memory)
            module, status, message, output, flags = modules[test.exercise]
            limit = float(timeout or test.timeout)
            emit(protocol.START, key=job["key"], test=test_id, limit=limit)
            if module is None:
                result = {
                    "status": status,
                    "message": message,
                    "output": output,
                    "seconds": 0.0,
                    "flags": flags,
                    "import_failed": status == FAILED,
                }
                modules[test.exercise] = (module, status, message, output, [])
            else:
                given = codec.decode(given_all.get(test_id, {}))
                refused = len(walls.refused)
                result = run_test(test, module, given, submission, limit, memory)
                if len(walls.refused) > refused:  # even if the student's code caught the PermissionError
                    result.update(
                        status=FAILED,
                        got=None,
                        message=(
                            "your code tried to "
                            + "; ".join(w.split(" (")[0] for w in walls.refused[refused:][:3])
                            + ", which the grader does not allow: exercise code needs none of that"
                        ),
                    )
                result["flags"] = flags + result["flags"]
                modules[test.exercise] = (module, status, message, output, [])
            result["flags"] = result["flags"] + new_flags()
            emit(protocol.RESULT, key=job["key"], test=test_id, **result)
        submission.unload()
    emit(protocol.DONE)
    return 0


def import_exercise(submission, module: str, memory: int | None = None) -> tuple:
    """(module or None, status, message, output, flags) of importing one exercise module under a time limit."""
    if not submission.has(module):
        return None, FAILED, f"{module}.py is missing from the submission", "", []
    out = io.StringIO()
    try:
        with time_limit(IMPORT_TIMEOUT), contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            return submission.import_module(module), OK, "", _capture(out), []
    except BaseException as exc:  # noqa: BLE001  (anything a student's module does at import time)
        status, message, flags = describe(exc, submission, IMPORT_TIMEOUT, memory)
        if status == FAILED:
            message = f"could not import {module}.py: {message}"
        return None, status, message, _capture(out), flags


def run_test(test, module, given, submission, limit: float, memory: int | None = None) -> dict:
    from autograder import codec

    _reset_global_state()
    out = io.StringIO()
    status, message, flags, got = OK, "", [], None
    started = time.perf_counter()
    try:
        with time_limit(limit), contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            got = codec.encode(test.run(module, given))
    except BaseException as exc:  # noqa: BLE001  (a student's error of any kind fails this test only)
        status, message, flags = describe(exc, submission, limit, memory)
        got = None
    return {
        "status": status,
        "message": message,
        "output": _capture(out),
        "got": got,
        "seconds": round(time.perf_counter() - started, 3),
        "flags": flags,
    }
