"""Hidden graded tests: run when an instructor grades (python -m autograder, make grade-all, Gradescope), left out of
the student bundle, and reported with visibility "after_published". They check the same functions as the public
tests on other sizes and settings, so that code written to the public tests' inputs does not pass."""
