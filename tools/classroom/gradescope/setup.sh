#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image (the zip is unpacked in /autograder/source).
# It installs the course's pinned packages (only those grading needs; the CPU build of PyTorch) into a venv, and
# creates the unprivileged user that students' code runs as.
set -euxo pipefail
cd /autograder/source

if ! command -v python3 >/dev/null || ! python3 -c 'import sys; assert sys.version_info >= (3, 10)'; then
    apt-get update
    apt-get install -y --no-install-recommends python3 python3-venv python3-pip
fi
apt-get install -y --no-install-recommends python3-venv >/dev/null 2>&1 || true

python3 -m venv /autograder/venv
/autograder/venv/bin/pip install --quiet --upgrade pip
# torch from PyTorch's CPU index: no CUDA libraries (Gradescope has no GPU), a much smaller image.
/autograder/venv/bin/pip install --quiet "torch==__TORCH__" --index-url https://download.pytorch.org/whl/cpu
/autograder/venv/bin/pip install --quiet -r requirements-grader.txt

# Students' code runs as this user: it cannot read /autograder/source (hidden tests, the full reference) or write
# /autograder/results.
id -u student >/dev/null 2>&1 || useradd --no-create-home --shell /usr/sbin/nologin student

/autograder/venv/bin/python -c "import torch, gymnasium, pymunk, autograder.runner; print('grader ready')"
