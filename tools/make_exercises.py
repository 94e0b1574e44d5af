"""Generate exercises/ from solutions/: every `# BEGIN SOLUTION` ... `# END SOLUTION` block becomes one line,

    raise NotImplementedError("Exercise N.k: <what to write>")

at the block's indentation, where N is the module's number (ex02_... -> 2), k counts the blocks of the file from 1,
and <what to write> is the text after `# BEGIN SOLUTION:` on the opening line. Everything outside the blocks
(signatures, docstrings with shapes, hint comments, given code) is kept as it is.

    python tools/make_exercises.py            write exercises/ (refuses to overwrite files a student has edited)
    python tools/make_exercises.py --force    overwrite them anyway (the edits are lost)
    python tools/make_exercises.py --check    exit 1, listing the files, if exercises/ differs from a fresh generation
    python tools/make_exercises.py --only ex02_replay_buffer   just that module (with --force: a fresh copy of it)

Each generated file starts with a header that ends in a fingerprint of the generated text, which is how the tool
tells a file it generated (safe to replace with a newer version) from one somebody has edited (left alone).
Marker errors (a BEGIN inside a block, a block never closed, an END without a BEGIN, a malformed marker line, a block
outside any function) stop the tool with the file and line.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN = re.compile(r"^(?P<indent>[ \t]*)# BEGIN SOLUTION(?::[ \t]*(?P<what>.*?))?[ \t]*$")
END = re.compile(r"^[ \t]*# END SOLUTION[ \t]*$")
# A comment that looks like a marker but is not one (e.g. "### BEGIN SOLUTION"): an error, never silently kept.
MARKER_WORDS = re.compile(r"^[ \t]*#+[ \t]*(BEGIN|END)[ \t_]+SOLUTION", re.IGNORECASE)
MODULE_NUMBER = re.compile(r"^ex(?P<n>\d+)_")
FINGERPRINT = "# fingerprint: "
DEFAULT_WHAT = "write this part"


class MarkerError(ValueError):
    """A solution file whose markers cannot be turned into an exercise."""


def strip_solutions(source: str, path: str = "<string>", number: int | None = None) -> str:
    """The exercise version of one solution file's text (no header). Raises MarkerError naming path:line."""
    out: list[str] = []
    opened_at: int | None = None  # line number of the BEGIN of the block we are inside, if any
    blocks = 0
    for lineno, line in enumerate(source.splitlines(keepends=True), start=1):
        begin, end = BEGIN.match(line.rstrip("\r\n")), END.match(line.rstrip("\r\n"))
        if begin:
            if opened_at is not None:
                raise MarkerError(f"{path}:{lineno}: nested BEGIN SOLUTION (the block opened at line {opened_at} "
                                  "is not closed yet)")
            if number is None:
                raise MarkerError(f"{path}:{lineno}: SOLUTION blocks are only allowed in modules named exNN_*.py "
                                  "(the NN numbers the exercise)")
            opened_at, blocks = lineno, blocks + 1
            what = (begin.group("what") or "").strip() or DEFAULT_WHAT
            message = f"Exercise {number}.{blocks}: {what}".replace("\\", "\\\\").replace('"', '\\"')
            out.append(f'{begin.group("indent")}raise NotImplementedError("{message}")\n')
        elif end:
            if opened_at is None:
                raise MarkerError(f"{path}:{lineno}: END SOLUTION without a BEGIN SOLUTION before it")
            opened_at = None
        elif MARKER_WORDS.match(line):
            raise MarkerError(f"{path}:{lineno}: malformed marker line {line.strip()!r}: write "
                              "'# BEGIN SOLUTION: <what to write>' or '# END SOLUTION' alone on the line")
        elif opened_at is None:
            out.append(line)
    if opened_at is not None:
        raise MarkerError(f"{path}:{opened_at}: BEGIN SOLUTION is never closed by an END SOLUTION")
    text = "".join(out)
    _check_placeholders(text, path)
    return text


def _check_placeholders(text: str, path: str) -> None:
    """The exercise must parse, and every placeholder must sit inside a function (else importing it would raise)."""
    try:
        tree = ast.parse(text, filename=path)
    except SyntaxError as e:
        raise MarkerError(f"{path}: the generated exercise does not parse ({e.msg}, line {e.lineno}): does each "
                          "block replace whole statements?") from None

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Raise) and not in_function and _is_placeholder(child):
                raise MarkerError(f"{path}: the SOLUTION block that became line {child.lineno} of the exercise is "
                                  "not inside a function, so the exercise would raise as soon as it is imported")
            visit(child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    visit(tree, False)


def _is_placeholder(node: ast.Raise) -> bool:
    exc = node.exc
    return (isinstance(exc, ast.Call) and isinstance(exc.func, ast.Name) and exc.func.id == "NotImplementedError"
            and bool(exc.args) and isinstance(exc.args[0], ast.Constant)
            and str(exc.args[0].value).startswith("Exercise "))


def header(module: str, body: str) -> str:
    """The comment block every generated file starts with; its last line fingerprints `body`."""
    return (
        f"# GENERATED from solutions/{module}.py by `make exercises`. This is the file you edit: replace each\n"
        "# `raise NotImplementedError(...)` with your code. Your work here is yours: `make exercises` will not\n"
        "# overwrite a file you have changed (it stops and lists it) unless it is given --force.\n"
        f"# Fresh copy of this file (your edits are lost): python tools/make_exercises.py --force --only {module}\n"
        "# ruff: noqa: E501, F401, F841\n"
        f"{FINGERPRINT}{fingerprint(body)}\n"
    )


def fingerprint(body: str) -> str:
    return hashlib.sha256(body.encode()).hexdigest()[:16]


def render(solution: Path) -> str:
    """The full text of the exercise file generated from one solution file."""
    match = MODULE_NUMBER.match(solution.name)
    body = strip_solutions(solution.read_text(), str(solution), int(match.group("n")) if match else None)
    return header(solution.stem, body) + body


def is_pristine(text: str) -> bool:
    """True when `text` is exactly what this tool once generated (its body still matches its fingerprint)."""
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines[:12]):
        if line.startswith(FINGERPRINT):
            return line[len(FINGERPRINT):].strip() == fingerprint("".join(lines[i + 1:]))
    return False


@dataclass
class Plan:
    """What a generation would do: the text of every exercise file, and which existing files differ from it."""

    texts: dict[Path, str]  # exercise path -> generated text
    differ: list[Path]  # existing files whose text is not the generated one
    missing: list[Path]  # exercise files that do not exist yet
    extra: list[Path]  # files in exercises/ with no source in solutions/


def make_plan(solutions: Path, exercises: Path, only: list[str] | None = None) -> Plan:
    sources = sorted(solutions.glob("*.py"))
    if only:
        unknown = sorted(set(only) - {p.stem for p in sources})
        if unknown:
            raise SystemExit(f"make_exercises: no solutions/{unknown[0]}.py; modules are "
                             f"{', '.join(p.stem for p in sources)}")
        sources = [p for p in sources if p.stem in only]
    texts = {exercises / p.name: render(p) for p in sources}
    differ = [p for p, text in texts.items() if p.exists() and p.read_text() != text]
    missing = [p for p in texts if not p.exists()]
    extra = [] if only else sorted(set(exercises.glob("*.py")) - set(texts))
    return Plan(texts, differ, missing, extra)


def _rel(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Generate exercises/ from the marked blocks of solutions/.")
    parser.add_argument("--check", action="store_true", help="exit 1 if exercises/ differs from a fresh generation")
    parser.add_argument("--force", action="store_true", help="overwrite exercise files even if they were edited")
    parser.add_argument("--only", nargs="+", metavar="MODULE", help="only these modules, e.g. ex02_replay_buffer")
    parser.add_argument("--solutions", type=Path, default=ROOT / "solutions", help="source folder (solutions/)")
    parser.add_argument("--exercises", type=Path, default=ROOT / "exercises", help="target folder (exercises/)")
    args = parser.parse_args(argv)
    try:
        plan = make_plan(args.solutions, args.exercises, args.only)
    except MarkerError as e:
        print(f"make_exercises: {e}", file=sys.stderr)
        return 2

    if args.check:
        problems = ([f"  {_rel(p)}: differs from a fresh generation" for p in plan.differ]
                    + [f"  {_rel(p)}: missing" for p in plan.missing]
                    + [f"  {_rel(p)}: has no source in {_rel(args.solutions)}/" for p in plan.extra])
        if problems:
            print("exercises/ is out of date with solutions/ (run `make exercises`):", *problems, sep="\n")
            return 1
        print(f"exercises/ is in sync with solutions/ ({len(plan.texts)} files)")
        return 0

    edited = [p for p in plan.differ if not args.force and not is_pristine(p.read_text())]
    args.exercises.mkdir(parents=True, exist_ok=True)
    written = [p for p in plan.texts if p not in edited and (p in plan.missing or p in plan.differ)]
    for path in written:
        path.write_text(plan.texts[path])
    print(f"make_exercises: wrote {len(written)} file(s), {len(plan.texts) - len(written) - len(edited)} unchanged")
    for path in plan.extra:
        print(f"make_exercises: note: {_rel(path)} has no source in solutions/ (left as it is)")
    if edited:
        print("make_exercises: these files were edited since they were generated, and were NOT overwritten:",
              *(f"  {_rel(p)}" for p in edited),
              "Keep your work, or pass --force (with --only MODULE for one file) to replace them.", sep="\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
