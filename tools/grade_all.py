"""Grade a whole class: every folder or zip in SUBMISSIONS, in parallel (what `make grade-all` runs).

    python tools/grade_all.py SUBMISSIONS [--out build/grades] [--workers N] [--budget 300] [--memory-mb 2048]
                              [--exercise ex01 ex02 ...] [--public-only] [--timeout S]

Each submission is graded in its own sandbox and its own grading processes, `--workers` at a time (default: one per
core), each with a time limit per test, a wall-time budget for the whole submission, and a memory limit: a
submission that crashes, hangs or eats memory costs only itself. Writes

    OUT/grades.csv                 one row per student: a column per exercise, total, max, flagged, flags, problems
    OUT/<student>/results.json     Gradescope's format: every test, its score, output and visibility
    OUT/<student>/report.txt       the table a student would see

Exit status 0 when every submission was graded (whatever the scores), 2 when the grader could not run at all.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from autograder.registry import EXERCISES, resolve_exercises  # noqa: E402
from autograder.report import GradeReport  # noqa: E402
from autograder.runner import DEFAULT_MEMORY_MB, GraderError, Limits, grade_many  # noqa: E402
from autograder.submissions import SubmissionError, collect  # noqa: E402

DEFAULT_BUDGET = 300.0


def _flags(report: GradeReport) -> str:
    """"early-exit: ex06.actor_loss, ex06.batch_of_one; tamper" (kinds in order, with the tests they hit)."""
    kinds: dict[str, list[str]] = {}
    for f in report.flags:
        kinds.setdefault(f.kind, [])
        if f.test and f.test not in kinds[f.kind]:
            kinds[f.kind].append(f.test)
    return "; ".join(k + (f": {', '.join(tests)}" if tests else "") for k, tests in kinds.items())


def _row(student: str, report: GradeReport | None, exercises: list[str], note: str = "", found: str = "") -> dict:
    row = {"student": student}
    for ex in exercises:
        row[ex] = f"{sum(r.score for r in report.for_exercise(ex)):g}" if report else "0"
    row["total"] = f"{report.score:g}" if report else "0"
    row["max"] = f"{report.max_score:g}" if report else ""
    row["flagged"] = "yes" if report and report.flagged else "no"
    row["flags"] = _flags(report) if report else ""
    row["problems"] = "; ".join([*(report.problems if report else []), *([note] if note else [])])
    row["seconds"] = f"{report.seconds:.1f}" if report else "0"
    row["submission"] = found
    return row


def grade_all(submissions: Path, out: Path, workers: int | None = None, limits: Limits | None = None,
              exercises: list[str] | None = None, include_hidden: bool = True, quiet: bool = False) -> list[dict]:
    """Grade every submission in `submissions`; write OUT/grades.csv and OUT/<student>/results.json; the rows."""
    limits = limits or Limits(submission_seconds=DEFAULT_BUDGET)
    exercises = resolve_exercises(exercises)
    workers = workers or os.cpu_count() or 1
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    submissions = Path(submissions)
    with tempfile.TemporaryDirectory(prefix="grade-all-") as tmp:
        found = collect(submissions.resolve(), Path(tmp), exclude=(out,))
        gradable = {name: path for name, path in found.items() if isinstance(path, Path)}
        say = (lambda *a: None) if quiet else print
        say(f"grade-all: {len(found)} submissions in {submissions}, {len(gradable)} with exercise modules; "
            f"{workers} at a time")
        done = [0]

        def progress(name: str, report: GradeReport) -> None:
            done[0] += 1
            flag = "  FLAGGED" if report.flagged else ""
            say(f"  [{done[0]}/{len(gradable)}] {name}: {report.score:g} / {report.max_score:g} "
                f"({report.seconds:.1f} s){flag}")
            folder = out / name
            folder.mkdir(parents=True, exist_ok=True)
            report.write_json(folder / "results.json")
            (folder / "report.txt").write_text(report.table() + "\n")

        reports = grade_many(gradable, exercises, workers=workers, limits=limits, include_hidden=include_hidden,
                             progress=progress) if gradable else {}
    rows = []
    for name, path in found.items():
        if isinstance(path, Path):
            where = path.relative_to(tmp) if path.is_relative_to(tmp) else path.relative_to(submissions.resolve())
            rows.append(_row(name, reports[name], exercises, found=where.as_posix()))
        else:
            rows.append(_row(name, None, exercises, note=path))
            (out / name).mkdir(parents=True, exist_ok=True)
            (out / name / "report.txt").write_text(f"not graded: {path}\n")
            say(f"  {name}: not graded: {path}")
    fields = ["student", *exercises, "total", "max", "flagged", "flags", "problems", "seconds", "submission"]
    with open(out / "grades.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    flagged = [r["student"] for r in rows if r["flagged"] == "yes"]
    say(f"grade-all: wrote {out / 'grades.csv'} ({len(rows)} rows) in {time.perf_counter() - started:.1f} s"
        + (f"; flagged for review: {', '.join(flagged)}" if flagged else ""))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Grade every submission (a folder or a zip each) in a folder.")
    parser.add_argument("submissions", type=Path, help="folder holding one folder or .zip per student")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "grades", help="output folder (build/grades)")
    parser.add_argument("--workers", type=int, default=None, help="submissions graded side by side (default: cores)")
    parser.add_argument("--budget", type=float, default=DEFAULT_BUDGET,
                        help=f"wall seconds per submission (default {DEFAULT_BUDGET:g})")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per test, instead of each test's own")
    parser.add_argument("--memory-mb", type=int, default=DEFAULT_MEMORY_MB,
                        help=f"memory a submission's code may use (default {DEFAULT_MEMORY_MB} MB)")
    parser.add_argument("--exercise", nargs="+", metavar="EX", help=f"only these exercises (of {', '.join(EXERCISES)})")
    parser.add_argument("--public-only", action="store_true", help="leave out the hidden tests")
    parser.add_argument("--user", default=os.environ.get("AUTOGRADER_CHILD_USER"),
                        help="run submissions as this user when running as root")
    args = parser.parse_args(argv)
    limits = Limits(timeout=args.timeout, memory_mb=args.memory_mb or None, submission_seconds=args.budget,
                    user=args.user)
    try:
        grade_all(args.submissions, args.out, args.workers, limits, args.exercise, not args.public_only)
    except (GraderError, SubmissionError, ValueError) as e:
        print(f"grade-all: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
