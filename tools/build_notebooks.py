"""Build notebooks/NN_topic.ipynb from their sources notebooks/src/NN_topic.md (the one place to edit a notebook).

A source is a notebook in jupytext's Markdown format (https://jupytext.readthedocs.io, "Jupytext Markdown"), which
jupytext reads into cells here; with jupytext installed, Jupyter opens the source itself as a notebook too. Its YAML
header names that format (without it jupytext would take the `:::` lines below for Pandoc's). Its fenced blocks:

    ```python                   a code cell
    ```python parameters        a code cell tagged "parameters" (the defaults of the training budget)
    ```python ci active="md"    not a cell (a raw cell in Jupyter, so never run there): the overrides that CI runs
                                with (`tools/run_notebooks.py --budget ci` injects them as a cell right after the
                                parameters cell); kept in the notebook's metadata

Everything else is Markdown; two blank lines in a row start a new Markdown cell. Fences of any other language
(```text for pseudocode, say) stay inside the Markdown. Every notebook's first code cell is the set-up cell,
notebooks/src/setup_cell.py (one source for all of them; tagged "setup", shown collapsed under its title), which
finds the course folder wherever the notebook runs and, on Google Colab, fetches the course. The notebooks are
written without outputs or execution counts and with stable cell ids, so building twice gives the same bytes.

A source describes two editions of its notebook: the course repository's (notebooks/*.ipynb, "full") and the
student bundle's ("student", which tools/release.py builds). What only one edition says sits between a line
`::: full` (or `::: student`) and a line `:::`; blocks may hold Markdown and code cells and do not nest; everything
outside them is in both. Each edition speaks of itself alone. The builder drops the other edition's blocks from the
text before jupytext reads it; Jupyter, opening a source, shows both editions and the `:::` lines as Markdown.

    python tools/build_notebooks.py           write every notebook (or only those named: 03 07_ddpg ...)
    python tools/build_notebooks.py --check   exit 1, naming them, if a notebook differs from its source
    python tools/build_notebooks.py --edition student --out DIR    the student edition, into DIR
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "notebooks" / "src"
OUT = ROOT / "notebooks"
FENCE = re.compile(r"^(?P<ticks>`{3,})(?P<info>.*)$")
JUPYTEXT_FORMAT = "md:markdown"  # named: jupytext would take the `:::` lines for Pandoc's format
CODE_BLOCKS = {"python": "code", "python parameters": "parameters", 'python ci active="md"': "ci"}  # by fence info
LAYOUT_KEYS = {"lines_to_next_cell", "lines_to_end_of_cell_marker", "cell_marker"}  # jupytext's notes on blank lines
METADATA_KEY = "ddpg_course"  # notebook metadata of ours: {"ci_parameters": "<code>"}
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
SETUP_CELL = SRC / "setup_cell.py"
SETUP_TAG = "setup"
EDITIONS = ("full", "student")
EDITION_LINE = re.compile(r"^:::\s*(?P<edition>\w*)\s*$")


def setup_cell() -> nbformat.NotebookNode:
    """The first code cell of every notebook (collapsed: a form under its @title in Colab, hidden in JupyterLab)."""
    cell = nbformat.v4.new_code_cell(SETUP_CELL.read_text(encoding="utf-8").strip("\n"))
    cell.metadata = {"cellView": "form", "jupyter": {"source_hidden": True}, "tags": [SETUP_TAG]}
    return cell


class SourceError(ValueError):
    """A notebook source that cannot be turned into a notebook (the message names the file, and the line if it can)."""


def select_edition(text: str, edition: str = "full", path: str = "<string>") -> str:
    """The source's text as one edition reads it: the other edition's ::: blocks dropped, the ::: lines removed."""
    if edition not in EDITIONS:
        raise ValueError(f"unknown edition {edition!r}; valid: {', '.join(EDITIONS)}")
    kept: list[str] = []
    block, opened = None, 0  # the edition of the open block (None outside blocks) and the line that opened it
    for n, line in enumerate(text.splitlines(), start=1):
        match = EDITION_LINE.match(line)
        if not match:
            if block in (None, edition):
                kept.append(line)
            continue
        name = match.group("edition")
        if name and block is not None:
            raise SourceError(
                f"{path}:{n}: '::: {name}' inside the '::: {block}' block of line {opened} "
                "(blocks do not nest; close it with a line ':::')"
            )
        if name and name not in EDITIONS:
            raise SourceError(f"{path}:{n}: unknown edition '::: {name}' (valid: {', '.join(EDITIONS)})")
        if not name and block is None:
            raise SourceError(f"{path}:{n}: ':::' closes no block")
        block, opened = (name or None), n
    if block is not None:
        raise SourceError(f"{path}:{opened}: the '::: {block}' block is never closed (a line ':::' ends it)")
    return "\n".join(kept) + "\n"


def check_fences(text: str, path: str) -> None:
    """Raise if a fenced block is never closed (jupytext would read the rest of the source into it, silently)."""
    lines = text.splitlines()
    ticks, opened = None, 0  # the open fence's backticks (None outside fences) and its line
    for n, line in enumerate(lines, start=1):
        if ticks is None and (fence := FENCE.match(line)):
            ticks, opened = fence.group("ticks"), n
        elif ticks is not None and line.rstrip() == ticks:
            ticks = None
    if ticks is not None:
        raise SourceError(f"{path}:{opened}: the fence {lines[opened - 1].strip()} is never closed")


def fence_info(read: nbformat.NotebookNode) -> str:
    """The info string of the fence jupytext read a cell from: the language, then the cell's metadata as options."""
    options = [k if v is None else f"{k}={json.dumps(v)}" for k, v in read.metadata.items() if k not in LAYOUT_KEYS]
    return " ".join(["python", *options])


def parse(text: str, path: str = "<string>", edition: str = "full") -> nbformat.NotebookNode:
    """The notebook a source describes, in one edition ("full": the course repository's; "student": the bundle's)."""
    import jupytext  # here: tools/venvs.py's lowest-versions and Colab venvs import this module (via tools/release.py)

    check_fences(text, path)
    text = select_edition(text, edition, path)
    cells: list[nbformat.NotebookNode] = []
    ci_source: str | None = None
    for read in jupytext.reads(text, fmt=JUPYTEXT_FORMAT).cells:
        if read.cell_type == "markdown":  # stripped of the blank lines left where the other edition's block was
            if read.source.strip():
                cells.append(nbformat.v4.new_markdown_cell(read.source.strip("\n")))
            continue
        info = fence_info(read)
        kind = CODE_BLOCKS.get(info)
        if kind is None or (read.cell_type == "raw") != (kind == "ci"):
            raise SourceError(f"{path}: a block ```{info} (valid: {', '.join('```' + i for i in CODE_BLOCKS)})")
        if kind == "ci":
            if ci_source is not None:
                raise SourceError(f"{path}: a second ```python ci block (only one is allowed)")
            ci_source = read.source
            continue
        cell = nbformat.v4.new_code_cell(read.source)
        if kind == "parameters":
            cell.metadata["tags"] = ["parameters"]
        cells.append(cell)
    first_code = next((i for i, c in enumerate(cells) if c.cell_type == "code"), len(cells))
    cells.insert(first_code, setup_cell())

    tagged = [c for c in cells if "parameters" in c.metadata.get("tags", [])]
    if len(tagged) > 1:
        raise SourceError(f"{path}: {len(tagged)} parameters cells; a notebook has at most one")
    if ci_source is not None and not tagged:
        raise SourceError(f"{path}: a ```python ci block without a ```python parameters cell to override")

    nb = nbformat.v4.new_notebook()
    nb.metadata = {"kernelspec": KERNELSPEC, "language_info": {"name": "python"}}
    if ci_source is not None:
        nb.metadata[METADATA_KEY] = {"ci_parameters": ci_source}
    for n, cell in enumerate(cells):
        cell.id = f"cell-{n:02d}"  # stable ids: rebuilding changes nothing
    nb.cells = cells
    nbformat.validate(nb)
    return nb


def render(nb: nbformat.NotebookNode) -> str:
    return nbformat.writes(nb) + "\n"


def sources(names: list[str]) -> list[Path]:
    found = sorted(SRC.glob("*.md"))
    if not names:
        return found
    chosen = [p for p in found if any(p.stem == n or p.stem.startswith(n.removesuffix(".ipynb")) for n in names)]
    missing = [n for n in names if not any(p.stem == n or p.stem.startswith(n.removesuffix(".ipynb")) for p in found)]
    if missing:
        raise SystemExit(f"no notebook source matches {', '.join(missing)} in {SRC}")
    return chosen


def _shown(path: Path) -> str:
    return str(path.relative_to(ROOT) if path.resolve().is_relative_to(ROOT) else path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="notebooks to build, by name or number prefix (default: all)")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a notebook is out of date")
    parser.add_argument(
        "--edition",
        choices=EDITIONS,
        default="full",
        help="full (the course repository's notebooks/, default) or student (the bundle's)",
    )
    parser.add_argument("--out", type=Path, help="write the notebooks here (default: notebooks/, only for full)")
    args = parser.parse_args(argv)
    if args.edition != "full" and args.out is None:
        parser.error("the student edition is not written into notebooks/: name a folder with --out")
    out = args.out or OUT
    out.mkdir(parents=True, exist_ok=True)

    stale = []
    for src in sources(args.names):
        target = out / f"{src.stem}.ipynb"
        text = render(parse(src.read_text(encoding="utf-8"), src.relative_to(ROOT).as_posix(), args.edition))
        current = target.read_text(encoding="utf-8") if target.exists() else None
        if current == text:
            continue
        if args.check:
            stale.append(_shown(target))
        else:
            target.write_text(text, encoding="utf-8")
            print(f"wrote {_shown(target)}")
    if stale:
        print("out of date with notebooks/src/ (run python tools/build_notebooks.py): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
