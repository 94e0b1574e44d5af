"""python -m autograder [--submission DIR] [--exercise ex02 ...] [--json PATH] [--quiet] [--workers N] [--timeout S]
                       [--memory-mb MB] [--budget S] [--reference auto|live|fixtures] [--public-only] [--hints 1|2]

Exit status 0 whatever the score (this is a grader); 2 when it cannot grade (no such folder, unknown exercise,
missing fixtures).
"""

from __future__ import annotations

import argparse
import sys

from autograder.notebook import DEFAULT_SUBMISSION
from autograder.references import MODES
from autograder.runner import DEFAULT_MEMORY_MB, GraderError, Limits, grade


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m autograder", description="Grade a DDPG course submission.")
    parser.add_argument("--submission", default=str(DEFAULT_SUBMISSION),
                        help="folder with the exercise modules (default: exercises/)")
    parser.add_argument("--exercise", nargs="+", metavar="EX", help="only these exercises, e.g. ex02 ex03")
    parser.add_argument("--json", default="results.json", metavar="PATH",
                        help="where to write Gradescope's results.json (default: ./results.json)")
    parser.add_argument("--quiet", action="store_true", help="print only each exercise's score and the total")
    parser.add_argument("--workers", type=int, default=1, help="grading processes to run side by side (default 1)")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per test, instead of each test's own")
    parser.add_argument("--memory-mb", type=int, default=DEFAULT_MEMORY_MB,
                        help=f"memory the submission's code may use (default {DEFAULT_MEMORY_MB} MB; 0: no limit)")
    parser.add_argument("--budget", type=float, default=None, metavar="S",
                        help="wall seconds for the whole submission (default: no limit)")
    parser.add_argument("--reference", choices=MODES, default=None,
                        help="where reference values come from (default auto: fixtures in the student bundle, "
                             "ddpg_ref elsewhere)")
    parser.add_argument("--public-only", action="store_true", help="leave out the hidden tests")
    parser.add_argument("--hints", type=int, choices=(1, 2), default=1,
                        help="under a failure: 1, what was expected and the idea behind it (default); 2, also where "
                             "to look in the code")
    args = parser.parse_args(argv)
    limits = Limits(timeout=args.timeout, memory_mb=args.memory_mb or None, submission_seconds=args.budget)
    try:
        report = grade(args.submission, args.exercise, workers=args.workers, limits=limits,
                       reference=args.reference, include_hidden=not args.public_only)
    except GraderError as e:
        print(f"autograder: {e}", file=sys.stderr)
        return 2
    report.hints, report.ask = args.hints, "python -m autograder --hints 2" if args.hints == 1 else ""
    print(report.summary() if args.quiet else report.table())
    path = report.write_json(args.json)
    print(f"results written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
