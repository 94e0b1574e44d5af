#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image (the zip is unpacked in /autograder/source).
#
# It leaves the image's python3 alone (Gradescope's own harness uses it; on the default Ubuntu 22.04 image it is
# Python 3.10) and builds a venv from it in /autograder/venv, with the CPU build of PyTorch and the pinned packages
# grading needs (requirements-grader.txt: environment.txt's lines, whose markers pick the versions for Python 3.10).
# Then it creates the unprivileged user that students' code runs as.
#
# AUTOGRADER_ROOT (default /autograder) and AUTOGRADER_SYSTEM_PYTHON (default python3) exist so that the course can
# run this against a fake layout on another machine (benchmarks/gradescope.py, tests/test_classroom.py).
set -euo pipefail
ROOT="${AUTOGRADER_ROOT:-/autograder}"
SYSTEM_PYTHON="${AUTOGRADER_SYSTEM_PYTHON:-python3}"
cd "$ROOT/source"

if ! "$SYSTEM_PYTHON" -c 'import ensurepip, venv' >/dev/null 2>&1; then
    apt-get update
    apt-get install -y --no-install-recommends python3-venv  # adds the venv module; python3 itself is untouched
fi
"$SYSTEM_PYTHON" -c 'import sys; assert sys.version_info >= (3, 10), sys.version' || {
    echo "setup.sh: the course needs Python 3.10 or newer; choose the Ubuntu 22.04 base image" >&2
    exit 1
}

"$SYSTEM_PYTHON" -m venv "$ROOT/venv"
PIP=("$ROOT/venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-input)
# torch's CPU build from PyTorch's index: about 200 MB, against 4.6 GB with the CUDA libraries of the default index
# (Gradescope has no GPU). If that index cannot be reached, the default index's build runs on the CPU as well.
if ! "${PIP[@]}" --retries 2 --timeout 30 "torch==__TORCH__" --index-url https://download.pytorch.org/whl/cpu; then
    echo "setup.sh: PyTorch's CPU index could not be reached; installing torch==__TORCH__ from the default index" >&2
    "${PIP[@]}" "torch==__TORCH__"
fi
"${PIP[@]}" -r requirements-grader.txt

# Students' code runs as this user: it cannot read $ROOT/source (hidden tests and their reference values, the full
# reference) or write $ROOT/results (run_autograder closes both to it), but it can run the venv.
if [ "$(id -u)" = "0" ]; then
    id -u student >/dev/null 2>&1 || useradd --no-create-home --shell /usr/sbin/nologin student
    chmod -R a+rX "$ROOT/venv"
fi

"$ROOT/venv/bin/python" -c "import sys, torch, gymnasium, pymunk, autograder.runner; print('grader ready: Python',
      sys.version.split()[0], 'torch', torch.__version__)"
