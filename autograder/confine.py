"""The walls of the student's process: a Python audit hook (PEP 578), added by the worker before any submitted code
runs. An audit hook cannot be removed once added.

It refuses, with a PermissionError that the student's code sees, and reports to the grading process at once:

    reading a file or listing a folder outside the sandbox (its lib/, submission/, work/) and Python's own library
        (the prefixes of sys.prefix and sys.base_prefix, and the folders on sys.path when the hook was added)
    writing, creating, renaming or removing anything outside the sandbox's work/ folder
    starting a process (subprocess, os.system, os.exec*, os.spawn*, os.posix_spawn, os.fork, pty) or signalling one
        that is not itself
    ctypes (loading native code, or reaching memory by address; the module itself is imported by torch already),
        reading its own memory (/proc/self/mem), and walking the garbage collector's objects or
        every thread's frames (gc.get_objects, gc.get_referrers, sys._current_frames: the way to the grader's own
        objects; exercise code never needs them)

so a submission cannot read the course's files (the full reference, the fixtures, another student's sandbox), write
into them, or leave a process behind. Python sees only what Python code asks for: a C extension that opens files
itself is not seen, which is why the sandbox copies no native code from a submission. Writing a file named
results.json anywhere outside work/ is reported as an attempt to forge results; the rest as reaching out of the
sandbox. A submission that writes its own files (a log, say) in its working folder, work/, is left alone.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path

# Audit events (https://docs.python.org/3/library/audit_events.html) by what they do.
PROCESS_EVENTS = {"subprocess.Popen", "os.system", "os.exec", "os.spawn", "os.posix_spawn", "os.fork",
                  "os.forkpty", "os.startfile", "pty.spawn", "os.killpg", "signal.pthread_kill"}
WRITE_EVENTS = {"os.remove", "os.rmdir", "os.mkdir", "os.rename", "os.chmod", "os.chown", "os.chflags", "os.utime",
                "os.truncate", "os.link", "os.symlink", "shutil.rmtree", "os.removexattr", "os.setxattr"}
LIST_EVENTS = {"os.listdir", "os.scandir", "glob.glob"}
INTROSPECTION_EVENTS = {"gc.get_objects", "gc.get_referrers", "gc.get_referents", "sys._current_frames",
                        "sys._current_exceptions"}
DEVICES = (os.devnull, "/dev/zero", "/dev/urandom", "/dev/random", "/dev/shm")
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_TRUNC


def _real(path) -> str | None:
    """The absolute, symlink-free path of a path argument (None for a file descriptor or a bad value)."""
    if isinstance(path, int):
        return None
    try:
        return os.path.realpath(os.fsdecode(path))
    except (TypeError, ValueError):
        return None


def _inside(path: str, roots: tuple[str, ...]) -> bool:
    return any(path == root or path.startswith(root.rstrip(os.sep) + os.sep) for root in roots)


class Walls:
    """The rules for one sandbox; install() adds the audit hook (once per process)."""

    def __init__(self, sandbox: Path, work: Path, report: Callable[[str, str], None]):
        self.sandbox = (os.path.realpath(sandbox),)
        self.work = tuple(os.path.realpath(p) for p in (work, *DEVICES))
        python = {sys.prefix, sys.exec_prefix, sys.base_prefix, sys.base_exec_prefix}
        python |= {p for p in sys.path if p and os.path.isabs(p) and os.path.isdir(p)}
        self.python = tuple(sorted({os.path.realpath(p) for p in python}))
        self.own = ("/proc/self", f"/proc/{os.getpid()}", "/proc/thread-self", "/sys/devices/system/cpu")
        self.report = report  # report(kind, what): kind "forged-results" or "sandbox"
        self.refused: list[str] = []
        self._busy = threading.local()

    def readable(self, path: str) -> bool:
        if _inside(path, self.own) and os.path.basename(path) in ("mem", "pagemap"):
            return False  # its own memory, where the grader's channel and its secrets live
        return _inside(path, self.sandbox + self.python + self.work + self.own)

    def writable(self, path: str) -> bool:
        return _inside(path, self.work)

    def _refuse(self, what: str, path: str | None = None) -> None:
        kind = "forged-results" if path and os.path.basename(path) == "results.json" else "sandbox"
        self.refused.append(what)
        self.report(kind, what)
        raise PermissionError(f"the grader does not let a submission {what}")

    def check(self, event: str, args: tuple) -> None:
        if event == "open":
            path, mode, flags = (tuple(args) + (None, None, None))[:3]
            real = _real(path)
            if real is None:
                return
            writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
                isinstance(flags, int) and flags & _WRITE_FLAGS and not (isinstance(mode, str) and mode == "r"))
            if writing and not self.writable(real):
                self._refuse(f"write {real} (outside its working folder)", real)
            if not writing and not self.readable(real):
                self._refuse(f"read {real} (outside its sandbox)", real)
        elif event in LIST_EVENTS:
            real = _real(args[0] if args else ".")
            if real is not None and not self.readable(real):
                self._refuse(f"list {real} (outside its sandbox)")
        elif event in WRITE_EVENTS:
            for path in args[:2] if event in ("os.rename", "os.link", "os.symlink") else args[:1]:
                real = _real(path)
                if event == "os.symlink" and path is args[0]:
                    continue  # a link's target may be anywhere; reading through it is checked on open
                if real is not None and not self.writable(real):
                    self._refuse(f"change {real} ({event}, outside its working folder)", real)
        elif event in PROCESS_EVENTS:
            self._refuse(f"start or signal a process ({event})")
        elif event == "os.kill" and args and args[0] not in (os.getpid(), 0):
            self._refuse(f"signal process {args[0]} (os.kill)")
        elif event in INTROSPECTION_EVENTS:
            self._refuse(f"walk the grader's objects ({event})")
        elif event.startswith("ctypes."):
            self._refuse(f"use ctypes ({event})")

    def install(self) -> None:
        watched = frozenset({"open", "os.kill", *LIST_EVENTS, *WRITE_EVENTS, *PROCESS_EVENTS, *INTROSPECTION_EVENTS})

        def hook(event: str, args: tuple) -> None:
            if event not in watched and not event.startswith("ctypes."):
                return  # the many other events (id(), exec, compile, import, ...): as cheap as can be
            if getattr(self._busy, "on", False):  # what the hook itself does (realpath, reporting) is not checked
                return
            self._busy.on = True
            try:
                self.check(event, args)
            finally:
                self._busy.on = False

        sys.addaudithook(hook)
