"""Where the course installs: every supported Python on every supported platform, checked with pip's resolver.

    python -m tools.matrix                          resolve every requirement set in every cell (prints a table)
    python -m tools.matrix --python 3.10 --platform windows       one cell
    python -m tools.matrix --jobs 6 --json build/matrix.json      side by side; the versions pip chose, as JSON
    python -m tools.matrix lowest                   print the "lowest supported versions" requirements

The requirement sets: environment.txt (the course), the student bundle's environment.txt (tools/release.py) and
what the Gradescope autograder installs (tools/gradescope.py: torch, then requirements-grader.txt; Linux only).
A cell is resolved with `pip install --dry-run --ignore-installed --only-binary :all: --python-version X
--platform P`: wheels only, against the real registry, nothing installed.

pip evaluates environment markers (`numpy==2.2.6; python_version < "3.11"`) against the interpreter it runs on, not
against --python-version and --platform: asked for Python 3.10 on Windows from Python 3.11 on Linux, it would skip
that line and pull in torch's Linux-only CUDA packages. So this tool evaluates each cell's markers itself
(packaging.markers) before resolving, and runs pip with its marker environment set to the cell's, so that the
markers of the dependencies (torch's `platform_system == "Linux"`, say) are evaluated for the cell too.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent
ENVIRONMENT = ROOT / "environment.txt"
PYTHONS = ("3.10", "3.11", "3.12", "3.13", "3.14")


@dataclass(frozen=True)
class Platform:
    name: str
    tags: tuple[str, ...]  # pip --platform values (pip matches manylinux tags exactly, so all of them are listed)
    markers: dict  # the PEP 508 marker variables that differ from one platform to another
    about: str


PLATFORMS = {
    "linux": Platform("linux", (*(f"manylinux_2_{n}_x86_64" for n in range(28, 4, -1)), "manylinux2014_x86_64",
                                "manylinux2010_x86_64", "manylinux1_x86_64"),
                      {"os_name": "posix", "sys_platform": "linux", "platform_system": "Linux",
                       "platform_machine": "x86_64"}, "Linux x86_64, glibc 2.28 or newer"),
    "macos": Platform("macos", ("macosx_14_0_arm64",),
                      {"os_name": "posix", "sys_platform": "darwin", "platform_system": "Darwin",
                       "platform_machine": "arm64"}, "macOS 14 or newer on Apple silicon (arm64)"),
    "windows": Platform("windows", ("win_amd64",),
                        {"os_name": "nt", "sys_platform": "win32", "platform_system": "Windows",
                         "platform_machine": "AMD64"}, "Windows x86_64"),
}

# Run by the pip under test: set packaging's marker environment to the cell's (argv[1], JSON), then pip's own main.
_PIP_FOR_CELL = """\
import json, sys
from pip._vendor.packaging import markers
cell, default = json.loads(sys.argv[1]), markers.default_environment
markers.default_environment = lambda: {**default(), **cell}
from pip._internal.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


@dataclass(frozen=True)
class Cell:
    python: str
    platform: str

    def __str__(self) -> str:
        return f"Python {self.python} on {self.platform}"

    def markers(self) -> dict[str, str]:
        """The marker environment of this cell (CPython, version X.Y.0)."""
        env = dict(default_environment())
        env.update(PLATFORMS[self.platform].markers)
        env.update(python_version=self.python, python_full_version=f"{self.python}.0",
                   implementation_version=f"{self.python}.0", implementation_name="cpython",
                   platform_python_implementation="CPython", platform_release="", platform_version="")
        return env


def cells(pythons=PYTHONS, platforms=tuple(PLATFORMS)) -> list[Cell]:
    return [Cell(py, plat) for py in pythons for plat in platforms]


def requirement_lines(text: str) -> list[str]:
    """The requirement lines of a requirements file (comments, blank lines and options dropped)."""
    lines = []
    for raw in text.splitlines():
        line = re.sub(r"(^|\s)#.*$", "", raw).strip()
        if line and not line.startswith("-"):
            lines.append(line)
    return lines


def for_cell(lines: list[str], cell: Cell) -> list[str]:
    """The requirements that apply in a cell: markers evaluated for it, and removed. Two pins of one package in one
    cell (markers that overlap) or none of its alternatives (markers that leave a gap) raise ValueError, naming the
    cell."""
    env, chosen, count = cell.markers(), {}, {}
    for line in lines:
        req = Requirement(line)
        count[req.name.lower()] = count.get(req.name.lower(), 0) + 1
        if req.marker is None or req.marker.evaluate(env):
            if req.name.lower() in chosen:
                raise ValueError(f"{cell}: two lines apply to {req.name}: {chosen[req.name.lower()]!r} and {line!r}")
            req.marker = None
            chosen[req.name.lower()] = str(req)
    # A package pinned on one line with a marker (colorama on Windows only) may be absent; one with several
    # version alternatives must have one for every cell.
    missing = sorted(name for name, n in count.items() if n > 1 and name not in chosen)
    if missing:
        raise ValueError(f"{cell}: no line applies to {', '.join(missing)} (the markers leave a gap)")
    return list(chosen.values())


@dataclass
class Resolution:
    cell: Cell
    requirements: list[str]
    ok: bool
    versions: dict[str, str] = field(default_factory=dict)  # name -> version pip would install
    error: str = ""
    seconds: float = 0.0

    def failure(self) -> str:
        """One line: which package failed in which cell, and pip's reason."""
        return f"{self.cell}: {self.error}"


def _pip_error(stderr: str) -> str:
    errors = [line.removeprefix("ERROR: ") for line in stderr.splitlines() if line.startswith("ERROR:")]
    for line in errors:
        found = re.search(r"No matching distribution found for (\S+)", line)
        if found:
            why = next((e for e in errors if "Could not find a version that satisfies" in e), "")
            versions = re.search(r"\(from versions: ([^)]*)\)", why)
            seen = versions.group(1).split(", ") if versions and versions.group(1) != "none" else []
            tail = f" (wheels here for: {', '.join(seen[-5:])})" if seen else " (no wheel at all for this cell)"
            return f"no wheel of {found.group(1)}{tail}"
    if "ResolutionImpossible" in stderr or any("conflict" in e for e in errors):
        blamed = next((m.group(1) for e in errors if (m := re.search(r"Cannot install (.+?) because", e))), "")
        conflict = [line.strip() for line in stderr.splitlines() if "depends on" in line or "requested" in line]
        return (f"{blamed or 'the requirements'}: no wheel fits this cell, or the dependencies conflict"
                + (": " + "; ".join(conflict[:4]) if conflict else ""))
    return (errors[-1] if errors else stderr.strip().splitlines()[-1:] or ["pip failed"])[0][:400]


def resolve(requirements: list[str], cell: Cell, python: str = sys.executable) -> Resolution:
    """What pip (the one of `python`) would install for these requirements in this cell, installing nothing."""
    import time

    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="matrix-") as tmp:
        req_file, report = Path(tmp) / "requirements.txt", Path(tmp) / "report.json"
        req_file.write_text("\n".join(requirements) + "\n")
        platform = PLATFORMS[cell.platform]
        # --isolated: the registry itself, without this machine's pip configuration (local wheel folders, say)
        cmd = [python, "-c", _PIP_FOR_CELL, json.dumps(cell.markers()), "--isolated", "install", "--dry-run",
               "--ignore-installed", "--only-binary", ":all:", "--implementation", "cp",
               "--python-version", cell.python,
               *(arg for tag in platform.tags for arg in ("--platform", tag)), "--target", str(Path(tmp) / "target"),
               "--quiet", "--no-input", "--disable-pip-version-check", "--report", str(report), "-r", str(req_file)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        seconds = time.perf_counter() - started
        if proc.returncode != 0:
            return Resolution(cell, requirements, False, error=_pip_error(proc.stderr), seconds=seconds)
        installed = json.loads(report.read_text())["install"]
        versions = {item["metadata"]["name"].lower(): item["metadata"]["version"] for item in installed}
    return Resolution(cell, requirements, True, versions, seconds=seconds)


# ---- the requirement sets --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RequirementSet:
    name: str
    lines: tuple[str, ...]
    pythons: tuple[str, ...] = PYTHONS
    platforms: tuple[str, ...] = tuple(PLATFORMS)


def requirement_sets() -> list[RequirementSet]:
    """environment.txt, the student bundle's environment.txt and what Gradescope's setup.sh installs."""
    from tools import gradescope, release

    torch, grader = gradescope.grader_requirements()
    return [
        RequirementSet("environment.txt", tuple(requirement_lines(ENVIRONMENT.read_text()))),
        RequirementSet("the student bundle's environment.txt", tuple(requirement_lines(release.environment_text()))),
        # Gradescope's default image is Ubuntu 22.04, and setup.sh builds its venv with the image's python3, 3.10.
        # It installs torch from PyTorch's CPU index (its wheels carry a +cpu label and no CUDA dependencies; that
        # index is not reachable from every machine), resolved here from the default index, which has the version.
        RequirementSet("Gradescope's setup.sh (torch, requirements-grader.txt)", (torch, *grader), ("3.10",),
                       ("linux",)),
    ]


def check(sets: list[RequirementSet], pythons=PYTHONS, platforms=tuple(PLATFORMS), jobs: int = 6,
          echo=None) -> tuple[list[Resolution], list[str]]:
    """Resolve every set in every cell (identical requirement lists once); (resolutions, failures, one line each)."""
    todo: dict[tuple, list[str]] = {}
    problems = []
    for rs in sets:
        for cell in cells([p for p in pythons if p in rs.pythons], [p for p in platforms if p in rs.platforms]):
            try:
                reqs = for_cell(list(rs.lines), cell)
            except ValueError as e:
                problems.append(f"{rs.name}: {e}")
                continue
            todo.setdefault((cell, tuple(sorted(reqs))), []).append(rs.name)
    results: list[Resolution] = []
    with concurrent.futures.ThreadPoolExecutor(max(1, jobs)) as pool:
        futures = {pool.submit(resolve, list(reqs), cell): names for (cell, reqs), names in todo.items()}
        for future in concurrent.futures.as_completed(futures):
            res = future.result()
            results.append(res)
            if echo:
                echo(f"{res.cell}: {'ok' if res.ok else 'FAILED'} ({res.seconds:.0f} s)")
            if not res.ok:
                problems.append(f"{' and '.join(futures[future])}: {res.failure()}")
    results.sort(key=lambda r: (PYTHONS.index(r.cell.python), list(PLATFORMS).index(r.cell.platform)))
    return results, sorted(problems)


# ---- the lowest supported versions -----------------------------------------------------------------------------------

def _dependencies() -> list[str]:
    """pyproject.toml's [project] dependencies."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the installed package's metadata holds the same list
        import importlib.metadata

        return [r for r in importlib.metadata.requires("ddpg_ref") or [] if "extra ==" not in r]
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]


def lowest_requirements() -> list[str]:
    """environment.txt with every dependency of the package (pyproject.toml) at its lower bound instead of its pin.

    torch stays at its pin: its floor is checked where the course meets an older torch (Colab's, `make test-colab`).
    """
    floors = {}
    for dep in _dependencies():
        req = Requirement(dep)
        low = [s.version for s in req.specifier if s.operator == ">="]
        if req.name.lower() != "torch" and low:
            floors[req.name.lower()] = f"{req.name}=={low[0]}"
    out, done = [], set()
    for line in requirement_lines(ENVIRONMENT.read_text()):
        name = Requirement(line).name.lower()
        if name in floors:
            if name not in done:
                out.append(floors[name])
                done.add(name)
        else:
            out.append(line)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.matrix", description=__doc__.split("\n")[0])
    parser.add_argument("action", nargs="?", choices=("check", "lowest"), default="check")
    parser.add_argument("--python", nargs="+", default=list(PYTHONS), choices=PYTHONS)
    parser.add_argument("--platform", nargs="+", default=list(PLATFORMS), choices=list(PLATFORMS))
    parser.add_argument("--jobs", type=int, default=6, help="pip processes side by side (default 6)")
    parser.add_argument("--json", type=Path, help="write what pip chose in each cell to this file")
    args = parser.parse_args(argv)
    if args.action == "lowest":
        print("\n".join(lowest_requirements()))
        return 0
    results, problems = check(requirement_sets(), args.python, args.platform, args.jobs, echo=print)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([{"python": r.cell.python, "platform": r.cell.platform, "ok": r.ok,
                                          "requirements": r.requirements, "versions": r.versions, "error": r.error}
                                         for r in results], indent=1) + "\n")
    print(f"\n{len(results)} resolutions, {len(problems)} problems")
    for p in problems:
        print(f"  {p}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
