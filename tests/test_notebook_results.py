"""tools/notebook_results.py: the precomputed results the notebooks draw (notebook 09's bug costs, notebook 10's SAC
runs)."""

from __future__ import annotations

import json
import re

import numpy as np

from ddpg_ref import studies
from ddpg_ref.metrics import METRIC_FIELDS
from tools import notebook_results as nr


def test_run_09_on_a_tiny_budget_gives_curves_and_returns_per_seed():
    one = {"all seven fixed": nr.SETTINGS_09["all seven fixed"]}
    results = nr.run_09("ci", settings=one, echo=lambda line: None)
    assert results["settings"]["seeds"] == nr.BUDGETS["ci"]["seeds"]
    seeds = results["runs"]["all seven fixed"]["seeds"]
    assert sorted(seeds) == [str(s) for s in nr.BUDGETS["ci"]["seeds"]]
    for run in seeds.values():
        # 300 steps of 200-step episodes: one finished episode; eval_episodes greedy returns
        assert len(run["episode_returns"]) == nr.BUDGETS["ci"]["steps"] // 200
        assert len(run["greedy_returns"]) == nr.BUDGETS["ci"]["eval_episodes"]
        assert all(-2000 < r <= 0 for r in run["episode_returns"] + run["greedy_returns"])
    json.dumps(results)  # JSON-ready


def test_the_committed_results_have_every_setting_and_seed_of_the_default_budget():
    results = json.loads((nr.RESULTS / "09_bug_costs.json").read_text(encoding="utf-8"))
    budget = nr.BUDGETS["default"]
    assert {k: results["settings"][k] for k in budget} == budget
    assert set(results["runs"]) == set(nr.SETTINGS_09)
    for name, run in results["runs"].items():
        assert run["pieces"] == nr.SETTINGS_09[name]
        assert sorted(run["seeds"], key=int) == [str(s) for s in budget["seeds"]]
        for per_seed in run["seeds"].values():
            assert len(per_seed["episode_returns"]) == budget["steps"] // 200
            assert len(per_seed["greedy_returns"]) == budget["eval_episodes"]
            assert np.isfinite(per_seed["greedy_returns"]).all()


def test_notebook_09_draws_the_results_it_precomputes_with_the_same_settings():
    source = (nr.ROOT / "notebooks" / "src" / "09_debugging.md").read_text(encoding="utf-8")
    assert "09_bug_costs.json" in source
    # the notebook's shared settings are the script's
    assert re.search(rf"NOISE_SIGMA = {nr.NOISE_SIGMA}\b", source)
    assert f'preset("{nr.PRESET}"' in source
    parameters = source.split("```python parameters", 1)[1].split("```", 1)[0]  # the default budget's live runs
    for name in ("learning_starts", "eval_episodes"):
        assert re.search(rf"^{name.upper()} = {nr.BUDGETS['default'][name]}\b", parameters, re.M), name


# ---- notebook 10: the reference's SAC over five seeds -----------------------------------------------------------


def test_run_10_on_a_tiny_budget_gives_curves_with_alpha_and_entropy_finals_and_policy_maps():
    name = "10_sac_pendulum"
    results = nr.run_10("ci", names=[name], echo=lambda line: None)
    run = results["runs"][name]
    settings = studies.resolve_entry(nr.RUNS_10[name], "ci")
    assert run["settings"] == settings and run["engine"] == "plain"
    assert sorted(run["curves"], key=int) == sorted(run["finals"], key=int) == [str(s) for s in settings["seeds"]]
    learning_starts = settings["config"]["learning_starts"]
    for seed, curve in run["curves"].items():
        assert set(curve) == set(METRIC_FIELDS) and curve["step"][-1] == settings["steps"]
        learning = [a for step, a in zip(curve["step"], curve["alpha"]) if step > learning_starts]
        assert learning and all(a is not None and 0 < a <= 1.5 for a in learning)  # alpha logged once updates run
        assert all(-20 < h < np.log(2) + 0.05 for h in curve["entropy"] if h is not None)  # at most log 2, roughly
        assert set(run["finals"][seed]) == {"eval_mean", "q0", "g0"}
        maps = run["policy_maps"][seed]
        mean, spread = np.array(maps["mean"]), np.array(maps["std"])
        assert mean.shape == spread.shape == (nr.MAP_N, nr.MAP_N)
        assert np.all(np.abs(mean) <= 2.0) and np.all(spread >= 0) and spread.max() > 0
    json.dumps(results, allow_nan=False)  # JSON-ready, with None where a row lacks a column


def test_the_committed_sac_runs_have_every_setting_and_seed_of_the_default_budget():
    results = json.loads((nr.RESULTS / "10_sac_runs.json").read_text(encoding="utf-8"))
    assert set(results["runs"]) == set(nr.RUNS_10)
    assert results["map"] == {"n": nr.MAP_N, "max_speed": nr.MAP_MAX_SPEED, "samples": nr.MAP_SAMPLES}
    for name, run in results["runs"].items():
        settings = studies.resolve_entry(nr.RUNS_10[name])
        assert run["settings"] == settings, name
        seeds = [str(s) for s in settings["seeds"]]
        assert sorted(run["curves"], key=int) == seeds == sorted(run["finals"], key=int)
        assert ("policy_maps" in run) == (name in nr.MAPPED_10), name
        evaluations = settings["steps"] // settings["config"]["eval_every"]
        for seed, curve in run["curves"].items():
            assert curve["step"][-1] == settings["steps"]
            assert sum(v is not None for v in curve["eval_mean"]) == evaluations
            assert sum(v is not None for v in curve["alpha"]) > 0 and sum(v is not None for v in curve["entropy"]) > 0
            assert np.isfinite(list(run["finals"][seed].values())).all()
            for kind in run.get("policy_maps", {}).get(seed, {}).values():
                assert np.array(kind).shape == (nr.MAP_N, nr.MAP_N)


def test_notebook_10_compares_sac_with_the_settings_of_notebook_08s_ddpg_and_td3():
    """The precomputed SAC runs on Pendulum-v1 differ from notebook 08's reference entries in the algorithm only, and
    the notebook's parameters are the file's."""
    manifest = {entry["name"]: entry for entry in json.loads(studies.MANIFEST.read_text())}
    for reused in ("08_ddpg_pendulum", "08_td3_pendulum"):
        as_sac = {**manifest[reused], "algo": "sac"}
        for budget in studies.BUDGETS:
            assert studies.resolve_entry(as_sac, budget) == studies.resolve_entry(nr.RUNS_10["10_sac_pendulum"], budget)
    source = (nr.ROOT / "notebooks" / "src" / "10_sac.md").read_text(encoding="utf-8")
    assert "10_sac_runs.json" in source
    for reused in ("08_ddpg_pendulum", "08_td3_pendulum", "10_sac_pendulum", "10_sac_pymunk"):
        assert f'"{reused}"' in source, reused
    parameters = source.split("```python parameters", 1)[1].split("```", 1)[0]
    entry = nr.RUNS_10["10_sac_pendulum"]
    expected = {
        "REFERENCE_STEPS": entry["steps"],
        "SEEDS": entry["seeds"],
        **{key.upper(): entry["set"][key] for key in ("learning_starts", "eval_every", "eval_episodes")},
    }
    for name, value in expected.items():
        assert re.search(rf"^{name} = {re.escape(str(value))}(\s|$)", parameters, re.M), name
