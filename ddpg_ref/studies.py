"""Reference runs over several seeds for the notebooks: trained on the spot where the full reference is installed,
read from what `make release` precomputed where it is not (the student bundle).

One learning curve proves little about DDPG: seeds disagree. So a notebook that makes a claim about learning asks for
the reference over several seeds:

    runs = seed_runs("07_reference", config, env_id="Pendulum-v1", steps=6000, seeds=(0, 1, 2, 3, 4))
    runs.curves[s]    {metrics.csv column: array}, as ddpg_ref.metrics.read_metrics gives them (NaN where n/a)
    runs.finals[s]    {"eval_mean": final greedy return, "q0": the critic's Q(s0, mu(s0)), "g0": the measured
                      discounted return}, each a mean over config.eval_episodes fixed start states s0
    runs.source       one sentence saying where the numbers come from, for the notebook to print

Where ddpg_ref.train can be imported (the course repository), the runs are trained here with train_seeds (all
seeds at once: five seeds cost about twice one). In the student bundle the training code is withheld; the runs are
read from reference_results/<name>/, which tools/release.py trains from the entry of that name in
notebooks/reference_runs.json:

    {"name": "07_reference", "env": "Pendulum-v1", "steps": 6000, "seeds": [0, 1, 2, 3, 4], "preset": "pendulum",
     "algo": "ddpg", "set": {config field: value}, "ci": {"steps": 400, "seeds": [0, 1], "set": {...}}}

In the repository, seed_runs refuses a call that matches neither the entry's default nor its CI settings: the bundle
would otherwise show runs other than the ones its text describes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddpg_ref.config import DDPGConfig, preset

ROOT = Path(__file__).resolve().parent.parent  # the course repository, or the student bundle
MANIFEST = ROOT / "notebooks" / "reference_runs.json"
RESULTS = ROOT / "reference_results"
BUDGETS = ("default", "ci")
FINALS_FILE = "finals.json"
RUN_FILE = "run.json"


@dataclass
class SeedRuns:
    """The reference's runs of one setting, one per seed."""

    name: str
    settings: dict  # env, steps, seeds, env_kwargs, config (a dict)
    curves: dict[int, dict[str, np.ndarray]] = field(repr=False)
    finals: dict[int, dict[str, float]]
    source: str  # where the numbers come from, in a sentence

    @property
    def seeds(self) -> list[int]:
        return list(self.settings["seeds"])

    def final(self, key: str = "eval_mean") -> np.ndarray:
        """One number per seed, shape (N,), in the order of `seeds`: a key of `finals` or "q0 - g0"."""
        if key == "q0 - g0":
            return self.final("q0") - self.final("g0")
        return np.array([self.finals[s][key] for s in self.seeds], dtype=float)


def settings_of(
    config: DDPGConfig, env_id: str, steps: int, seeds: Sequence[int], env_kwargs: dict | None = None
) -> dict:
    """What identifies a set of runs, as JSON has it (tuples become lists): what run.json and the manifest compare."""
    return json.loads(json.dumps({"env": env_id, "steps": int(steps), "seeds": [int(s) for s in seeds],
                                  "env_kwargs": dict(env_kwargs or {}), "config": config.to_dict()}))


def resolve_entry(entry: dict, budget: str = "default") -> dict:
    """The settings of a manifest entry at a budget (the "ci" block's steps, seeds and set override the default)."""
    if budget not in BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; valid: {', '.join(BUDGETS)}")
    steps, seeds = entry.get("steps", 10_000), entry.get("seeds", [entry.get("seed", 0)])
    changes = dict(entry.get("set", {}))
    if budget == "ci":
        ci = entry.get("ci", {})
        steps, seeds = ci.get("steps", steps), ci.get("seeds", seeds)
        changes.update(ci.get("set", {}))
    config = preset(entry.get("preset", "pendulum"), entry.get("algo", "ddpg"), **changes)
    return settings_of(config, entry.get("env", "Pendulum-v1"), steps, seeds, entry.get("env_kwargs"))


def differences(have: dict, wanted: dict) -> list[str]:
    """How the settings `have` differ from `wanted`, one phrase per difference (empty if they are the same)."""
    have, wanted = _flat(have), _flat(wanted)
    return [f"{key} {have.get(key)!r} (asked: {value!r})" for key, value in wanted.items()
            if key != "name" and have.get(key) != value]


def _flat(settings: dict) -> dict:
    return {**{k: v for k, v in settings.items() if k != "config"}, **settings.get("config", {})}


def _manifest_entry(name: str, wanted: dict, manifest: Path) -> None:
    """Raise ValueError unless the manifest's entry `name` gives `wanted` at one of its budgets."""
    entries = {e["name"]: e for e in json.loads(manifest.read_text())}
    if name not in entries:
        raise ValueError(f"seed_runs({name!r}): no entry {name!r} in {manifest}; add one with these settings "
                         "so that the student bundle ships these runs")
    gaps = {budget: differences(resolve_entry(entries[name], budget), wanted) for budget in BUDGETS}
    if all(gaps.values()):
        raise ValueError(f"seed_runs({name!r}): the settings match neither budget of its entry in {manifest}, so the "
                         f"student bundle would show other runs. Default budget: {'; '.join(gaps['default'])}. "
                         f"CI budget: {'; '.join(gaps['ci'])}.")


def write_runs(runs: SeedRuns, folder: Path) -> None:
    """folder/seed_<s>/metrics.csv per seed, finals.json and run.json (the settings): metrics only, no weights."""
    folder.mkdir(parents=True, exist_ok=True)
    from ddpg_ref.metrics import columns_to_rows, write_metrics

    for seed, curve in runs.curves.items():
        (folder / f"seed_{seed}").mkdir(exist_ok=True)
        write_metrics(folder / f"seed_{seed}" / "metrics.csv", columns_to_rows(curve))
    (folder / FINALS_FILE).write_text(json.dumps({str(s): v for s, v in runs.finals.items()}, indent=1) + "\n")
    (folder / RUN_FILE).write_text(json.dumps({"name": runs.name, **runs.settings}, indent=1, sort_keys=True) + "\n")


def read_runs(name: str, folder: Path) -> SeedRuns:
    """The runs precomputed into folder (write_runs' layout)."""
    from ddpg_ref.metrics import read_metrics

    settings = json.loads((folder / RUN_FILE).read_text())
    settings.pop("name", None)
    curves = {int(s): read_metrics(folder / f"seed_{s}" / "metrics.csv") for s in settings["seeds"]}
    finals = {int(s): v for s, v in json.loads((folder / FINALS_FILE).read_text()).items()}
    source = (f"{name}: {len(settings['seeds'])} seeds x {settings['steps']} steps of the reference, PRECOMPUTED "
              f"when this bundle was built (reference_results/{name}/), not trained here")
    return SeedRuns(name, settings, curves, finals, source)


def seed_runs(
    name: str,
    config: DDPGConfig,
    env_id: str = "Pendulum-v1",
    steps: int = 6_000,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    env_kwargs: dict | None = None,
) -> SeedRuns:
    """The reference's runs of `config`, one per seed (see the module docstring): trained here, or precomputed."""
    wanted = settings_of(config, env_id, steps, seeds, env_kwargs)
    try:
        from ddpg_ref.train import train_study  # withheld in the student bundle
    except ImportError:
        folder = RESULTS / name
        if not (folder / RUN_FILE).is_file():
            raise FileNotFoundError(f"{folder} is missing: this bundle has no precomputed runs {name!r} (the "
                                    "reference's training code is not in the bundle, so they cannot be trained here)"
                                    ) from None
        runs = read_runs(name, folder)
        gaps = differences(runs.settings, wanted)
        if gaps:
            runs.source += ". ITS SETTINGS DIFFER from this notebook's: " + "; ".join(gaps)
        return runs
    if MANIFEST.is_file():
        _manifest_entry(name, wanted, MANIFEST)
    return train_study(name, wanted)
