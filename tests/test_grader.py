"""Proof that the autograder grades: full marks for solutions/, zero for fresh exercises, and every mutant (one classic
bug each) loses the points of the test meant to catch it, with a message that names the mistake. Plus the grader's
own promises: time limits, crashes, import errors and printing stay inside one test or one exercise, and results.json
has Gradescope's shape."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from autograder import grade, grade_many, supervise
from autograder import report as grade_report
from autograder.registry import EXERCISES, load_tests
from tests.mutants import MUTANTS

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"


@pytest.fixture(scope="session")
def solutions_report():
    started = time.perf_counter()
    report = grade(SOLUTIONS)
    return report, time.perf_counter() - started


@pytest.fixture(scope="session")
def fresh_exercises(tmp_path_factory) -> Path:
    """exercises/ generated now from solutions/ (not the committed copy, which test_exercises_sync checks)."""
    out = tmp_path_factory.mktemp("fresh") / "exercises"
    subprocess.run([sys.executable, str(ROOT / "tools" / "make_exercises.py"), "--solutions", str(SOLUTIONS),
                    "--exercises", str(out)], check=True, capture_output=True)
    return out


@pytest.fixture(scope="session")
def mutant_reports(tmp_path_factory, fresh_exercises):
    """Every mutant graded on its own exercise, plus the fresh exercises, in two grading processes side by side."""
    base = tmp_path_factory.mktemp("mutants")
    folders = {m.name: m.apply(SOLUTIONS, base / f"m{i:02d}") for i, m in enumerate(MUTANTS)}
    only = {m.name: [m.exercise] for m in MUTANTS}
    started = time.perf_counter()
    reports = grade_many({**folders, "fresh exercises": fresh_exercises}, workers=2, per_submission_exercises=only,
                         isolate=False)  # trusted submissions may share grading processes (faster)
    return reports, time.perf_counter() - started


def test_solutions_score_full_marks(solutions_report, terminal_summary):
    report, seconds = solutions_report
    failed = [f"{r.id}: {r.status}: {r.message}" for r in report.results if not r.passed]
    assert not failed, "the solutions must pass every graded test:\n" + "\n".join(failed)
    assert report.score == report.max_score == sum(t.points for t in load_tests().values())
    assert {r.exercise for r in report.results} == set(EXERCISES)
    assert not report.flags and not report.problems, "an honest submission must not be flagged"
    terminal_summary("autograder: solutions/",
                     f"{report.score:g} / {report.max_score:g} points, {len(report.results)} tests, graded in "
                     f"{seconds:.1f} s wall time")


def test_fresh_exercises_score_zero_all_not_attempted(mutant_reports):
    report = mutant_reports[0]["fresh exercises"]
    assert len(report.results) == len(load_tests())
    wrong = [f"{r.id}: {r.status}: {r.message}" for r in report.results if r.status != "not_attempted"]
    assert not wrong, "every graded test of the blank exercises must report 'not attempted':\n" + "\n".join(wrong)
    assert report.score == 0
    for r in report.results:
        assert r.message.startswith("not attempted yet (Exercise "), r.message
        assert "Traceback" not in r.details()


def test_every_mutant_is_caught(mutant_reports, terminal_summary):
    reports, seconds = mutant_reports
    rows, problems = [], []
    for mutant in MUTANTS:
        report = reports[mutant.name]
        caught = report.result(mutant.catches)
        lost = report.max_score - report.score
        also = [r.id.split(".", 1)[1] for r in report.results if not r.passed and r.id != mutant.catches]
        rows.append((mutant.name, mutant.catches, f"{caught.points - caught.score:g}/{caught.points:g}", f"{lost:g}",
                     ", ".join(also) or "-"))
        if caught.passed:
            problems.append(f"{mutant.name}: {mutant.catches} passed; it must catch this bug")
        elif caught.status != "failed":
            problems.append(f"{mutant.name}: {mutant.catches} is {caught.status}, expected failed")
        elif not re.search(mutant.message, caught.message, re.DOTALL):
            problems.append(f"{mutant.name}: {mutant.catches} failed, but its message does not match "
                            f"{mutant.message!r}:\n    {caught.message}")
    widths = [max(len(str(r[i])) for r in [*rows, _HEADER]) for i in range(len(_HEADER))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in [_HEADER, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(f"{len(MUTANTS)} mutants graded (each on its own exercise) in {seconds:.1f} s, with the blank "
                 "exercises, in 2 processes")
    table = "\n".join(lines)
    print(table)
    terminal_summary("autograder: mutation table (mutant -> the test that caught it)", table)
    assert not problems, "\n".join(problems)


_HEADER = ("mutant", "caught by", "its points lost", "exercise points lost", "other tests failing")


def test_mutants_match_the_solutions():
    for mutant in MUTANTS:
        text = (SOLUTIONS / mutant.file).read_text()
        assert text.count(mutant.original) == 1, f"mutant {mutant.name!r}: snippet not found exactly once"
        assert mutant.catches in load_tests(), f"mutant {mutant.name!r}: no graded test {mutant.catches}"
        assert mutant.catches.startswith(mutant.exercise + ".")


# ---- the grader's own promises --------------------------------------------------------------------------------------

_HANG = "    while True:\n        pass\n"
_HANG_BLOCKING_ALARM = ("    import signal\n    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})\n"
                        "    while True:\n        pass\n")


def _sabotage(path: Path, original: str, replacement: str) -> None:
    text = path.read_text()
    assert text.count(original) == 1, original
    path.write_text(text.replace(original, replacement))


@pytest.fixture(scope="module")
def robustness_report(tmp_path_factory, monkeypatch_module):
    """A submission whose code hangs, hangs with the alarm blocked, kills its process, fails to import, and prints."""
    import shutil

    sub = tmp_path_factory.mktemp("robust") / "submission"
    shutil.copytree(SOLUTIONS, sub, ignore=shutil.ignore_patterns("__pycache__"))
    _sabotage(sub / "ex04_target_networks.py", "def make_target(net: nn.Module) -> nn.Module:\n",
              "def make_target(net: nn.Module) -> nn.Module:\n" + _HANG)
    scale_line = "    scale = (np.asarray(action_high)"
    _sabotage(sub / "ex05_noise.py", scale_line, _HANG_BLOCKING_ALARM + scale_line)
    _sabotage(sub / "ex06_losses.py", "    return -q_of_policy.mean()", "    import os\n    os._exit(3)")
    _sabotage(sub / "ex03_networks.py", "import torch\n", "import torch\n\nraise RuntimeError('broken on purpose')\n")
    _sabotage(sub / "ex02_replay_buffer.py", "        i = self.index\n",
              "        print('hello from add')\n        i = self.index\n")
    monkeypatch_module.setattr(supervise, "GRACE", 2.0)
    started = time.perf_counter()
    report = grade(sub, ["ex02", "ex03", "ex04", "ex05", "ex06"], timeout=2.0, include_hidden=False)
    return report, time.perf_counter() - started


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def test_a_hanging_function_fails_only_its_test(robustness_report):
    report, _ = robustness_report
    r = report.result("ex04.make_target")
    assert r.status == "failed" and "time limit" in r.message and "within 2 s" in r.message, r.message
    assert "ex04_target_networks.py, line" in r.message, "the message should point at the student's loop"
    assert all(x.passed for x in report.for_exercise("ex04") if x.id != "ex04.make_target")


def test_a_hang_that_blocks_the_alarm_is_stopped_by_the_watchdog(robustness_report):
    report, seconds = robustness_report
    r = report.result("ex05.explore")
    assert r.status == "failed" and "stopped from outside" in r.message, r.message
    assert all(x.passed for x in report.for_exercise("ex05") if x.id != "ex05.explore")
    assert seconds < 60


def test_a_process_crash_fails_only_that_test(robustness_report):
    report, _ = robustness_report
    r = report.result("ex06.actor_loss")
    assert r.status == "failed" and "died" in r.message and "exit code 3" in r.message, r.message
    assert all(x.passed for x in report.for_exercise("ex06") if x.id != "ex06.actor_loss")


def test_an_import_error_fails_only_its_exercise_with_one_message(robustness_report):
    report, _ = robustness_report
    first, *others = report.for_exercise("ex03")
    for r in (first, *others):
        assert r.status == "failed", r
        assert "could not import ex03_networks.py: RuntimeError: broken on purpose" in r.message, r.message
        assert "ex03_networks.py, line" in r.message
        assert "hint:" not in r.details(hints=2), "a module that cannot be imported says so, with no test's hint"
    assert first.message in report.table() and report.table().count("RuntimeError: broken on purpose") == 1
    assert others and all(r.same_as == first.id and "the same failure as above" in r.details() for r in others)
    assert all(r.passed for r in report.for_exercise("ex02"))


def test_student_printing_is_captured_per_test(robustness_report, capsys):
    report, _ = robustness_report
    r = report.result("ex02.len")
    assert r.passed and "hello from add" in r.output
    assert "hello from add" in r.details()
    assert "hello from add" not in capsys.readouterr().out


def test_results_json_has_gradescope_shape(robustness_report, tmp_path):
    report, _ = robustness_report
    path = report.write_json(tmp_path / "results.json")
    data = json.loads(path.read_text())
    assert {"score", "output", "visibility", "stdout_visibility", "tests"} <= set(data)
    assert data["score"] == report.score
    assert len(data["tests"]) == len(report.results)
    for test in data["tests"]:
        assert set(test) == {"name", "score", "max_score", "status", "output", "output_format", "visibility"}
        assert test["status"] in ("passed", "failed")
        assert test["visibility"] in ("visible", "hidden", "after_due_date", "after_published")
        assert 0 <= test["score"] <= test["max_score"]
    assert any("time limit" in t["output"] for t in data["tests"])


def test_results_json_feedback_is_markdown():
    """Gradescope renders each test's output as Markdown: the observation, expected against got, the hint quoted,
    underscores escaped, long values folded; the plain-text variant is the terminal's."""
    long_print = "".join(f"line {i}\n" for i in range(40))
    results = [
        grade_report.TestResult("ex06.a", "ex06", "actor_loss sign", 2, 0, "failed",
                   message="actor_loss of a batch of one: expected array of shape () [0.39], got tensor of shape () "
                           "[-0.39] (largest difference 0.78)", hint="The optimiser *minimises*.", code_hint="sign",
                   output=long_print),
        grade_report.TestResult("ex06.b", "ex06", "td_target detached", 1, 0, "failed",
                   message="the TD target still requires grad: expected " + "x" * 900 + ", got y"),
        grade_report.TestResult("ex06.c", "ex06", "passes", 1, 1, "passed"),
    ]
    report = grade_report.GradeReport("s", results)
    data = report.to_gradescope()
    assert data["test_output_format"] == "md" and {t["output_format"] for t in data["tests"]} == {"md"}
    first, second, third = (t["output"] for t in data["tests"])
    assert "**actor\\_loss of a batch of one**" in first
    assert "| `array of shape () [0.39]` | `tensor of shape () [-0.39]` |" in first
    assert "largest difference 0.78" in first and "> **Hint:** The optimiser \\*minimises\\*." in first
    assert "`check(\"ex06\", hints=2)`" in first and "sign" not in first.split("hints=2")[-1]  # level 1: no pointer
    assert "line 11\n... (28 more lines)" in first and "line 12" not in first
    assert "(500 more characters)" in second and "x" * 401 not in second
    assert third == ""
    plain = report.to_gradescope(markdown=False)
    assert plain["tests"][0]["output"] == report._details(results[0]) and plain["test_output_format"] == "text"
    assert "line 39" in plain["tests"][0]["output"]


def test_cli_exit_codes_and_output(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "autograder", *args], capture_output=True, text=True, cwd=ROOT,
                              timeout=120)

    bad = run("--submission", str(tmp_path / "missing"))
    assert bad.returncode == 2 and "does not exist" in bad.stderr
    unknown = run("--exercise", "ex42")
    assert unknown.returncode == 2 and "valid exercises: ex01" in unknown.stderr
    out = tmp_path / "results.json"
    ok = run("--submission", str(SOLUTIONS), "--exercise", "ex06", "--json", str(out), "--public-only")
    assert ok.returncode == 0, ok.stderr
    worth = sum(t.points for t in load_tests(["ex06"]).values() if t.exercise == "ex06" and not t.hidden)
    assert "ex06  TD target and losses" in ok.stdout and f"Total: {worth:g} / {worth:g} points" in ok.stdout
    assert json.loads(out.read_text())["score"] == worth


def test_check_helper_grades_one_exercise(capsys):
    from autograder import check

    report = check("ex06", submission=SOLUTIONS)
    assert report.score == report.max_score > 0 and report.exercises() == ["ex06"]
    assert report.results and not any(r.hidden for r in report.results), "a student's check: public tests only"
    assert "ex06  TD target and losses" in capsys.readouterr().out
    blank = check("ex04", show=False)  # the committed exercises/ (blank unless a student has worked there)
    assert blank.exercises() == ["ex04"]


def test_hints_come_in_tiers_the_code_hint_on_request_or_on_a_second_failure(tmp_path):
    """A failure shows what was observed and the concept; the pointer into the code comes with hints=2, or when the
    same test fails again in a later check."""
    from autograder import check, notebook

    mutant = next(m for m in MUTANTS if m.catches == "ex06.td_target_matches_reference")
    sub = mutant.apply(SOLUTIONS, tmp_path / "sub")
    notebook._failed_before.clear()
    first = check("ex06", submission=sub, show=False)
    failed = [r for r in first.results if r.status == "failed"]
    assert failed and all(r.code_hint for r in failed), "every failing test should have a code hint to ask for"
    table = first.table()
    assert all(r.hint in table for r in failed if r.hint)
    assert not any(r.code_hint in table for r in failed), "the code hint appears only on request"
    assert 'check("ex06", hints=2)' in table
    again = check("ex06", submission=sub, show=False)
    assert all(r.code_hint in again.table() for r in failed), "a second failing check shows the code hint"
    asked = check("ex06", submission=sub, show=False, hints=2)
    assert all(r.code_hint in asked.table() for r in failed)
    with pytest.raises(ValueError, match="hints must be 1 or 2"):
        check("ex06", submission=sub, show=False, hints=3)


def test_a_checked_report_is_shown_once_in_a_notebook(monkeypatch):
    """check("ex02") ending a notebook cell shows the table once, and no stray <GradeReport ...> line."""
    from IPython import display as ipd

    from autograder.report import GradeReport

    shown = []
    monkeypatch.setattr(ipd, "display", lambda obj: shown.append(obj))
    report = GradeReport("sub", [])
    report.show()  # what check() does in a notebook
    report._ipython_display_()  # what IPython does with the cell's value
    assert len(shown) == 1 and "<GradeReport" not in shown[0].data
    report._ipython_display_()  # shown again when asked later
    assert len(shown) == 2


def test_a_scalar_keeps_its_shape_in_the_feedback():
    import torch

    from autograder import codec
    from autograder.checks import describe, fmt, seen

    back = codec.decode(codec.encode(seen(torch.tensor(1.5))))
    assert back.shape == () and back.value.shape == () and "shape ()" in fmt(back) and describe(back).endswith("()")
