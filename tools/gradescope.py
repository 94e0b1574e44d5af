"""Build dist/gradescope_autograder.zip, the autograder to upload to Gradescope (what `make gradescope` runs).

    python tools/gradescope.py [--out dist/gradescope_autograder.zip] [--exercise ex01 ex02 ...] [--budget 540]
                               [--memory-mb 2048] [--timeout S] [--public-only] [--no-child-user]

The zip holds, at its top level (Gradescope unpacks it into /autograder/source):
    setup.sh               installs the pinned packages grading needs (CPU PyTorch) and the user `student`
    run_autograder         grades /autograder/submission, writes /autograder/results/results.json
    gradescope.json        the assignment: which exercises, the time budget and memory limit
    requirements-grader.txt  the lines of environment.txt that grading needs, exact versions
    autograder/            the grader, public AND hidden tests (no fixtures needed: references are computed live)
    ddpg_ref/              the full reference package (the grading process computes reference values with it)
No solutions, notebooks or course tests are in it.
"""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from autograder.registry import resolve_exercises  # noqa: E402
from autograder.runner import DEFAULT_MEMORY_MB  # noqa: E402

TEMPLATES = ROOT / "tools" / "classroom" / "gradescope"
GRADING_PACKAGES = ("numpy", "gymnasium", "pymunk", "matplotlib", "pillow", "tqdm")  # torch is installed on its own
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


def _pins() -> tuple[str, list[str]]:
    torch, lines = "", []
    for line in (ROOT / "environment.txt").read_text().splitlines():
        name = line.split("==", 1)[0].strip().lower()
        if name == "torch":
            torch = line.split("==", 1)[1].strip()
        elif name in GRADING_PACKAGES:
            lines.append(line.strip())
    missing = set(GRADING_PACKAGES) - {line.split("==", 1)[0].lower() for line in lines}
    if missing or not torch:
        raise SystemExit(f"gradescope: environment.txt does not pin {sorted(missing) or ['torch']}")
    return torch, lines


def _sources() -> list[tuple[Path, str]]:
    files = []
    for package in ("autograder", "ddpg_ref"):
        for path in sorted((ROOT / package).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc" and path.name != (
                    "edition.json"):
                files.append((path, path.relative_to(ROOT).as_posix()))
    return files


def build(out: Path, exercises: list[str] | None = None, budget: float = 540.0, memory_mb: int = DEFAULT_MEMORY_MB,
          timeout: float | None = None, hidden: bool = True, child_user: str | None = "student") -> Path:
    torch, pins = _pins()
    config = {"exercises": resolve_exercises(exercises) if exercises else None, "budget_s": budget,
              "timeout_s": timeout, "memory_mb": memory_mb, "hidden": hidden, "child_user": child_user}
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        def add(name: str, data: bytes, mode: int = 0o644) -> None:
            info = zipfile.ZipInfo(name, ZIP_DATE)
            info.external_attr = (mode | 0o100000) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)

        add("setup.sh", (TEMPLATES / "setup.sh").read_text().replace("__TORCH__", torch).encode(), 0o755)
        add("run_autograder", (TEMPLATES / "run_autograder").read_bytes(), 0o755)
        add("gradescope.json", (json.dumps(config, indent=1) + "\n").encode())
        add("requirements-grader.txt", ("\n".join(pins) + "\n").encode())
        for path, name in _sources():
            add(name, path.read_bytes())
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the Gradescope autograder zip.")
    parser.add_argument("--out", type=Path, default=ROOT / "dist" / "gradescope_autograder.zip")
    parser.add_argument("--exercise", nargs="+", metavar="EX", help="grade only these exercises (default: all)")
    parser.add_argument("--budget", type=float, default=540.0,
                        help="wall seconds per submission (default 540: under Gradescope's 10 minutes)")
    parser.add_argument("--memory-mb", type=int, default=DEFAULT_MEMORY_MB)
    parser.add_argument("--timeout", type=float, default=None, help="seconds per test, instead of each test's own")
    parser.add_argument("--public-only", action="store_true", help="leave out the hidden tests")
    parser.add_argument("--no-child-user", action="store_true",
                        help="run students' code as root (not recommended: it could read the hidden tests)")
    args = parser.parse_args(argv)
    path = build(args.out, args.exercise, args.budget, args.memory_mb, args.timeout, not args.public_only,
                 None if args.no_child_user else "student")
    print(f"gradescope: wrote {path} ({path.stat().st_size / 1024:.0f} kB); upload it as the assignment's "
          "autograder (Configure Autograder > Zip file upload), Ubuntu 22.04 image, Python 3.10+")
    return 0


if __name__ == "__main__":
    sys.exit(main())
