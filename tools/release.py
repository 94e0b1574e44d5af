"""Build the student bundle: dist/student/ and dist/student.zip (what `make release` runs).

    python -m tools.release                  build, verify, zip
    python -m tools.release --out DIR        somewhere else (DIR/student/ and DIR/student.zip)
    python -m tools.release --verify DIR     only verify an existing bundle folder
    python -m tools.release --no-reference-results   skip training the reference runs of notebooks/reference_runs.json
    python -m tools.release --reference-budget ci     train them on the notebooks' CI budget (tests; not to hand out)

(from the top of the course: it imports the autograder and the other tools as packages)

The bundle holds:
    notebooks/        the .ipynb files, without outputs (notebooks/src/ stays behind)
    exercises/        generated afresh from solutions/ (tools/make_exercises.py): every answer is a placeholder
    autograder/       the grader and the PUBLIC tests only (autograder/hidden/ stays behind), with the fixtures of
                      autograder/fixtures/ and edition.json, which makes it compare with the fixtures
    ddpg_ref/         the student edition (autograder/edition.py): env, config, plots, Batch; no graded code (its
                      env, autograder/student_pendulum.py, runs the student's own ex01 pendulum)
    reference_results/  <name>/ of each entry of notebooks/reference_runs.json: seed_<s>/metrics.csv, finals.json,
                      run.json, trained once with ddpg_ref (cached in build/reference_results/ by their settings and
                      ddpg_ref's source); the notebooks read them with ddpg_ref.studies.seed_runs
    environment.txt, README.md (tools/classroom/student_README.md), Makefile (tools/classroom/student_Makefile)

Verification (also run by tests/test_classroom.py) fails the build if any file holds a solution marker or the
text of a solution block, a hidden test, a withheld ddpg_ref module, the reference's pendulum simulation (ddpg_ref's
envs/pendulum.py must be the student edition's), an instructor-only folder, notebook outputs, or anything in
reference_results/ but metrics, finals and settings (no checkpoints: they would hold the reference's weights).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import hashlib
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import ddpg_ref
from autograder import edition
from autograder.registry import EXERCISES, TITLES, load_tests
from ddpg_ref import studies
from tools import build_notebooks as builder
from tools import make_exercises

ROOT = Path(__file__).resolve().parent.parent

TEMPLATES = ROOT / "tools" / "classroom"
INSTRUCTOR_ONLY = (
    "solutions",
    "tests",
    "tools",
    "benchmarks",
    ".git",
    ".ci",
    "autograder/hidden",
    "runs",
    "build",
    "dist",
    "notebooks/src",
)
TEXT_SUFFIXES = {".py", ".md", ".txt", ".json", ".ipynb", ".csv", ".cfg", ".toml", ".sh", ""}
MARKER = re.compile(r"^[ \t]*#+[ \t]*(BEGIN|END)[ _]+(SOLUTION|HIDDEN[ _]+TESTS)", re.IGNORECASE | re.MULTILINE)
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


def _needs_full() -> re.Pattern:
    """ddpg_ref.<what> that only the full course has (for the report of what a bundle lacks): the withheld modules
    and names (autograder/edition.py), and every public name of ddpg_ref the student edition does not ship, so that
    a new one counts before edition.py knows it."""
    shipped = {name for names in edition.shipped_names().values() for name in names}
    withheld = {*edition.WITHHELD, *edition.withheld_names(), *(set(ddpg_ref.__all__) - shipped)}
    return re.compile(r"ddpg_ref\.(" + "|".join(sorted(map(re.escape, withheld))) + r")\b")


NEEDS_FULL = _needs_full()


# ---- building ------------------------------------------------------------------------------------------------------


def _copy_notebooks(dest: Path) -> list[str]:
    names = []
    for path in sorted((ROOT / "notebooks").rglob("*")):
        rel = path.relative_to(ROOT / "notebooks")
        if (
            rel.parts[0] in ("src", "output", ".ipynb_checkpoints", "__pycache__")
            or path.is_dir()
            or path.suffix in (".pyc", ".html")
        ):
            continue
        if path.name == "reference_runs.json":
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".ipynb":  # the student edition, built from its source (tools/build_notebooks.py)
            source = ROOT / "notebooks" / "src" / f"{path.stem}.md"
            nb = builder.parse(source.read_text(encoding="utf-8"), source.relative_to(ROOT).as_posix(), "student")
            target.write_text(builder.render(nb), encoding="utf-8")
            names.append(path.stem)
        else:
            shutil.copy2(path, target)
    return names


# ---- Google Colab ----------------------------------------------------------------------------------------------------
# COURSE_URL says where the bundle is published: the address of its zip (a course page, a release asset), or a GitHub
# repository that holds the bundle's files (https://github.com/OWNER/REPO, or .../tree/BRANCH). The notebooks' set-up
# cell fetches the zip from there on Colab; for a GitHub repository each notebook also gets an "Open in Colab" link.

_GITHUB = re.compile(
    r"https://github\.com/(?P<owner>[\w.-]+)/(?P<repo>[\w.-]+?)(?:\.git)?"
    r"(?:/tree/(?P<tree>[\w./-]+?)|/archive/refs/heads/(?P<archive>[\w./-]+?)\.zip)?/?"
)
COLAB_BADGE = "https://colab.research.google.com/assets/colab-badge.svg"


def course_zip_url(course_url: str) -> str:
    """The zip the set-up cell fetches: course_url itself, or a GitHub repository's archive of its branch."""
    found = _GITHUB.fullmatch(course_url)
    if found and not found["archive"]:
        return f"https://github.com/{found['owner']}/{found['repo']}/archive/refs/heads/{found['tree'] or 'main'}.zip"
    if found or course_url.startswith(("https://", "http://", "file://")) and course_url.endswith(".zip"):
        return course_url
    raise ValueError(
        f"COURSE_URL {course_url!r} is neither the address of the bundle's zip (https://.../x.zip) nor "
        "a GitHub repository holding the bundle (https://github.com/OWNER/REPO)"
    )


def colab_link(course_url: str, notebook: str) -> str | None:
    """The 'Open in Colab' address of notebooks/<notebook>.ipynb, where the bundle is a GitHub repository."""
    found = _GITHUB.fullmatch(course_url)
    if not found:
        return None
    branch = found["tree"] or found["archive"] or "main"
    return (
        f"https://colab.research.google.com/github/{found['owner']}/{found['repo']}/blob/{branch}/notebooks/"
        f"{notebook}.ipynb"
    )


def _publish_notebook(path: Path, course_url: str) -> None:
    """Write COURSE_URL into the set-up cell, and the Colab link under the title."""
    nb = json.loads(path.read_text())
    for cell in nb["cells"]:
        if "setup" in cell.get("metadata", {}).get("tags", []):
            source = "".join(cell["source"])
            if source.count('COURSE_URL = ""') != 1:
                raise ValueError(f'{path.name}: its set-up cell has no `COURSE_URL = ""` line to fill in')
            cell["source"] = source.replace('COURSE_URL = ""', f"COURSE_URL = {json.dumps(course_zip_url(course_url))}")
    link = colab_link(course_url, path.stem)
    if link:
        title = next(c for c in nb["cells"] if c["cell_type"] == "markdown")
        title["source"] = "".join(title["source"]).rstrip() + f"\n\n[![Open In Colab]({COLAB_BADGE})]({link})"
    path.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")


def _colab_section(course_url: str | None, names: list[str]) -> str:
    if not course_url:
        return ""
    lines = [
        "## Google Colab",
        "",
        "The notebooks run on Google Colab too. Each one's first cell keeps the course in your Google Drive",
        "(`MyDrive/ddpg-course/`, fetched there the first time, so your exercises survive Colab's machine being",
        "wiped) and installs Pymunk, the one package Colab lacks. Notebook 00 says how to edit your exercises",
        "there.",
        "",
    ]
    links = [(name, colab_link(course_url, name)) for name in names]
    if all(link for _, link in links):
        lines += [f"- [{name}]({link})" for name, link in links]
    else:
        lines.append("Upload a notebook to Colab (File > Upload notebook) and run its first cell.")
    return "\n".join(lines) + "\n"


def environment_text() -> str:
    """The bundle's environment.txt: the course's pins, under a header about the bundle's own set-up."""
    pins = (ROOT / "environment.txt").read_text().split("\n\n", 1)[1]  # everything after the course's header
    header = [
        "# The pinned environment of the course (pip requirements format).",
        "# Install with:  python3 -m venv .venv && .venv/bin/pip install -r environment.txt   (or: make setup;",
        "# README.md gives the Windows commands). Prebuilt wheels for Python 3.10 to 3.14 on Linux x86_64,",
        "# macOS arm64 and Windows x86_64; a marker picks a version per Python where one cannot serve all.",
    ]
    return "\n".join(header) + "\n\n" + pins


def _torch_pin() -> str:
    for line in (ROOT / "environment.txt").read_text().splitlines():
        if line.startswith("torch=="):
            return line.split("==", 1)[1].strip()
    return "2"


def _exercise_table() -> str:
    tests = [t for t in load_tests().values() if not t.hidden]
    rows = ["| exercise | notebook | public tests | points |", "|---|---|---|---|"]
    for ex, module in EXERCISES.items():
        mine = [t for t in tests if t.exercise == ex]
        rows.append(f"| `exercises/{module}.py` | {TITLES[ex]} | {len(mine)} | {sum(t.points for t in mine):g} |")
    rows.append(f"| | **total** | {len(tests)} | {sum(t.points for t in tests):g} |")
    return "\n".join(rows)


def notebooks_needing_full_reference(notebooks: Path) -> dict[str, list[str]]:
    """{notebook: [withheld things it uses]} for the bundle's README and the release log."""
    out = {}
    for path in sorted(notebooks.glob("*.ipynb")):
        code = _code_of(path)
        found = sorted({m.group(0) for m in NEEDS_FULL.finditer(code)})
        if found:
            out[path.stem] = found
    return out


def _code_of(notebook: Path) -> str:
    nb = json.loads(notebook.read_text())
    return "\n".join("".join(c.get("source", "")) for c in nb.get("cells", []) if c.get("cell_type") == "code")


def notebooks_with_reference_runs(notebooks: Path) -> set[str]:
    """The notebooks that show reference runs precomputed into reference_results/ (ddpg_ref.studies.seed_runs)."""
    return {p.stem for p in notebooks.glob("*.ipynb") if "seed_runs(" in _code_of(p)}


def _limitations(needs: dict[str, list[str]], with_runs: set[str] = frozenset()) -> str:
    if not needs and not with_runs:
        return ""
    lines = [
        "## What the notebooks show of the reference",
        "",
        "This bundle has none of the reference's implementations of what you write: everything in the notebooks",
        "runs on your own code, except where a notebook compares it with the reference's:",
        "",
    ]
    for name in sorted(with_runs):
        lines.append(
            f"- `notebooks/{name}.ipynb` shows reference runs over several seeds that were trained when this "
            "bundle was built (`reference_results/`); the notebook says so under each picture that uses them."
        )
    for name, uses in needs.items():
        what = ", ".join(f"`{x}`" for x in uses)
        lines.append(f"- `notebooks/{name}.ipynb`: the cells that use {what} raise ImportError in this bundle.")
    return "\n".join(lines) + "\n"


# ---- reference runs ------------------------------------------------------------------------------------------------
# notebooks/reference_runs.json lists the reference training runs whose learning curves the notebooks show in the
# bundle, where ddpg_ref's training loop is withheld. Each entry is a set of runs that a notebook asks for with
# ddpg_ref.studies.seed_runs, at its default budget:
#     {"name": ..., "env": "Pendulum-v1", "steps": 6000, "seeds": [0, 1, 2, 3, 4], "preset": "pendulum",
#      "algo": "ddpg", "set": {config field: value, ...},   the config is with_algo(preset(preset), algo).replace(**set)
#      "ci": {"steps": 400, "seeds": [0, 1], "set": {...}}}  optional: what --reference-budget ci changes
# ("seed": s stands for "seeds": [s]; ddpg_ref.studies.resolve_entry reads an entry). `make release` trains each
# entry once with the stacked engine and ships reference_results/<name>/: seed_<s>/metrics.csv per seed, finals.json
# and run.json (ddpg_ref.studies.write_runs): no weights, no code.

MANIFEST = ROOT / "notebooks" / "reference_runs.json"
REFERENCE_CACHE = ROOT / "build" / "reference_results"
REFERENCE_BUDGETS = studies.BUDGETS
SEED_RUN_FILES = (studies.FINALS_FILE, studies.RUN_FILE)  # all that reference_results/<name>/ holds, with seed_<s>/
SEED_DIR = re.compile(r"seed_\d+")
_RUN_KEYS = {"name", "env", "steps", "seed", "seeds", "env_kwargs", "preset", "algo", "set", "ci"}
_TRAIN = """\
import json, sys
from pathlib import Path
from ddpg_ref.train import train_study
from ddpg_ref.studies import write_runs
for spec in json.loads(sys.stdin.read()):
    runs = train_study(spec["name"], {k: spec[k] for k in ("env", "steps", "seeds", "env_kwargs", "config")})
    write_runs(runs, Path(spec["out"]))
    print(runs.source + ", final evaluations " + ", ".join(f"{r:.0f}" for r in runs.final()), flush=True)
"""


def load_manifest(path: Path = MANIFEST) -> list[dict]:
    """The entries of notebooks/reference_runs.json ([] if there is none), checked."""
    if not path.is_file():
        return []
    runs = json.loads(path.read_text())
    if not isinstance(runs, list):
        raise ValueError(f"{path}: expected a list of runs")
    names = set()
    for run in runs:
        unknown = set(run) - _RUN_KEYS
        if unknown or "name" not in run or not re.fullmatch(r"[A-Za-z0-9_.-]+", str(run["name"])):
            raise ValueError(f"{path}: bad entry {run!r} (keys: {', '.join(sorted(_RUN_KEYS))}; a plain name)")
        if run["name"] in names:
            raise ValueError(f"{path}: the name {run['name']!r} is used twice")
        names.add(run["name"])
    return runs


def resolve_run(run: dict, budget: str = "default") -> dict:
    """The settings of one entry at a budget: name, env, steps, seeds, env_kwargs, config (a dict) and budget."""
    return {"name": run["name"], **studies.resolve_entry(run, budget), "budget": budget}


def _reference_source_hash() -> str:
    """A hash of ddpg_ref's source and the torch version: a cached run is retrained when either changes."""
    digest = hashlib.sha256()
    for path in sorted((ROOT / "ddpg_ref").rglob("*.py")):
        if "__pycache__" not in path.parts:
            digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        digest.update(importlib.metadata.version("torch").encode())
    return digest.hexdigest()


def run_key(settings: dict, source_hash: str | None = None) -> str:
    """The cache key of a resolved run: its settings, ddpg_ref's source and the torch version."""
    text = json.dumps(settings, sort_keys=True) + (source_hash if source_hash is not None else _reference_source_hash())
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cached(folder: Path) -> bool:
    return all((folder / name).is_file() for name in SEED_RUN_FILES)


def train_reference_runs(runs: list[dict], cache: Path = REFERENCE_CACHE, echo=print) -> list[Path]:
    """cache/<name>/<key>/ of each resolved run, holding its metrics and run.json; the missing ones are trained, all
    in one subprocess (one start-up of torch for all of them)."""
    folders = [cache / settings["name"] / run_key(settings) for settings in runs]
    todo = [(settings, folder) for settings, folder in zip(runs, folders) if not _cached(folder)]
    for settings, folder in zip(runs, folders):
        if _cached(folder):
            echo(f"release: reference run {settings['name']} ({settings['budget']} budget): cached in {folder}")
    if not todo:
        return folders
    started = time.perf_counter()
    specs = []
    for settings, folder in todo:
        scratch = folder.with_name(f".training-{folder.name}")
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        specs.append({**settings, "out": str(scratch)})
    echo(
        f"release: training {len(todo)} reference run(s) ({', '.join(s['name'] for s, _ in todo)}; "
        f"{todo[0][0]['budget']} budget) ..."
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("AUTOGRADER_")}
    proc = subprocess.run(
        [sys.executable, "-c", _TRAIN], input=json.dumps(specs), cwd=ROOT, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        for spec in specs:
            shutil.rmtree(spec["out"], ignore_errors=True)
        raise RuntimeError(f"training the reference runs failed:\n{proc.stdout}{proc.stderr[-3000:]}")
    for spec, (settings, folder) in zip(specs, todo):
        scratch = Path(spec["out"])
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copytree(scratch, folder, dirs_exist_ok=True)  # write_runs' files: metrics and finals, no weights
        (folder / "run.json").write_text(json.dumps({**settings, "key": folder.name}, indent=1, sort_keys=True) + "\n")
        shutil.rmtree(scratch, ignore_errors=True)
    for line in proc.stdout.strip().splitlines():
        echo(f"release: {line}")
    echo(f"release: trained in {time.perf_counter() - started:.0f} s with start-up")
    return folders


def reference_runs(
    dest: Path, budget: str = "default", cache: Path = REFERENCE_CACHE, manifest: Path = MANIFEST, echo=print
) -> list[str]:
    """Train (or reuse) each entry of the manifest and copy its runs' files to dest/reference_results/<name>/."""
    done = []
    entries = load_manifest(manifest)
    for run, folder in zip(entries, train_reference_runs([resolve_run(run, budget) for run in entries], cache, echo)):
        target = dest / "reference_results" / run["name"]
        shutil.copytree(folder, target, dirs_exist_ok=True)
        done.append(run["name"])
    return done


def build(
    out: Path,
    train_reference_runs: bool = True,
    reference_budget: str = "default",
    reference_cache: Path = REFERENCE_CACHE,
    course_url: str | None = None,
) -> Path:
    """Write the bundle to out/student/ (replacing it). Returns that folder.

    train_reference_runs: train (or take from reference_cache) the runs of notebooks/reference_runs.json and ship
    their metrics in reference_results/; reference_budget "ci" trains them on the notebooks' CI budget (for tests).
    course_url: where the bundle will be published (see COURSE_URL above), for Colab.
    """
    if course_url:
        course_zip_url(course_url)  # refuse a bad address before building anything
    bundle = out / "student"
    if bundle.exists():
        shutil.rmtree(bundle)
    bundle.mkdir(parents=True)
    plan = make_exercises.make_plan(ROOT / "solutions", bundle / "exercises")
    (bundle / "exercises").mkdir()
    for path, text in plan.texts.items():
        path.write_text(text)
    shutil.copytree(
        ROOT / "autograder",
        bundle / "autograder",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "hidden", "edition.json"),
    )
    for path in sorted((bundle / "autograder" / "graded").glob("ex*.py")):
        path.write_text(strip_references(path.read_text()))
    (bundle / "autograder" / "edition.json").write_text(
        json.dumps(
            {
                "edition": "student",
                "reference": "fixtures",
                "about": "the student bundle: public tests only, compared with the fixtures in autograder/fixtures/",
            },
            indent=1,
        )
        + "\n"
    )
    edition.build(ROOT / "ddpg_ref", bundle / "ddpg_ref")
    names = _copy_notebooks(bundle / "notebooks")
    if course_url:
        for name in names:
            _publish_notebook(bundle / "notebooks" / f"{name}.ipynb", course_url)
    (bundle / "environment.txt").write_text(environment_text())
    runs = reference_runs(bundle, reference_budget, reference_cache) if train_reference_runs else []
    needs = notebooks_needing_full_reference(bundle / "notebooks")
    with_runs = notebooks_with_reference_runs(bundle / "notebooks")
    readme = (TEMPLATES / "student_README.md").read_text()
    everything = load_tests().values()
    hidden = sum(t.points for t in everything if t.hidden)
    readme = readme.replace("__EXERCISES__", _exercise_table()).replace("__TORCH__", _torch_pin())
    readme = readme.replace("__HIDDEN__", f"{hidden:g} of the {sum(t.points for t in everything):g} points")
    readme = readme.replace("__COLAB__", _colab_section(course_url, names))
    readme = readme.replace("__LIMITATIONS__", _limitations(needs, with_runs)).rstrip() + "\n"
    (bundle / "README.md").write_text(readme)
    shutil.copy2(TEMPLATES / "student_Makefile", bundle / "Makefile")
    print(
        f"release: {len(names)} notebooks, {len(plan.texts)} exercise files, "
        f"{sum(1 for t in load_tests().values() if not t.hidden)} public tests, {len(runs)} reference runs"
    )
    for name, uses in needs.items():
        print(f"release: note: notebooks/{name}.ipynb uses {', '.join(uses)}, which the bundle does not have")
    return bundle


FIXTURE_ONLY = 'raise RuntimeError("the student bundle reads this test\'s reference values from autograder/fixtures/")'


def strip_references(source: str) -> str:
    """A graded test file with the body of every test's reference() replaced by one raise: the bundle reads the
    values from its fixtures, and the code that computes them (with ddpg_ref) would show answers."""
    lines = source.splitlines(keepends=True)
    cuts = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name == "reference":
                    cuts.append((item.body[0].lineno, item.end_lineno, item.body[0].col_offset))
    for first, last, indent in sorted(cuts, reverse=True):
        lines[first - 1 : last] = [" " * indent + FIXTURE_ONLY + "\n"]
    return "".join(lines)


def zip_bundle(bundle: Path, path: Path) -> Path:
    """A reproducible zip of the bundle (sorted names, fixed dates), everything under student/."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for file in sorted(p for p in bundle.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(f"{bundle.name}/{file.relative_to(bundle).as_posix()}", ZIP_DATE)
            info.external_attr = (0o755 if file.suffix == ".sh" else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, file.read_bytes())
    return path


# ---- verifying -----------------------------------------------------------------------------------------------------

MIN_SECRET = 12  # characters without spaces: a shorter line (`i += 1`, `else:`, `return y`) gives nothing away
MIN_RIGHT_SIDE = 16  # the same for a right-hand side alone (`float(reward)` says nothing; `copy.deepcopy(net)` does)


def _squeeze(text: str) -> str:
    return re.sub(r"\s+", "", text)


# The course's vocabulary (gymnasium's API, torch's) rather than an answer: lines any notebook may show.
IDIOMS = {
    "withtorch.no_grad():",
    "ifterminatedortruncated:",
    "obs,_=env.reset()",
    "forstepinrange(steps):",
    "obs,_=env.reset(seed=seed)",
    "env.step(action)",
    "theta,theta_dot=self.state",
    "reward(theta,theta_dot,u)",  # exercise 1's own function, called
    "torch.manual_seed(seed)",
}


def _code_only(path: Path) -> str:
    """A Python file's code without comments and docstrings, spaces removed: what it gives a student as code."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(getattr(body[0], "value", None), ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return _squeeze(ast.unparse(tree))


def solution_lines(solutions: Path = ROOT / "solutions", exercises: Path = ROOT / "exercises") -> dict[str, str]:
    """{line without spaces: "exNN_file.py:line"} for every line of every solution block that gives something away.

    A line counts when it has at least MIN_SECRET characters once its spaces are removed, and also its right-hand side
    (after `=`, `return`, `yield`), so that a hint holding only `torch.min(...)` of `return torch.min(...)` is found.
    One name of a longer statement (`critic_optimizer,`) is not an answer. Lines that the exercise files show anyway
    as code (given code around the blocks; their comments and docstrings do not count) and the IDIOMS are left out.
    """
    secrets: dict[str, str] = {}
    given = "|".join(_code_only(p) for p in sorted(exercises.glob("*.py")))
    for path in sorted(solutions.glob("*.py")):
        inside = False
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            if make_exercises.BEGIN.match(line):
                inside = True
            elif make_exercises.END.match(line):
                inside = False
            elif inside:
                code = line.split("  #", 1)[0].strip()
                if code.startswith("#") or _squeeze(code) in IDIOMS:
                    continue
                candidates = [code]
                rhs = re.match(r"^(?:return|yield|[\w.\[\], ]+?\s*[-+*/]?=(?!=))\s*(.+)$", code)
                if rhs:
                    candidates.append(rhs.group(1))
                for candidate, shortest in zip(candidates, (MIN_SECRET, MIN_RIGHT_SIDE)):
                    flat = _squeeze(candidate)
                    if re.fullmatch(r"[\w.]+[,)\]]*", flat):
                        continue
                    if len(flat) >= shortest and flat not in given and flat not in IDIOMS:
                        secrets.setdefault(flat, f"{path.name}:{lineno}")
    return secrets


def leaked_lines(text: str, secrets: dict[str, str] | None = None) -> list[str]:
    """Where (file:line) each solution line found in `text` comes from: [] when text gives none away."""
    secrets = solution_lines() if secrets is None else secrets
    flat = _squeeze(text)
    return sorted({where for line, where in secrets.items() if line in flat})


def _allowed_result(parts: tuple[str, ...]) -> bool:
    """A file reference_results/<run>/... may hold: metrics, settings and finals, never weights."""
    return (len(parts) == 2 and parts[1] in SEED_RUN_FILES) or (
        len(parts) == 3 and SEED_DIR.fullmatch(parts[1]) is not None and parts[2] == "metrics.csv"
    )


def verify(bundle: Path) -> list[str]:
    """Problems with a bundle folder (empty if it is fit to hand out)."""
    problems = []
    files = sorted(p for p in bundle.rglob("*") if p.is_file())
    for name in INSTRUCTOR_ONLY:
        if (bundle / name).exists():
            problems.append(f"{name}/ is instructor-only and must not be in the bundle")
    secrets = solution_lines()
    public = {t.id for t in load_tests().values() if not t.hidden}
    hidden = {t.id for t in load_tests().values() if t.hidden}
    for path in files:
        rel = path.relative_to(bundle).as_posix()
        if path.suffix not in TEXT_SUFFIXES:
            continue
        text = path.read_text(errors="replace")
        if MARKER.search(text):
            problems.append(f"{rel}: holds a BEGIN/END SOLUTION (or HIDDEN TESTS) marker")
        flat = (
            text
            if path.suffix != ".ipynb"
            else "\n".join("".join(c.get("source", "")) for c in json.loads(text).get("cells", []))
        )
        for where in leaked_lines(flat, secrets):
            problems.append(f"{rel}: contains a solution line (solutions/{where})")
        for test_id in hidden:
            name = test_id.split(".", 1)[1]
            if re.search(rf"\b(test_)?{re.escape(name)}\b", text) and name not in {t.split(".", 1)[1] for t in public}:
                problems.append(f"{rel}: mentions the hidden test {test_id}")
        if re.search(r"hidden\s*=\s*True\s*[,)]", text) and rel.startswith("autograder/"):
            problems.append(f"{rel}: registers a hidden test")
        if path.suffix == ".ipynb":
            for cell in json.loads(text).get("cells", []):
                if cell.get("cell_type") == "code" and (cell.get("outputs") or cell.get("execution_count")):
                    problems.append(f"{rel}: has outputs (they could show answers)")
                    break
    ref = bundle / "ddpg_ref"
    if not edition.is_student_edition(ref):
        problems.append("ddpg_ref/ is not the student edition")
    for module in edition.WITHHELD:
        path = ref / f"{module}.py"
        if path.exists() and "raise ImportError" not in path.read_text():
            problems.append(f"ddpg_ref/{module}.py is a withheld module, but it is not a stub")
    if ref.is_dir():  # the env must be autograder/student_pendulum.py, not the reference's simulation (ex01's answer)
        problems.extend(edition.env_problems(ref))
    withheld_names = set(edition.withheld_names())
    for path in ref.rglob("*.py"):
        for match in re.finditer(r"^(?:class|def) (\w+)", path.read_text(), re.MULTILINE):
            if match.group(1) in withheld_names:
                problems.append(f"{path.relative_to(bundle)} defines {match.group(1)}, a withheld reference")
    fixtures = bundle / "autograder" / "fixtures"
    for path in sorted(fixtures.glob("*.json")):
        for test_id in json.loads(path.read_text()).get("tests", {}):
            if test_id not in public:
                problems.append(f"autograder/fixtures/{path.name}: has a fixture for {test_id}, not a public test")
    results = bundle / "reference_results"
    for path in sorted(results.rglob("*")) if results.is_dir() else []:
        rel = path.relative_to(bundle).as_posix()
        if path.is_file() and not _allowed_result(path.relative_to(results).parts):
            problems.append(
                f"{rel}: reference_results/<run>/ may hold only {' and '.join(SEED_RUN_FILES)} and seed_<s>/metrics.csv"
            )
    edition_file = bundle / "autograder" / "edition.json"
    if not edition_file.is_file() or json.loads(edition_file.read_text()).get("edition") != "student":
        problems.append("autograder/edition.json is missing: the bundle's grader would not use the fixtures")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the student bundle (dist/student/ and dist/student.zip).")
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (default dist/)")
    parser.add_argument("--verify", type=Path, metavar="BUNDLE", help="only verify an existing bundle folder")
    parser.add_argument("--no-zip", action="store_true", help="do not write the zip")
    parser.add_argument(
        "--no-reference-results", action="store_true", help="do not train the runs of notebooks/reference_runs.json"
    )
    parser.add_argument(
        "--reference-budget",
        choices=REFERENCE_BUDGETS,
        default="default",
        help="train the reference runs at the notebooks' default budget (what students get) or at "
        "their CI budget (a few hundred steps, for tests); default: default",
    )
    parser.add_argument(
        "--course-url",
        help="where the bundle will be published, for Google Colab: its zip's address, "
        "or a GitHub repository holding it (default: $COURSE_URL)",
    )
    parser.add_argument(
        "--reference-cache",
        type=Path,
        default=REFERENCE_CACHE,
        help="where trained reference runs are kept (default build/reference_results/)",
    )
    args = parser.parse_args(argv)
    if args.verify:
        problems = verify(args.verify)
    else:
        bundle = build(
            args.out,
            train_reference_runs=not args.no_reference_results,
            reference_budget=args.reference_budget,
            reference_cache=args.reference_cache,
            course_url=args.course_url or os.environ.get("COURSE_URL") or None,
        )
        problems = verify(bundle)
        if not problems and not args.no_zip:
            path = zip_bundle(bundle, args.out / "student.zip")
            print(f"release: wrote {bundle} and {path} ({path.stat().st_size / 1024:.0f} kB)")
    if problems:
        print("release: the bundle is NOT fit to hand out:", *(f"  {p}" for p in problems), sep="\n")
        return 1
    print("release: verified: no solutions, no hidden tests, no reference implementations of graded code")
    return 0


if __name__ == "__main__":
    sys.exit(main())
