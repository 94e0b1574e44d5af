"""python -m autograder [--submission DIR] [--exercise ex02 ...] [--json PATH] [--quiet] [--workers N] [--timeout S]

Exit status 0 whatever the score (this is a grader); 2 when it cannot grade (no such folder, unknown exercise).
"""

from __future__ import annotations

import argparse
import sys

from autograder.notebook import DEFAULT_SUBMISSION
from autograder.runner import GraderError, grade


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
    args = parser.parse_args(argv)
    try:
        report = grade(args.submission, args.exercise, timeout=args.timeout, workers=args.workers)
    except GraderError as e:
        print(f"autograder: {e}", file=sys.stderr)
        return 2
    print(report.summary() if args.quiet else report.table())
    path = report.write_json(args.json)
    print(f"results written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
