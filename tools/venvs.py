"""Run the course's tests in other environments: another Python, the lowest supported versions, Colab's versions.

    python -m tools.venvs python 3.10     build/venvs/py3.10: that Python, environment.txt; then the whole suite
    python -m tools.venvs lowest          build/venvs/lowest: every dependency at its floor in pyproject.toml (torch
                                          at its pin), and the few tools the run needs; then the reference's tests
                                          and notebook 01
    python -m tools.venvs colab           build/venvs/colab: Python 3.13 with Google Colab's versions (torch 2.11,
                                          gymnasium 1.3.0, numpy 2.1.3, no pymunk); then tests/test_colab.py there
                                          (which installs pymunk as the set-up cell does) and the reference's tests
    ... -- ARGS                           anything after -- goes to pytest instead of the default selection

(`make test-python V=3.10`, `make test-lowest` and `make test-colab` run these.) A venv is built once and rebuilt
when what it installs changes. The interpreter for a version comes from pyenv (its versions/X.Y.*), the Windows
launcher (`py -X.Y`), or `pythonX.Y` on the PATH. torch for another Python comes from the default index: about a
minute and, on Linux, 4.6 GB with its CUDA libraries (it runs on the CPU).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENVS = ROOT / "build" / "venvs"
REFERENCE_TESTS = ["tests/test_components.py", "tests/test_env_pendulum.py", "tests/test_training.py",
                   "tests/test_plots.py"]
LOWEST_NOTEBOOK = ["tests/test_notebooks.py::test_runs_against_the_solutions[01_mdp]"]
# Google Colab's versions (late 2026) of what the course uses, where wheels exist for its Python.
COLAB_PYTHON = "3.13"
COLAB = ["torch==2.11.0", "gymnasium==1.3.0", "numpy==2.1.3", "matplotlib==3.10.0", "pillow==11.1.0",
         "tqdm==4.67.1", "pytest==8.4.0", "ipykernel==6.17.1", "nbclient==0.10.2", "nbformat==5.10.4",
         "psutil==5.9.5", "packaging==24.2"]


class VenvError(RuntimeError):
    """An interpreter that cannot be found, or a venv that cannot be built."""


def find_python(version: str) -> str:
    """The path of a Python X.Y interpreter on this machine."""
    candidates = []
    pyenv_root = os.environ.get("PYENV_ROOT") or str(Path.home() / ".pyenv")
    for folder in sorted((Path(pyenv_root) / "versions").glob(f"{version}.*"), reverse=True):
        candidates.append(str(folder / "bin" / "python3"))
    if shutil.which("py"):
        candidates.append(f"py -{version}")
    if shutil.which(f"python{version}"):
        candidates.append(shutil.which(f"python{version}"))
    for candidate in candidates:
        cmd = candidate.split() if candidate.startswith("py -") else [candidate]
        try:
            out = subprocess.run([*cmd, "-c", "import sys; print(sys.executable, '%d.%d' % sys.version_info[:2])"],
                                 capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            continue
        parts = out.stdout.split()
        if out.returncode == 0 and parts[-1:] == [version]:
            return parts[0]
    raise VenvError(f"no Python {version} found (tried pyenv's versions, `py -{version}` and python{version} on the "
                    "PATH); install it, e.g. `pyenv install " + version + "`")


def venv_python(venv: Path) -> Path:
    return venv / ("Scripts" if os.name == "nt" else "bin") / ("python.exe" if os.name == "nt" else "python")


def build(name: str, python: str, requirements: list[str], editable: bool = True, echo=print) -> Path:
    """build/venvs/NAME made with `python`, with the requirements installed (and the course, editable, with no
    dependencies); kept while neither the requirements nor pyproject.toml change."""
    venv = VENVS / name
    stamp = hashlib.sha256("\n".join([python, *requirements, str(editable),
                                      (ROOT / "pyproject.toml").read_text()]).encode()).hexdigest()
    if (venv / ".ready").is_file() and (venv / ".ready").read_text() == stamp:
        echo(f"venvs: {venv} is up to date")
        return venv
    shutil.rmtree(venv, ignore_errors=True)
    echo(f"venvs: building {venv} with {python}")
    subprocess.run([python, "-m", "venv", str(venv)], check=True)
    py = str(venv_python(venv))
    reqs = venv / "requirements.txt"
    reqs.write_text("\n".join(requirements) + "\n")
    pip = [py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    subprocess.run([*pip, "-r", str(reqs)], check=True)
    if editable:
        subprocess.run([*pip, "--no-deps", "-e", str(ROOT)], check=True)
    (venv / ".ready").write_text(stamp)
    return venv


def run(venv: Path, args: list[str], echo=print, env: dict | None = None) -> int:
    """Run `python ARGS` in the venv, from the repository's root (with env added); its exit status."""
    py = str(venv_python(venv))
    probe = ("import sys, importlib.metadata as m; print('Python', sys.version.split()[0], *(f'{p} {m.version(p)}' "
             "for p in ('torch', 'numpy', 'gymnasium', 'matplotlib')))")
    echo(f"venvs: {venv}: " + subprocess.run([py, "-c", probe], capture_output=True, text=True).stdout.strip())
    env = {**{k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}, **(env or {})}
    return subprocess.run([py, *args], cwd=ROOT, env=env).returncode


def publish_bundle(folder: Path) -> Path:
    """A student bundle zipped in folder/, with its COURSE_URL the zip's file:// address (built here, with the
    course's own packages: a venv without pymunk cannot load the graded tests that the release counts)."""
    from tools import release

    shutil.rmtree(folder, ignore_errors=True)
    url = (folder / "student.zip").as_uri()
    bundle = release.build(folder, train_reference_runs=False, course_url=url)
    problems = release.verify(bundle)
    if problems:
        raise VenvError("the bundle is not fit to publish: " + "; ".join(problems))
    release.zip_bundle(bundle, folder / "student.zip")
    return folder


def environment_lines() -> list[str]:
    from tools import matrix

    return matrix.requirement_lines(matrix.ENVIRONMENT.read_text())


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else None
    argv = argv[:argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(prog="python -m tools.venvs", description=__doc__.split("\n")[0])
    parser.add_argument("which", choices=("python", "lowest", "colab"))
    parser.add_argument("version", nargs="?", help="for `python`: 3.10, 3.12, 3.13 ...")
    args = parser.parse_args(argv)
    try:
        if args.which == "python":
            if not args.version:
                parser.error("say which Python: python -m tools.venvs python 3.10")
            venv = build(f"py{args.version}", find_python(args.version), environment_lines())
            pytest_args = ["-m", "pytest", "-q", *(extra or [])]
        elif args.which == "lowest":
            from packaging.requirements import Requirement

            from tools import matrix

            tools = {"pytest", "packaging", "psutil", "ipykernel", "nbclient", "nbformat"}  # what the run needs
            package = {Requirement(r).name.lower() for r in matrix._dependencies()}
            lowest = [line for line in matrix.lowest_requirements()
                      if Requirement(line).name.lower() in package | tools]
            venv = build("lowest", find_python("3.11"), lowest)
            pytest_args = ["-m", "pytest", "-q", *(extra or [*REFERENCE_TESTS, *LOWEST_NOTEBOOK])]
        else:
            venv = build("colab", find_python(COLAB_PYTHON), COLAB, editable=False)
            published = publish_bundle(VENVS / "colab-published")
            # Colab has no pymunk: take away the one a previous run's set-up cell installed, so this one must too
            subprocess.run([str(venv_python(venv)), "-m", "pip", "uninstall", "--quiet", "--yes", "pymunk"],
                           capture_output=True)
            code = run(venv, ["-m", "pytest", "-q", "-p", "no:cacheprovider", *(extra or ["tests/test_colab.py"])],
                       env={"COLAB_PUBLISHED": str(published)})
            if code == 0 and extra is None:  # and the reference itself on Colab's torch (pymunk is there by now)
                code = run(venv, ["-m", "pytest", "-q", "-p", "no:cacheprovider", *REFERENCE_TESTS])
            return code
    except (VenvError, subprocess.CalledProcessError) as e:
        print(f"venvs: {e}", file=sys.stderr)
        return 2
    return run(venv, pytest_args)


if __name__ == "__main__":
    sys.exit(main())
