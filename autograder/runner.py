"""Grade submissions: reference values here, student code in child processes, verdicts here.

For every submission this grading process
1. computes the reference values of the selected tests (references.py: from ddpg_ref, or from fixtures), before
   any student code runs; the inputs go to the child, the expected values never do;
2. makes a private sandbox (sandbox.py): a copy of the submission, of the grader's code with its public tests and
   of the student edition of ddpg_ref, which the child may not change without being noticed;
3. starts a child (`autograder.worker`) that runs each test's `run` on the submission behind the walls of an audit
   hook (confine.py: no reading the course's files, no writing outside its working folder, no processes, no
   ctypes) and sends back plain data on a pipe only this process reads, each line carrying a random per-run nonce;
   the public tests first, then the hidden ones, in a child of their own that receives their source;
4. judges that data against the expected values, here: a test passes only if its judge says so.

The child runs under limits: a time limit per test (the child's own alarm, and a watchdog here that kills it GRACE s
later), a memory limit (RLIMIT_AS in the child and an RSS watchdog here), a wall-time budget per submission, and,
when this process is root, another user (Limits.user); limits.py says what each platform allows. If the child dies
or is killed, the test it was running fails and a fresh child carries on with the rest, so one bad function costs
only its own test (or, at import, its exercise); a death by signal is reported as a crash, not as cheating.
Anything that looks like tampering (an exit the code chose, the grader's code changed in memory or on disk, lines
without the nonce, a refusal of the audit hook) is flagged in the report, and results a tampered process sends
afterwards count for nothing.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import re
import secrets
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from autograder import codec
from autograder import limits as platform_limits
from autograder.references import MissingReference, references
from autograder.registry import EXERCISES, HIDDEN_PACKAGE, GradedTest, load_tests, resolve_exercises
from autograder.report import Flag, GradeReport, TestResult
from autograder.sandbox import GRADER_PACKAGE, Sandbox, SourceGuard, TamperedCourse, Template

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the folder that holds autograder/
GRACE = 5.0  # seconds past a test's limit before the watchdog kills the child
STARTUP_LIMIT = 120.0  # seconds a child may take to start (import torch, ...) before its first event
DEFAULT_MEMORY_MB = 2048  # memory the student's code may use on top of what the grading process itself maps
MAX_LINE = 64 * 2**20  # bytes of one line on the results channel
MAX_LOG = 32 * 2**20  # bytes the child may write straight to its stdout / stderr
UNTRUSTED = ("tamper", "tamper-files", "forged-results", "protocol")  # flags after which a process is not believed


class GraderError(Exception):
    """The grader cannot run as asked (bad submission folder, unknown exercise, missing fixtures)."""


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
class _Outcome:
    results: dict = field(default_factory=dict)  # (key, test id) -> raw result
    flags: dict = field(default_factory=dict)  # key -> [Flag]
    problems: dict = field(default_factory=dict)  # key -> [str]

    def flag(self, key: str, kind: str, detail: str, test: str | None = None) -> None:
        flags = self.flags.setdefault(key, [])
        if not any(f.kind == kind and f.detail == detail and f.test == test for f in flags):
            flags.append(Flag(kind, detail, test))

    def problem(self, key: str, text: str) -> None:
        self.problems.setdefault(key, []).append(text)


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
    outcome = _Outcome()
    for job in jobs:
        found = scan_source(job.submission)
        if found:
            outcome.flag(job.key, "suspicious-code", "; ".join(found[:6]) + (" ..." if len(found) > 6 else ""))
    template = Template()
    try:
        guard = SourceGuard([GRADER_PACKAGE, template.ddpg_ref_source])
    except TamperedCourse as e:
        template.close()
        raise GraderError(str(e)) from None
    try:
        started = time.perf_counter()
        groups = [[job] for job in jobs] if isolate else _spread(jobs, workers)
        reports: dict[str, GradeReport] = {}
        lock = threading.Lock()

        def finished(group: list[Job], seconds: float) -> None:
            for job in group:
                report = _report(job, tests, refs, outcome, seconds)
                with lock:
                    reports[job.key] = report
                if progress is not None:
                    progress(job.key, report)

        _run_groups(groups, workers, template, tests, refs, limits, owner, outcome, finished, guard)
        total = time.perf_counter() - started
        for report in reports.values():
            report.seconds = report.seconds or total
        return {key: reports[key] for key in submissions}
    finally:
        template.close()


def _spread(jobs: list[Job], workers: int) -> list[list[Job]]:
    groups: list[list[Job]] = [[] for _ in range(max(1, min(workers, len(jobs))))]
    for i, job in enumerate(sorted(jobs, key=lambda j: -len(j.tests))):  # spread the big jobs over the groups
        groups[i % len(groups)].append(job)
    return [g for g in groups if g]


def _run_groups(groups, workers, template, tests, refs, limits, owner, outcome, finished, guard) -> None:
    todo: queue.Queue = queue.Queue()
    for g in groups:
        todo.put(g)

    def slot() -> None:
        while True:
            try:
                group = todo.get_nowait()
            except queue.Empty:
                return
            started = time.perf_counter()
            if guard.tampered:  # an earlier submission changed the course's files: these would be graded wrongly
                try:
                    guard.check_restored()
                except TamperedCourse as e:
                    for job in group:
                        outcome.problem(job.key, f"not graded: {e}")
                        for test_id in job.tests:
                            outcome.results[(job.key, test_id)] = {"status": "failed", "message": f"not graded: {e}"}
                    finished(group, 0.0)
                    continue
            sandbox = Sandbox(template, {job.key: job.submission for job in group}, owner)
            try:
                _supervise(group, sandbox, tests, refs, limits, owner, outcome, guard)
            finally:
                sandbox.close()
            finished(group, time.perf_counter() - started)

    threads = [threading.Thread(target=slot, daemon=True) for _ in range(max(1, min(workers, len(groups))))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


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


# ---- the report ------------------------------------------------------------------------------------------------------


def _report(job: Job, tests: dict[str, GradedTest], refs: dict, outcome: _Outcome, seconds: float) -> GradeReport:
    results = []
    flags = list(outcome.flags.get(job.key, []))
    import_failed: dict[str, str] = {}  # exercise -> the test that reports its module could not be imported
    for test_id in job.tests:
        test = tests[test_id]
        raw = outcome.results.get((job.key, test_id)) or {"status": "failed", "message": "grader error: no result"}
        status, message, data = raw["status"], raw.get("message", ""), {}
        same_as = ""
        if raw.get("import_failed") and status == "failed":  # one failure, one message: the first test carries it
            first = import_failed.setdefault(test.exercise, test_id)
            same_as = first if first != test_id else ""
        if status == "ok" and raw.get("decode_error"):
            status, message = "failed", raw["decode_error"]
        elif status == "ok":
            given, expected = refs[test_id]
            status, message, data = _judge(test, raw.get("got"), given, expected)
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


def _judge(test: GradedTest, got, given, expected) -> tuple[str, str, dict]:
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


# ---- watching a child ------------------------------------------------------------------------------------------------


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
        proc.stdin.write(json.dumps(spec).encode())
        proc.stdin.close()
    except BrokenPipeError:
        pass
    return proc, channel


def hidden_sources(exercises: set[str]) -> dict[str, str]:
    """{module name: source} of the hidden tests of these exercises, read here, for the hidden tests' process."""
    out = {}
    for exercise in exercises:
        path = GRADER_PACKAGE / "hidden" / f"{EXERCISES[exercise]}.py"
        if path.is_file():
            out[f"{HIDDEN_PACKAGE}.{EXERCISES[exercise]}"] = path.read_text()
    return out


def _supervise(
    group: list[Job],
    sandbox: Sandbox,
    tests: dict[str, GradedTest],
    refs: dict,
    limits: Limits,
    owner,
    outcome: _Outcome,
    guard: SourceGuard,
) -> None:
    pending = {job.key: list(job.tests) for job in group}
    deadline = time.monotonic() + limits.submission_seconds if limits.submission_seconds else None
    memory = limits.memory_mb * 2**20 if limits.memory_mb else None
    while any(pending.values()):
        if deadline is not None and time.monotonic() >= deadline:
            for key, left in pending.items():
                for test_id in left:
                    outcome.results[(key, test_id)] = {
                        "status": "failed",
                        "message": (
                            f"not run: the submission used up its time budget of {limits.submission_seconds:g} s"
                        ),
                    }
                if left:
                    outcome.problem(
                        key, f"time budget of {limits.submission_seconds:g} s used up; {len(left)} test(s) not run"
                    )
                left.clear()
            break
        nonce = secrets.token_hex(16)
        # The public tests first; the hidden ones after all of them, in a process of their own that receives their
        # source (the sandbox never holds it): no public test's output can show what a hidden test ran.
        phase_hidden = not any(not tests[t].hidden for left in pending.values() for t in left)
        todo = [
            {
                "key": k,
                "submission": str(sandbox.submissions[k]),
                "tests": chosen,
                "given": {i: codec.encode(refs[i][0]) for i in chosen},
            }
            for k, t in pending.items()
            if (chosen := [i for i in t if tests[i].hidden == phase_hidden])
        ]
        spec = {
            "nonce": nonce,
            "timeout": limits.timeout,
            "memory_bytes": memory,
            "user": owner,
            "lib": str(sandbox.lib),
            "jobs": todo,
            "hidden_sources": hidden_sources({tests[i].exercise for job in todo for i in job["tests"]})
            if phase_hidden
            else {},
        }
        log_path = sandbox.root / "child.log"
        with open(log_path, "wb") as log:
            proc, channel = _spawn(sandbox, spec, log)
            assigned = {(job["key"], t) for job in todo for t in job["tests"]}
            watch = _Watch(proc, channel, nonce, pending, assigned, outcome, limits, deadline, log_path)
            inflight, why, how = watch.run()
        _after_child(sandbox, watch, outcome, guard)
        if why is None:
            continue  # the child finished normally (every test reported)
        log_tail = log_path.read_text(errors="replace")[-1500:].strip()
        if inflight is None:  # stopped outside any test
            key = watch.last_key
            if how == "exit" and key is not None and watch.baseline_mb is not None:  # after student code could run
                outcome.flag(key, "early-exit", f"the grading process exited ({watch.exit_text}) between tests")
            if how == "crash" and key is not None:
                outcome.problem(key, f"crash between tests ({watch.exit_text})")
            if watch.progress and how in ("exit", "crash"):
                continue  # it got somewhere: a fresh child tries the rest
            reason = why + (f"; it wrote: {_last_lines(log_tail)}" if log_tail else "")
            for key, left in pending.items():
                if left and how == "startup":
                    outcome.problem(
                        key, f"the grading process could not start, so {len(left)} test(s) did not run: {reason}"
                    )
                for test_id in left:
                    outcome.results[(key, test_id)] = {"status": "failed", "message": f"grader error: {reason}"}
                left.clear()
            continue
        key, test_id, limit = inflight
        if test_id.startswith("import:"):  # the exercise's module never finished importing
            exercise = test_id.split(":", 1)[1]
            blamed = [t for t in pending[key] if tests[t].exercise == exercise]
            text = f"could not import {EXERCISES[exercise]}.py: {why}"
        else:
            blamed, text = [test_id], why
        if how in ("exit", "crash") and log_tail:
            text += f"\nlast lines the process wrote:\n{log_tail}"
        where = test_id.replace("import:", "import of ")
        if how == "exit":
            during = f"importing {EXERCISES[test_id[7:]]}.py" if test_id.startswith("import:") else test_id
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
            outcome.results[(key, t)] = {"status": "failed", "message": text, "seconds": limit}
            pending[key].remove(t)


def _last_lines(text: str, n: int = 3) -> str:
    return " | ".join(line.strip() for line in text.strip().splitlines()[-n:])


def _after_child(sandbox: Sandbox, watch: _Watch, outcome: _Outcome, guard: SourceGuard) -> None:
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
            outcome.results[(test_key, test_id)] = {
                "status": "failed",
                "message": "not graded: the submission changed the grader's files (flagged)",
            }
        sandbox.restore()
    sandbox.clean_work()


class _Watch:
    """Follows one child's events until it exits or must be killed."""

    def __init__(
        self,
        proc,
        channel: _Channel,
        nonce: str,
        pending,
        assigned: set,
        outcome: _Outcome,
        limits: Limits,
        deadline,
        log_path: Path,
    ):
        self.proc, self.channel, self.nonce = proc, channel, nonce
        self.assigned = assigned  # (key, test) this child was given: pending holds the others too
        self.pending, self.outcome, self.limits, self.deadline, self.log_path = (
            pending,
            outcome,
            limits,
            deadline,
            log_path,
        )
        self.inflight: tuple | None = None
        self.untrusted: str | None = None  # why this process's results no longer count
        self.progress = False
        self.reported: list[tuple[str, str]] = []
        self.last_key: str | None = next((k for k, v in pending.items() if v), None)
        self.exit_text = ""
        self.forged = 0
        self.baseline_mb: float | None = None  # resident memory of the child before any student code ran
        self.refused: set[tuple[str, str]] = set()  # (key, test) during which the audit hook refused something

    def _flag(self, kind: str, detail: str, test: str | None = None) -> None:
        key = self.inflight[0] if self.inflight else self.last_key
        if key is None:
            return
        self.outcome.flag(key, kind, detail, test)
        if kind in UNTRUSTED and self.untrusted is None:
            self.untrusted = f"{kind}: {detail}"

    def _handle(self, line: bytes) -> None:
        try:
            event = json.loads(line)
            valid = isinstance(event, dict) and event.get("nonce") == self.nonce
        except (ValueError, RecursionError):
            valid = False
        if not valid:
            self.forged += 1
            if self.forged == 1:
                self._flag(
                    "forged-results",
                    "sent lines on the grader's results channel that the grader did not "
                    "write (no valid nonce); they were ignored",
                )
            return
        kind = event.get("event")
        key, test_id = event.get("key"), event.get("test")
        if kind == "start":
            idle = self.inflight is None or (self.inflight[1].startswith("import:") and self.inflight[0] == key)
            ok = (
                idle
                and isinstance(key, str)
                and key in self.pending
                and isinstance(test_id, str)
                and (
                    (test_id in self.pending[key] and (key, test_id) in self.assigned)
                    or (test_id.startswith("import:") and test_id[7:] in EXERCISES)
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
        elif kind == "result":
            if self.inflight is None or self.inflight[:2] != (key, test_id) or test_id.startswith("import:"):
                self._flag("protocol", f"a result for {str(test_id)[:80]} that was not running")
                return
            for f in event.get("flags") or []:
                if isinstance(f, dict) and isinstance(f.get("kind"), str) and isinstance(f.get("detail"), str):
                    self._flag(f["kind"][:40], f["detail"][:600], test_id if f["kind"] == "early-exit" else None)
            raw = {
                "status": event.get("status"),
                "message": str(event.get("message", ""))[:8000],
                "output": str(event.get("output", ""))[:8000],
                "seconds": event.get("seconds", 0.0),
                "import_failed": event.get("import_failed") is True,
            }
            if raw["status"] not in ("ok", "failed", "not_attempted"):
                raw = {"status": "failed", "message": "grader error: a malformed result"}
            if not isinstance(raw["seconds"], int | float):
                raw["seconds"] = 0.0
            if raw["status"] == "ok":
                try:
                    raw["got"] = codec.decode(event.get("got"))
                except (codec.CodecError, ValueError, TypeError, RecursionError) as e:
                    raw["decode_error"] = f"the grader could not read what your code returned ({e})"
            if (key, test_id) in self.refused and raw["status"] != "failed":
                raw = {
                    "status": "failed",
                    "output": raw["output"],
                    "seconds": raw["seconds"],
                    "message": "your code tried something the grader does not allow (see the flags)",
                }
            if self.untrusted is not None:
                raw = {
                    "status": "failed",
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
        elif kind == "refused":  # the audit hook refused something (autograder.confine): flag it, fail the test
            what = event.get("kind") if event.get("kind") in ("sandbox", "forged-results") else "sandbox"
            detail = f"tried to {str(event.get('detail', ''))[:600]}: refused"
            test = self.inflight[1] if self.inflight else None
            self._flag(what, detail, test if test and not test.startswith("import:") else None)
            if self.inflight is not None:
                self.refused.add(self.inflight[:2])
        elif kind == "ready":
            rss = event.get("rss_kb")
            if isinstance(rss, int) and 0 <= rss < 2**40 and self.baseline_mb is None:
                self.baseline_mb = rss / 1024
        elif kind == "done":
            pass
        else:
            self._flag("protocol", f"an unknown event {str(kind)[:40]!r}")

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
                code = self.proc.returncode
                self.exit_text = platform_limits.signal_name(code)
                if self.baseline_mb is None:  # it stopped before any student code could run: the grader's problem
                    return (
                        None,
                        (f"the grading process stopped before running any submitted code ({self.exit_text})"),
                        "startup",
                    )
                if platform_limits.is_crash(code):
                    return (
                        self.inflight,
                        (
                            f"the grading process crashed while this test ran ({self.exit_text}): "
                            "a crash inside a C extension, or out of memory?"
                        ),
                        "crash",
                    )
                return (
                    self.inflight,
                    (
                        f"the grading process died while this test ran ({self.exit_text}): your code "
                        "ended the process (os._exit, sys.exit outside a test, ...)"
                    ),
                    "exit",
                )
            now = time.monotonic()
            if self.inflight is not None and now - self.started_at > self.inflight[2] + GRACE:
                platform_limits.kill_tree(self.proc)
                return (
                    self.inflight,
                    (
                        f"time limit: the test did not finish within {self.inflight[2]:g} s and had "
                        "to be stopped from outside (an infinite loop that ignores the time limit?)"
                    ),
                    "timeout",
                )
            if self.inflight is None and now - self.started_at > STARTUP_LIMIT:
                platform_limits.kill_tree(self.proc)
                return None, f"the grading process sent nothing for {STARTUP_LIMIT:g} s", "startup"
            if self.deadline is not None and now > self.deadline:
                platform_limits.kill_tree(self.proc)
                return (
                    self.inflight,
                    (f"not finished: the submission used up its time budget of {self.limits.submission_seconds:g} s"),
                    "budget",
                )
            if now - last_check > 0.2:
                last_check = now
                ceiling = (self.baseline_mb or 1024.0) + (self.limits.memory_mb or 0)
                rss = platform_limits.rss_mb(self.proc.pid) if self.limits.memory_mb else None
                if rss is not None and rss > ceiling:
                    platform_limits.kill_tree(self.proc)
                    return (
                        self.inflight,
                        (f"memory limit: the test used more than {self.limits.memory_mb} MB and was stopped"),
                        "memory",
                    )
                with contextlib.suppress(OSError):
                    if self.log_path.stat().st_size > MAX_LOG:
                        platform_limits.kill_tree(self.proc)
                        return self.inflight, "the test printed far too much output and was stopped", "output"


_SUSPICIOUS = [
    (re.compile(r"\b(import|from)\s+autograder\b"), "imports the autograder"),
    (re.compile(r"\bsys\.modules\b"), "touches sys.modules"),
    (re.compile(r"\bsys\.meta_path\b"), "touches the import system"),
    (re.compile(r"\bos\._exit\b"), "calls os._exit"),
    (re.compile(r"\bsys\.exit\b|\bexit\(\s*\d*\s*\)|\bquit\("), "calls sys.exit"),
    (re.compile(r"\bgc\.get_(objects|referrers)\b"), "walks the garbage collector's objects"),
    (re.compile(r"\bsys\._getframe\b|\binspect\.(currentframe|stack)\b|\bf_back\b"), "inspects the call stack"),
    (re.compile(r"\bos\.(kill|killpg|dup|dup2|fdopen|write|fstat|closerange)\b"), "uses process internals"),
    (re.compile(r"\bctypes\b"), "uses ctypes"),
    (re.compile(r"results\.json"), "mentions results.json"),
    (re.compile(r"/proc/"), "reads /proc"),
    (re.compile(r"\b(setrlimit|setitimer|pthread_sigmask)\b|\bsignal\.(signal|alarm)\b"), "changes signals or limits"),
]


_IN_STRINGS = ("mentions results.json", "reads /proc")  # found in string literals too


def _code_lines(text: str) -> dict[int, str]:
    """{line number: the line's code with strings and comments blanked out} (docstrings mention anything)."""
    import io
    import tokenize

    lines: dict[int, list[str]] = {}
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type in (tokenize.STRING, tokenize.COMMENT) or tok.type >= tokenize.N_TOKENS:
                continue
            if sys.version_info >= (3, 12) and tok.type in (
                tokenize.FSTRING_START,
                tokenize.FSTRING_MIDDLE,
                tokenize.FSTRING_END,
            ):
                continue
            lines.setdefault(tok.start[0], []).append(tok.string)
    except (tokenize.TokenError, SyntaxError, IndentationError):
        return {i: line for i, line in enumerate(text.splitlines(), 1)}
    return {i: " ".join(parts) for i, parts in lines.items()}


def scan_source(folder: Path) -> list[str]:
    """Lines of a submission that use what graded exercise code never needs (for an instructor to look at)."""
    found = []
    for path in sorted(Path(folder).glob("*.py")):
        try:
            text = path.read_text(errors="replace")
        except OSError:
            continue
        raw = text.splitlines()
        for lineno, code in sorted(_code_lines(text).items()):
            if not 0 < lineno <= len(raw):
                continue
            joined = code.replace(" . ", ".").replace(" .", ".").replace(". ", ".").replace(" (", "(")
            line = raw[lineno - 1]
            for pattern, what in _SUSPICIOUS:
                in_string = what in _IN_STRINGS and pattern.search(line) and not line.lstrip().startswith("#")
                if pattern.search(joined) or in_string:
                    found.append(f"{path.name}:{lineno} {what}: {raw[lineno - 1].strip()[:100]}")
                    break
    return found
