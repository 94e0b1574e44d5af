"""The graded tests: plain functions registered with an exercise, points, a name, a hint and a visibility.

    @graded("ex02", points=2, name="the storage is preallocated", hint="np.zeros((capacity, obs_dim), ...)")
    def test_storage_preallocated(m):   # m: the submission's ex02_replay_buffer module
        ...                             # raise AssertionError("expected ..., got ...") to fail

A test passes when it returns, fails on AssertionError (its message is shown to the student) or any other exception,
and counts as "not attempted yet" when an exercise placeholder's NotImplementedError is raised underneath it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

# exercise id -> module name in a submission (and in solutions/ and exercises/)
EXERCISES: dict[str, str] = {
    "ex01": "ex01_mdp",
    "ex02": "ex02_replay_buffer",
    "ex03": "ex03_networks",
    "ex04": "ex04_target_networks",
    "ex05": "ex05_noise",
    "ex06": "ex06_losses",
    "ex07": "ex07_ddpg",
    "ex08": "ex08_td3",
    "ex09": "ex09_debugging",
}
TITLES: dict[str, str] = {
    "ex01": "The pendulum as an MDP",
    "ex02": "Replay buffer",
    "ex03": "Actor and critic networks",
    "ex04": "Target networks",
    "ex05": "Exploration noise",
    "ex06": "TD target and losses",
    "ex07": "DDPG: update step and training loop",
    "ex08": "TD3",
    "ex09": "Debugging DDPG",
}
VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")
DEFAULT_TIMEOUT = 10.0  # seconds per test


@dataclass(frozen=True)
class GradedTest:
    id: str  # "ex02.storage_preallocated"
    exercise: str  # "ex02"
    name: str  # what the student reads
    points: float
    hint: str
    func: Callable
    timeout: float = DEFAULT_TIMEOUT
    visibility: str = "visible"

    @property
    def module(self) -> str:
        return EXERCISES[self.exercise]


_TESTS: dict[str, GradedTest] = {}


def graded(exercise: str, points: float, name: str, hint: str = "", timeout: float = DEFAULT_TIMEOUT,
           visibility: str = "visible") -> Callable[[Callable], Callable]:
    """Register a graded test of `exercise` worth `points`. The function receives the submission's module."""
    if exercise not in EXERCISES:
        raise ValueError(f"unknown exercise {exercise!r}; valid: {', '.join(EXERCISES)}")
    if visibility not in VISIBILITIES:
        raise ValueError(f"visibility must be one of {VISIBILITIES}, got {visibility!r}")

    def register(func: Callable) -> Callable:
        test_id = f"{exercise}.{func.__name__.removeprefix('test_')}"
        if test_id in _TESTS and _TESTS[test_id].func.__qualname__ != func.__qualname__:
            raise ValueError(f"two graded tests are called {test_id}")
        _TESTS[test_id] = GradedTest(test_id, exercise, name, float(points), hint, func, float(timeout), visibility)
        return func

    return register


def load_tests() -> dict[str, GradedTest]:
    """Import every module of autograder.graded (which registers its tests) and return all tests by id, in order."""
    for module in EXERCISES.values():
        importlib.import_module(f"autograder.graded.{module}")
    order = list(EXERCISES)
    return dict(sorted(_TESTS.items(), key=lambda kv: order.index(kv[1].exercise)))


def resolve_exercises(names: list[str] | None) -> list[str]:
    """Exercise ids from what a user typed ("ex02", "2", "ex02_replay_buffer"); ValueError listing the valid ones."""
    if not names:
        return list(EXERCISES)
    out = []
    for name in names:
        key = name.strip().lower()
        key = {m: e for e, m in EXERCISES.items()}.get(key, key)
        if key.isdigit():
            key = f"ex{int(key):02d}"
        if key not in EXERCISES:
            valid = ", ".join(f"{e} ({m})" for e, m in EXERCISES.items())
            raise ValueError(f"unknown exercise {name!r}; valid exercises: {valid}")
        if key not in out:
            out.append(key)
    return out
