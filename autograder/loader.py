"""Load a submission folder as a package of its own, under a private name, fresh in every grading process.

The folder's own __init__.py is NOT run: each exercise module is imported on its own, so a broken ex03 does not
stop ex02 from being graded. Relative imports between the folder's modules (`from . import ex03_networks`) work,
and so do absolute ones written the way the notebooks import (`from exercises import ex03_networks`): while a
submission is loaded, `exercises.X` is the same module object as the submission's X (Submission.alias()).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import itertools
import os
import sys
import types
from pathlib import Path

_counter = itertools.count()


class Submission:
    """A folder holding exNN_*.py modules, importable as a private package."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory).resolve()
        self.package = f"_submission_{os.getpid()}_{next(_counter)}"
        package = types.ModuleType(self.package)
        package.__path__ = [str(self.directory)]
        package.__package__ = self.package
        sys.modules[self.package] = package

    def has(self, module: str) -> bool:
        return (self.directory / f"{module}.py").is_file()

    def import_module(self, module: str) -> types.ModuleType:
        return importlib.import_module(f"{self.package}.{module}")

    def owns(self, filename: str) -> bool:
        """True when a traceback frame's file is part of this submission."""
        try:
            return Path(filename).resolve().is_relative_to(self.directory)
        except (OSError, ValueError):
            return False

    def alias(self, name: str = "exercises") -> None:
        """Make `import exercises.X` give this submission's module X (until unload)."""
        for finder in [f for f in sys.meta_path if isinstance(f, _Alias)]:
            sys.meta_path.remove(finder)
        for module in [n for n in sys.modules if n == name or n.startswith(name + ".")]:
            del sys.modules[module]
        sys.meta_path.insert(1, _Alias(name, self))

    def unload(self) -> None:
        for name in [n for n in sys.modules if n == self.package or n.startswith(self.package + ".")
                     or n == "exercises" or n.startswith("exercises.")]:
            del sys.modules[name]
        for finder in [f for f in sys.meta_path if isinstance(f, _Alias) and f.submission is self]:
            sys.meta_path.remove(finder)


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """`exercises` and `exercises.X` as the submission's private package and its modules (the same objects)."""

    def __init__(self, name: str, submission: Submission):
        self.name, self.submission = name, submission

    def find_spec(self, fullname, path=None, target=None):
        if fullname == self.name or (fullname.startswith(self.name + ".") and fullname.count(".") == 1):
            return importlib.util.spec_from_loader(fullname, self, is_package=fullname == self.name)
        return None

    def create_module(self, spec):
        if spec.name == self.name:
            return sys.modules[self.submission.package]
        return self.submission.import_module(spec.name.split(".", 1)[1])

    def exec_module(self, module):
        pass  # already executed under its private name
