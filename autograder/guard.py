"""Tamper detection inside the student's process (autograder.worker): best effort, reported to the grading process.

None of this is what keeps a score honest (the verdicts are given in the grading process, against reference values
the student's process never sees); it is what lets an instructor see that a submission tried:

- ReferenceGuard keeps every `import ddpg_ref...` inside the sandbox's student edition (an editable install of the
  full package would otherwise answer `import ddpg_ref.losses`) and records imports of withheld modules.
- Fingerprints notes the identity and the bytecode of every function and class in the grader's and ddpg_ref's
  modules, and the graded tests' own functions, before any student code runs; `changes()` lists what a
  submission has replaced or patched since (monkeypatching the reference, editing or skipping the tests).
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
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
