# Every target sets up .venv first if needed (python3 -m venv, then environment.txt and this package). Each target
# a student uses has a plain `python -m ...` equivalent (README: "Without make"), for Windows.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
READY := $(VENV)/.ready
SITE_READY := $(VENV)/.site-ready

.PHONY: demo test lint lab bench clean help exercises check-exercises grade notebooks
.PHONY: release fixtures check-fixtures grade-all gradescope check-matrix test-python test-lowest test-colab similarity
.PHONY: site test-site release-site

SUBMISSION ?= exercises
GRADE_JSON ?= results.json
SUBMISSIONS ?= submissions
GRADES ?= build/grades
EXERCISE ?=
CANVAS ?=
LEADERBOARD ?=
WORKERS ?=
TORCH ?=
V ?=

help:
	@echo "make demo   - set up, then train DDPG on Pendulum-v1 and write runs/demo/ (about a minute)"
	@echo "make test   - set up, then run the whole test suite"
	@echo "             (add TORCH=cpu to any first target on Linux: PyTorch's CPU build, 190 MB instead of 4.6 GB)"
	@echo "make grade  - grade your exercises (make grade SUBMISSION=path grades another folder)"
	@echo "make exercises / make check-exercises - regenerate exercises/ from solutions/ / check they agree"
	@echo "make notebooks - run every notebook against the solutions into build/notebooks/ (.ipynb and HTML)"
	@echo "make site   - the course as a website, build/site/ (Sphinx; runs only the notebooks that build/notebooks/"
	@echo "             lacks or holds out of date: a full run takes 10+ minutes)"
	@echo "make test-site - make site, then open every page in headless Chromium (tests/test_site.py;"
	@echo "             needs Debian's chromium and chromium-driver); screenshots in build/site-screens/"
	@echo "make release-site - make release, then the student edition of the site: dist/student-site/ and .zip"
	@echo "make release - build the student bundle dist/student/ and dist/student.zip"
	@echo "               (COURSE_URL=... where it will be published: for Google Colab)"
	@echo "make grade-all SUBMISSIONS=dir - grade a class into build/grades/ (EXERCISE=ex06: regrade only that one;"
	@echo "               CANVAS=roster.csv: also build/grades/canvas.csv for Canvas's gradebook)"
	@echo "make similarity SUBMISSIONS=dir - which pairs of a class's submissions look copied, per exercise (build/similarity/)"
	@echo "make gradescope - build dist/gradescope_autograder.zip (LEADERBOARD=1: with the opt-in leaderboard)"
	@echo "make fixtures / check-fixtures - regenerate / check the public tests' reference values"
	@echo "make lint   - ruff"
	@echo "make lab    - open JupyterLab on the notebooks"
	@echo "make bench  - run the benchmarks (tables in benchmarks/results/)"
	@echo "make check-matrix - resolve the pins for Python 3.10-3.14 on Linux, macOS and Windows (pip, no install)"
	@echo "make test-python V=3.10 - the whole suite in a venv of another Python (build/venvs/py3.10)"
	@echo "make test-lowest - the reference's tests with every dependency at its lowest supported version"
	@echo "make test-colab  - notebooks as on Google Colab: Python 3.13 and Colab's versions (build/venvs/colab)"

$(READY): environment.txt pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(if $(filter cpu,$(TORCH)),$(PY) -m pip install --quiet --disable-pip-version-check \
	    "$$(grep '^torch==' environment.txt)" --index-url https://download.pytorch.org/whl/cpu)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $@

demo: $(READY)
	$(PY) -m ddpg_ref train --env Pendulum-v1 --steps 10000 --seed 0 --out runs/demo
	$(PY) -m ddpg_ref evaluate runs/demo/checkpoint.pt --episodes 20 --gif runs/demo/swingup.gif

test: $(READY) check-exercises check-fixtures
	$(PY) -m pytest -q

check-matrix: $(READY)
	$(PY) -m tools.matrix --json build/matrix.json

test-python: $(READY)
	@test -n "$(V)" || { echo "say which Python: make test-python V=3.10"; exit 2; }
	$(PY) -m tools.venvs python $(V)

test-lowest: $(READY)
	$(PY) -m tools.venvs lowest

test-colab: $(READY)
	$(PY) -m tools.venvs colab

exercises: $(READY)
	$(PY) tools/make_exercises.py $(if $(FORCE),--force)

check-exercises: $(READY)
	$(PY) tools/make_exercises.py --check

grade: $(READY)
	$(PY) -m autograder --submission $(SUBMISSION) --json $(GRADE_JSON)

lint: $(READY)
	$(PY) -m ruff check .

fixtures: $(READY)
	$(PY) -m autograder.references write

check-fixtures: $(READY)
	$(PY) -m autograder.references check

release: $(READY) check-exercises check-fixtures
	$(PY) -m tools.release $(if $(COURSE_URL),--course-url "$(COURSE_URL)")

grade-all: $(READY)
	$(PY) tools/grade_all.py $(SUBMISSIONS) --out $(GRADES) $(if $(WORKERS),--workers $(WORKERS)) \
	    $(if $(EXERCISE),--exercise $(EXERCISE)) $(if $(CANVAS),--canvas $(CANVAS))

similarity: $(READY)
	$(PY) -m tools.similarity $(SUBMISSIONS) --out build/similarity

gradescope: $(READY) check-fixtures
	$(PY) tools/gradescope.py $(if $(LEADERBOARD),--leaderboard)

notebooks: $(READY)
	$(PY) tools/build_notebooks.py --check
	$(PY) tools/run_notebooks.py --against solutions --out build/notebooks --html --jobs 2

# The site's packages (Sphinx, myst-nb, the theme, MathJax, Selenium) under environment.txt's pins.
$(SITE_READY): $(READY) docs/site-requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check -r docs/site-requirements.txt -c environment.txt
	@touch $@

site: $(SITE_READY)
	$(PY) -m tools.build_site

test-site: site
	$(PY) -m pytest -q tests/test_site.py

release-site: release $(SITE_READY)
	$(PY) -m tools.build_site --bundle dist/student

lab: $(READY)
	$(PY) -m jupyter lab notebooks/

bench: $(READY)
	$(PY) -m benchmarks.pendulum
	$(PY) -m benchmarks.pendulum --env ddpg_ref/PymunkPendulum-v0
	$(PY) -m benchmarks.time_to_solve
	$(PY) -m benchmarks.speed
	$(PY) -m benchmarks.multiseed
	$(PY) -m benchmarks.gradescope
	$(PY) -m benchmarks.overestimation_long

clean:
	rm -rf runs build dist .pytest_cache
