"""The grader on a platform without the Unix-only parts of Python (Windows, and macOS's missing /proc and RLIMIT_AS),
simulated here: a sitecustomize removes pwd, resource, os.fork, os.killpg, os.setsid, SIGALRM, setitimer and /proc,
and makes Popen refuse pass_fds as Windows does, in the grading process and in every child it starts.

What it shows: the whole course grades there (solutions get every point), a hang is stopped by the grading process's
watchdog, memory is watched through psutil, and the grader says once what it cannot enforce."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"

NO_UNIX = '''\
"""Python as on Windows, as far as the grader can tell: no Unix-only modules, names, signals or /proc.

psutil stands for the platform's own process API (Win32, Mach): on Linux it reads /proc and imports resource, so it
is imported first and its own reads of /proc go through."""
import builtins, io, os, signal, subprocess, sys

if os.environ.get("SIMULATE_NO_PSUTIL"):
    sys.modules["psutil"] = None
else:
    import psutil  # noqa: F401

for name in ("pwd", "grp", "resource", "fcntl", "termios"):
    sys.modules[name] = None  # importing it raises ImportError
for name in ("fork", "forkpty", "killpg", "setsid", "getpgid", "setpgid", "getuid", "geteuid", "setuid", "setgid",
             "setgroups", "wait3", "wait4", "getloadavg"):
    if hasattr(os, name):
        delattr(os, name)
for name in ("SIGALRM", "setitimer", "getitimer", "alarm", "ITIMER_REAL", "pthread_sigmask", "SIGKILL", "SIGQUIT"):
    if hasattr(signal, name):
        delattr(signal, name)
_open = builtins.open


def _open_without_proc(file, *args, **kwargs):
    caller = sys._getframe(1).f_globals.get("__name__", "")
    if (isinstance(file, (str, bytes, os.PathLike)) and os.fsdecode(file).startswith("/proc")
            and not caller.startswith("psutil")):
        raise FileNotFoundError(2, "No such file or directory (no /proc here)", file)
    return _open(file, *args, **kwargs)


builtins.open = io.open = _open_without_proc
_popen_init = subprocess.Popen.__init__


def _popen_as_on_windows(self, *args, pass_fds=(), start_new_session=False, **kwargs):
    assert not pass_fds, "pass_fds not supported on Windows."
    _popen_init(self, *args, **kwargs)  # start_new_session is ignored on Windows


subprocess.Popen.__init__ = _popen_as_on_windows
subprocess.Popen.kill = lambda self: self.send_signal(9)  # TerminateProcess: cannot be caught either
'''


@pytest.fixture(scope="module")
def no_unix(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("no_unix")
    (folder / "sitecustomize.py").write_text(NO_UNIX)
    return folder


def _grade(no_unix: Path, submission: Path, *args: str, psutil: bool = True, tmp: Path) -> tuple[dict, str, float]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "AUTOGRADER_", "SIMULATE_"))}
    env["PYTHONPATH"] = str(no_unix)
    if not psutil:
        env["SIMULATE_NO_PSUTIL"] = "1"
    out = tmp / "results.json"
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "autograder", "--submission", str(submission), "--json", str(out),
                           "--quiet", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    seconds = time.perf_counter() - started
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(out.read_text()), proc.stderr, seconds


def test_the_simulation_removes_what_it_says(no_unix):
    env = {**os.environ, "PYTHONPATH": str(no_unix), "SIMULATE_NO_PSUTIL": "1"}
    probe = ("import os, signal, subprocess\n"
             "from autograder import limits\n"
             "missing = [n for n in ('fork', 'killpg', 'setsid', 'geteuid') if hasattr(os, n)]\n"
             "assert not missing and not hasattr(signal, 'SIGALRM'), missing\n"
             "for m in ('pwd', 'resource', 'psutil'):\n"
             "    try:\n"
             "        __import__(m)\n"
             "    except ImportError:\n"
             "        pass\n"
             "    else:\n"
             "        raise AssertionError(m)\n"
             "try:\n"
             "    open('/proc/self/status')\n"
             "except FileNotFoundError:\n"
             "    pass\n"
             "else:\n"
             "    raise AssertionError('/proc')\n"
             "assert not limits.has_alarm() and not limits.can_watch_memory() and not limits.can_switch_user()\n"
             "print('simulated')\n")
    proc = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.stdout.strip() == "simulated", proc.stderr


def test_solutions_get_full_marks_without_unix(no_unix, tmp_path):
    results, stderr, _ = _grade(no_unix, SOLUTIONS, tmp=tmp_path)
    from autograder.registry import load_tests

    every_point = sum(t.points for t in load_tests().values())
    assert results["score"] == results["extra_data"]["max_score"] == every_point, [
        t for t in results["tests"] if t["score"] < t["max_score"]]
    assert not results["extra_data"]["flags"] and not results["extra_data"]["problems"]
    assert stderr.count("no SIGALRM here") == 1, stderr  # said once, not once per test or per child
    assert stderr.count("watching the test's resident memory") == 1, stderr


def _sabotaged(tmp: Path, name: str, module: str, snippet: str, replacement: str) -> Path:
    """A copy of the solutions with one exact snippet of one module replaced."""
    sub = tmp / name
    shutil.copytree(SOLUTIONS, sub, ignore=shutil.ignore_patterns("__pycache__"))
    path = sub / module
    text = path.read_text()
    assert text.count(snippet) == 1, snippet
    path.write_text(text.replace(snippet, replacement))
    return sub


def test_a_hang_is_stopped_by_the_watchdog_without_unix(no_unix, tmp_path):
    head = "def make_target(net: nn.Module) -> nn.Module:\n"
    sub = _sabotaged(tmp_path, "hang", "ex04_target_networks.py", head, head + "    while True:\n        pass\n")
    results, _, seconds = _grade(no_unix, sub, "--exercise", "ex04", "--timeout", "2", "--public-only",
                                 psutil=False, tmp=tmp_path)
    tests = {t["name"].split(": ", 1)[1]: t for t in results["tests"]}
    hung = [t for t in tests.values() if t["score"] < t["max_score"]]
    assert len(hung) == 1 and "stopped from outside" in hung[0]["output"], hung
    assert results["score"] == results["extra_data"]["max_score"] - hung[0]["max_score"]
    assert seconds < 90


def test_memory_is_watched_through_psutil_without_proc(no_unix, tmp_path):
    line = "    return -q_of_policy.mean()"
    greedy = "    import numpy\n    hoard = [numpy.ones(2**24) for _ in range(200)]  # 200 x 128 MB, touched\n"
    sub = _sabotaged(tmp_path, "greedy", "ex06_losses.py", line, greedy + line)
    results, stderr, _ = _grade(no_unix, sub, "--exercise", "ex06", "--public-only", "--memory-mb", "400",
                                tmp=tmp_path)
    failed = [t for t in results["tests"] if t["score"] < t["max_score"]]
    assert failed and all("memory limit" in t["output"] for t in failed), failed
    assert results["score"] > 0, "the other tests of the exercise still pass"


def test_without_psutil_the_grader_says_memory_is_not_limited(no_unix, tmp_path):
    results, stderr, _ = _grade(no_unix, SOLUTIONS, "--exercise", "ex02", "--public-only", psutil=False,
                                tmp=tmp_path)
    assert results["score"] == results["extra_data"]["max_score"]
    assert "the memory limit is not enforced here" in stderr, stderr
