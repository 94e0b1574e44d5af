"""ddpg_ref.studies: reference runs over several seeds, trained here or read from what make release precomputed."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from ddpg_ref import studies
from ddpg_ref.config import preset
from ddpg_ref.train import evaluate

ENTRY = {"name": "tiny", "env": "Pendulum-v1", "steps": 2000, "seeds": [0, 1, 2], "preset": "pendulum",
         "algo": "ddpg", "set": {"learning_starts": 100, "eval_episodes": 2},
         "ci": {"steps": 250, "seeds": [3, 4], "set": {"batch_size": 32}}}
CI_CONFIG = preset("pendulum", learning_starts=100, eval_episodes=2, batch_size=32)


@pytest.fixture
def manifest(tmp_path, monkeypatch):
    path = tmp_path / "reference_runs.json"
    path.write_text(json.dumps([ENTRY]))
    monkeypatch.setattr(studies, "MANIFEST", path)
    return path


@pytest.fixture(scope="module")
def trained():
    """The tiny entry's CI runs, trained here (2 seeds x 250 steps)."""
    from ddpg_ref.train import train_study

    return train_study("tiny", studies.resolve_entry(ENTRY, "ci"))


def test_an_entry_resolves_per_budget():
    default, ci = studies.resolve_entry(ENTRY), studies.resolve_entry(ENTRY, "ci")
    assert (default["steps"], default["seeds"], default["config"]["batch_size"]) == (2000, [0, 1, 2], 128)
    assert (ci["steps"], ci["seeds"], ci["config"]["batch_size"]) == (250, [3, 4], 32)
    assert ci["config"]["learning_starts"] == 100  # the default's set, under the CI's
    assert studies.resolve_entry({**ENTRY, "algo": "td3"})["config"]["twin_critics"] is True
    with pytest.raises(ValueError, match="unknown budget"):
        studies.resolve_entry(ENTRY, "huge")


def test_a_call_must_match_its_manifest_entry(manifest):
    with pytest.raises(ValueError, match=r"match neither budget.*steps 2000 \(asked: 300\)"):
        studies.seed_runs("tiny", CI_CONFIG, steps=300, seeds=[3, 4])
    with pytest.raises(ValueError, match=r"batch_size 32 \(asked: 64\)"):
        studies.seed_runs("tiny", CI_CONFIG.replace(batch_size=64), steps=250, seeds=[3, 4])
    with pytest.raises(ValueError, match="no entry 'other'"):
        studies.seed_runs("other", CI_CONFIG, steps=250, seeds=[3, 4])


def test_trained_runs_have_a_curve_and_finals_per_seed(trained):
    assert trained.seeds == [3, 4] and "trained here" in trained.source
    for seed in trained.seeds:
        curve = trained.curves[seed]
        assert curve["step"][-1] == 250 and np.isfinite(curve["eval_mean"][-1])
        # the finals' greedy return is the final evaluation's (the same fixed start states, the same policy)
        assert trained.finals[seed]["eval_mean"] == pytest.approx(curve["eval_mean"][-1])
        assert trained.finals[seed]["g0"] > trained.finals[seed]["eval_mean"]  # discounted: less negative
    assert trained.final("q0 - g0") == pytest.approx(trained.final("q0") - trained.final("g0"))
    assert trained.final().shape == (2,) and trained.final()[0] != trained.final()[1]


def test_finals_are_measured_on_the_evaluation_episodes(trained):
    from ddpg_ref.agent import DDPGAgent
    from ddpg_ref.train import start_values

    agent = DDPGAgent(3, 1, [-2.0], [2.0], CI_CONFIG, seed=0)
    values = start_values(agent, "Pendulum-v1", 3)
    assert values["eval_mean"] == pytest.approx(np.mean(evaluate(agent, "Pendulum-v1", episodes=3)))
    assert abs(values["q0"]) < 5  # an untrained critic's output is near 0, far from the returns


def test_precomputed_runs_are_read_back_and_their_settings_checked(trained, tmp_path, monkeypatch):
    studies.write_runs(trained, tmp_path / "tiny")
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()) == [
        "tiny/finals.json", "tiny/run.json", "tiny/seed_3/metrics.csv", "tiny/seed_4/metrics.csv"]
    monkeypatch.setattr(studies, "RESULTS", tmp_path)
    monkeypatch.setitem(sys.modules, "ddpg_ref.train", None)  # as in the student bundle: the import fails
    runs = studies.seed_runs("tiny", CI_CONFIG, steps=250, seeds=[3, 4])
    assert "PRECOMPUTED" in runs.source and "DIFFER" not in runs.source
    assert runs.finals == trained.finals
    for seed in trained.seeds:
        for key, column in trained.curves[seed].items():
            np.testing.assert_allclose(runs.curves[seed][key], column, rtol=1e-9, equal_nan=True, err_msg=key)
    other = studies.seed_runs("tiny", CI_CONFIG.replace(tau=0.01), steps=250, seeds=[3, 4])
    assert "ITS SETTINGS DIFFER" in other.source and "tau 0.005 (asked: 0.01)" in other.source
    with pytest.raises(FileNotFoundError, match="no precomputed runs 'absent'"):
        studies.seed_runs("absent", CI_CONFIG, steps=250, seeds=[3, 4])
