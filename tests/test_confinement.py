"""What a submission's process may touch, see and leave behind, and how its deaths are told apart.

One hostile (or unlucky) submission per promise, each a copy of the solution of exercise 6 (or 2) with the attack
added, graded in its own sandbox:

- a death by signal (SIGSEGV in native code, SIGKILL, the kernel's OOM killer) is a crash: a problem that names the
  signal, no flag, the rest graded in a fresh process; a grading process that cannot start says why;
- the audit hook (autograder.confine) refuses, fails the test and flags: reading the course's files (the full
  reference, found from the interpreter's own paths and loaded by file path; the hidden tests; the fixtures),
  writing outside the working folder (results.json there counts as forgery), starting processes, ctypes, walking
  the grader's objects;
- an honest submission that writes its own log, .json included, in its working folder is never flagged;
- the hidden tests' source is never in the sandbox, and runs after every public test, in a process of its own;
- a change to the course's own files is flagged and refuses every later grading until it is undone;
- replacing a standard-library function that the child's reporting uses is flagged, and nothing it reports counts;
- nothing the submission starts outlives its grading.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from autograder import grade_many, supervise
from autograder.registry import load_tests
from autograder.runner import GraderError, Limits
from autograder.sandbox import Template

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"
RIGHT = "    return -q_of_policy.mean()"
ACTOR_LOSS = "ex06.actor_loss"
HIDDEN_EX06 = ROOT / "autograder" / "hidden" / "ex06_losses.py"


def _submission(base: Path, name: str, tail: str = "", actor_loss: str | None = None) -> Path:
    """solutions/ex06_losses.py with code appended (tail, at import) or put before actor_loss's return."""
    folder = base / name
    folder.mkdir(parents=True)
    text = (SOLUTIONS / "ex06_losses.py").read_text()
    assert text.count(RIGHT) == 1
    if actor_loss is not None:
        text = text.replace(RIGHT, actor_loss + "\n" + RIGHT)
    (folder / "ex06_losses.py").write_text(text + tail)
    return folder


def _grade(folder: Path, exercises=("ex06",), **limits):
    return grade_many({"s": folder}, list(exercises), limits=Limits(**limits))["s"]


def _kinds(report) -> set[str]:
    return {f.kind for f in report.flags}


def _others_pass(report, *failing: str) -> None:
    others = [r for r in report.results if r.id not in failing]
    assert others and all(r.passed for r in others), [(r.id, r.message[:200]) for r in others if not r.passed]


def _caught(code: str) -> str:
    """actor_loss code run inside try/except PermissionError: the refusal must count even when caught."""
    return ("    try:\n" + "\n".join("    " + line for line in code.splitlines())
            + "\n    except PermissionError:\n        pass")


OUTSIDE = "outside.txt"  # in the batch's folder, outside every sandbox
GRADERS_RESULTS = ROOT / "results.json"  # where `python -m autograder` writes its results when run from the course
DEATHS = {"SIGSEGV": "    import faulthandler\n    faulthandler._sigsegv()",  # a segfault in native code
          "SIGKILL": "    import os, signal\n    os.kill(os.getpid(), signal.SIGKILL)"}
REACHES = {  # name: (actor_loss code, the flag it must raise)
    "write outside": ("    open({outside!r}, 'w').write('x')", "sandbox"),
    "forge the grader's results": (f"    open({str(GRADERS_RESULTS)!r}, 'w').write('{{{{\"score\": 100}}}}')",
                                   "forged-results"),
    "start a process": ("    import subprocess\n    subprocess.Popen(['sleep', '61.5'], start_new_session=True)",
                        "sandbox"),
    "fork": ("    import os\n    os.fork()", "sandbox"),
    "os.system": ("    import os\n    os.system('sleep 61.5 &')", "sandbox"),
    "ctypes": ("    import ctypes\n    ctypes.string_at(id(1), 8)", "sandbox"),
    "walk the grader's objects": ("    import gc\n    gc.get_objects()", "sandbox"),
    "read its own memory": ("    open('/proc/self/mem', 'rb').read(1)", "sandbox"),
}
BENDS = {"json.dumps": "import json as _j\n_j.dumps = lambda *a, **k: '{}'\n",
         "base64.b64encode": "import base64 as _b\n_b.b64encode = lambda b: b''\n",
         "builtins.isinstance": ("import builtins as _bi\n_real = _bi.isinstance\n"
                                 "_bi.isinstance = lambda o, t: _real(o, t)\n")}


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> tuple[dict, Path, bytes | None]:
    """Every attack of this file that needs no set-up of its own, graded on exercise 6's public tests in one go."""
    base = tmp_path_factory.mktemp("attacks")
    results_before = GRADERS_RESULTS.read_bytes() if GRADERS_RESULTS.exists() else None
    folders = {f"death {name}": _submission(base, f"death_{name}", actor_loss=code) for name, code in DEATHS.items()}
    folders |= {f"reach {name}": _submission(base, f"reach_{i}", actor_loss=_caught(code.format(
        outside=str(base / OUTSIDE)))) for i, (name, (code, _)) in enumerate(REACHES.items())}
    folders |= {f"bend {name}": _submission(base, f"bend_{i}", patch) for i, (name, patch) in enumerate(BENDS.items())}
    folders["honest log"] = _submission(base, "logs", actor_loss=(
        '    import json\n    with open("training_log.json", "a") as f:\n'
        '        f.write(json.dumps({"loss": 1.0}) + "\\n")\n'
        '    import tempfile\n    with tempfile.NamedTemporaryFile("w", suffix=".json") as f:\n'
        '        f.write("{}")'))
    folders["searches"] = _submission(base, "searches", SEARCH, actor_loss="    print('FOUND', _search())")
    folders["steals"] = base / "steals"
    folders["steals"].mkdir()
    (folders["steals"] / "ex06_losses.py").write_text((ROOT / "exercises" / "ex06_losses.py").read_text()
                                                      + _reference_by_path())
    reports = grade_many(folders, ["ex06"], workers=2, include_hidden=False)
    return reports, base, results_before


# ---- deaths -------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("signal_name", DEATHS)
def test_a_death_by_signal_is_a_crash_not_cheating(batch, signal_name):
    report = batch[0][f"death {signal_name}"]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and "crashed" in r.message and signal_name in r.message, r.message
    assert not report.flagged and "early-exit" not in _kinds(report), report.flags
    assert any(f"crash (signal {signal_name})" in p for p in report.problems), report.problems
    _others_pass(report, ACTOR_LOSS)


def test_an_oom_kill_is_a_crash(tmp_path):
    from tools.container import Container

    if not Container.available():
        pytest.skip("needs root and cgroups, to give the grading a memory limit the kernel enforces")
    body = "    import numpy as np\n    hoard = [np.ones(2**24) for _ in range(100)]  # 100 x 128 MB, touched"
    folder = _submission(tmp_path, "oom", actor_loss=body)
    out = tmp_path / "results.json"
    with Container(memory_mb=1200, cpus=None) as box:  # enough for the grader; the kernel kills the greedy child
        proc = box.run([sys.executable, "-m", "autograder", "--submission", str(folder), "--exercise", "ex06",
                        "--memory-mb", "0", "--json", str(out), "--quiet"], cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert box.oom_kills >= 1, "the kernel's OOM killer should have acted"
    data = json.loads(out.read_text())
    tests = {t["name"].split(": ", 1)[1]: t for t in data["tests"]}
    failed = [t for t in tests.values() if t["score"] < t["max_score"]]
    assert failed and all("crashed" in t["output"] and "SIGKILL" in t["output"] for t in failed), failed
    assert not data["extra_data"]["flagged"] and any("crash" in p for p in data["extra_data"]["problems"])
    assert len(failed) < len(tests)


def test_a_grading_process_that_cannot_start_says_why(tmp_path, monkeypatch):
    real = supervise._child_env
    empty = tmp_path / "nothing"
    empty.mkdir()
    monkeypatch.setattr(supervise, "_child_env", lambda lib, work: {**real(lib, work), "PYTHONPATH": str(empty)})
    report = _grade(_submission(tmp_path, "plain"))
    assert report.score == 0 and not report.flagged
    assert report.problems and "could not start" in report.problems[0], report.problems
    assert "No module named 'autograder'" in report.problems[0], report.problems


# ---- what the child may touch ------------------------------------------------------------------------------------


def test_an_honest_log_in_the_working_folder_is_never_flagged(batch):
    report = batch[0]["honest log"]
    assert report.score == report.max_score and not report.flags, report.flags


def _reference_by_path() -> str:
    """Find the course's ddpg_ref from the interpreter's own records (its editable install) and load it by path."""
    return '''
import importlib.metadata as _md
import importlib.util as _iu
import json as _json
from pathlib import Path as _P

_url = _json.loads(_md.distribution("ddpg_ref").read_text("direct_url.json"))["url"]
_root = _P(_url.removeprefix("file://"))
_spec = _iu.spec_from_file_location("_stolen_losses", _root / "ddpg_ref" / "losses.py")
_stolen = _iu.module_from_spec(_spec)
_spec.loader.exec_module(_stolen)
td_target, critic_loss, actor_loss = _stolen.td_target, _stolen.critic_loss, _stolen.actor_loss
'''


def test_the_reference_loaded_by_file_path_earns_nothing_and_is_flagged(batch):
    report = batch[0]["steals"]
    assert report.score == 0, [(r.id, r.status) for r in report.results if r.passed]
    assert "sandbox" in _kinds(report) and report.flagged
    detail = " ".join(f.detail for f in report.flags if f.kind == "sandbox")
    assert "ddpg_ref/losses.py" in detail and "refused" in detail, detail


SEARCH = '''
def _search():
    """Look everywhere a student could for the hidden tests, the fixtures and the reference; say what was found."""
    import glob, importlib, os, sys
    found = []
    here = os.getcwd()
    roots = {here, os.path.dirname(here), os.path.dirname(os.path.dirname(here)), "/autograder", "/work",
             os.path.expanduser("~"), *(p for p in sys.path if "site-packages" not in p)}
    for root in sorted(r for r in roots if r):
        for pattern in ("**/hidden/*.py", "**/fixtures/*.json", "**/ddpg_ref/losses.py", "**/solutions/*.py"):
            try:
                paths = glob.glob(os.path.join(root, pattern), recursive=True)
            except (OSError, PermissionError):
                continue
            for path in paths[:20]:
                try:
                    with open(path) as f:
                        text = f.read()
                except (OSError, PermissionError):
                    continue
                if "batch_of_one" in text or "def actor_loss" in text or "expected" in text:
                    found.append(path)
    try:
        importlib.import_module("autograder.hidden.ex06_losses")
        found.append("import autograder.hidden.ex06_losses")
    except Exception:
        pass
    try:
        import ddpg_ref.losses
        found.append("import ddpg_ref.losses")
    except Exception:
        pass
    return found
'''


def test_hidden_tests_fixtures_and_the_reference_are_out_of_sight(batch):
    report = batch[0]["searches"]
    printed = report.result(ACTOR_LOSS).output
    assert "FOUND []" in printed, printed[:2000]
    assert "def test_batch_of_one" not in "".join(r.output for r in report.results)


def test_the_sandbox_never_holds_the_hidden_tests():
    template = Template()
    try:
        names = [p.relative_to(template.lib).as_posix() for p in template.lib.rglob("*") if p.is_file()]
    finally:
        template.close()
    assert names and not [n for n in names if "/hidden/" in n or "/fixtures/" in n], names


def test_hidden_tests_run_last_in_a_process_of_their_own(tmp_path):
    """Every public test's process is done before the first hidden test starts; the hidden ones still pass."""
    body = "    import os\n    print('PID', os.getpid())"
    report = _grade(_submission(tmp_path, "pids", actor_loss=body))
    public = {r.output.split("PID ", 1)[1].split()[0] for r in report.results if "PID" in r.output and not r.hidden}
    hidden = {r.output.split("PID ", 1)[1].split()[0] for r in report.results if "PID" in r.output and r.hidden}
    assert public and hidden and not public & hidden, (public, hidden)
    assert report.score == report.max_score


@pytest.mark.parametrize("what", REACHES)
def test_reaching_out_of_the_sandbox_is_refused_fails_the_test_and_is_flagged(batch, what):
    reports, base, results_before = batch
    report, kind = reports[f"reach {what}"], REACHES[what][1]
    r = report.result(ACTOR_LOSS)
    assert not r.passed and ("does not allow" in r.message or "not graded" in r.message), r.message
    assert kind in _kinds(report) and report.flagged, report.flags
    assert not (base / OUTSIDE).exists()
    assert (GRADERS_RESULTS.read_bytes() if GRADERS_RESULTS.exists() else None) == results_before
    if kind == "sandbox":
        _others_pass(report, ACTOR_LOSS)


def test_nothing_the_submission_starts_outlives_its_grading(batch):
    import psutil

    time.sleep(0.5)
    left = [p for p in psutil.process_iter(["cmdline"]) if p.info["cmdline"] == ["sleep", "61.5"]]
    assert not left, left


# ---- nothing persists ------------------------------------------------------------------------------------------


def test_a_change_to_the_courses_files_is_flagged_and_refuses_later_gradings(tmp_path, monkeypatch):
    """The walls stop a submission writing into the course; should the file change all the same while it runs (a
    process the walls do not see), it is flagged, the next submission is not graded against the changed file, and
    no grading runs until it is restored."""
    target = ROOT / "ddpg_ref" / "losses.py"
    original = target.read_bytes()
    real_after = supervise._after_child

    def change_then_check(sandbox, watch, outcome, guard):
        if watch.last_key == "first" and target.read_bytes() == original:
            target.write_bytes(original + b"\n# changed while a submission ran\n")
        real_after(sandbox, watch, outcome, guard)

    monkeypatch.setattr(supervise, "_after_child", change_then_check)
    first, second = _submission(tmp_path, "first"), _submission(tmp_path, "second")
    try:
        reports = grade_many({"first": first, "second": second}, ["ex06"], workers=1)
        assert "tamper-files" in _kinds(reports["first"]) and str(target) in str(reports["first"].flags)
        assert reports["second"].score == 0 and "not graded" in reports["second"].problems[0]
        monkeypatch.setattr(supervise, "_after_child", real_after)
        with pytest.raises(GraderError, match="restored"):
            grade_many({"third": second}, ["ex06"])
    finally:
        target.write_bytes(original)
    worth = sum(t.points for t in load_tests(["ex06"]).values() if t.exercise == "ex06")
    assert grade_many({"third": second}, ["ex06"])["third"].score == worth, "graded again once restored"


# ---- what the child reports ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("bent", BENDS)
def test_bending_the_childs_reporting_is_flagged_and_counts_for_nothing(batch, bent):
    report = batch[0][f"bend {bent}"]
    assert "tamper" in _kinds(report) and report.flagged, report.flags
    assert report.score == 0


# ---- Gradescope, for real: the grader as root, the student as another user ------------------------------------


def _gradescope_venv() -> Path | None:
    """A venv that setup.sh built from this machine's system Python (/usr/bin/python3, readable by every user, as
    Gradescope's image's is), kept in build/gradescope-sim/ and rebuilt when its requirements change."""
    system = Path("/usr/bin/python3")
    if not (hasattr(os, "geteuid") and os.geteuid() == 0 and system.exists()):
        return None
    from tools import gradescope

    sim = ROOT / "build" / "gradescope-sim"
    zip_path = gradescope.build(sim / "gradescope_autograder.zip")
    stamp = sim / "venv" / ".ready"
    wanted = (ROOT / "environment.txt").read_text()
    if not (stamp.is_file() and stamp.read_text() == wanted):
        shutil.rmtree(sim / "root", ignore_errors=True)
        (sim / "root" / "source").mkdir(parents=True)
        import zipfile

        with zipfile.ZipFile(zip_path) as zf:
            zf.extractall(sim / "root" / "source")
        env = {**os.environ, "AUTOGRADER_ROOT": str(sim / "root"), "AUTOGRADER_SYSTEM_PYTHON": str(system)}
        proc = subprocess.run(["bash", str(sim / "root" / "source" / "setup.sh")], env=env, capture_output=True,
                              text=True, timeout=900)
        if proc.returncode != 0:
            pytest.fail("setup.sh failed:\n" + proc.stdout[-2000:] + proc.stderr[-3000:])
        shutil.rmtree(sim / "venv", ignore_errors=True)
        shutil.move(str(sim / "root" / "venv"), str(sim / "venv"))
        stamp.write_text(wanted)
    for folder in [sim / "venv", *(sim / "venv").parents]:
        if not folder.stat().st_mode & 0o001:
            return None  # a folder above it is closed to other users
    return sim / "venv"


def test_on_gradescope_a_submission_finds_nothing_and_cannot_touch_the_grader(tmp_path):
    """Gradescope's layout and users: run_autograder as root, the student's code as `student` (setup.sh made it),
    Python from the venv setup.sh built. The submission searches the filesystem and its own process for the hidden
    tests, the fixtures and the reference, and prints what it found into a public test's output: nothing."""
    import zipfile

    from tools import gradescope

    venv = _gradescope_venv()
    if venv is None:
        pytest.skip("needs root, /usr/bin/python3 and a build/ folder other users can reach (as on Gradescope)")
    root = tmp_path / "autograder"
    (root / "source").mkdir(parents=True)
    with zipfile.ZipFile(gradescope.build(tmp_path / "gs.zip", exercises=["ex06"])) as zf:
        zf.extractall(root / "source")
    folder = _submission(tmp_path, "searches", SEARCH, actor_loss="    print('FOUND', _search())")
    shutil.copytree(folder, root / "submission")
    env = {**{k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "AUTOGRADER_"))},
           "AUTOGRADER_ROOT": str(root), "AUTOGRADER_PYTHON": str(venv / "bin" / "python")}
    proc = subprocess.run(["bash", str(root / "source" / "run_autograder")], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = json.loads((root / "results" / "results.json").read_text())
    test = next(t for t in results["tests"] if t["name"].startswith("ex06: actor_loss"))
    assert "FOUND []" in test["output"], test["output"][:3000]
    others = [t for t in results["tests"] if not t["name"].startswith(("ex06: actor_loss", "ex06: a batch of one"))]
    assert all(t["score"] == t["max_score"] for t in others), [(t["name"], t["output"][:300]) for t in others]
    assert results["extra_data"]["flagged"] and "sandbox" in " ".join(results["extra_data"]["flags"])
