"""The graded tests: each is a small class of (up to) three functions, registered with an exercise and its points.

    @graded("ex06", points=2, name="the TD target matches the reference", hint="what y means (a concept)",
            code_hint="which call or tensor to look at (never a line of the answer)")
    class test_td_target_matches_reference:
        def reference():              # grading process, before any student code runs (or its saved fixture)
            return given, expected    # `given` goes to the student's process; `expected` never does
        def run(m, given):            # the student's process: call the submission's module m on the inputs,
            return {...}              # return plain data (checks.seen(x) describes any value)
        def judge(got, given, expected):  # grading process: raise AssertionError (checks.fail) to fail
            ...

A test passes only when its judge, in the grading process, accepts what run sent back: nothing the student's code
does in its own process can make a test pass without producing the right values. `run` may fail a test early
(AssertionError); a NotImplementedError underneath marks it "not attempted yet". `reference` is optional (a test
that needs no reference values); `judge` is not.

Feedback comes in tiers: a failing test shows its message (what was observed against what was expected) and `hint`,
the idea behind the step; `code_hint`, a pointer at the code, appears only when the student asks for it
(check("ex02", hints=2), or a second check of a test that failed before). Neither may hold a line of the solution
(tests/test_exercises_sync.py and the release check look).

Hidden tests live in autograder/hidden/ (left out of the student bundle) and are registered with hidden=True; the
results report them with visibility "after_published".
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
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
    "ex10": "ex10_sac",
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
    "ex10": "SAC",
}
VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")
HIDDEN_VISIBILITY = "after_published"
DEFAULT_TIMEOUT = 10.0  # seconds per test
PUBLIC_PACKAGE = "autograder.graded"
HIDDEN_PACKAGE = "autograder.hidden"
# Tests that run only when asked for by id (load_tests(optional=...)), and the module that defines each.
OPTIONAL_TESTS = {"ex07.leaderboard": "autograder.leaderboard"}


@dataclass(frozen=True)
class GradedTest:
    id: str  # "ex02.storage_preallocated"
    exercise: str  # "ex02"
    name: str  # what the student reads
    points: float
    hint: str  # tier 1: the concept behind the step
    run: Callable  # run(m, given) -> plain data, in the student's process
    judge: Callable  # judge(got, given, expected), in the grading process
    reference: Callable | None = None  # reference() -> (given, expected), in the grading process
    timeout: float = DEFAULT_TIMEOUT
    visibility: str = "visible"
    hidden: bool = False
    code_hint: str = ""  # tier 2, on request: where in the code to look (no solution line)
    optional: bool = False  # run only when asked for by id (OPTIONAL_TESTS), never as part of an exercise

    @property
    def module(self) -> str:
        return EXERCISES[self.exercise]


_TESTS: dict[str, GradedTest] = {}


def graded(exercise: str, points: float, name: str, hint: str = "", timeout: float = DEFAULT_TIMEOUT,
           visibility: str | None = None, hidden: bool = False, code_hint: str = "",
           optional: bool = False) -> Callable[[type], type]:
    """Register a graded test (a class with run, judge and optionally reference) of `exercise` worth `points`."""
    if exercise not in EXERCISES:
        raise ValueError(f"unknown exercise {exercise!r}; valid: {', '.join(EXERCISES)}")
    visibility = visibility or (HIDDEN_VISIBILITY if hidden else "visible")
    if visibility not in VISIBILITIES:
        raise ValueError(f"visibility must be one of {VISIBILITIES}, got {visibility!r}")

    def register(cls: type) -> type:
        test_id = f"{exercise}.{cls.__name__.removeprefix('test_')}"
        where = cls.__module__
        if hidden != where.startswith(HIDDEN_PACKAGE + "."):
            raise ValueError(f"{test_id}: hidden tests belong in {HIDDEN_PACKAGE} (and only there), so that the "
                             f"student bundle can leave them out; it is defined in {where} with hidden={hidden}")
        parts = vars(cls)
        if "run" not in parts or "judge" not in parts:
            raise ValueError(f"{test_id}: a graded test needs run(m, given) and judge(got, given, expected)")
        if test_id in _TESTS and _TESTS[test_id].run.__qualname__ != parts["run"].__qualname__:
            raise ValueError(f"two graded tests are called {test_id}")
        _TESTS[test_id] = GradedTest(test_id, exercise, name, float(points), hint, parts["run"], parts["judge"],
                                     parts.get("reference"), float(timeout), visibility, hidden, code_hint,
                                     optional)
        return cls

    return register


def _import_hidden(modules: list[str]) -> None:
    try:
        pkg = importlib.import_module(HIDDEN_PACKAGE)
    except ModuleNotFoundError as e:
        if e.name == HIDDEN_PACKAGE:  # the student bundle has no hidden tests
            return
        raise
    present = {info.name for info in pkgutil.iter_modules(pkg.__path__)}
    for module in modules:
        if module in present:
            importlib.import_module(f"{HIDDEN_PACKAGE}.{module}")


def load_tests(exercises: list[str] | None = None, optional: Iterable[str] = ()) -> dict[str, GradedTest]:
    """Import the graded tests (autograder.graded, and autograder.hidden when present); all by id, in order.

    exercises: import only those exercises' test modules (the others may still be registered from before).
    optional: ids of OPTIONAL_TESTS to include too (they are left out otherwise, even once imported).
    """
    modules = [EXERCISES[e] for e in (exercises or EXERCISES)]
    for module in modules:
        importlib.import_module(f"{PUBLIC_PACKAGE}.{module}")
    _import_hidden(modules)
    optional = set(optional)
    unknown = optional - set(OPTIONAL_TESTS)
    if unknown:
        raise ValueError(f"unknown optional test(s) {', '.join(sorted(unknown))}; valid: {', '.join(OPTIONAL_TESTS)}")
    for test_id in optional:
        importlib.import_module(OPTIONAL_TESTS[test_id])
    order = list(EXERCISES)
    chosen = {i: t for i, t in _TESTS.items() if not t.optional or i in optional}
    # optional tests last of all: a slow one cannot use up the time budget of an exercise's tests
    return dict(sorted(chosen.items(), key=lambda kv: (kv[1].optional, order.index(kv[1].exercise), kv[1].hidden)))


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
