"""The job pool: submissions' jobs in groups, the groups worked through by a few threads at a time."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

from autograder.supervise import Job


def spread(jobs: list[Job], workers: int) -> list[list[Job]]:
    """At most `workers` groups of jobs, the big jobs spread over them (for trusted submissions that share a
    sandbox and its processes)."""
    groups: list[list[Job]] = [[] for _ in range(max(1, min(workers, len(jobs))))]
    for i, job in enumerate(sorted(jobs, key=lambda j: -len(j.tests))):
        groups[i % len(groups)].append(job)
    return [g for g in groups if g]


def run(groups: list[list[Job]], workers: int, work: Callable[[list[Job]], None]) -> None:
    """work(group) for every group, on `workers` threads (no more than there are groups); returns when all are done."""
    todo: queue.Queue = queue.Queue()
    for g in groups:
        todo.put(g)

    def slot() -> None:
        while True:
            try:
                group = todo.get_nowait()
            except queue.Empty:
                return
            work(group)

    threads = [threading.Thread(target=slot, daemon=True) for _ in range(max(1, min(workers, len(groups))))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
