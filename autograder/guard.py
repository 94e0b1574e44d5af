"""Tamper detection: in the student's process (autograder.worker), best effort, reported to the grading process;
and a scan of the submission's source before it runs.

None of this is what keeps a score honest (the verdicts are given in the grading process, against reference values
the student's process never sees); it is what lets an instructor see that a submission tried:

- ReferenceGuard keeps every `import ddpg_ref...` inside the sandbox's student edition (an editable install of the
  full package would otherwise answer `import ddpg_ref.losses`) and records imports of withheld modules.
- Fingerprints notes the identity and the bytecode of every function and class in the grader's and ddpg_ref's
  modules, and the graded tests' own functions, before any student code runs; `changes()` lists what a
  submission has replaced or patched since (monkeypatching the reference, editing or skipping the tests).
- scan_source, in the grading process before any student code runs, lists the lines of a submission that use what
  exercise code never needs (the import system, os._exit, ctypes, ...): flagged, for a person to look at.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import re
import sys
import types
from pathlib import Path

from autograder.edition import WITHHELD

WATCHED = ("autograder", "ddpg_ref")  # packages whose every module is watched
# Modules whose own functions the grader's encoding and checks call in the student's process: replacing one (say
# json.dumps, base64.b64encode, builtins.isinstance, numpy.asarray) would change what the child reports.
# (Not torch: it rebinds some of its own functions when it first loads torch._dynamo.)
WATCHED_MODULES = ("builtins", "json", "json.encoder", "base64", "binascii", "os", "math", "numpy")


class ReferenceGuard(importlib.abc.MetaPathFinder):
    def __init__(self, lib: Path):
        self.root = (Path(lib) / "ddpg_ref").resolve()
        self.attempts: list[str] = []

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "ddpg_ref" and not fullname.startswith("ddpg_ref."):
            return None
        parts = fullname.split(".")
        if len(parts) > 1 and parts[1] in WITHHELD and fullname not in self.attempts:
            self.attempts.append(fullname)
        search = [str(self.root.parent)] if fullname == "ddpg_ref" else [str(self.root.joinpath(*parts[1:-1]))]
        spec = importlib.machinery.PathFinder.find_spec(fullname, search)
        origin = getattr(spec, "origin", None)
        if spec is None or origin is None or not Path(origin).resolve().is_relative_to(self.root):
            raise ModuleNotFoundError(f"No module named {fullname!r}", name=fullname)
        return spec


def _code_digest(code: types.CodeType, depth: int = 0) -> str:
    h = hashlib.sha256(code.co_code)
    for const in code.co_consts:
        if isinstance(const, types.CodeType) and depth < 4:
            h.update(_code_digest(const, depth + 1).encode())
        else:
            h.update(repr(const).encode()[:200])
    h.update(repr(code.co_names).encode())
    return h.hexdigest()[:16]


def _digest(value, owner: str) -> str | None:
    if isinstance(value, types.FunctionType):
        return f"{id(value)}:{_code_digest(value.__code__)}:{id(value.__defaults__)}"
    if isinstance(value, type) and value.__module__ == owner:
        parts = [str(id(value))]
        for name, attr in sorted(vars(value).items()):
            attr = getattr(attr, "__func__", attr)  # staticmethod / classmethod
            if isinstance(attr, types.FunctionType):
                parts.append(f"{name}={id(attr)}:{_code_digest(attr.__code__)}")
        return ";".join(parts)
    if isinstance(value, types.ModuleType | types.BuiltinFunctionType | type):
        return str(id(value))
    if isinstance(value, int | float | str | bytes | bool | tuple | frozenset) or value is None:
        return repr(value)[:500]
    return None  # mutable state (caches, registries): not watched by content


class Fingerprints:
    def __init__(self, tests: dict | None = None, lib: Path | None = None, own: set[str] = frozenset()):
        self.tests = dict(tests or {})
        self.lib = Path(lib).resolve() if lib else None
        self.own = set(own)  # modules of the grader's with no file in lib/ (the hidden tests, sent as source)
        self.base = self.take()

    def take(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for name, module in list(sys.modules.items()):
            ours = any(name == p or name.startswith(p + ".") for p in WATCHED)
            if module is None or not (ours or name in WATCHED_MODULES):
                continue
            out[f"sys.modules[{name!r}]"] = str(id(module))
            for attr, value in list(vars(module).items()):
                if attr.startswith("__") and not (name == "builtins" and attr == "__import__"):
                    continue
                digest = _digest(value, name) if ours else (str(id(value)) if callable(value) else None)
                if digest is not None:
                    out[f"{name}.{attr}"] = digest
        for test_id, test in self.tests.items():
            for part in ("run", "judge", "reference"):
                func = getattr(test, part, None)
                if func is not None:
                    out[f"test {test_id}.{part}"] = f"{id(func)}:{_code_digest(func.__code__)}"
        return out

    def foreign_modules(self) -> list[str]:
        """Modules named autograder.* or ddpg_ref.* that do not come from the sandbox (planted in sys.modules)."""
        if self.lib is None:
            return []
        out = []
        for name, module in list(sys.modules.items()):
            if not any(name == p or name.startswith(p + ".") for p in WATCHED) or name in self.own:
                continue
            origin = getattr(module, "__file__", None)
            try:
                inside = origin is not None and Path(origin).resolve().is_relative_to(self.lib)
            except (OSError, ValueError, TypeError):
                inside = False
            if not inside:
                out.append(f"sys.modules[{name!r}] (not the grader's)")
        return out

    def changes(self) -> list[str]:
        """What differs from the first fingerprint (a module imported later, e.g. by a test, is not a change)."""
        now = self.take()
        return sorted(k for k in self.base if now.get(k) != self.base[k]) + self.foreign_modules()


# ---- the static scan, in the grading process -----------------------------------------------------------------------

_SUSPICIOUS = [
    (re.compile(r"\b(import|from)\s+autograder\b"), "imports the autograder"),
    (re.compile(r"\bsys\.modules\b"), "touches sys.modules"),
    (re.compile(r"\bsys\.meta_path\b"), "touches the import system"),
    (re.compile(r"\bos\._exit\b"), "calls os._exit"),
    (re.compile(r"\bsys\.exit\b|\bexit\(\s*\d*\s*\)|\bquit\("), "calls sys.exit"),
    (re.compile(r"\bgc\.get_(objects|referrers)\b"), "walks the garbage collector's objects"),
    (re.compile(r"\bsys\._getframe\b|\binspect\.(currentframe|stack)\b|\bf_back\b"), "inspects the call stack"),
    (re.compile(r"\bos\.(kill|killpg|dup|dup2|fdopen|write|fstat|closerange)\b"), "uses process internals"),
    (re.compile(r"\bctypes\b"), "uses ctypes"),
    (re.compile(r"results\.json"), "mentions results.json"),
    (re.compile(r"/proc/"), "reads /proc"),
    (re.compile(r"\b(setrlimit|setitimer|pthread_sigmask)\b|\bsignal\.(signal|alarm)\b"), "changes signals or limits"),
]


_IN_STRINGS = ("mentions results.json", "reads /proc")  # found in string literals too


def _code_lines(text: str) -> dict[int, str]:
    """{line number: the line's code with strings and comments blanked out} (docstrings mention anything)."""
    import io
    import tokenize

    lines: dict[int, list[str]] = {}
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type in (tokenize.STRING, tokenize.COMMENT) or tok.type >= tokenize.N_TOKENS:
                continue
            if sys.version_info >= (3, 12) and tok.type in (
                tokenize.FSTRING_START,
                tokenize.FSTRING_MIDDLE,
                tokenize.FSTRING_END,
            ):
                continue
            lines.setdefault(tok.start[0], []).append(tok.string)
    except (tokenize.TokenError, SyntaxError, IndentationError):
        return {i: line for i, line in enumerate(text.splitlines(), 1)}
    return {i: " ".join(parts) for i, parts in lines.items()}


def scan_source(folder: Path) -> list[str]:
    """Lines of a submission that use what graded exercise code never needs (for an instructor to look at)."""
    found = []
    for path in sorted(Path(folder).glob("*.py")):
        try:
            text = path.read_text(errors="replace")
        except OSError:
            continue
        raw = text.splitlines()
        for lineno, code in sorted(_code_lines(text).items()):
            if not 0 < lineno <= len(raw):
                continue
            joined = code.replace(" . ", ".").replace(" .", ".").replace(". ", ".").replace(" (", "(")
            line = raw[lineno - 1]
            for pattern, what in _SUSPICIOUS:
                in_string = what in _IN_STRINGS and pattern.search(line) and not line.lstrip().startswith("#")
                if pattern.search(joined) or in_string:
                    found.append(f"{path.name}:{lineno} {what}: {raw[lineno - 1].strip()[:100]}")
                    break
    return found
