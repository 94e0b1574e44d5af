"""What the grader can enforce on this computer: the few calls that differ between Linux, macOS and Windows.

    time limit per test   Linux and macOS: the child's own alarm (SIGALRM) and the grading process's watchdog;
                          Windows: the watchdog only
    memory limit          Linux: RLIMIT_AS and a watchdog on resident memory (/proc); macOS and Windows: the
                          watchdog (psutil)
    what the child starts Linux and macOS: ended with the child's session; Windows: with its process tree (psutil)
    another user          Linux and macOS, when grading as root; never on Windows

Each call checks for what it needs (a name in os, signal or resource; /proc; psutil) rather than for the name of
the platform, so the grader degrades the same way wherever something is missing. notes() says, in a sentence each,
what cannot be enforced here; the runner prints them once per process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

try:
    import psutil
except ImportError:  # optional: environment.txt pins it; without it macOS and Windows have no memory limit
    psutil = None


def _proc_status(pid: int | str) -> dict[str, int]:
    """VmSize and VmRSS from /proc/PID/status, in kB ({} where there is no /proc)."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                key = line.split(":", 1)[0]
                if key in ("VmSize", "VmRSS"):
                    out[key] = int(line.split()[1])
    except (OSError, ValueError):
        pass
    return out


def own_memory_kb() -> dict[str, int]:
    """{"VmSize": address space, "VmRSS": resident memory} of this process in kB, or {} where neither can be read."""
    found = _proc_status("self")
    if not found and psutil is not None:
        info = psutil.Process().memory_info()
        found = {"VmSize": info.vms // 1024, "VmRSS": info.rss // 1024}
    return found


def rss_mb(pid: int) -> float | None:
    """Resident memory of a process in MB, or None where this computer cannot tell."""
    kb = _proc_status(pid).get("VmRSS")
    if kb is not None:
        return kb / 1024
    if psutil is not None:
        with contextlib.suppress(psutil.Error):
            return psutil.Process(pid).memory_info().rss / 2**20
        return 0.0  # gone already
    return None


def can_watch_memory() -> bool:
    return bool(_proc_status("self")) or psutil is not None


def can_cap_address_space() -> bool:
    """RLIMIT_AS caps a process's memory on Linux; macOS accepts it without enforcing it, Windows has no resource."""
    try:
        import resource
    except ImportError:
        return False
    return sys.platform.startswith("linux") and hasattr(resource, "RLIMIT_AS")


def has_alarm() -> bool:
    return hasattr(signal, "setitimer") and hasattr(signal, "SIGALRM")


def can_switch_user() -> bool:
    if not all(hasattr(os, name) for name in ("geteuid", "setuid", "setgid", "setgroups")):
        return False
    try:
        import pwd  # noqa: F401
    except ImportError:
        return False
    return True


def is_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


def new_process_group() -> dict:
    """Popen arguments that start the child in a group of its own, so that what it starts can be ended with it."""
    if hasattr(os, "setsid"):
        return {"start_new_session": True}
    if hasattr(subprocess, "CREATE_NEW_PROCESS_GROUP"):
        return {"creationflags": subprocess.CREATE_NEW_PROCESS_GROUP}
    return {}


def kill_tree(proc: subprocess.Popen) -> None:
    """End the child, everything it started (its session where there is one, its descendants where psutil sees
    them), and wait for it."""
    descendants = []
    if psutil is not None:
        with contextlib.suppress(psutil.Error):
            descendants = psutil.Process(proc.pid).children(recursive=True)
    if hasattr(os, "killpg") and hasattr(signal, "SIGKILL"):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # the child leads its own session
    for child in descendants:
        with contextlib.suppress(psutil.Error):
            child.kill()
    with contextlib.suppress(OSError):
        proc.kill()
    proc.wait()


def is_crash(returncode: int) -> bool:
    """A death the process did not choose: a signal (POSIX), or an unhandled exception's NTSTATUS code (Windows)."""
    return returncode < 0 or returncode >= 0xC0000000


def signal_name(returncode: int) -> str:
    """'signal SIGSEGV' for a death by signal, 'exit code N' for an exit."""
    if returncode < 0:
        try:
            return f"signal {signal.Signals(-returncode).name}"
        except ValueError:
            return f"signal {-returncode}"
    if returncode >= 0xC0000000:
        return f"Windows exception 0x{returncode:08X}"
    return f"exit code {returncode}"


def notes(memory_limited: bool = True) -> list[str]:
    """What the grader cannot enforce on this computer, one sentence each (empty on Linux)."""
    out = []
    if not has_alarm():
        out.append("no SIGALRM here: a test that runs past its time limit is stopped by the grading process a few "
                   "seconds late, and the rest of its exercise is graded in a fresh process")
    if memory_limited and not can_watch_memory():
        out.append("the memory limit is not enforced here (the grader needs psutil to see a process's memory: "
                   "`pip install psutil`, pinned in environment.txt)")
    elif memory_limited and not can_cap_address_space():
        out.append("the memory limit is enforced by watching the test's resident memory (no RLIMIT_AS here): a "
                   "very fast allocation can get past it briefly")
    if not hasattr(os, "setsid") and psutil is None:
        out.append("processes a submission starts may outlive its grading (the grader needs psutil to find them)")
    return out
