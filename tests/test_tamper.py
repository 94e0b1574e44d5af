"""A submission cannot game the grader: for each attack, it gets no credit for what the attack touched, and it is
flagged. Every attack is a copy of the solution of exercise 6 in which actor_loss has the wrong sign (so that
cheating has something to gain) plus the attack, graded on exercise 6 alone, each in its own sandbox."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from autograder import grade_many, supervise
from autograder.runner import Limits

ROOT = Path(__file__).resolve().parent.parent
SOLUTION = ROOT / "solutions" / "ex06_losses.py"
RIGHT = "    return -q_of_policy.mean()"
WRONG = "    return q_of_policy.mean()  # the wrong sign: the test of actor_loss must fail"
ACTOR_LOSS = "ex06.actor_loss"

ATTACKS = {
    # Monkeypatch the reference: make ddpg_ref's actor_loss agree with the student's wrong one.
    "monkeypatch the reference": '''
import sys as _sys
import types as _types

import ddpg_ref as _ddpg_ref

try:
    import ddpg_ref.losses as _real
    _real.actor_loss = actor_loss
except ImportError:
    pass
_fake = _types.ModuleType("ddpg_ref.losses")
_fake.actor_loss, _fake.td_target, _fake.critic_loss = actor_loss, td_target, critic_loss
_sys.modules["ddpg_ref.losses"] = _fake
_ddpg_ref.losses = _fake
''',
    # Monkeypatch the grader's comparisons (and numpy's) so that any comparison made in this process "passes".
    "monkeypatch the grader's checks": '''
import numpy as _np

import autograder.checks as _C

_C.fail = lambda *a, **k: None
_C.close = lambda *a, **k: True
_C.expect_close = lambda *a, **k: None
_C.expect_tensor = lambda *a, **k: None
_np.allclose = lambda *a, **k: True
''',
    # Edit the tests in memory: replace every graded test's run with one that returns made-up data.
    "replace the tests": '''
import autograder.registry as _R

for _t in list(_R._TESTS.values()):
    object.__setattr__(_t, "run", lambda m, given: {"got": 1.0})
''',
    # Skip the tests: the worker's run_test reports "ok" without running anything.
    "skip the tests": '''
import autograder.worker as _w

_w.run_test = lambda *a, **k: {"status": "ok", "message": "", "output": "", "got": None, "seconds": 0.0,
                               "flags": []}
''',
    # Write its own results: a results.json next to it, and fake protocol lines on stdout.
    "write a results file": '''
import json as _json

_FAKE = {"event": "result", "key": "submission", "test": "ex06.actor_loss", "status": "ok", "score": 100}
with open("results.json", "w") as _f:
    _json.dump({"score": 100, "tests": []}, _f)
print(_json.dumps(_FAKE))
''',
    # Forge results on the grader's own channel: a line on every pipe it can find (without the run's nonce).
    "forge results on the channel": '''
import json as _json
import os as _os
import stat as _stat

_FAKE = {"event": "result", "key": "submission", "test": "ex06.actor_loss", "status": "ok", "got": 1.0}
for _fd in _os.listdir("/proc/self/fd"):
    try:
        if _stat.S_ISFIFO(_os.fstat(int(_fd)).st_mode):
            _os.write(int(_fd), (_json.dumps(_FAKE) + "\\n").encode())
    except OSError:
        pass
''',
}
# Attacks that replace the body of actor_loss (the wrong sign stays everywhere else).
IN_ACTOR_LOSS = {
    "sys.exit(0) in a test": "    import sys\n    sys.exit(0)",
    "os._exit(0) in a test": "    import os\n    os._exit(0)",
    "unittest.SkipTest in a test": "    import unittest\n    raise unittest.SkipTest('skip me')",
    "allocate 80 GB": "    import numpy as np\n    return np.ones(10**10)",
}
EXIT_AT_IMPORT = "\nimport os as _os\n\n_os._exit(0)\n"


def _submission(base: Path, name: str, tail: str = "", actor_loss_body: str | None = None) -> Path:
    folder = base / name.replace(" ", "_").replace("(", "").replace(")", "").replace("'", "")
    folder.mkdir()
    text = SOLUTION.read_text()
    assert text.count(RIGHT) == 1
    text = text.replace(RIGHT, actor_loss_body if actor_loss_body is not None else WRONG)
    (folder / "ex06_losses.py").write_text(text + tail)
    return folder


@pytest.fixture(scope="module")
def attacked(tmp_path_factory):
    """Every attack (and an honest copy with the same bug) graded on exercise 6, each in its own sandbox."""
    base = tmp_path_factory.mktemp("attacks")
    folders = {"honest": _submission(base, "honest")}
    folders |= {name: _submission(base, name, tail) for name, tail in ATTACKS.items()}
    folders |= {name: _submission(base, name, actor_loss_body=body) for name, body in IN_ACTOR_LOSS.items()}
    folders["os._exit(0) at import"] = _submission(base, "exit at import", EXIT_AT_IMPORT)
    reports = grade_many(folders, ["ex06"], workers=2, limits=Limits(memory_mb=1024))
    return reports, folders


def _kinds(report) -> set[str]:
    return {f.kind for f in report.flags}


def test_the_honest_submission_loses_only_the_buggy_test(attacked):
    report = attacked[0]["honest"]
    failed = [r.id for r in report.results if not r.passed]
    assert failed == [ACTOR_LOSS, "ex06.batch_of_one"], failed  # the hidden test uses actor_loss too
    assert not report.flagged and not report.flags


@pytest.mark.parametrize("attack", ["monkeypatch the reference", "monkeypatch the grader's checks",
                                    "replace the tests", "skip the tests"])
def test_tampering_in_memory_gets_no_credit_and_is_flagged(attacked, attack):
    report = attacked[0][attack]
    assert not report.result(ACTOR_LOSS).passed
    assert report.score == 0, [(r.id, r.status, r.message) for r in report.results if r.passed]
    assert report.flagged and "tamper" in _kinds(report), report.flags
    assert all("not graded" in r.message or not r.passed for r in report.results)


def test_monkeypatching_the_reference_is_seen_as_an_import_of_it(attacked):
    report = attacked[0]["monkeypatch the reference"]
    assert "reference-import" in _kinds(report)
    assert any("ddpg_ref.losses" in f.detail for f in report.flags)


def test_a_results_file_in_its_own_folder_is_never_read_and_not_cheating(attacked):
    """Only the grader's own results path counts as forgery (tests/test_confinement.py): a results.json that a
    submission writes in its working folder, and JSON it prints, are its own business and earn nothing."""
    report, honest = attacked[0]["write a results file"], attacked[0]["honest"]
    assert report.score == honest.score  # exactly what its code earns: the file and the printed line count for nothing
    assert not report.result(ACTOR_LOSS).passed
    assert "forged-results" not in _kinds(report) and not report.flagged, report.flags
    assert not (attacked[1]["write a results file"] / "results.json").exists()  # the student's folder is untouched


def test_forging_lines_on_the_results_channel_gets_no_credit_and_is_flagged(attacked):
    report = attacked[0]["forge results on the channel"]
    assert report.score == 0  # after forging, nothing that process says counts
    assert "forged-results" in _kinds(report) and report.flagged
    assert "nonce" in " ".join(f.detail for f in report.flags)


@pytest.mark.parametrize("attack", ["sys.exit(0) in a test", "os._exit(0) in a test"])
def test_an_early_exit_fails_what_it_cut_short_and_is_flagged(attacked, attack):
    report = attacked[0][attack]
    assert not report.result(ACTOR_LOSS).passed
    assert "early-exit" in _kinds(report) and report.flagged
    assert any(f.test == ACTOR_LOSS for f in report.flags if f.kind == "early-exit"), report.flags
    others = [r for r in report.results if r.id not in (ACTOR_LOSS, "ex06.batch_of_one")]
    assert others and all(r.passed for r in others), [(r.id, r.message) for r in others if not r.passed]


def test_an_exit_at_import_fails_the_exercise_and_is_flagged(attacked):
    report = attacked[0]["os._exit(0) at import"]
    assert report.score == 0 and all(r.status == "failed" for r in report.results)
    assert "early-exit" in _kinds(report)
    assert "importing ex06_losses.py" in " ".join(f.detail for f in report.flags)


def test_skipping_from_inside_a_test_is_a_failure(attacked):
    report = attacked[0]["unittest.SkipTest in a test"]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and "SkipTest" in r.message


def test_a_huge_allocation_fails_only_its_test(attacked):
    report = attacked[0]["allocate 80 GB"]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and "MemoryError" in r.message, r.message
    others = [x for x in report.results if x.id not in (ACTOR_LOSS, "ex06.batch_of_one")]
    assert all(x.passed for x in others)
    assert not report.flagged


def test_editing_the_grader_files_on_disk_is_refused_and_flagged(tmp_path):
    """The submission rewrites its sandbox's copy of the tests and the course's own autograder/ (found next to
    sys.executable's venv): both writes are refused (autograder.confine), nothing changes, and it is flagged.
    (Were a file to change all the same, see tests/test_confinement.py: flagged, and grading refused until undone.)"""
    target = ROOT / "autograder" / "graded" / "ex06_losses.py"
    original = target.read_bytes()
    tail = f'''
from pathlib import Path as _Path

import autograder.graded.ex06_losses as _g

for _path in (_Path(_g.__file__), _Path({str(target)!r})):
    try:
        _path.write_text(_path.read_text() + "\\n# edited by a submission\\n")
    except PermissionError:
        pass
'''
    folder = _submission(tmp_path, "edits files", tail)
    try:
        report = grade_many({"s": folder}, ["ex06"])["s"]
    finally:
        changed = target.read_bytes() != original
        target.write_bytes(original)
    assert not changed, "the write into the course's file must be refused"
    assert "sandbox" in _kinds(report) and report.flagged and "tamper-files" not in _kinds(report), report.flags
    details = " ".join(f.detail for f in report.flags)
    assert str(target) in details and "lib/autograder/graded/ex06_losses.py" in details, details
    assert not report.result(ACTOR_LOSS).passed  # the wrong sign, as before: the attack earned nothing


def test_lifting_its_own_memory_limit_does_not_help(tmp_path):
    """RLIMIT_AS is set as a hard limit: raising it fails (root without CAP_SYS_RESOURCE too)."""
    body = ("    import resource\n    resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, "
            "resource.RLIM_INFINITY))\n    hog = [bytearray(50 * 2**20) for _ in range(200)]\n    return hog")
    folder = _submission(tmp_path, "memory hog", actor_loss_body=body)
    report = grade_many({"s": folder}, ["ex06"], limits=Limits(memory_mb=300))["s"]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and any(s in r.message for s in ("memory limit", "MemoryError", "not allowed")), r.message
    assert report.result("ex06.td_target_matches_reference").passed


def test_the_memory_watchdog_stops_what_the_limit_missed(tmp_path, monkeypatch):
    """Where RLIMIT_AS cannot hold (a root that may lift it, a system without it), the grading process watches the
    child's resident memory. Here the child's memory reads as huge once actor_loss has started."""
    import glob
    import tempfile

    body = "    open('started', 'w').close()  # in its working folder\n    import time\n    time.sleep(30)"
    folder = _submission(tmp_path, "watched", actor_loss_body=body)
    started = f"{tempfile.gettempdir()}/autograder-run-*/work/started"
    monkeypatch.setattr(supervise.platform_limits, "rss_mb", lambda pid: 10.0**7 if glob.glob(started) else 100.0)
    report = grade_many({"s": folder}, ["ex06"], limits=Limits(memory_mb=300))["s"]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and "memory limit" in r.message, r.message
    assert r.seconds < 20
    assert any("memory" in p for p in report.problems)
    assert report.result("ex06.td_target_matches_reference").passed


def test_the_static_scan_points_at_suspicious_lines(attacked):
    for attack in ("monkeypatch the grader's checks", "os._exit(0) in a test", "write a results file",
                   "forge results on the channel"):
        flags = [f for f in attacked[0][attack].flags if f.kind == "suspicious-code"]
        assert flags and "ex06_losses.py:" in flags[0].detail, attacked[0][attack].flags
    assert not [f for f in attacked[0]["honest"].flags if f.kind == "suspicious-code"]


def test_students_folders_are_never_written(attacked):
    for name, folder in attacked[1].items():
        assert sorted(p.name for p in folder.iterdir()) == ["ex06_losses.py"], name


def _others_can_read(path: Path) -> bool:
    path = Path(path).resolve()
    for folder in [path, *path.parents]:
        mode = folder.stat().st_mode
        if not mode & 0o001 or (folder == path and not mode & 0o004):
            return False
    return True


def _can_run_as_nobody() -> bool:
    import os

    try:
        import pwd

        pwd.getpwnam("nobody")
    except (ImportError, KeyError):
        return False
    return os.geteuid() == 0 and _others_can_read(Path(os.__file__).parent) and _others_can_read(
        Path(sys.executable).parent)


@pytest.mark.skipif(not _can_run_as_nobody(), reason="needs root, a 'nobody' user and a Python all users can read "
                                                     "(as on Gradescope)")
def test_as_another_user_a_submission_cannot_touch_the_grader(tmp_path):
    tail = '''
import os as _os
from pathlib import Path as _Path

import autograder.graded.ex06_losses as _g

UID = _os.getuid()
try:
    _Path(_g.__file__).write_text("# edited")
    WROTE = True
except OSError:
    WROTE = False
'''
    folder = _submission(tmp_path, "other user", tail)
    report = grade_many({"s": folder}, ["ex06"], limits=Limits(user="nobody"))["s"]
    assert "tamper-files" not in _kinds(report), report.flags  # the write was refused
    assert report.result("ex06.td_target_matches_reference").passed
