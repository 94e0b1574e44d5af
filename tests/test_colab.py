"""The notebooks on Google Colab, simulated: a student bundle published at COURSE_URL (a file:// zip here), a fake
`google.colab` whose drive.mount records its call, a notebook opened with nothing of the course on disk, from a
working directory that is not notebooks/ (Colab's is /content).

The set-up cell must fetch the course into "Drive" ($DDPG_COURSE stands in for MyDrive/ddpg-course), install what the
Python lacks (pymunk, on Colab) without touching what it has, and run the notebook there; a second run must keep the
student's work. `make test-colab` runs this file in a venv with Colab's versions (Python 3.13, torch 2.11,
gymnasium 1.3.0, numpy 2.1.3, no pymunk: tools/venvs.py); `make test` runs it with the course's own."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from tools import release

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"
FAKE_COLAB = '''\
"""A stand-in for Google Colab's package: the set-up cell only calls drive.mount."""
'''
FAKE_DRIVE = '''\
import json, os


def mount(mountpoint, force_remount=False, **kwargs):
    with open(os.environ["FAKE_COLAB_LOG"], "a") as log:
        log.write(json.dumps({"mount": mountpoint}) + "\\n")
'''


@pytest.fixture(scope="module")
def published(tmp_path_factory) -> tuple[Path, str]:
    """The student bundle, zipped, and the file:// address it is published at ($COLAB_PUBLISHED: one built already,
    by `make test-colab`, whose venv lacks pymunk as Colab does and so cannot build one)."""
    if os.environ.get("COLAB_PUBLISHED"):
        out = Path(os.environ["COLAB_PUBLISHED"])
        return out / "student", (out / "student.zip").as_uri()
    out = tmp_path_factory.mktemp("published")
    url = (out / "student.zip").as_uri()
    bundle = release.build(out, train_reference_runs=False, course_url=url)
    assert release.verify(bundle) == []
    release.zip_bundle(bundle, out / "student.zip")
    return bundle, url


@pytest.fixture
def colab(tmp_path, monkeypatch) -> dict:
    """A fake google.colab on the kernel's path, an empty working directory and an empty "Drive"."""
    fake = tmp_path / "fake_colab"
    (fake / "google" / "colab").mkdir(parents=True)  # google/ stays a namespace package (protobuf's, if installed)
    (fake / "google" / "colab" / "__init__.py").write_text(FAKE_COLAB)
    (fake / "google" / "colab" / "drive.py").write_text(FAKE_DRIVE)
    content, drive = tmp_path / "content", tmp_path / "drive" / "MyDrive"
    content.mkdir()
    log = tmp_path / "colab.log"
    monkeypatch.setenv("PYTHONPATH", str(fake))
    monkeypatch.setenv("FAKE_COLAB_LOG", str(log))
    monkeypatch.setenv("DDPG_COURSE", str(drive / "ddpg-course"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return {"content": content, "course": drive / "ddpg-course", "log": log}


def _run(notebook: Path, cwd: Path) -> nbformat.NotebookNode:
    nb = nbformat.read(notebook, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


def _printed(nb: nbformat.NotebookNode) -> str:
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                   if o.output_type == "stream")


def _published_notebook(bundle: Path, name: str, where: Path) -> Path:
    """The notebook as Colab opens it: the file alone, nothing of the course beside it."""
    where.mkdir(exist_ok=True)
    return Path(shutil.copy(bundle / "notebooks" / f"{name}.ipynb", where / f"{name}.ipynb"))


def test_the_release_writes_the_course_url_into_every_set_up_cell(published):
    bundle, url = published
    for path in sorted((bundle / "notebooks").glob("*.ipynb")):
        setup = nbformat.read(path, as_version=4).cells
        setup = next(c for c in setup if "setup" in c.metadata.get("tags", []))
        assert f"COURSE_URL = {json.dumps(url)}" in setup.source, path.name
    assert "## Google Colab" in (bundle / "README.md").read_text()


def test_colab_links_for_a_bundle_published_on_github():
    url = "https://github.com/someone/ddpg-course"
    assert release.course_zip_url(url) == "https://github.com/someone/ddpg-course/archive/refs/heads/main.zip"
    assert release.colab_link(url + "/tree/spring", "02_replay_buffer") == (
        "https://colab.research.google.com/github/someone/ddpg-course/blob/spring/notebooks/02_replay_buffer.ipynb")
    assert release.colab_link("https://example.org/ddpg/student.zip", "00_welcome") is None
    with pytest.raises(ValueError, match="COURSE_URL"):
        release.course_zip_url("https://example.org/ddpg/")


def test_a_notebook_fetches_the_course_into_drive_and_runs_there(published, colab):
    bundle, url = published
    lacks_pymunk = importlib.util.find_spec("pymunk") is None  # true in `make test-colab`'s venv, as on Colab
    nb = _run(_published_notebook(bundle, "00_welcome", colab["content"] / "opened"), colab["content"])
    printed = _printed(nb)
    assert f"fetching the course from {url}" in printed
    assert ("installing pymunk==" in printed) == lacks_pymunk, printed[:2000]
    assert importlib.util.find_spec("pymunk") is not None or not lacks_pymunk
    course = colab["course"]
    assert (course / "exercises" / "ex01_mdp.py").is_file() and (course / "notebooks" / "00_welcome.ipynb").is_file()
    assert (course / "exercises" / "ex01_mdp.py").read_text() == (bundle / "exercises" / "ex01_mdp.py").read_text()
    assert not (course.parent / "ddpg-course.partial").exists()
    assert [json.loads(line) for line in colab["log"].read_text().splitlines()] == [{"mount": "/content/drive"}]
    assert sorted(p.name for p in colab["content"].iterdir()) == ["opened"], "nothing is written to the cwd"


def test_a_second_session_keeps_the_students_work_and_grades_it(published, colab):
    bundle, _ = published
    course = colab["course"]
    _run(_published_notebook(bundle, "00_welcome", colab["content"]), colab["content"])  # the first session
    shutil.copy(SOLUTIONS / "ex02_replay_buffer.py", course / "exercises" / "ex02_replay_buffer.py")  # the work
    nb = _run(_published_notebook(bundle, "02_replay_buffer", colab["content"]), colab["content"])
    assert "fetching the course" not in _printed(nb)
    work = (course / "exercises" / "ex02_replay_buffer.py").read_text()
    assert work == (SOLUTIONS / "ex02_replay_buffer.py").read_text()
    check = next(c for c in nb.cells if c.cell_type == "code" and c.source.strip() == 'check("ex02")')
    table = "".join(o.get("data", {}).get("text/html", "") for o in check.outputs)
    assert "ex02" in table and "failed" not in table and "not attempted" not in table, table[:3000]
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, [(e.ename, e.evalue) for e in errors]


def test_without_colab_and_outside_the_course_the_cell_says_what_to_do(published, tmp_path, monkeypatch):
    bundle, _ = published
    monkeypatch.delenv("DDPG_COURSE", raising=False)
    lone = _published_notebook(bundle, "00_welcome", tmp_path / "elsewhere")
    nb = nbformat.read(lone, as_version=4)
    client = NotebookClient(nb, timeout=120, kernel_name="python3", allow_errors=True,
                            resources={"metadata": {"path": str(lone.parent)}})
    client.execute()
    setup = next(c for c in nb.cells if "setup" in c.metadata.get("tags", []))
    error = next(o for o in setup.outputs if o.output_type == "error")
    assert error.ename == "RuntimeError" and "DDPG_COURSE" in error.evalue and "notebooks/ folder" in error.evalue
    assert os.environ.get("DDPG_COURSE") is None
