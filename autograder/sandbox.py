"""The private folder a submission's grading processes run in, and how the grading process watches it.

    ROOT/lib/autograder/   a copy of the grader's code and its PUBLIC tests, without the fixtures: expected values
                           never reach the student's process, not even on disk; the hidden tests reach it only as
                           source, in the last process of a grading (supervise.hidden_sources)
    ROOT/lib/ddpg_ref/     the student edition of ddpg_ref (autograder.edition): nothing to copy answers from
    ROOT/submission/       a copy of the student's folder, without native code (the original is never written to)
    ROOT/work/             the working directory of the student's process, the only place it may write
                           (autograder.confine), with its TMPDIR, HOME and MPLCONFIGDIR

The grading process hashes lib/ before the student's code runs and checks it after every process: a submission that
edits the grader's files on disk is flagged, and lib/ is restored before its next process starts. SourceGuard does
the same for the course's own autograder/ and ddpg_ref/, across submissions.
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

    def __init__(self, ddpg_ref_dir: Path | None = None):
        self._tmp = tempfile.TemporaryDirectory(prefix="autograder-lib-")
        self.lib = Path(self._tmp.name) / "lib"
        ignore_fixed = shutil.ignore_patterns("__pycache__", "*.pyc", "fixtures", "edition.json", "hidden")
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


NATIVE = {".so", ".pyd", ".dll", ".dylib", ".o", ".a", ".exe"}  # code the audit hook would not see running


def copy_submission(source: Path, dest: Path) -> None:
    """Copy a student's folder: everything but caches and native code, or only its .py files if it is very large."""
    files = [p for p in source.rglob("*") if p.is_file() and not p.is_symlink() and p.suffix.lower() not in NATIVE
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
        (self.work / "tmp").mkdir()
        self.owner = owner
        if owner is not None:  # the student's process runs as another user: it may write only in work/
            os.chown(self.work, *owner)
            os.chown(self.work / "tmp", *owner)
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

    def clean_work(self) -> None:
        for path in self.work.iterdir():
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        (self.work / "tmp").mkdir()
        if self.owner is not None:
            os.chown(self.work / "tmp", *self.owner)

    def close(self) -> None:
        self._tmp.cleanup()


class TamperedCourse(RuntimeError):
    """The course's own grader or reference files were changed by a submission and are not restored yet."""


_TAMPERED: dict[Path, tuple[str | None, str]] = {}  # file -> (its digest before, the submission that changed it)


def _digest(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class SourceGuard:
    """The course's own files that grading reads (autograder/ with its tests and fixtures, the full ddpg_ref/),
    watched while a class is graded, outside any sandbox.

    A submission that reaches them (it should not: the audit hook refuses, and on Gradescope another user runs it)
    and changes one is flagged, and from then on this process refuses to grade (TamperedCourse), in this grading
    and the next ones, until the file is as it was: the next submission would be graded against changed tests. It
    only reports: it never writes into the course's folders (an instructor may be editing them); `git checkout`
    restores them.
    """

    def __init__(self, folders: list[Path]):
        self.check_restored()
        self._lock = threading.Lock()
        self.digests: dict[Path, str] = {}
        for folder in folders:
            for path in sorted(Path(folder).rglob("*")):
                if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                    self.digests[path] = _digest(path)
        self.stats = {p: self._stat(p) for p in self.digests}

    @staticmethod
    def check_restored() -> None:
        """Raise TamperedCourse while a file a submission changed is not back as it was."""
        for path, (before, _) in list(_TAMPERED.items()):
            if _digest(path) == before:
                del _TAMPERED[path]
        if _TAMPERED:
            files = ", ".join(str(p) for p in list(_TAMPERED)[:4])
            who = ", ".join(sorted({key for _, key in _TAMPERED.values()}))
            raise TamperedCourse(f"the submission {who} changed the course's own files ({files}): grading is refused "
                                 "until they are restored (git checkout -- those files)")

    @staticmethod
    def _stat(path: Path):
        try:
            st = path.stat()
            return st.st_size, st.st_mtime_ns
        except OSError:
            return None

    @property
    def tampered(self) -> bool:
        return bool(_TAMPERED)

    def changed(self, key: str | None = None) -> list[str]:
        """Files changed since grading started and not reported before (recorded against the submission key)."""
        out = []
        with self._lock:
            for path, digest in self.digests.items():
                if path in _TAMPERED or self._stat(path) == self.stats[path]:
                    continue
                if _digest(path) != digest:
                    out.append(str(path))
                    _TAMPERED[path] = (digest, key or "?")
        return out
