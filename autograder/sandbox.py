"""The private folder a submission's grading processes run in, and how the grading process watches it.

    ROOT/lib/autograder/   a copy of the grader's code (graded tests, hidden ones too when they are graded), without
                           the fixtures: expected values never reach the student's process, not even on disk
    ROOT/lib/ddpg_ref/     the student edition of ddpg_ref (autograder.edition): nothing to copy answers from
    ROOT/submission/       a copy of the student's folder (the original is never written to)
    ROOT/work/             the working directory of the student's process

The grading process hashes lib/ before the student's code runs and checks it after every process: a submission that
edits the grader's files on disk is flagged, and lib/ is restored before its next process starts. Files named
results.json (or any .json) that the student's process leaves in work/ are reported too: a results file written by
the submission is never read, but writing one is an attempt worth flagging.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import threading
from pathlib import Path

from autograder import edition

GRADER_PACKAGE = Path(__file__).resolve().parent
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", ".ipynb_checkpoints", ".pytest_cache")
MAX_SUBMISSION_BYTES = 50 * 2**20
MAX_SUBMISSION_FILES = 2000


class Template:
    """lib/ built once per grading run (the grader's code and the student edition), copied into every sandbox."""

    def __init__(self, include_hidden: bool = True, ddpg_ref_dir: Path | None = None):
        self._tmp = tempfile.TemporaryDirectory(prefix="autograder-lib-")
        self.lib = Path(self._tmp.name) / "lib"
        ignore_fixed = shutil.ignore_patterns("__pycache__", "*.pyc", "fixtures", "edition.json",
                                              *(() if include_hidden else ("hidden",)))
        shutil.copytree(GRADER_PACKAGE, self.lib / "autograder", ignore=ignore_fixed)
        self.ddpg_ref_source = Path(ddpg_ref_dir or edition.locate_ddpg_ref())
        edition.build(self.ddpg_ref_source, self.lib / "ddpg_ref")
        self.digest = tree_digest(self.lib)

    def close(self) -> None:
        self._tmp.cleanup()


def tree_digest(root: Path) -> dict[str, str]:
    out = {}
    for path in sorted(root.rglob("*")):
        if path.is_symlink():
            out[str(path.relative_to(root))] = "symlink"
        elif path.is_file() and "__pycache__" not in path.parts:
            out[str(path.relative_to(root))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def copy_submission(source: Path, dest: Path) -> None:
    """Copy a student's folder: everything (no caches), or only its .py files if it is very large."""
    files = [p for p in source.rglob("*") if p.is_file() and not p.is_symlink()
             and not {"__pycache__", ".ipynb_checkpoints"} & set(p.relative_to(source).parts)]
    total = sum(p.stat().st_size for p in files)
    if total > MAX_SUBMISSION_BYTES or len(files) > MAX_SUBMISSION_FILES:
        files = [p for p in files if p.suffix == ".py" and p.parent == source]
    dest.mkdir(parents=True)
    for path in files:
        target = dest / path.relative_to(source)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)


class Sandbox:
    def __init__(self, template: Template, submissions: dict[str, Path], owner: tuple[int, int] | None = None):
        self.template = template
        self._tmp = tempfile.TemporaryDirectory(prefix="autograder-run-")
        self.root = Path(self._tmp.name)
        os.chmod(self.root, 0o755)
        self.lib, self.submission, self.work = self.root / "lib", self.root / "submission", self.root / "work"
        shutil.copytree(template.lib, self.lib)
        self.submissions = {}
        for i, (key, path) in enumerate(submissions.items()):  # several only when trusted ones share a sandbox
            self.submissions[key] = self.submission if len(submissions) == 1 else self.submission / f"s{i:03d}"
            copy_submission(Path(path), self.submissions[key])
        self.work.mkdir()
        self._initial_json = self._json_files()
        self.owner = owner
        if owner is not None:  # the student's process runs as another user: it may write only in work/
            os.chown(self.work, *owner)
            for path in [self.submission, *self.submission.rglob("*")]:
                os.chmod(path, 0o755 if path.is_dir() else 0o644)
            for path in [self.lib, *self.lib.rglob("*")]:
                os.chmod(path, 0o755 if path.is_dir() else 0o644)

    def changed_grader_files(self) -> list[str]:
        """Paths under lib/ that differ from the template (edited, added or removed)."""
        now, then = tree_digest(self.lib), self.template.digest
        return sorted(p for p in set(now) | set(then) if now.get(p) != then.get(p))

    def restore(self) -> None:
        shutil.rmtree(self.lib, ignore_errors=True)
        shutil.copytree(self.template.lib, self.lib)

    def _json_files(self) -> set[str]:
        return {str(p.relative_to(self.root)) for base in (self.work, self.submission) for p in base.rglob("*.json")}

    def new_results_files(self) -> list[str]:
        """.json files the student's process has left in its working folder or its submission copy."""
        return sorted(self._json_files() - self._initial_json)

    def clean_work(self) -> None:
        for path in self.work.iterdir():
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)

    def close(self) -> None:
        self._tmp.cleanup()


class SourceGuard:
    """The grader's own files on disk (autograder/, outside any sandbox), watched while a class is graded.

    A submission run as the same user could find them (next to sys.executable's venv) and edit them: that would not
    change this grading (its code is loaded and its sandboxes copied), but it would change the next one.
    `changed()` after every child says which files differ from when grading started. It only reports: it never
    writes into the course's folders (an instructor may be editing them). Run untrusted submissions as another
    user (Limits.user; Gradescope does) or in a container to make the files unreachable.
    """

    def __init__(self, folders: list[Path]):
        self._lock = threading.Lock()
        self.digests: dict[Path, str] = {}
        for folder in folders:
            for path in sorted(Path(folder).rglob("*")):
                if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                    self.digests[path] = hashlib.sha256(path.read_bytes()).hexdigest()
        self.stats = {p: self._stat(p) for p in self.digests}
        self.reported: set[Path] = set()

    @staticmethod
    def _stat(path: Path):
        try:
            st = path.stat()
            return st.st_size, st.st_mtime_ns
        except OSError:
            return None

    def changed(self) -> list[str]:
        """Files changed since grading started and not reported before."""
        out = []
        with self._lock:
            for path, digest in self.digests.items():
                if path in self.reported or self._stat(path) == self.stats[path]:
                    continue
                try:
                    now = hashlib.sha256(path.read_bytes()).hexdigest()
                except OSError:
                    now = None
                if now != digest:
                    out.append(str(path))
                    self.reported.add(path)
        return out
