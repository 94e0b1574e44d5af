"""A Gradescope-sized box on this machine: a Linux cgroup with a memory limit and a CPU quota, and what ran in it.

    with Container(memory_mb=768, cpus=0.5) as box:
        proc = box.run(["bash", "run_autograder"], env=...)
    box.peak_mb, box.cpu_seconds, box.oom_kills

Gradescope's default autograder container has 768 MB and half a vCPU. The kernel enforces both here exactly as in a
container (the memory limit with its OOM killer, counting page cache as a container does; the CPU quota with CFS
bandwidth control). It needs root and a cgroup file system (v1 or v2); Container.available() says whether this
machine has them, and Container(...) raises ContainerError where it does not.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import subprocess
import threading
import time
from pathlib import Path

CGROUP = Path("/sys/fs/cgroup")


class ContainerError(RuntimeError):
    """No cgroup can be made here (not root, not Linux, no cgroup file system)."""


def _v2() -> bool:
    return (CGROUP / "cgroup.controllers").is_file()


class Container:
    def __init__(self, memory_mb: int | None = 768, cpus: float | None = 0.5):
        if not self.available():
            raise ContainerError("no cgroup can be made here (needs root and /sys/fs/cgroup)")
        self.memory_mb, self.cpus = memory_mb, cpus
        self.name = f"ddpg-course-{secrets.token_hex(4)}"
        self.paths: dict[str, Path] = {}
        self.peak_mb = 0.0  # the most memory the cgroup held at once (anonymous memory and page cache), MB
        self.cpu_seconds = 0.0
        self.oom_kills = 0
        self.peak_rss_mb = 0.0  # the most resident memory of the process tree at once, summed over its processes

    @staticmethod
    def available() -> bool:
        if not hasattr(os, "geteuid") or os.geteuid() != 0 or not CGROUP.is_dir():
            return False
        return _v2() or all((CGROUP / c).is_dir() for c in ("memory", "cpu", "cpuacct"))

    def __enter__(self) -> Container:
        if _v2():
            path = CGROUP / self.name
            path.mkdir()
            self.paths = {c: path for c in ("memory", "cpu", "cpuacct")}
            if self.memory_mb:
                (path / "memory.max").write_text(str(self.memory_mb * 2**20))
                (path / "memory.swap.max").write_text("0")
            if self.cpus:
                (path / "cpu.max").write_text(f"{int(self.cpus * 100_000)} 100000")
        else:
            for controller in ("memory", "cpu", "cpuacct"):
                path = CGROUP / controller / self.name
                path.mkdir()
                self.paths[controller] = path
            if self.memory_mb:
                (self.paths["memory"] / "memory.limit_in_bytes").write_text(str(self.memory_mb * 2**20))
                with contextlib.suppress(OSError):  # no swap either
                    (self.paths["memory"] / "memory.memsw.limit_in_bytes").write_text(str(self.memory_mb * 2**20))
            if self.cpus:
                (self.paths["cpu"] / "cpu.cfs_period_us").write_text("100000")
                (self.paths["cpu"] / "cpu.cfs_quota_us").write_text(str(int(self.cpus * 100_000)))
        return self

    def _enter_cgroup(self) -> None:  # runs in the child, before exec
        for path in dict.fromkeys(self.paths.values()):
            (path / "cgroup.procs").write_text(str(os.getpid()))

    def run(self, cmd: list[str], **kwargs) -> subprocess.CompletedProcess:
        """Run a command inside the box (capturing its output), sampling its process tree's resident memory."""
        import psutil

        proc = subprocess.Popen(cmd, preexec_fn=self._enter_cgroup, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, **kwargs)
        done = threading.Event()

        def sample() -> None:
            while not done.is_set():
                with contextlib.suppress(psutil.Error):
                    root = psutil.Process(proc.pid)
                    total = 0
                    for p in [root, *root.children(recursive=True)]:
                        with contextlib.suppress(psutil.Error):
                            total += p.memory_info().rss
                    self.peak_rss_mb = max(self.peak_rss_mb, total / 2**20)
                time.sleep(0.05)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        out, err = proc.communicate()
        done.set()
        sampler.join()
        self._read()
        return subprocess.CompletedProcess(cmd, proc.returncode, out, err)

    def _read(self) -> None:
        mem, acct = self.paths["memory"], self.paths["cpuacct"]
        if _v2():
            with contextlib.suppress(OSError):
                self.peak_mb = int((mem / "memory.peak").read_text()) / 2**20
            stat = dict(line.split() for line in (acct / "cpu.stat").read_text().splitlines())
            self.cpu_seconds = int(stat.get("usage_usec", 0)) / 1e6
            events = dict(line.split() for line in (mem / "memory.events").read_text().splitlines())
            self.oom_kills = int(events.get("oom_kill", 0))
        else:
            self.peak_mb = int((mem / "memory.max_usage_in_bytes").read_text()) / 2**20
            self.cpu_seconds = int((acct / "cpuacct.usage").read_text()) / 1e9
            oom = dict(line.split() for line in (mem / "memory.oom_control").read_text().splitlines())
            self.oom_kills = int(oom.get("oom_kill", 0))

    def __exit__(self, *exc) -> None:
        for path in dict.fromkeys(self.paths.values()):
            for _ in range(50):  # the last processes may take a moment to leave
                try:
                    path.rmdir()
                    break
                except OSError:
                    time.sleep(0.1)
