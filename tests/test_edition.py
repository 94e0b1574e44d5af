"""autograder/edition.py is the one list of what the student edition of ddpg_ref ships and withholds: every module of
ddpg_ref/ (read from disk, so a new one is caught) and every public name of ddpg_ref is classified there, and what is
derived from it (the student edition's __init__, tools/release.py's NEEDS_FULL) says the same."""

from __future__ import annotations

import ast
from pathlib import Path

import ddpg_ref
from autograder import edition
from tools import release

DDPG_REF = Path(__file__).resolve().parent.parent / "ddpg_ref"


def _modules_on_disk() -> set[str]:
    """The modules of ddpg_ref/: its .py files and its packages (folders with an __init__.py), __init__ aside."""
    files = {p.stem for p in DDPG_REF.glob("*.py") if p.stem != "__init__"}
    return files | {p.parent.name for p in DDPG_REF.glob("*/__init__.py")}


def _shipped() -> set[str]:
    return {name for names in edition.shipped_names().values() for name in names}


def test_every_module_of_ddpg_ref_is_shipped_or_withheld():
    classified = {*edition.SHIPPED, *edition.PARTIAL, *edition.WITHHELD}
    missing = sorted(_modules_on_disk() - classified)
    assert not missing, (
        f"autograder/edition.py neither ships nor withholds ddpg_ref's {missing}: add each to SHIPPED (the student "
        "edition has it) or to WITHHELD (with the exercise a student writes instead)"
    )
    assert not set(edition.SHIPPED) & set(edition.WITHHELD) and not set(edition.PARTIAL) & set(edition.WITHHELD)


def test_every_public_name_of_ddpg_ref_is_shipped_or_withheld():
    missing = sorted(set(ddpg_ref.__all__) - set(edition.NAMES))
    assert not missing, f"ddpg_ref.__all__ has {missing}, which autograder/edition.py's NAMES does not classify"
    assert _shipped() | set(edition.withheld_names()) == set(edition.NAMES)
    assert not _shipped() & set(edition.withheld_names())


def test_each_public_name_is_in_the_module_edition_says():
    """The module decides whether a name ships: a class or function moved to another module must be classified
    again (constants, which do not know their module, are left out)."""
    moved = {}
    for name in set(ddpg_ref.__all__) & set(edition.NAMES):
        module = getattr(getattr(ddpg_ref, name), "__module__", None)
        if isinstance(module, str) and module.startswith("ddpg_ref.") and module.split(".")[1] != edition.NAMES[name]:
            moved[name] = module
    assert not moved, f"defined elsewhere than autograder/edition.py's NAMES says: {moved}"


def test_the_student_init_imports_the_shipped_names_and_explains_the_withheld_ones():
    tree = ast.parse(edition._init_source("0"))
    imported = {
        (node.module, alias.name) for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) for alias in node.names
    }
    assert imported == {(f"ddpg_ref.{edition.NAMES[n]}", n) for n in _shipped()}
    values = {
        target.id: ast.literal_eval(node.value)
        for node in tree.body
        if isinstance(node, ast.Assign)
        for target in node.targets
        if isinstance(target, ast.Name) and target.id in ("__all__", "_WITHHELD")
    }
    assert values["__all__"] == sorted(["EDITION", *_shipped()])
    assert values["_WITHHELD"] == edition.withheld_names()
    assert "ReplayBuffer" in values["_WITHHELD"] and "Batch" in values["__all__"]


def test_release_counts_every_withheld_module_and_name_as_needing_the_full_course(monkeypatch):
    for what in [*edition.WITHHELD, *edition.withheld_names()]:
        assert release.NEEDS_FULL.search(f"import ddpg_ref.{what}\n"), what
    for what in [*edition.SHIPPED, *edition.PARTIAL, *_shipped()]:
        assert not release.NEEDS_FULL.search(f"x = ddpg_ref.{what}\n"), what
    # a public name edition.py does not know yet needs the full course too
    monkeypatch.setattr(ddpg_ref, "__all__", [*ddpg_ref.__all__, "brand_new_trainer"])
    assert release._needs_full().search("ddpg_ref.brand_new_trainer(config)")
