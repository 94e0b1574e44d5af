"""Load a submission folder as a package of its own, under a private name, fresh in every grading process.

The folder's own __init__.py is NOT run: each exercise module is imported on its own, so a broken ex03 does not
stop ex02 from being graded. Relative imports between the folder's modules (`from . import ex03_networks`) work.
"""

from __future__ import annotations

import importlib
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

    def unload(self) -> None:
        for name in [n for n in sys.modules if n == self.package or n.startswith(self.package + ".")]:
            del sys.modules[name]
