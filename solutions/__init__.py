"""The course's exercise modules, one per notebook (exNN_topic.py).

solutions/ holds the worked answers, each between `# BEGIN SOLUTION` and `# END SOLUTION`. exercises/ is generated
from it by `make exercises`, each answer replaced by a `raise NotImplementedError("Exercise N.k: ...")` for you to
fill in. Grade your work with `from autograder import check; check("ex02")` or `make grade`.
"""
