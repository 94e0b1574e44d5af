# Every target sets up .venv first if needed (python3 -m venv, then environment.txt and this package).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
READY := $(VENV)/.ready

.PHONY: demo test lint lab bench clean help exercises check-exercises grade notebooks
.PHONY: release fixtures check-fixtures grade-all gradescope

SUBMISSION ?= exercises
GRADE_JSON ?= results.json
SUBMISSIONS ?= submissions
GRADES ?= build/grades
WORKERS ?=

help:
	@echo "make demo   - set up, then train DDPG on Pendulum-v1 and write runs/demo/ (about a minute)"
	@echo "make test   - set up, then run the whole test suite"
	@echo "make grade  - grade your exercises (make grade SUBMISSION=path grades another folder)"
	@echo "make exercises / make check-exercises - regenerate exercises/ from solutions/ / check they agree"
	@echo "make notebooks - run every notebook against the solutions into build/notebooks/ (.ipynb and HTML)"
	@echo "make release - build the student bundle dist/student/ and dist/student.zip"
	@echo "make grade-all SUBMISSIONS=dir - grade a class into build/grades/"
	@echo "make gradescope - build dist/gradescope_autograder.zip"
	@echo "make fixtures / check-fixtures - regenerate / check the public tests' reference values"
	@echo "make lint   - ruff"
	@echo "make lab    - open JupyterLab on the notebooks"
	@echo "make bench  - run the benchmarks (tables in benchmarks/results/)"

$(READY): environment.txt pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $@

demo: $(READY)
	$(PY) -m ddpg_ref train --env Pendulum-v1 --steps 10000 --seed 0 --out runs/demo
	$(PY) -m ddpg_ref evaluate runs/demo/checkpoint.pt --episodes 20 --gif runs/demo/swingup.gif

test: $(READY) check-exercises check-fixtures
	$(PY) -m pytest -q

exercises: $(READY)
	$(PY) tools/make_exercises.py $(if $(FORCE),--force)

check-exercises: $(READY)
	$(PY) tools/make_exercises.py --check

grade: $(READY)
	$(PY) -m autograder --submission $(SUBMISSION) --json $(GRADE_JSON)

lint: $(READY)
	$(VENV)/bin/ruff check .

fixtures: $(READY)
	$(PY) -m autograder.references write

check-fixtures: $(READY)
	$(PY) -m autograder.references check

release: $(READY) check-exercises check-fixtures
	$(PY) tools/release.py

grade-all: $(READY)
	$(PY) tools/grade_all.py $(SUBMISSIONS) --out $(GRADES) $(if $(WORKERS),--workers $(WORKERS))

gradescope: $(READY) check-fixtures
	$(PY) tools/gradescope.py

notebooks: $(READY)
	$(PY) tools/build_notebooks.py --check
	$(PY) tools/run_notebooks.py --against solutions --out build/notebooks --html --jobs 2

lab: $(READY)
	$(VENV)/bin/jupyter lab notebooks/

bench: $(READY)
	$(PY) -m benchmarks.pendulum
	$(PY) -m benchmarks.pendulum --env ddpg_ref/PymunkPendulum-v0
	$(PY) -m benchmarks.time_to_solve
	$(PY) -m benchmarks.speed
	$(PY) -m benchmarks.multiseed

clean:
	rm -rf runs build dist .pytest_cache
