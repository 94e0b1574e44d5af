"""Build the student bundle: dist/student/ and dist/student.zip (what `make release` runs).

    python tools/release.py                  build, verify, zip
    python tools/release.py --out DIR        somewhere else (DIR/student/ and DIR/student.zip)
    python tools/release.py --verify DIR     only verify an existing bundle folder
    python tools/release.py --no-reference-results   skip training the reference runs of notebooks/reference_runs.json

The bundle holds:
    notebooks/        the .ipynb files, without outputs (notebooks/src/ stays behind)
    exercises/        generated afresh from solutions/ (tools/make_exercises.py): every answer is a placeholder
    autograder/       the grader and the PUBLIC tests only (autograder/hidden/ stays behind), with the fixtures of
                      autograder/fixtures/ and edition.json, which makes it compare with the fixtures
    ddpg_ref/         the student edition (autograder/edition.py): env, config, plots, Batch; no graded code
    reference_results/  metrics.csv of the reference runs listed in notebooks/reference_runs.json, if that exists
    environment.txt, README.md (tools/classroom/student_README.md), Makefile (tools/classroom/student_Makefile)

Verification (also run by tests/test_classroom.py) fails the build if any file holds a solution marker or the
text of a solution block, a hidden test, a withheld ddpg_ref module, an instructor-only folder, or notebook outputs.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from autograder import edition  # noqa: E402
from autograder.registry import EXERCISES, TITLES, load_tests  # noqa: E402

TEMPLATES = ROOT / "tools" / "classroom"
INSTRUCTOR_ONLY = ("solutions", "tests", "tools", "benchmarks", ".git", ".ci", "autograder/hidden", "runs", "build",
                   "dist", "notebooks/src")
TEXT_SUFFIXES = {".py", ".md", ".txt", ".json", ".ipynb", ".csv", ".cfg", ".toml", ".sh", ""}
MARKER = re.compile(r"^[ \t]*#+[ \t]*(BEGIN|END)[ _]+(SOLUTION|HIDDEN[ _]+TESTS)", re.IGNORECASE | re.MULTILINE)
# Modules of ddpg_ref the notebooks may import only in the full course (for the report of what a bundle lacks).
NEEDS_FULL = re.compile(r"ddpg_ref\.(train|evaluate|networks|noise|targets|losses|agent|ReplayBuffer|Actor|Critic|"
                        r"DDPGAgent|multiseed|soft_update|hard_update|td_target|critic_loss|actor_loss|"
                        r"GaussianNoise|OrnsteinUhlenbeckNoise|load_agent)\b")
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


def _make_exercises_tool():
    spec = importlib.util.spec_from_file_location("make_exercises", ROOT / "tools" / "make_exercises.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_exercises"] = module
    spec.loader.exec_module(module)
    return module


# ---- building ------------------------------------------------------------------------------------------------------

def _strip_outputs(source: Path, dest: Path) -> None:
    nb = json.loads(source.read_text())
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"], cell["execution_count"] = [], None
    dest.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")


def _copy_notebooks(dest: Path) -> list[str]:
    names = []
    for path in sorted((ROOT / "notebooks").rglob("*")):
        rel = path.relative_to(ROOT / "notebooks")
        if (rel.parts[0] in ("src", "output", ".ipynb_checkpoints", "__pycache__") or path.is_dir()
                or path.suffix in (".pyc", ".html")):
            continue
        if path.name == "reference_runs.json":
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".ipynb":
            _strip_outputs(path, target)
            names.append(path.stem)
        else:
            shutil.copy2(path, target)
    return names


def _environment(dest: Path) -> None:
    lines = (ROOT / "environment.txt").read_text().splitlines()
    body = [line for line in lines if not line.startswith("#") or not re.search(r"make |pip install|-e \.", line)]
    header = ["# The pinned environment of the course (pip requirements format).",
              "# Install with:  python3 -m venv .venv && .venv/bin/pip install -r environment.txt   (or: make setup)"]
    while body and body[0].startswith("# The pinned environment"):
        body.pop(0)
    (dest / "environment.txt").write_text("\n".join(header + body) + "\n")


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
        nb = json.loads(path.read_text())
        code = "\n".join("".join(c.get("source", "")) for c in nb.get("cells", []) if c.get("cell_type") == "code")
        found = sorted({m.group(0) for m in NEEDS_FULL.finditer(code)})
        if found:
            out[path.stem] = found
    return out


def _limitations(needs: dict[str, list[str]]) -> str:
    if not needs:
        return ""
    lines = ["## Notebook cells that need the full reference",
             "",
             "This bundle has none of the reference's implementations of what you write. A few notebook cells compare",
             "your code with them directly: in this bundle they raise ImportError (or, where the notebook provides for",
             "it, use the precomputed results in `reference_results/`). Everything else in these notebooks, and every",
             "exercise and check, works:",
             ""]
    lines += [f"- `notebooks/{name}.ipynb`: {', '.join(f'`{x}`' for x in uses)}" for name, uses in needs.items()]
    return "\n".join(lines) + "\n"


def reference_runs(dest: Path, cache: Path = ROOT / "build" / "reference_results") -> list[str]:
    """Train each run of notebooks/reference_runs.json once (cached by its settings) and copy its metrics.csv."""
    manifest = ROOT / "notebooks" / "reference_runs.json"
    if not manifest.is_file():
        return []
    runs = json.loads(manifest.read_text())
    done = []
    for run in runs:
        key = hashlib.sha256(json.dumps(run, sort_keys=True).encode()).hexdigest()[:12]
        out = cache / f"{run['name']}-{key}"
        if not (out / "metrics.csv").is_file():
            cmd = [sys.executable, "-m", "ddpg_ref", "train", "--env", run.get("env", "Pendulum-v1"),
                   "--steps", str(run.get("steps", 10_000)), "--seed", str(run.get("seed", 0)), "--out", str(out),
                   "--preset", run.get("preset", "pendulum"), "--algo", run.get("algo", "ddpg")]
            for k, v in run.get("set", {}).items():
                cmd += ["--set", f"{k}={v}"]
            subprocess.run(cmd, check=True, cwd=ROOT)
        target = dest / "reference_results" / run["name"]
        target.mkdir(parents=True, exist_ok=True)
        shutil.copy2(out / "metrics.csv", target / "metrics.csv")
        (target / "run.json").write_text(json.dumps(run, indent=1, sort_keys=True) + "\n")
        done.append(run["name"])
    return done


def build(out: Path, train_reference_runs: bool = True) -> Path:
    """Write the bundle to out/student/ (replacing it). Returns that folder."""
    bundle = out / "student"
    if bundle.exists():
        shutil.rmtree(bundle)
    bundle.mkdir(parents=True)
    tool = _make_exercises_tool()
    plan = tool.make_plan(ROOT / "solutions", bundle / "exercises")
    (bundle / "exercises").mkdir()
    for path, text in plan.texts.items():
        path.write_text(text)
    shutil.copytree(ROOT / "autograder", bundle / "autograder",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "hidden", "edition.json"))
    (bundle / "autograder" / "edition.json").write_text(json.dumps(
        {"edition": "student", "reference": "fixtures",
         "about": "the student bundle: public tests only, compared with the fixtures in autograder/fixtures/"},
        indent=1) + "\n")
    edition.build(ROOT / "ddpg_ref", bundle / "ddpg_ref")
    names = _copy_notebooks(bundle / "notebooks")
    _environment(bundle)
    runs = reference_runs(bundle) if train_reference_runs else []
    needs = notebooks_needing_full_reference(bundle / "notebooks")
    readme = (TEMPLATES / "student_README.md").read_text()
    everything = load_tests().values()
    hidden = sum(t.points for t in everything if t.hidden)
    readme = readme.replace("__EXERCISES__", _exercise_table()).replace("__TORCH__", _torch_pin())
    readme = readme.replace("__HIDDEN__", f"{hidden:g} of the {sum(t.points for t in everything):g} points")
    readme = readme.replace("__LIMITATIONS__", _limitations(needs)).rstrip() + "\n"
    (bundle / "README.md").write_text(readme)
    shutil.copy2(TEMPLATES / "student_Makefile", bundle / "Makefile")
    print(f"release: {len(names)} notebooks, {len(plan.texts)} exercise files, "
          f"{sum(1 for t in load_tests().values() if not t.hidden)} public tests, {len(runs)} reference runs")
    for name, uses in needs.items():
        print(f"release: note: notebooks/{name}.ipynb uses {', '.join(uses)}, which the bundle does not have")
    return bundle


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

def _normalise(text: str) -> str:
    """Code lines, stripped, without comments and blank lines, one per line (to find pasted code anywhere)."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip() if not line.lstrip().startswith(("'", '"')) else line.strip()
        if line:
            out.append(re.sub(r"\s+", " ", line))
    return "\n".join(out)


def solution_blocks(solutions: Path = ROOT / "solutions") -> list[tuple[str, str]]:
    """(where, normalised text) of every solution block with at least two lines of code."""
    blocks = []
    for path in sorted(solutions.glob("*.py")):
        inside, lines, start = False, [], 0
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            if "# BEGIN SOLUTION" in line:
                inside, lines, start = True, [], lineno
            elif "# END SOLUTION" in line:
                inside = False
                text = _normalise("\n".join(lines))
                if text.count("\n") >= 1:
                    blocks.append((f"{path.name}:{start}", text))
            elif inside:
                lines.append(line)
    return blocks


def verify(bundle: Path) -> list[str]:
    """Problems with a bundle folder (empty if it is fit to hand out)."""
    problems = []
    files = sorted(p for p in bundle.rglob("*") if p.is_file())
    for name in INSTRUCTOR_ONLY:
        if (bundle / name).exists():
            problems.append(f"{name}/ is instructor-only and must not be in the bundle")
    blocks = solution_blocks()
    public = {t.id for t in load_tests().values() if not t.hidden}
    hidden = {t.id for t in load_tests().values() if t.hidden}
    for path in files:
        rel = path.relative_to(bundle).as_posix()
        if path.suffix not in TEXT_SUFFIXES:
            continue
        text = path.read_text(errors="replace")
        if MARKER.search(text):
            problems.append(f"{rel}: holds a BEGIN/END SOLUTION (or HIDDEN TESTS) marker")
        flat = _normalise(text) if path.suffix != ".ipynb" else _normalise("\n".join(
            "".join(c.get("source", "")) for c in json.loads(text).get("cells", [])))
        for where, block in blocks:
            if block in flat:
                problems.append(f"{rel}: contains the solution block of solutions/{where}")
        for test_id in hidden:
            name = test_id.split(".", 1)[1]
            if re.search(rf"\b(test_)?{re.escape(name)}\b", text) and name not in {t.split('.', 1)[1] for t in public}:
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
    withheld_names = set(edition.WITHHELD_NAMES) | set(edition._REFERENCE_NAMES)
    for path in ref.rglob("*.py"):
        for match in re.finditer(r"^(?:class|def) (\w+)", path.read_text(), re.MULTILINE):
            if match.group(1) in withheld_names:
                problems.append(f"{path.relative_to(bundle)} defines {match.group(1)}, a withheld reference")
    fixtures = bundle / "autograder" / "fixtures"
    for path in sorted(fixtures.glob("*.json")):
        for test_id in json.loads(path.read_text()).get("tests", {}):
            if test_id not in public:
                problems.append(f"autograder/fixtures/{path.name}: has a fixture for {test_id}, not a public test")
    edition_file = bundle / "autograder" / "edition.json"
    if not edition_file.is_file() or json.loads(edition_file.read_text()).get("edition") != "student":
        problems.append("autograder/edition.json is missing: the bundle's grader would not use the fixtures")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the student bundle (dist/student/ and dist/student.zip).")
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (default dist/)")
    parser.add_argument("--verify", type=Path, metavar="BUNDLE", help="only verify an existing bundle folder")
    parser.add_argument("--no-zip", action="store_true", help="do not write the zip")
    parser.add_argument("--no-reference-results", action="store_true",
                        help="do not train the runs of notebooks/reference_runs.json")
    args = parser.parse_args(argv)
    if args.verify:
        problems = verify(args.verify)
    else:
        bundle = build(args.out, train_reference_runs=not args.no_reference_results)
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
