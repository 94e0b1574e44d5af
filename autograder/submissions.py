"""Finding a student's exercise modules in what they handed in: a folder or a zip, in whatever layout.

    find_exercises(folder) -> the folder holding the most exNN_*.py modules (exercises/ preferred), or None
    unpack(zip_path, dest) -> dest, after checking every entry (no absolute paths, no .., no links, size limits)
    collect(submissions_dir) -> {student: Path or error text}, one entry per folder or .zip in it

Zips come from students, so unpacking is defensive: a zip bomb, a path that escapes the folder, or a symlink is
refused with a message, and that student's row says why.
"""

from __future__ import annotations

import stat
import zipfile
from pathlib import Path, PurePosixPath

from autograder.registry import EXERCISES

MAX_FILES = 2000
MAX_TOTAL = 100 * 2**20  # bytes, uncompressed
MAX_FILE = 25 * 2**20
MAX_DEPTH = 6
SKIP_DIRS = {"__MACOSX", "__pycache__", ".ipynb_checkpoints", ".git", ".venv", "venv", "node_modules"}


class SubmissionError(ValueError):
    """A submission that cannot be graded as it is (an unsafe zip, no exercise modules)."""


def _modules_in(folder: Path) -> int:
    return sum((folder / f"{m}.py").is_file() for m in EXERCISES.values())


def find_exercises(root: Path) -> Path | None:
    """The folder under root (root included) with the most exercise modules: exercises/ wins a tie, then the
    shallowest. None if there is none."""
    root = Path(root)
    best: tuple | None = None
    stack = [(root, 0)]
    while stack:
        folder, depth = stack.pop()
        count = _modules_in(folder)
        if count:
            key = (count, folder.name == "exercises", -depth, str(folder))
            if best is None or key > best[0]:
                best = (key, folder)
        if depth < MAX_DEPTH:
            try:
                children = sorted(p for p in folder.iterdir() if p.is_dir() and not p.is_symlink()
                                  and p.name not in SKIP_DIRS and not p.name.startswith("."))
            except OSError:
                continue
            stack.extend((child, depth + 1) for child in children)
    return best[1] if best else None


def unpack(zip_path: Path, dest: Path) -> Path:
    """Extract a student's zip into dest (a new folder) after checking every entry."""
    try:
        zf = zipfile.ZipFile(zip_path)
    except (zipfile.BadZipFile, OSError) as e:
        raise SubmissionError(f"{Path(zip_path).name} is not a readable zip file ({e})") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_FILES:
            raise SubmissionError(f"the zip holds {len(infos)} entries (more than {MAX_FILES})")
        total = 0
        for info in infos:
            name = PurePosixPath(info.filename.replace("\\", "/"))
            if name.is_absolute() or ".." in name.parts or (info.filename[1:3] == ":/"):
                raise SubmissionError(f"the zip entry {info.filename!r} points outside its folder")
            if stat.S_ISLNK(info.external_attr >> 16):
                raise SubmissionError(f"the zip entry {info.filename!r} is a symbolic link")
            if info.file_size > MAX_FILE:
                raise SubmissionError(f"the zip entry {info.filename!r} is {info.file_size} bytes (limit {MAX_FILE})")
            total += info.file_size
            if total > MAX_TOTAL:
                raise SubmissionError(f"the zip unpacks to more than {MAX_TOTAL // 2**20} MB")
        dest.mkdir(parents=True, exist_ok=False)
        for info in infos:
            if info.is_dir():
                continue
            target = dest.joinpath(*PurePosixPath(info.filename.replace("\\", "/")).parts)
            if not target.resolve().is_relative_to(dest.resolve()):
                raise SubmissionError(f"the zip entry {info.filename!r} points outside its folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(info) as src:
                data = src.read(MAX_FILE + 1)  # never trust the declared size
            if len(data) > MAX_FILE:
                raise SubmissionError(f"the zip entry {info.filename!r} is larger than it says")
            target.write_bytes(data)
    return dest


def student_name(path: Path) -> str:
    name = path.name[:-4] if path.suffix.lower() == ".zip" else path.name
    return "".join(c if c.isalnum() or c in "-_.@+" else "_" for c in name) or "student"


def collect(submissions: Path, unpack_to: Path, exclude: tuple[Path, ...] = ()) -> dict[str, Path | str]:
    """{student: the folder with their exercise modules, or why there is none}, for every folder or zip inside
    `submissions` (except the folders in `exclude`, e.g. the grader's output). Zips are unpacked under `unpack_to`."""
    skip = {Path(p).resolve() for p in exclude}
    submissions = Path(submissions)
    if not submissions.is_dir():
        raise SubmissionError(f"{submissions} is not a folder")
    out: dict[str, Path | str] = {}
    for entry in sorted(submissions.iterdir()):
        if entry.name.startswith(".") or entry.name in SKIP_DIRS or entry.resolve() in skip:
            continue
        if not (entry.is_dir() or entry.suffix.lower() == ".zip"):
            continue
        name = student_name(entry)
        while name in out:
            name += "_"
        try:
            root = entry if entry.is_dir() else unpack(entry, unpack_to / name)
        except SubmissionError as e:
            out[name] = str(e)
            continue
        found = find_exercises(root)
        out[name] = found if found is not None else "no exercise modules (exNN_*.py) found in the submission"
    return out
