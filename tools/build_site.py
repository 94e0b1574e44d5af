"""Build the course website (what `make site` runs): build/site/, from the executed notebooks in build/notebooks/.

    python -m tools.build_site                       the full course: notebooks, README, CLI and instructors' pages
    python -m tools.build_site --stale               only name the notebooks that would be run first, run nothing
    python -m tools.build_site --no-run              run none: the executed copies there are, stale or not
    python -m tools.build_site --bundle dist/student --out dist/student-site    the student edition (make release-site)

The pages are the notebooks as `make notebooks` runs them: against the answer key (tools/run_notebooks.py --against
solutions), so that every picture, animation and check is there. Against the blank exercises a notebook stops at
the first exercise cell with NotImplementedError, and its pictures are never drawn. A notebook is run first only if
its executed copy is missing, older than the notebook or its source (notebooks/src/), or from a run that failed; a
full run takes 10 minutes or more on two cores. Sphinx with myst-nb turns them into HTML (docs/conf.py), from
build/site-src/, the staged source tree: the notebooks (each widget, a progress bar say, drawn as it last looked),
the README cut into pages by its sections, docs/INSTRUCTORS.md, the `python -m ddpg_ref COMMAND -h` texts and
docs/site/*.md.

The student edition (--bundle, after `make release`) is built from the bundle's own notebooks (the student edition
of each, run inside the bundle against the answer key) with the bundle's README as its home page and no
instructors' pages; it is refused if any page holds a solution line, a solution marker or a hidden test's name.
"""

from __future__ import annotations

import argparse
import html
import os
import re
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
EXECUTED = ROOT / "build" / "notebooks"
SITE = ROOT / "build" / "site"
CONF = ROOT / "docs"  # docs/conf.py
HAND_WRITTEN = ROOT / "docs" / "site"  # pages written for the site itself
NOTEBOOK_NAME = re.compile(r"^\d\d_\w+$")  # notebooks/NN_topic.ipynb: the course, in the order of NN
# "<h4>ex02 Replay buffer: 15 / 15 points</h4>": the heading of a check's report in a notebook
SCORE = re.compile(r"<h4>(ex\d\d\w*)[^<]*?:\s*([\d.]+)\s*/\s*([\d.]+) points</h4>")
SPHINX = [sys.executable, "-m", "sphinx", "-q", "-E", "-b", "html", "-c", str(CONF)]  # -E: every page afresh
CLI_COMMANDS = ("train", "evaluate", "plot")
HELP = (
    "import contextlib, sys\nfrom ddpg_ref.__main__ import main\nfor command in sys.argv[1:]:\n"
    "    with contextlib.suppress(SystemExit):\n        main([command, '-h'])\n    print('\\f')\n"
)


@dataclass(frozen=True)
class Page:
    """A page of the site made of README sections: those whose title starts with one of `sections`."""

    name: str
    title: str
    sections: tuple[str, ...]


# The README, cut into pages. A section that no page names goes to the last page, so none is lost.
README_PAGES = (
    Page("index", "", ("", "Quick start", "Working through the course")),  # "": the text above the first section
    Page("setup", "Setting up and running", ("Where it runs", "Without make", "Other make targets")),
    Page("cli", "The command line", ("The command line", "Presets")),
    Page("teaching", "Teaching with it", ("Teaching with it",)),
    Page("about", "About the code", ("Layout", "References")),
)
INSTRUCTORS = ROOT / "docs" / "INSTRUCTORS.md"
FILE_PAGES = {"README.md": "index.md", "docs/INSTRUCTORS.md": "instructors.md"}  # repository path -> page


# ---------------------------------------------------------------------------------------------- executed notebooks
def course_notebooks(folder: Path = NOTEBOOKS) -> list[str]:
    """The course's notebooks (stems), in course order: whatever notebooks/NN_*.ipynb exist."""
    return sorted(p.stem for p in folder.glob("*.ipynb") if NOTEBOOK_NAME.match(p.stem))


def stale_notebooks(names: list[str], executed: Path = EXECUTED, folder: Path = NOTEBOOKS) -> list[str]:
    """The notebooks to run again: their executed copy is missing, older than the notebook or its source, or unfit
    to publish (notebook_problems: a run that failed)."""
    stale = []
    for name in names:
        copy = executed / f"{name}.ipynb"
        sources = [p for p in (folder / f"{name}.ipynb", folder / "src" / f"{name}.md") if p.exists()]
        if (
            not copy.exists()
            or any(p.stat().st_mtime > copy.stat().st_mtime for p in sources)
            or notebook_problems(copy)
        ):
            stale.append(name)
    return stale


def run_notebooks(names: list[str], executed: Path, bundle: Path | None) -> None:
    """Execute `names` against the answer key into `executed`, as `make notebooks` does (exits if one fails)."""
    run = [sys.executable, "tools/run_notebooks.py", "--against", "solutions", "--jobs", "2", "--out", str(executed)]
    if bundle is None:
        _call([sys.executable, "tools/build_notebooks.py", "--check", *names])
        _call([*run, "--html", *names])
    else:
        _call([*run, "--bundle", str(bundle), *names])


def notebook_problems(path: Path) -> list[str]:
    """What an executed notebook shows that an answer-key page must not: errors, and checks short of full marks."""
    problems = []
    nb = nbformat.read(path, as_version=4)
    for index, cell in enumerate(nb.cells):
        for output in cell.get("outputs", []):
            if output.get("output_type") == "error":
                problems.append(f"{path.name} cell {index}: {output.get('ename')}: {output.get('evalue', '')[:200]}")
            for exercise, score, most in SCORE.findall(str(output.get("data", {}).get("text/html", ""))):
                if float(score) < float(most):
                    problems.append(f"{path.name} cell {index}: check({exercise!r}) gave {score} / {most} points")
    return problems


# ---------------------------------------------------------------------------------------- widgets, drawn static
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"
BOXES = {"HBoxModel": "row", "VBoxModel": "column", "BoxModel": "row", "GridBoxModel": "row"}
TEXTS = {"HTMLModel", "HTMLMathModel"}  # their value is HTML already


def widget_html(model_id: str, models: dict) -> str | None:
    """A widget as it last looked (from the notebook's saved widget state), as static HTML; None if not drawable.

    A progress bar (tqdm.auto's: a row of text, bar, text) shows its final count; a control its value; an Output
    widget the outputs it holds. Drawing them needs no JavaScript, which would have to come from a CDN."""
    model = models.get(model_id.removeprefix("IPY_MODEL_"))
    if model is None:
        return None
    name, state = model.get("model_name", ""), model.get("state", {})
    label = f"{html.escape(state['description'])} " if state.get("description") else ""
    if name in BOXES:
        parts = [widget_html(child, models) for child in state.get("children", [])]
        if any(part is None for part in parts):
            return None
        return (
            f'<div style="display:flex;flex-direction:{BOXES[name]};gap:0.5em;align-items:center">'
            + "".join(parts)
            + "</div>"
        )
    if name in TEXTS:
        return f'<span style="white-space:nowrap">{label}{state.get("value", "")}</span>'
    if name in ("FloatProgressModel", "IntProgressModel"):
        bar = f'<progress style="flex:1;min-width:8em" value="{state.get("value", 0)}" max="{state.get("max", 100)}">'
        return f"{label}{bar}</progress>"
    if name == "OutputModel":
        parts = [output_html(output) for output in state.get("outputs", [])]
        return None if any(part is None for part in parts) else "<div>" + "".join(parts) + "</div>"
    if "value" in state:  # a control (a slider, a label, ...): its value
        return f"<span>{label}<code>{html.escape(str(state.get('value', '')))}</code></span>"
    return None


def output_html(output: dict) -> str | None:
    """One output held by an Output widget, as HTML (None for a kind not drawn here)."""
    if output.get("output_type") == "stream":
        return f"<pre>{html.escape(''.join(output.get('text', '')))}</pre>"
    data = output.get("data", {})
    for kind in ("image/png", "image/gif", "image/jpeg"):
        if kind in data:
            return f'<img src="data:{kind};base64,{"".join(data[kind]).strip()}" alt="">'
    if "text/html" in data:
        return "".join(data["text/html"])
    if "text/plain" in data:
        return f"<pre>{html.escape(''.join(data['text/plain']))}</pre>"
    return None


def for_the_site(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """The notebook as the site shows it: each widget output drawn as static HTML (or left as its text), no widget
    state, and no inline math split across lines."""
    models = nb.metadata.pop("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = one_line_math(cell.source)
        for output in cell.get("outputs", []):
            view = output.get("data", {}).pop(WIDGET_VIEW, None)
            drawn = view and widget_html(view.get("model_id", ""), models)
            if drawn:
                output["data"]["text/html"] = drawn
    return nb


# ----------------------------------------------------------------------------------- math across a line break
MATH = re.compile(r"\$\$.+?\$\$|(?<![$\\])\$(?!\$)[^$]{1,400}?(?<![$\\])\$(?!\$)", re.DOTALL)  # $$..$$ or $..$
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def one_line_math(markdown: str) -> str:
    """Math that a line break splits, put on one line (TeX reads a line break as a space).

    Jupyter takes the math out before it reads the Markdown; MyST (CommonMark) reads the Markdown first, so a
    continuation line that starts with `+ ` or `- ` inside $...$ becomes a list item and the math is lost."""

    def join(match: re.Match) -> str:
        return match.group(0).replace("\n", " ")

    pieces, last = [], 0
    for fence in FENCE.finditer(markdown):  # code blocks stay as they are
        pieces += [MATH.sub(join, markdown[last : fence.start()]), fence.group(0)]
        last = fence.end()
    return "".join(pieces) + MATH.sub(join, markdown[last:])


# ------------------------------------------------------------------------------------------------- staged pages
def sections(markdown: str) -> list[tuple[str, str]]:
    """A Markdown text cut at its `## ` headings: [(title, text with its heading)], the text above first as ""."""
    parts: list[tuple[str, str]] = [("", "")]
    fence = False
    for line in markdown.splitlines(keepends=True):
        if line.startswith("```"):
            fence = not fence
        if not fence and line.startswith("## "):
            parts.append((line[3:].strip(), ""))
        title, text = parts[-1]
        parts[-1] = (title, text + line)
    return parts


def slug(title: str) -> str:
    """A heading's anchor as GitHub and MyST (myst_heading_anchors) make it."""
    text = re.sub(r"[^\w\- ]", "", title.strip().lower())
    return text.replace(" ", "-")


def readme_pages(readme: str) -> dict[str, str]:
    """{page name: Markdown} of the README cut as README_PAGES says, with its links pointed at the pages."""
    texts = {page.name: f"# {page.title}\n\n" if page.title else "" for page in README_PAGES}
    where: dict[str, str] = {}  # anchor -> page
    for title, text in sections(readme):
        page = next(
            (p for p in README_PAGES if any(title.startswith(s) for s in p.sections if s or not title)),
            README_PAGES[-1],
        )
        texts[page.name] += text.rstrip() + "\n\n"
        for heading in re.findall(r"^#{2,4} (.+)$", text, re.MULTILINE):
            where[slug(heading)] = page.name
    return {name: relink(text, where, name) for name, text in texts.items()}


def relink(text: str, anchors: dict[str, str], page: str) -> str:
    """Point the README's links at the site's pages: files it holds, and #anchors on whichever page has them."""

    def target(match: re.Match) -> str:
        label, href = match.group(1), match.group(2)
        if href.startswith("#"):
            home = anchors.get(href[1:], page)
            href = href if home == page else f"{home}.md{href}"
        elif href.split("#")[0] in FILE_PAGES:
            path, _, anchor = href.partition("#")
            href = FILE_PAGES[path] + (f"#{anchor}" if anchor else "")
        return f"[{label}]({href})"

    return re.sub(r"\[([^\]]*)\]\(([^)\s]+)\)", target, text)


def cli_help() -> str:
    """`python -m ddpg_ref COMMAND -h` for each command, as Markdown (one Python for all: each import takes seconds)."""
    env = {**os.environ, "COLUMNS": "100"}
    texts = subprocess.run(
        [sys.executable, "-c", HELP, *CLI_COMMANDS], cwd=ROOT, env=env, check=True, capture_output=True, text=True
    ).stdout.split("\f")
    out = ["## Every option\n"]
    for command, text in zip(CLI_COMMANDS, texts):
        out.append(f"### `python -m ddpg_ref {command}`\n\n```text\n{text.strip()}\n```\n")
    return "\n".join(out)


def toctree(caption: str, entries: list[str]) -> str:
    return f"```{{toctree}}\n:caption: {caption}\n:hidden:\n\n" + "\n".join(entries) + "\n```\n"


def full_pages(names: list[str]) -> dict[str, str]:
    """{path in the staged tree: text} of the course repository's site."""
    pages = readme_pages((ROOT / "README.md").read_text(encoding="utf-8"))
    pages["cli"] += cli_help()
    pages["instructors"] = INSTRUCTORS.read_text(encoding="utf-8")
    extra = {p.stem: p.read_text(encoding="utf-8") for p in sorted(HAND_WRITTEN.glob("*.md"))}
    pages["index"] += "\n".join(
        [
            toctree("The course", [f"notebooks/{n}" for n in names]),
            toctree("Using the code", ["setup", "cli", "about"]),
            toctree("Teaching", ["teaching", "instructors"]),
            toctree("This site", sorted(extra)),
        ]
    )
    return {f"{name}.md": text for name, text in {**pages, **extra}.items()}


def student_pages(names: list[str], bundle: Path) -> dict[str, str]:
    """The student edition: the bundle's README as the home page, then the notebooks."""
    home = (bundle / "README.md").read_text(encoding="utf-8")
    return {"index.md": home.rstrip() + "\n\n" + toctree("The course", [f"notebooks/{n}" for n in names])}


def stage(pages: dict[str, str], names: list[str], executed: Path, stage_dir: Path) -> None:
    """Fill `stage_dir` afresh with the pages and the executed notebooks."""
    shutil.rmtree(stage_dir, ignore_errors=True)
    (stage_dir / "notebooks").mkdir(parents=True)
    for rel, text in pages.items():
        (stage_dir / rel).write_text(text, encoding="utf-8")
    for name in names:
        nb = for_the_site(nbformat.read(executed / f"{name}.ipynb", as_version=4))
        nbformat.write(nb, stage_dir / "notebooks" / f"{name}.ipynb")


# ------------------------------------------------------------------------------------------------------ building
def sphinx(stage_dir: Path, out: Path) -> None:
    """sphinx-build, with docs/conf.py, into a fresh `out`: every page, as its navigation lists every other page
    (an incremental build would leave the sidebars of unchanged pages as they were)."""
    shutil.rmtree(out, ignore_errors=True)
    _call([*SPHINX, "-d", f"{out}-doctrees", str(stage_dir), str(out)])


def student_problems(site: Path) -> list[str]:
    """What in a built student site gives an answer away (tools/release.py's own checks of the bundle)."""
    from autograder.registry import load_tests
    from tools import release

    secrets = release.solution_lines()
    tests = load_tests().values()
    hidden = {t.id.split(".", 1)[1] for t in tests if t.hidden} - {t.id.split(".", 1)[1] for t in tests if not t.hidden}
    problems = []
    for path in sorted(site.rglob("*.html")):
        text = path.read_text(encoding="utf-8", errors="replace")
        rel = path.relative_to(site).as_posix()
        if release.MARKER.search(text):
            problems.append(f"{rel}: holds a BEGIN/END SOLUTION (or HIDDEN TESTS) marker")
        problems += [f"{rel}: contains a solution line (solutions/{w})" for w in release.leaked_lines(text, secrets)]
        problems += [f"{rel}: mentions the hidden test {n}" for n in sorted(hidden) if re.search(rf"\b{n}\b", text)]
    return problems


def zip_site(site: Path) -> Path:
    path = site.with_suffix(".zip")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for file in sorted(site.rglob("*")):
            if file.is_file():
                archive.write(file, Path(site.name) / file.relative_to(site))
    return path


def _call(command: list[str]) -> None:
    result = subprocess.run(command, cwd=ROOT)
    if result.returncode:
        raise SystemExit(result.returncode)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="the site's folder (default build/site/)")
    parser.add_argument(
        "--bundle",
        type=Path,
        metavar="DIR",
        help="build the student edition from this student bundle (dist/student after make release)",
    )
    parser.add_argument("--stale", action="store_true", help="only print the notebooks that would be run first")
    parser.add_argument(
        "--no-run",
        action="store_true",
        help="run no notebook: build from the executed copies there are, stale or not, without the missing ones",
    )
    args = parser.parse_args(argv)
    bundle = args.bundle.resolve() if args.bundle else None
    folder = bundle / "notebooks" if bundle else NOTEBOOKS
    executed = EXECUTED if bundle is None else ROOT / "build" / "notebooks-student"
    out = (args.out or (SITE if bundle is None else ROOT / "dist" / "student-site")).resolve()
    stage_dir = ROOT / "build" / f"{out.name}-src"  # build/site-src/, build/student-site-src/

    names = course_notebooks(folder)
    stale = stale_notebooks(names, executed, folder)
    if args.stale:
        print("\n".join(stale))
        return 0
    if args.no_run:
        names = [n for n in names if (executed / f"{n}.ipynb").exists()]
        if stale:
            print(f"build_site: not running {', '.join(stale)} (--no-run): missing ones are left out")
    elif stale:
        print(f"build_site: running {', '.join(stale)} first (no executed copy, an old one, or a failed run)")
        run_notebooks(stale, executed, bundle)
    problems = [p for name in names for p in notebook_problems(executed / f"{name}.ipynb")]
    if problems:
        print("build_site: the answer-key run of these notebooks is not fit to publish:")
        print("\n".join(f"  {p}" for p in problems))
        return 1
    pages = full_pages(names) if bundle is None else student_pages(names, bundle)
    stage(pages, names, executed, stage_dir)
    sphinx(stage_dir, out)
    if bundle is not None:
        problems = student_problems(out)
        if problems:
            shutil.rmtree(out)
            print("build_site: the student site gives answers away; removed it:\n" + "\n".join(problems))
            return 1
        print(f"wrote {zip_site(out).relative_to(ROOT)}")
    print(f"build_site: {len(names)} notebooks; open {(out / 'index.html').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
