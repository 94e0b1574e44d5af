"""The student edition of ddpg_ref: the course's environment, config and plots, without the answers.

The student bundle, and every grading process that runs student code, get this edition instead of the full
package. It ships what the notebooks and the exercises need that is not an exercise (the env
"ddpg_ref/PymunkPendulum-v0", DDPGConfig and its presets, the plots, the Batch NamedTuple, ddpg_ref.studies, which
reads the precomputed reference runs) and none of ddpg_ref's implementations of graded functions.

This module is the one list of what ships: every module of ddpg_ref/ is in SHIPPED, PARTIAL or WITHHELD, and every
public name of ddpg_ref (its __all__) is in NAMES (tests/test_edition.py checks both against the package on disk):

    shipped:  SHIPPED whole, and PARTIAL's kept definitions (buffer.Batch); the student edition's __init__ imports
              the public names among them (shipped_names)
    withheld: the WITHHELD modules (networks for ex03, losses for ex06, ...), and every other name of NAMES
              (withheld_names: buffer.ReplayBuffer for ex02, ...)
    replaced: envs/pendulum.py, whose Pymunk simulation is the answer to ex01, by autograder/student_pendulum.py:
              an env with the same interface that runs the student's own PendulumMDP (exercises/ex01_mdp.py), with
              gymnasium's Pendulum-v1 equations standing in (and a warning) until ex01 is written; the drawing
              (envs/drawing.py) ships as it is

A withheld module is replaced by a stub whose import raises ImportError saying which exercise writes it, so a
notebook can `try: import ddpg_ref.train` and fall back to the precomputed reference results.

    build(source_dir, dest_dir) -> the list of shipped modules; EditionError if a shipped module imports a withheld one
                                   or the result still holds the reference's simulation (see env_problems)
"""

from __future__ import annotations

import ast
import json
import re
import shutil
from pathlib import Path

# Every module of ddpg_ref/ is in one of SHIPPED, PARTIAL and WITHHELD.
# Modules shipped whole (with whatever they import from ddpg_ref, which must not be withheld).
SHIPPED = ("envs", "config", "metrics", "plots", "progress", "rollout", "studies")
# Modules shipped with only some of their top-level definitions (imports and the docstring are kept).
PARTIAL = {"buffer": ("Batch",)}
# Withheld modules: what a student writes instead (the stub's message).
WITHHELD = {
    "networks": "exercise 3 (exercises/ex03_networks.py: mlp, Actor, Critic)",
    "targets": "exercise 4 (exercises/ex04_target_networks.py: soft_update, hard_update)",
    "noise": "exercise 5 (exercises/ex05_noise.py: GaussianNoise, OrnsteinUhlenbeckNoise)",
    "losses": "exercise 6 (exercises/ex06_losses.py: td_target, critic_loss, actor_loss)",
    "agent": "exercises 7 and 8 (the DDPG and TD3 update steps)",
    "train": "exercise 7 (exercises/ex07_ddpg.py: train, evaluate)",
    "engines": "exercise 7 (the engines run the reference's DDPG and TD3 updates)",
    "stacked": "exercises 7 and 8 (the reference's DDPG and TD3 updates, for several seeds at once)",
    "checkpoint": "exercise 7 (a checkpoint holds the reference's trained agent)",
    "speed": "exercise 4 (its fast Polyak average is the soft update)",
    "sac": "exercise 10 (exercises/ex10_sac.py: SAC's log-probability, soft target, losses and update)",
    "__main__": "exercise 7 (the command line trains the reference agent)",
}
# What a student writes instead of the definitions a PARTIAL module leaves out.
PARTIAL_WITHHELD = {"buffer": "exercise 2 (exercises/ex02_replay_buffer.py)"}
# ddpg_ref's public names (its __all__), each with the module that defines it, and mlp, which no shipped file may
# define either. Those the student edition ships are imported by its __init__; asking it for another one says which
# exercise writes it.
NAMES = {
    "Batch": "buffer",
    "ReplayBuffer": "buffer",
    "DDPGConfig": "config",
    "PRESETS": "config",
    "preset": "config",
    "with_algo": "config",
    "Actor": "networks",
    "Critic": "networks",
    "mlp": "networks",
    "soft_update": "targets",
    "hard_update": "targets",
    "GaussianNoise": "noise",
    "OrnsteinUhlenbeckNoise": "noise",
    "td_target": "losses",
    "critic_loss": "losses",
    "actor_loss": "losses",
    "DDPGAgent": "agent",
    "train": "train",
    "train_seeds": "train",
    "evaluate": "train",
    "TrainResult": "train",
    "load_agent": "checkpoint",
    "CheckpointError": "checkpoint",
}
MARKER = "STUDENT_EDITION"
# Shipped files written over with another source: the reference's env steps the Pymunk simulation of ex01.
REPLACED = {"envs/pendulum.py": Path(__file__).resolve().with_name("student_pendulum.py")}
# What gives away the reference's simulation in a shipped file: Pymunk itself, or a Space being stepped.
_SIMULATION = re.compile(r"^\s*(import|from)\s+pymunk\b|\bspace\.step\(", re.MULTILINE)

_INIT = '''"""ddpg_ref, student edition: the course's environment, config and plots, without the reference's answers.

This copy ships the env "ddpg_ref/PymunkPendulum-v0" (ddpg_ref.envs), which runs YOUR pendulum of exercise 1
(exercises/ex01_mdp.py's PendulumMDP; gymnasium's Pendulum-v1 equations stand in, with a warning, until you have
written it), DDPGConfig and its presets (ddpg_ref.config), the plots (ddpg_ref.plots) and the Batch NamedTuple
(ddpg_ref.buffer). The reference's pendulum simulation, replay buffer, networks, noise, target updates, losses, agent
and training loop are what the exercises ask you to write, so they are not here: importing a withheld module raises
ImportError saying which exercise it is. Reference learning curves, where a notebook compares with them, are in
reference_results/ at the top of the bundle (ddpg_ref.studies.seed_runs reads them).
"""

import ddpg_ref.envs  # noqa: F401  (registers ddpg_ref/PymunkPendulum-v0 with gymnasium)
{imports}

EDITION = "student"
_WITHHELD = {withheld!r}

__all__ = {names}
__version__ = {version!r}


def __getattr__(name):
    if name in _WITHHELD:
        raise AttributeError(f"ddpg_ref.{{name}} is not in the student edition: you write it in {{_WITHHELD[name]}}")
    raise AttributeError(f"module 'ddpg_ref' has no attribute {{name!r}}")
'''

_STUB = '''"""Not in the student edition of ddpg_ref: this is what {what} asks you to write."""

raise ImportError("ddpg_ref.{name} is not part of the student bundle: it is the reference's answer to {what}. "
                  "Use your own code from exercises/ instead.", name="ddpg_ref.{name}")
'''


class EditionError(RuntimeError):
    """The student edition cannot be built without shipping a withheld module."""


def _is_shipped(name: str) -> bool:
    module = NAMES[name]
    return module in SHIPPED or name in PARTIAL.get(module, ())


def shipped_names() -> dict[str, list[str]]:
    """{module: the names of NAMES the student edition ships from it}, as its __init__ imports them."""
    out: dict[str, list[str]] = {}
    for name in sorted(filter(_is_shipped, NAMES), key=_import_order):
        out.setdefault(NAMES[name], []).append(name)
    return dict(sorted(out.items()))


def withheld_names() -> dict[str, str]:
    """{name: what a student writes instead} for the names of NAMES the student edition does not ship."""
    out = {}
    for name, module in NAMES.items():
        if _is_shipped(name):
            continue
        what = WITHHELD.get(module) or PARTIAL_WITHHELD.get(module)
        if what is None:
            raise EditionError(f"ddpg_ref.{name} is in ddpg_ref.{module}, which is neither shipped nor withheld")
        out[name] = what
    return out


def _import_order(name: str) -> tuple[int, str]:
    """isort's order of the names of one import: CONSTANTS, then Classes, then functions."""
    return (0 if name.isupper() else 1 if name[0].isupper() else 2), name


def _init_source(version: str) -> str:
    shipped = shipped_names()
    imports = "\n".join(f"from ddpg_ref.{module} import {', '.join(names)}" for module, names in shipped.items())
    names = sorted(["EDITION", *(n for names in shipped.values() for n in names)])
    return _INIT.format(imports=imports, withheld=withheld_names(), names=json.dumps(names), version=version)


def _guarded(tree: ast.AST) -> set[int]:
    """ids of the nodes inside the body of a `try:` that catches ImportError: imports that are allowed to fail."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
            isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError") for h in node.handlers
        ):
            out |= {id(inner) for statement in node.body for inner in ast.walk(statement)}
    return out


def _ddpg_imports(tree: ast.AST, module: str) -> set[str]:
    """The ddpg_ref modules (names under ddpg_ref, e.g. "envs.pendulum") a module's code imports, anywhere in it,
    except inside a `try:` that catches ImportError (the fallback pattern: such an import may fail in this edition)."""
    package = module.rsplit(".", 1)[0] if "." in module else ""
    guarded = _guarded(tree)
    found = set()
    for node in ast.walk(tree):
        if id(node) in guarded:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name.removeprefix("ddpg_ref.") for a in node.names if a.name.startswith("ddpg_ref.")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from . import x / from .x import y
                base = package.split(".")[: max(0, len(package.split(".")) - node.level + 1)] if package else []
                name = ".".join([*filter(None, base), *(node.module.split(".") if node.module else [])])
            elif node.module and (node.module == "ddpg_ref" or node.module.startswith("ddpg_ref.")):
                name = node.module.removeprefix("ddpg_ref").removeprefix(".")
            else:
                continue
            if name:
                found.add(name)
            else:  # from ddpg_ref import x: x may be a module
                found |= {a.name for a in node.names}
    return found


def _top(name: str) -> str:
    return name.split(".", 1)[0]


def _partial_source(path: Path, keep: tuple[str, ...]) -> str:
    text = path.read_text()
    tree = ast.parse(text)
    lines = text.splitlines(keepends=True)
    drop, kept = set(), set()
    for node in tree.body:
        name = getattr(node, "name", None)
        is_doc = node is tree.body[0] and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        if is_doc or isinstance(node, ast.Import | ast.ImportFrom) or name in keep:
            kept.add(name)
            continue
        start = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", []))]) - 1
        drop.update(range(start, node.end_lineno))
    missing = set(keep) - kept
    if missing:
        raise EditionError(f"{path} no longer defines {sorted(missing)}, which the student edition ships")
    body = "".join(line for i, line in enumerate(lines) if i not in drop)
    body = re.sub(r"\n{3,}", "\n\n\n", body).rstrip() + "\n"
    return f"# {MARKER}: only {', '.join(keep)} from the reference's {path.name}; the rest is an exercise.\n" + body


def locate_ddpg_ref() -> Path:
    """The folder of the ddpg_ref package this Python imports."""
    import importlib.util

    spec = importlib.util.find_spec("ddpg_ref")
    if spec is None or not spec.submodule_search_locations:
        raise EditionError("ddpg_ref is not importable")
    return Path(list(spec.submodule_search_locations)[0]).resolve()


def build(source: Path, dest: Path) -> list[str]:
    """Write the student edition of the ddpg_ref at `source` into `dest` (a new folder). Returns the shipped modules.

    `source` may itself be a student edition (the bundle's): building again gives the same files.
    """
    source, dest = Path(source), Path(dest)
    if dest.exists():
        raise EditionError(f"{dest} already exists")
    dest.mkdir(parents=True)
    shipped: list[str] = []
    todo = [*SHIPPED, *PARTIAL]
    seen: set[str] = set()
    while todo:
        name = todo.pop(0)
        top = _top(name)
        if top in seen:
            continue
        seen.add(top)
        if top in WITHHELD:
            raise EditionError(f"the student edition would need ddpg_ref.{top}, which is withheld ({WITHHELD[top]})")
        package, module = source / top, source / f"{top}.py"
        if package.is_dir():
            files = sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)
            shutil.copytree(package, dest / top, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            for rel, replacement in REPLACED.items():
                if rel.startswith(f"{top}/"):
                    (dest / rel).write_text(replacement.read_text())
        elif module.is_file():
            files = [module]
            if top in PARTIAL and MARKER not in module.read_text()[:200]:
                (dest / module.name).write_text(_partial_source(module, PARTIAL[top]))
            else:
                shutil.copy2(module, dest / module.name)
        else:
            raise EditionError(f"ddpg_ref.{top} is not in {source}")
        shipped.append(top)
        for path in files:
            mod = ".".join(path.relative_to(source).with_suffix("").parts).removesuffix(".__init__")
            tree = ast.parse((dest / path.relative_to(source)).read_text())
            todo.extend(sorted(_top(n) for n in _ddpg_imports(tree, mod)))
    init_src = source / "__init__.py"
    version = "0"
    if init_src.is_file():
        for line in init_src.read_text().splitlines():
            if line.startswith("__version__"):
                version = line.split("=", 1)[1].strip().strip("\"'")
    (dest / "__init__.py").write_text(_init_source(version))
    for name, what in WITHHELD.items():
        (dest / f"{name}.py").write_text(_STUB.format(name=name, what=what))
    problems = env_problems(dest)
    if problems:
        raise EditionError("the student edition would ship the reference's pendulum simulation: " + "; ".join(problems))
    return shipped


def env_problems(directory: Path) -> list[str]:
    """Why the student edition at `directory` still holds the reference's env (empty if it does not): its
    envs/pendulum.py must be autograder/student_pendulum.py (marked with MARKER), and no module may use Pymunk."""
    directory = Path(directory)
    problems = []
    for rel in REPLACED:
        path = directory / rel
        if not path.is_file() or not path.read_text().startswith(f"# {MARKER}"):
            problems.append(f"ddpg_ref/{rel} is not the student edition's (autograder/student_pendulum.py)")
    for path in sorted(directory.rglob("*.py")):
        if "__pycache__" not in path.parts and _SIMULATION.search(path.read_text()):
            problems.append(
                f"ddpg_ref/{path.relative_to(directory).as_posix()} simulates the pendulum with Pymunk "
                "(the answer to exercise 1)"
            )
    return problems


def is_student_edition(directory: Path) -> bool:
    init = Path(directory) / "__init__.py"
    return init.is_file() and 'EDITION = "student"' in init.read_text()
