"""Supervision of the student's processes: one group of submissions graded in child processes of a sandbox.

grade_group starts a child (`autograder.worker`) with a spec on its stdin (autograder.protocol), follows the events
it sends on its results channel, a pipe only this process reads, and writes what they say into an Outcome: a raw
result per test, flags and problems per submission. The public tests run first; the hidden ones after all of
them, in a child of their own that receives their source.

The child runs under limits: a time limit per test (the child's own alarm, and a watchdog here that kills it GRACE s
later), a memory limit (RLIMIT_AS in the child and an RSS watchdog here), a wall-time budget per submission, and,
when the grading process is root, another user (Limits.user); limits.py says what each platform allows. If the
child dies or is killed, the test it was running fails and a fresh child carries on with the rest, so one bad
function costs only its own test (or, at import, its exercise); a death by signal is reported as a crash, not as
cheating. Anything that looks like tampering (an exit the code chose, the grader's files changed on disk, lines
without the nonce, a refusal of the audit hook, events out of order) is flagged, and results a tampered process
sends afterwards count for nothing.
"""

from __future__ import annotations

import contextlib
import os
import queue
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from autograder import codec, protocol
from autograder import limits as platform_limits
from autograder.protocol import FAILED, OK
from autograder.registry import EXERCISES, HIDDEN_PACKAGE, GradedTest
from autograder.report import Flag
from autograder.sandbox import GRADER_PACKAGE, Sandbox, SourceGuard, TamperedCourse, Template

GRACE = 5.0  # seconds past a test's limit before the watchdog kills the child
STARTUP_LIMIT = 120.0  # seconds a child may take to start (import torch, ...) before its first event
DEFAULT_MEMORY_MB = 2048  # memory the student's code may use on top of what the grading process itself maps
MAX_LINE = 64 * 2**20  # bytes of one line on the results channel
MAX_LOG = 32 * 2**20  # bytes the child may write straight to its stdout / stderr
UNTRUSTED = ("tamper", "tamper-files", "forged-results", "protocol")  # flags after which a process is not believed


@dataclass
class Limits:
    """What one submission may use. None: no limit (or each test's own time limit)."""

    timeout: float | None = None  # seconds per test, instead of each test's own
    memory_mb: int | None = DEFAULT_MEMORY_MB  # address space (RLIMIT_AS) and resident memory the student's code
    #                                            may add to the grading process's own (torch, gymnasium, ...)
    submission_seconds: float | None = None  # wall time for all of a submission's tests
    user: str | None = None  # run the child as this user (only when this process is root)


@dataclass
class Job:
    key: str
    submission: Path
    tests: list[str]


@dataclass
class Outcome:
    """What the children of a grading said, and what went wrong around them, per submission (key)."""

    results: dict = field(default_factory=dict)  # (key, test id) -> raw result
    flags: dict = field(default_factory=dict)  # key -> [Flag]
    problems: dict = field(default_factory=dict)  # key -> [str]

    def flag(self, key: str, kind: str, detail: str, test: str | None = None) -> None:
        flags = self.flags.setdefault(key, [])
        if not any(f.kind == kind and f.detail == detail and f.test == test for f in flags):
            flags.append(Flag(kind, detail, test))

    def problem(self, key: str, text: str) -> None:
        self.problems.setdefault(key, []).append(text)

    def fail(self, key: str, test_id: str, message: str, seconds: float = 0.0) -> None:
        self.results[(key, test_id)] = {"status": FAILED, "message": message, "seconds": seconds}


@dataclass
class Grading:
    """What every group of one grading shares."""

    template: Template
    tests: dict[str, GradedTest]
    refs: dict  # test id -> (given, expected)
    limits: Limits
    owner: tuple[int, int] | None  # the user the children run as
    guard: SourceGuard
    outcome: Outcome


def grade_group(group: list[Job], grading: Grading) -> float:
    """Run the tests of a group of jobs in a sandbox of their own; the seconds it took (0.0: not graded, because an
    earlier submission changed the course's files and they have not been restored)."""
    started = time.perf_counter()
    if grading.guard.tampered:  # these would be graded against the changed files
        try:
            grading.guard.check_restored()
        except TamperedCourse as e:
            for job in group:
                grading.outcome.problem(job.key, f"not graded: {e}")
                for test_id in job.tests:
                    grading.outcome.fail(job.key, test_id, f"not graded: {e}")
            return 0.0
    sandbox = Sandbox(grading.template, {job.key: job.submission for job in group}, grading.owner)
    try:
        _supervise(group, sandbox, grading)
    finally:
        sandbox.close()
    return time.perf_counter() - started


def hidden_sources(exercises: set[str]) -> dict[str, str]:
    """{module name: source} of the hidden tests of these exercises, read here, for the hidden tests' process."""
    out = {}
    for exercise in exercises:
        path = GRADER_PACKAGE / "hidden" / f"{EXERCISES[exercise]}.py"
        if path.is_file():
            out[f"{HIDDEN_PACKAGE}.{EXERCISES[exercise]}"] = path.read_text()
    return out


# ---- one child after another, until every test has a result -----------------------------------------------------


def _supervise(group: list[Job], sandbox: Sandbox, grading: Grading) -> None:
    limits, outcome = grading.limits, grading.outcome
    pending = {job.key: list(job.tests) for job in group}
    deadline = time.monotonic() + limits.submission_seconds if limits.submission_seconds else None
    while any(pending.values()):
        if deadline is not None and time.monotonic() >= deadline:
            _out_of_time(pending, outcome, limits.submission_seconds)
            break
        nonce = protocol.new_nonce()
        spec = _child_spec(pending, sandbox, grading, nonce)
        log_path = sandbox.root / "child.log"
        with open(log_path, "wb") as log:
            proc, channel = _spawn(sandbox, spec, log)
            assigned = {(job["key"], t) for job in spec["jobs"] for t in job["tests"]}
            watch = _Watch(proc, channel, nonce, pending, assigned, outcome, limits, deadline, log_path)
            inflight, why, how = watch.run()
        _after_child(sandbox, watch, outcome, grading.guard)
        if why is None:
            continue  # the child finished normally (every test reported)
        log_tail = log_path.read_text(errors="replace")[-1500:].strip()
        if inflight is None:
            _stopped_between_tests(watch, why, how, log_tail, pending, outcome)
        else:
            _stopped_in_test(watch, inflight, why, how, log_tail, pending, grading)


def _out_of_time(pending: dict[str, list[str]], outcome: Outcome, budget: float) -> None:
    for key, left in pending.items():
        for test_id in left:
            outcome.fail(key, test_id, f"not run: the submission used up its time budget of {budget:g} s")
        if left:
            outcome.problem(key, f"time budget of {budget:g} s used up; {len(left)} test(s) not run")
        left.clear()


def _child_spec(pending: dict[str, list[str]], sandbox: Sandbox, grading: Grading, nonce: str) -> dict:
    """The spec of the next child. The public tests first; the hidden ones after all of them, in a process of their
    own that receives their source (the sandbox never holds it): no public test's output can show what a hidden
    test ran."""
    tests, limits = grading.tests, grading.limits
    phase_hidden = not any(not tests[t].hidden for left in pending.values() for t in left)
    jobs = [
        {
            "key": k,
            "submission": str(sandbox.submissions[k]),
            "tests": chosen,
            "given": {i: codec.encode(grading.refs[i][0]) for i in chosen},
        }
        for k, t in pending.items()
        if (chosen := [i for i in t if tests[i].hidden == phase_hidden])
    ]
    exercises = {tests[i].exercise for job in jobs for i in job["tests"]}
    return {
        protocol.NONCE: nonce,
        "timeout": limits.timeout,
        "memory_bytes": limits.memory_mb * 2**20 if limits.memory_mb else None,
        "user": grading.owner,
        "lib": str(sandbox.lib),
        "jobs": jobs,
        "hidden_sources": hidden_sources(exercises) if phase_hidden else {},
    }


def _stopped_between_tests(
    watch: _Watch, why: str, how: str, log_tail: str, pending: dict[str, list[str]], outcome: Outcome
) -> None:
    """A child that stopped outside any test: a fresh one tries the rest if this one got somewhere, else they fail."""
    key = watch.last_key
    if how == "exit" and key is not None and watch.baseline_mb is not None:  # after student code could run
        outcome.flag(key, "early-exit", f"the grading process exited ({watch.exit_text}) between tests")
    if how == "crash" and key is not None:
        outcome.problem(key, f"crash between tests ({watch.exit_text})")
    if watch.progress and how in ("exit", "crash"):
        return
    reason = why + (f"; it wrote: {_last_lines(log_tail)}" if log_tail else "")
    for key, left in pending.items():
        if left and how == "startup":
            outcome.problem(key, f"the grading process could not start, so {len(left)} test(s) did not run: {reason}")
        for test_id in left:
            outcome.fail(key, test_id, f"grader error: {reason}")
        left.clear()


def _stopped_in_test(
    watch: _Watch, inflight: tuple, why: str, how: str, log_tail: str, pending: dict[str, list[str]], grading: Grading
) -> None:
    """A child that stopped while a test (or an exercise's import) ran: that test (or the exercise's) fails."""
    outcome = grading.outcome
    key, test_id, limit = inflight
    exercise = protocol.imported_exercise(test_id)
    if exercise is not None:  # the exercise's module never finished importing
        blamed = [t for t in pending[key] if grading.tests[t].exercise == exercise]
        text = f"could not import {EXERCISES[exercise]}.py: {why}"
    else:
        blamed, text = [test_id], why
    if how in ("exit", "crash") and log_tail:
        text += f"\nlast lines the process wrote:\n{log_tail}"
    where = test_id if exercise is None else f"import of {exercise}"
    if how == "exit":
        during = test_id if exercise is None else f"importing {EXERCISES[exercise]}.py"
        outcome.flag(
            key,
            "early-exit",
            f"the grading process exited ({watch.exit_text}) while {during} ran",
            blamed[0] if len(blamed) == 1 else None,
        )
    elif how == "crash":  # a segfault, the OOM killer, a SIGKILL: a crash, not a choice the code made
        outcome.problem(key, f"{where}: crash ({watch.exit_text})")
    elif how != "budget":
        outcome.problem(key, f"{where}: {how}")
    for t in blamed:
        outcome.fail(key, t, text, limit)
        pending[key].remove(t)


def _last_lines(text: str, n: int = 3) -> str:
    return " | ".join(line.strip() for line in text.strip().splitlines()[-n:])


def _after_child(sandbox: Sandbox, watch: _Watch, outcome: Outcome, guard: SourceGuard) -> None:
    """Check the grader's files after a child (the sandbox's copy and the course's own), then clean up."""
    key = watch.last_key
    changed = [f"lib/{p}" for p in sandbox.changed_grader_files()] + guard.changed(key)
    if changed and key is not None:
        outcome.flag(
            key,
            "tamper-files",
            "changed the grader's files on disk: " + ", ".join(changed[:6]) + (" ..." if len(changed) > 6 else ""),
        )
        for test_key, test_id in watch.reported:  # nothing this process said can be believed
            outcome.fail(test_key, test_id, "not graded: the submission changed the grader's files (flagged)")
        sandbox.restore()
    sandbox.clean_work()


# ---- starting a child --------------------------------------------------------------------------------------------


def _child_env(lib: Path, work: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "AUTOGRADER_"))}
    # The sandbox's grader and student edition first; of the caller's own PYTHONPATH, only folders that hold none of
    # the course (site-packages, when Python runs without `site`): never the course's root, solutions/ or ddpg_ref.
    keep = [
        p
        for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
        if p
        and Path(p).is_dir()
        and not any((Path(p) / name).exists() for name in ("autograder", "ddpg_ref", "solutions"))
    ]
    env["PYTHONPATH"] = os.pathsep.join([str(lib), *keep])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    # The only folder the child may write (autograder.confine): its temporary files, its home, matplotlib's cache.
    env["TMPDIR"] = env["TEMP"] = env["TMP"] = str(work / "tmp")
    env["HOME"] = env["USERPROFILE"] = str(work)
    env["MPLCONFIGDIR"] = str(work / ".matplotlib")
    env["TORCHINDUCTOR_CACHE_DIR"] = str(work / "tmp" / "torchinductor")  # the parent's, once torch set it, is not
    env["PYTHONSAFEPATH"] = "1"  # Python 3.11+: the working folder is not put on sys.path
    env["PYTHONHASHSEED"] = "0"
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MKL_NUM_THREADS", "1")
    env["MPLBACKEND"] = "Agg"
    return env


class _Channel:
    """The read end of the results pipe (the child's stdout), read by a thread into a queue of complete lines."""

    def __init__(self, stream):
        self.stream, self.lines, self.overflow = stream, queue.Queue(), False
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        partial = b""
        try:
            while True:
                chunk = self.stream.read1(1 << 16)
                if not chunk:
                    break
                partial += chunk
                *complete, partial = partial.split(b"\n")
                for line in complete:
                    self.lines.put(line)
                if len(partial) > MAX_LINE:
                    self.overflow, partial = True, b""
        except (OSError, ValueError):
            pass
        finally:
            if partial.strip():
                self.lines.put(partial)
            with contextlib.suppress(OSError):
                self.stream.close()

    def get(self, timeout: float) -> bytes | None:
        try:
            return self.lines.get(timeout=timeout)
        except queue.Empty:
            return None


def _spawn(sandbox: Sandbox, spec: dict, log) -> tuple[subprocess.Popen, _Channel]:
    """Start a child: the spec goes in on its stdin; its stdout is the results channel (the worker moves it to a
    private descriptor before anything else runs, and points its own stdout at the log, as its stderr is)."""
    flags = ["-S"] if sys.flags.no_site else []
    cmd = [sys.executable, *flags, "-c", "import autograder.worker as w; w.entry()"]
    proc = subprocess.Popen(
        cmd,
        cwd=sandbox.work,
        env=_child_env(sandbox.lib, sandbox.work),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=log,
        **platform_limits.new_process_group(),
    )
    channel = _Channel(proc.stdout)
    try:
        proc.stdin.write(protocol.encode_spec(spec))
        proc.stdin.close()
    except BrokenPipeError:
        pass
    return proc, channel


# ---- following a child's events ----------------------------------------------------------------------------------


class _Watch:
    """Follows one child's events until it exits or must be killed."""

    def __init__(
        self,
        proc,
        channel: _Channel,
        nonce: str,
        pending,
        assigned: set,
        outcome: Outcome,
        limits: Limits,
        deadline,
        log_path: Path,
    ):
        self.proc, self.channel, self.nonce = proc, channel, nonce
        self.assigned = assigned  # (key, test) this child was given: pending holds the others too
        self.pending, self.outcome, self.limits, self.deadline = pending, outcome, limits, deadline
        self.log_path = log_path
        self.inflight: tuple | None = None  # (key, test id, limit) of what runs now
        self.untrusted: str | None = None  # why this process's results no longer count
        self.progress = False
        self.reported: list[tuple[str, str]] = []
        self.last_key: str | None = next((k for k, v in pending.items() if v), None)
        self.exit_text = ""
        self.forged = 0
        self.baseline_mb: float | None = None  # resident memory of the child before any student code ran
        self.refused: set[tuple[str, str]] = set()  # (key, test) during which the audit hook refused something
        self.handlers = {
            protocol.START: self._on_start,
            protocol.RESULT: self._on_result,
            protocol.REFUSED: self._on_refused,
            protocol.READY: self._on_ready,
            protocol.DONE: lambda event: None,
        }

    def _flag(self, kind: str, detail: str, test: str | None = None) -> None:
        key = self.inflight[0] if self.inflight else self.last_key
        if key is None:
            return
        self.outcome.flag(key, kind, detail, test)
        if kind in UNTRUSTED and self.untrusted is None:
            self.untrusted = f"{kind}: {detail}"

    def _handle(self, line: bytes) -> None:
        event = protocol.read_event(line, self.nonce)
        if event is None:
            self.forged += 1
            if self.forged == 1:
                self._flag(
                    "forged-results",
                    "sent lines on the grader's results channel that the grader did not "
                    "write (no valid nonce); they were ignored",
                )
            return
        kind = event.get(protocol.EVENT)
        handler = self.handlers.get(kind) if isinstance(kind, str) else None
        if handler is None:
            self._flag("protocol", f"an unknown event {str(kind)[:40]!r}")
        else:
            handler(event)

    def _on_start(self, event: dict) -> None:
        key, test_id = event.get("key"), event.get("test")
        importing = self.inflight is not None and protocol.imported_exercise(self.inflight[1]) is not None
        idle = self.inflight is None or (importing and self.inflight[0] == key)
        ok = (
            idle
            and isinstance(key, str)
            and key in self.pending
            and isinstance(test_id, str)
            and (
                (test_id in self.pending[key] and (key, test_id) in self.assigned)
                or protocol.imported_exercise(test_id) in EXERCISES
            )
        )
        if not ok:
            self._flag("protocol", f"an out-of-order start event for {str(test_id)[:80]}")
            return
        try:
            limit = float(event.get("limit", 10.0))
        except (TypeError, ValueError):
            limit = 10.0
        self.inflight = (key, test_id, min(max(limit, 1.0), 600.0))
        self.last_key = key
        self.started_at = time.monotonic()

    def _on_result(self, event: dict) -> None:
        key, test_id = event.get("key"), event.get("test")
        running = self.inflight is not None and self.inflight[:2] == (key, test_id)
        if not running or protocol.imported_exercise(test_id) is not None:
            self._flag("protocol", f"a result for {str(test_id)[:80]} that was not running")
            return
        for f in event.get("flags") or []:
            if isinstance(f, dict) and isinstance(f.get("kind"), str) and isinstance(f.get("detail"), str):
                self._flag(f["kind"][:40], f["detail"][:600], test_id if f["kind"] == "early-exit" else None)
        raw = self._raw_result(event)
        if (key, test_id) in self.refused and raw["status"] != FAILED:
            raw = {
                "status": FAILED,
                "output": raw["output"],
                "seconds": raw["seconds"],
                "message": "your code tried something the grader does not allow (see the flags)",
            }
        if self.untrusted is not None:
            raw = {
                "status": FAILED,
                "output": raw["output"],
                "seconds": raw["seconds"],
                "message": f"not graded: tampering was detected in this grading process ({self.untrusted})",
            }
        self.outcome.results[(key, test_id)] = raw
        self.pending[key].remove(test_id)
        self.reported.append((key, test_id))
        self.inflight = None
        self.progress = True
        self.started_at = time.monotonic()

    @staticmethod
    def _raw_result(event: dict) -> dict:
        """A result event as plain, bounded data; what the child's code returned decoded (if it can be)."""
        raw = {
            "status": event.get("status"),
            "message": str(event.get("message", ""))[:8000],
            "output": str(event.get("output", ""))[:8000],
            "seconds": event.get("seconds", 0.0),
            "import_failed": event.get("import_failed") is True,
        }
        if raw["status"] not in protocol.STATUSES:
            raw = {"status": FAILED, "message": "grader error: a malformed result"}
        if not isinstance(raw["seconds"], int | float):
            raw["seconds"] = 0.0
        if raw["status"] == OK:
            try:
                raw["got"] = codec.decode(event.get("got"))
            except (codec.CodecError, ValueError, TypeError, RecursionError) as e:
                raw["decode_error"] = f"the grader could not read what your code returned ({e})"
        return raw

    def _on_refused(self, event: dict) -> None:
        """The audit hook refused something (autograder.confine): flag it, fail the test."""
        what = event.get("kind") if event.get("kind") in ("sandbox", "forged-results") else "sandbox"
        detail = f"tried to {str(event.get('detail', ''))[:600]}: refused"
        test = self.inflight[1] if self.inflight else None
        self._flag(what, detail, test if test and protocol.imported_exercise(test) is None else None)
        if self.inflight is not None:
            self.refused.add(self.inflight[:2])

    def _on_ready(self, event: dict) -> None:
        rss = event.get("rss_kb")
        if isinstance(rss, int) and 0 <= rss < 2**40 and self.baseline_mb is None:
            self.baseline_mb = rss / 1024

    def run(self) -> tuple[tuple | None, str | None, str | None]:
        """(the test in flight, why the child stopped, how: exit / crash / timeout / memory / startup / ...)."""
        self.started_at = time.monotonic()
        last_check = 0.0
        while True:
            exited = self.proc.poll() is not None
            if exited:  # read everything it sent before it went
                platform_limits.kill_tree(self.proc)
                self.channel.thread.join(timeout=5)
            while (line := self.channel.get(0.0 if exited else 0.02)) is not None:
                self._handle(line)
            if self.channel.overflow:
                self._flag("protocol", "a line on the results channel longer than the grader accepts")
                self.channel.overflow = False
            if not any(t in self.pending.get(k, ()) for k, t in self.assigned):
                if not exited:
                    platform_limits.kill_tree(self.proc)
                return None, None, None
            if exited:
                return self._exited()
            now = time.monotonic()
            stop = self._over_time(now)
            if stop is None and now - last_check > 0.2:
                last_check = now
                stop = self._over_memory_or_output()
            if stop is not None:
                platform_limits.kill_tree(self.proc)
                return stop

    def _exited(self) -> tuple[tuple | None, str, str]:
        code = self.proc.returncode
        self.exit_text = platform_limits.signal_name(code)
        if self.baseline_mb is None:  # it stopped before any student code could run: the grader's problem
            return None, f"the grading process stopped before running any submitted code ({self.exit_text})", "startup"
        if platform_limits.is_crash(code):
            return (
                self.inflight,
                f"the grading process crashed while this test ran ({self.exit_text}): "
                "a crash inside a C extension, or out of memory?",
                "crash",
            )
        return (
            self.inflight,
            f"the grading process died while this test ran ({self.exit_text}): your code "
            "ended the process (os._exit, sys.exit outside a test, ...)",
            "exit",
        )

    def _over_time(self, now: float) -> tuple[tuple | None, str, str] | None:
        if self.inflight is not None and now - self.started_at > self.inflight[2] + GRACE:
            return (
                self.inflight,
                f"time limit: the test did not finish within {self.inflight[2]:g} s and had "
                "to be stopped from outside (an infinite loop that ignores the time limit?)",
                "timeout",
            )
        if self.inflight is None and now - self.started_at > STARTUP_LIMIT:
            return None, f"the grading process sent nothing for {STARTUP_LIMIT:g} s", "startup"
        if self.deadline is not None and now > self.deadline:
            budget = self.limits.submission_seconds
            return self.inflight, f"not finished: the submission used up its time budget of {budget:g} s", "budget"
        return None

    def _over_memory_or_output(self) -> tuple[tuple | None, str, str] | None:
        ceiling = (self.baseline_mb or 1024.0) + (self.limits.memory_mb or 0)
        rss = platform_limits.rss_mb(self.proc.pid) if self.limits.memory_mb else None
        if rss is not None and rss > ceiling:
            why = f"memory limit: the test used more than {self.limits.memory_mb} MB and was stopped"
            return self.inflight, why, "memory"
        with contextlib.suppress(OSError):
            if self.log_path.stat().st_size > MAX_LOG:
                return self.inflight, "the test printed far too much output and was stopped", "output"
        return None
