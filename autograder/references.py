"""Reference values for the graded tests: computed from ddpg_ref in the grading process, or read from fixtures.

Every test's reference() gives (given, expected): the inputs sent to the student's process and the values its
results are judged against. They are computed before any student code runs, in the grading process.

    live      call each reference() now (needs the full ddpg_ref: the instructor's copy)
    fixtures  read autograder/fixtures/exNN_*.json, made from ddpg_ref by `make fixtures`: the student bundle, which
              has no implementation of the graded functions to compute them with, and the Gradescope autograder,
              whose fixtures `make gradescope` writes with the hidden tests' too (it saves 90 MB of memory there)
    auto      fixtures in the student bundle (autograder/edition.json says so), live everywhere else

AUTOGRADER_REFERENCE=live|fixtures|auto overrides the default (auto).

    python -m autograder.references write [--dir DIR] [--exercise ex02 ...]   write the public tests' fixtures
    python -m autograder.references check               exit 1, naming them, if a fixture differs from a fresh one
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import sys
import tempfile
from pathlib import Path

import numpy as np

from autograder import codec
from autograder.registry import EXERCISES, GradedTest, load_tests

HERE = Path(__file__).resolve().parent
FIXTURES = HERE / "fixtures"
EDITION_FILE = HERE / "edition.json"
FORMAT = 1
MODES = ("auto", "live", "fixtures")


class MissingReference(RuntimeError):
    """Reference values cannot be had (a fixture is missing, or ddpg_ref cannot compute them)."""


def course_edition() -> dict:
    """Which copy of the course this grader is part of, from autograder/edition.json (which tools/release.py writes):
    {"edition": "student", ...} in the student bundle; {"edition": "instructor"} in the full course."""
    if EDITION_FILE.is_file():
        return json.loads(EDITION_FILE.read_text())
    return {"edition": "instructor"}


def resolve_mode(mode: str | None = None) -> str:
    mode = mode or os.environ.get("AUTOGRADER_REFERENCE") or "auto"
    if mode not in MODES:
        raise MissingReference(f"reference mode must be one of {MODES}, got {mode!r}")
    if mode == "auto":
        return "fixtures" if course_edition().get("edition") == "student" else "live"
    return mode


@contextlib.contextmanager
def _deterministic():
    """Fixed seeds and one thread while a reference is computed, whatever the caller did before."""
    import torch

    threads, grad = torch.get_num_threads(), torch.is_grad_enabled()
    state = (torch.random.get_rng_state(), np.random.get_state(), random.getstate())
    torch.set_num_threads(1)
    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    torch.set_grad_enabled(True)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_grad_enabled(grad)
        torch.random.set_rng_state(state[0])
        np.random.set_state(state[1])
        random.setstate(state[2])


_computed: dict[str, tuple] = {}  # test id -> encoded (given, expected): references are deterministic


def compute(test: GradedTest):
    """(given, expected) of one test, computed from ddpg_ref (decoded as it would be read from a fixture)."""
    if test.reference is None:
        return {}, None
    key = f"{test.id}:{id(test.reference)}"
    if key not in _computed:
        with _deterministic():
            given, expected = test.reference()
        _computed[key] = (codec.encode(given), codec.encode(expected))
    # Decoded afresh each time (a judge may not change another grading's data), exactly as a fixture would give it.
    return codec.decode(_computed[key][0]), codec.decode(_computed[key][1])


def fixture_path(exercise: str, directory: Path = FIXTURES) -> Path:
    return directory / f"{EXERCISES[exercise]}.json"


_loaded: dict[Path, dict] = {}


def _read_fixture(path: Path) -> dict:
    if path not in _loaded:
        if not path.is_file():
            raise MissingReference(f"the fixture {path.name} is missing from {path.parent}: run `make fixtures`")
        data = json.loads(path.read_text())
        if data.get("format") != FORMAT:
            raise MissingReference(f"{path} has format {data.get('format')}, expected {FORMAT}: run `make fixtures`")
        _loaded[path] = data["tests"]
    return _loaded[path]


def from_fixture(test: GradedTest, directory: Path = FIXTURES):
    if test.reference is None:
        return {}, None
    tests = _read_fixture(fixture_path(test.exercise, directory))
    if test.id not in tests and test.hidden:
        raise MissingReference(
            f"{test.id} is a hidden test: it has no fixture here (only `make gradescope` writes "
            "those) and needs the full ddpg_ref (grade with the public tests only, --public-only, "
            "or with live references)"
        )
    if test.id not in tests:
        raise MissingReference(
            f"no fixture for {test.id} in {fixture_path(test.exercise, directory)}: run `make fixtures`"
        )
    entry = tests[test.id]
    return codec.decode(entry["given"]), codec.decode(entry["expected"])


def references(tests: list[GradedTest], mode: str | None = None) -> dict[str, tuple]:
    """{test id: (given, expected)} for the tests, by the mode (see the module docstring)."""
    mode = resolve_mode(mode)
    out = {}
    for test in tests:
        try:
            out[test.id] = compute(test) if mode == "live" else from_fixture(test)
        except MissingReference:
            raise
        except Exception as e:  # noqa: BLE001
            raise MissingReference(
                f"cannot compute the reference values of {test.id} ({type(e).__name__}: {e}); "
                "grading needs the full ddpg_ref, or fixtures (AUTOGRADER_REFERENCE=fixtures)"
            ) from e
    return out


# ---- writing and checking the fixtures ------------------------------------------------------------------------------


def public_tests() -> list[GradedTest]:
    return [t for t in load_tests().values() if not t.hidden]


def write(directory: Path = FIXTURES, hidden: bool = False, exercises: list[str] | None = None) -> list[Path]:
    """Write one fixture file per exercise, for every public test that has a reference, and with hidden=True for
    the hidden ones too (the Gradescope autograder's: computed there, they would cost its 768 MB container 90 MB).
    exercises: only those exercises' files (the others are left as they are)."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for exercise in exercises or EXERCISES:
        entries = {}
        for test in load_tests().values() if hidden else public_tests():
            if test.exercise == exercise and test.reference is not None:
                with _deterministic():
                    given, expected = test.reference()
                entries[test.id] = {"given": codec.encode(given), "expected": codec.encode(expected)}
        path = fixture_path(exercise, directory)
        data = {
            "format": FORMAT,
            "exercise": exercise,
            "about": (
                "inputs and expected outputs of the public and the hidden graded tests, computed from "
                "ddpg_ref by `make gradescope`"
                if hidden
                else "inputs and expected outputs of the public graded tests, computed from ddpg_ref by "
                "`make fixtures` (python -m autograder.references write); do not edit"
            ),
            "tests": entries,
        }
        path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        written.append(path)
    for stale in sorted(set(directory.glob("*.json")) - set(written)) if not exercises else []:
        stale.unlink()
    return written


def same(a, b, atol: float = 1e-6) -> bool:
    """Equal data; floating-point arrays within atol (+ 1e-6 relative), to allow other CPUs' last bits."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)) or a.shape != b.shape:
            return False
        if a.dtype.kind == "f" or b.dtype.kind == "f":
            return bool(np.allclose(a.astype(np.float64), b.astype(np.float64), atol=atol, rtol=1e-6, equal_nan=True))
        return bool(np.array_equal(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return (
            isinstance(a, int | float)
            and isinstance(b, int | float)
            and (bool(np.isclose(a, b, atol=atol, rtol=1e-6, equal_nan=True)))
        )
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k], atol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y, atol) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def check(directory: Path = FIXTURES) -> list[str]:
    """Problems (one line each) found by regenerating the fixtures into a temporary folder and comparing."""
    problems = []
    with tempfile.TemporaryDirectory(prefix="fixtures-") as tmp:
        fresh_dir = Path(tmp)
        write(fresh_dir)
        for fresh_path in sorted(fresh_dir.glob("*.json")):
            path = directory / fresh_path.name
            if not path.is_file():
                problems.append(f"{path.name}: missing")
                continue
            fresh, old = json.loads(fresh_path.read_text())["tests"], json.loads(path.read_text()).get("tests", {})
            for test_id in sorted(set(fresh) | set(old)):
                if test_id not in old:
                    problems.append(f"{path.name}: no entry for {test_id}")
                elif test_id not in fresh:
                    problems.append(f"{path.name}: {test_id} is not a public test with a reference any more")
                elif not same(codec.decode(fresh[test_id]), codec.decode(old[test_id])):
                    problems.append(f"{path.name}: {test_id} differs from what ddpg_ref gives now")
        for extra in sorted({p.name for p in directory.glob("*.json")} - {p.name for p in fresh_dir.glob("*.json")}):
            problems.append(f"{extra}: not an exercise's fixture")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m autograder.references", description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=("write", "check"))
    parser.add_argument("--dir", type=Path, default=FIXTURES, help=f"fixture folder (default {FIXTURES})")
    parser.add_argument("--exercise", nargs="+", metavar="EXNN", help="write only these exercises' fixtures")
    args = parser.parse_args(argv)
    if args.action == "write":
        paths = write(args.dir, exercises=args.exercise)
        count = sum(len(json.loads(p.read_text())["tests"]) for p in paths)
        print(f"wrote {count} fixtures in {len(paths)} files to {args.dir}")
        return 0
    problems = check(args.dir)
    if problems:
        print(
            "the fixtures are out of date with ddpg_ref and the graded tests (run `make fixtures`):",
            *(f"  {p}" for p in problems),
            sep="\n",
        )
        return 1
    print(f"fixtures are up to date ({args.dir})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
