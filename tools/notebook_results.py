"""Precompute the results a notebook draws but cannot afford to compute at its default budget.

    python -m tools.notebook_results 09                 notebook 09's bug costs -> notebooks/results/09_bug_costs.json
    python -m tools.notebook_results 09 --budget ci     the same on a tiny budget (a smoke test), into --out
    python -m tools.notebook_results 09 --out PATH      write elsewhere
    python -m tools.notebook_results 10                 notebook 10's SAC runs -> notebooks/results/10_sac_runs.json

Notebook 09 measures what each bug of exercise 9's listing costs by training on the listing's pieces, on the fixed
pieces, and on the fixed pieces with one bug put back, over 5 seeds. Twenty-five runs of 6000 steps take about a
quarter of an hour of one core (38 minutes on a busy 2-core machine), too long for a notebook: this script does them
once, with the ANSWER KEY's pieces (solutions/ex09_debugging.py, in solutions/ex07_ddpg.py's training loop, exactly
as the notebook wires the student's), and writes their per-seed curves and final returns into a JSON file that the
repository commits and the student bundle ships. The notebook draws that file and runs the student's own pieces live
on a smaller budget.

The JSON holds: "settings" (what every run shares), "runs" {name: {"pieces": {...}, "seeds": {seed: {"episode_returns":
[...], "greedy_returns": [...], "seconds": s}}}}, "torch", "python", "seconds" (in all), "created".

Notebook 10 compares DDPG, TD3 and SAC over 5 seeds. The reference's SAC trains on the plain engine only (about 5 ms
per env step), so its five seeds on Pendulum-v1 and on the Pymunk pendulum take several minutes: this script trains
them with ddpg_ref.train.train_seeds, with the settings of notebook 08's reference entries and algo "sac" (RUNS_10),
and writes, per run, "settings" (as ddpg_ref.studies.resolve_entry gives them), "engine", "seconds", "curves" {seed:
{metrics.csv column: [...], null where a row lacks it}}, "finals" {seed: {"eval_mean", "q0", "g0"}} and, for
the runs of MAPPED_10, "policy_maps" {seed: {"mean", "std"}: n x n lists}; with "map" (the grid), "torch", "python",
"seconds", "created".
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "notebooks" / "results"

# Notebook 09's settings: its parameters cell must say the same (it checks them against the file's "settings").
BUDGETS = {
    "default": {"steps": 6000, "learning_starts": 1000, "seeds": [0, 1, 2, 3, 4], "eval_episodes": 10},
    "ci": {"steps": 300, "learning_starts": 150, "seeds": [0, 1], "eval_episodes": 2},
}
NOISE_SIGMA = 0.1  # sigma of the listing's OU noise and of its fix (normalised units: times the half range)
PRESET = "pendulum"
# Each setting: which piece comes from the listing ("buggy") and which from the fix; the rest are the fixed ones.
PIECES = ("buffer", "actor", "critic", "noise", "flag", "update")
SETTINGS_09 = {
    "the listing as written": dict.fromkeys(PIECES, "buggy"),
    "all seven fixed": dict.fromkeys(PIECES, "fixed"),
    "fixed, but the listing's actor": {**dict.fromkeys(PIECES, "fixed"), "actor": "buggy"},
    "fixed, but the listing's noise": {**dict.fromkeys(PIECES, "fixed"), "noise": "buggy"},
    "fixed, but the listing's flag": {**dict.fromkeys(PIECES, "fixed"), "flag": "buggy"},
}


class StoredFlag(gym.Wrapper):
    """Pendulum-v1 whose `terminated` is done_flag(terminated, truncated): the flag a piece would store."""

    def __init__(self, env, done_flag):
        super().__init__(env)
        self.done_flag = done_flag

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, bool(self.done_flag(terminated, truncated)), truncated, info


class Flat(nn.Module):
    """A critic seen through the course's contract: Q of shape (B,)."""

    def __init__(self, critic):
        super().__init__()
        self.critic = critic

    def forward(self, obs, action):
        return self.critic(obs, action).reshape(-1)


def run_09(budget: str = "default", settings: dict | None = None, echo=print) -> dict:
    """Train every setting of notebook 09 once per seed with the answer key's pieces; the JSON-ready results."""
    from ddpg_ref import preset
    from solutions import ex04_target_networks, ex07_ddpg
    from solutions import ex09_debugging as ex

    torch.set_num_threads(1)
    b = BUDGETS[budget]
    config = preset(PRESET, learning_starts=b["learning_starts"])
    low, high = np.array([-2.0], dtype=np.float32), np.array([2.0], dtype=np.float32)
    for name, flag in (("buggy", ex.buggy_done_flag), ("fixed", ex.fixed_done_flag)):
        env_id = f"notebook_results/{name}-flag-Pendulum-v1"
        if env_id not in gym.registry:
            gym.register(env_id, lambda flag=flag: StoredFlag(gym.make("Pendulum-v1"), flag))

    def listing_update(agent, batch, config):
        """The listing's critic update, then ddpg_update with its critic step frozen (the actor and the targets)."""
        ex.buggy_critic_update(agent.critic, agent.critic_target, agent.actor_target, agent.critic_optimizer, batch,
                               config.gamma)
        rest = dataclasses.replace(agent, critic=Flat(agent.critic), critic_target=Flat(agent.critic_target),
                                   critic_optimizer=torch.optim.SGD(agent.critic.parameters(), lr=0.0))
        return ex07_ddpg.ddpg_update(rest, batch, config.gamma, config.tau)

    make = {
        "buffer": {"buggy": lambda seed: ex.BuggyReplayBuffer(config.buffer_size, seed=seed),
                   "fixed": lambda seed: ex.FixedReplayBuffer(config.buffer_size, 3, 1, seed=seed)},
        "actor": {"buggy": ex.BuggyActor, "fixed": ex.FixedActor},
        "critic": {"buggy": ex.BuggyCritic, "fixed": ex.FixedCritic},
        "noise": {"buggy": ex.BuggyOUNoise, "fixed": ex.FixedOUNoise},
        "update": {"buggy": listing_update, "fixed": None},  # None: ddpg_update of the answer key's ex07
    }

    def run(pieces: dict, seed: int) -> dict:
        start = time.perf_counter()
        torch.manual_seed(seed)
        nets = (make["actor"][pieces["actor"]](3, 1, low, high, hidden=config.hidden),
                make["critic"][pieces["critic"]](3, 1, hidden=config.hidden))
        rates = (config.actor_lr, config.critic_lr)  # the listing has no weight decay
        agent = ex07_ddpg.Agent(*nets, *map(ex04_target_networks.make_target, nets),
                                *(torch.optim.Adam(net.parameters(), lr) for net, lr in zip(nets, rates)), low, high)
        out = ex07_ddpg.train(config, env_id=f"notebook_results/{pieces['flag']}-flag-Pendulum-v1", steps=b["steps"],
                              seed=seed, noise=make["noise"][pieces["noise"]](1, sigma=NOISE_SIGMA, seed=seed),
                              agent=agent, update=make["update"][pieces["update"]],
                              buffer=make["buffer"][pieces["buffer"]](seed))
        greedy = ex07_ddpg.evaluate(out.agent, episodes=b["eval_episodes"])
        return {"episode_returns": [float(r) for r in out.episode_returns],
                "greedy_returns": [float(r) for r in greedy], "seconds": round(time.perf_counter() - start, 1)}

    start = time.perf_counter()
    runs = {}
    for name, pieces in (settings or SETTINGS_09).items():
        runs[name] = {"pieces": pieces, "seeds": {}}
        for seed in b["seeds"]:
            runs[name]["seeds"][str(seed)] = result = run(pieces, seed)
            echo(f"{name:<34} seed {seed}: greedy {np.mean(result['greedy_returns']):8.1f} "
                 f"({result['seconds']:.0f} s)")
    return {
        "notebook": "09_debugging",
        "what": "training runs of exercise 9's pieces (the answer key's) in the answer key's ex07 train()",
        "settings": {"preset": PRESET, "env": "Pendulum-v1", "noise": "OU", "noise_sigma": NOISE_SIGMA,
                     "hidden": list(config.hidden), "gamma": config.gamma, "tau": config.tau,
                     "batch_size": config.batch_size, "episode_length": 200, **b},
        "runs": runs,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "seconds": round(time.perf_counter() - start, 1),
        "created": time.strftime("%Y-%m-%d", time.gmtime()),
    }


# ----- notebook 10: SAC over five seeds -------------------------------------------------------------------------------
# The reference's SAC (ddpg_ref/sac.py) runs on the plain engine only, at about 5 ms per env step: five seeds of
# 10,000 steps take about five minutes, too long for the notebook. Each run is described like an entry of
# notebooks/reference_runs.json (resolved by ddpg_ref.studies.resolve_entry, so the notebook can compare its settings
# with notebook 08's DDPG and TD3 entries), trained by ddpg_ref.train.train_seeds, measured at the end as
# ddpg_ref.studies.seed_runs measures (ddpg_ref.train.start_values), and each seed's final policy is mapped over the
# pendulum's states.
LOGGING_10 = {"learning_starts": 1000, "eval_every": 1000, "eval_episodes": 10, "checkpoint_every": 0}
CI_10 = {"steps": 400, "seeds": [0, 1], "set": {"learning_starts": 200, "eval_every": 200, "eval_episodes": 2}}
RUNS_10 = {  # notebook 08's entries 08_ddpg_pendulum and 08_td3_pendulum with algo sac, and on the Pymunk pendulum
    "10_sac_pendulum": {
        "env": "Pendulum-v1",
        "steps": 10000,
        "seeds": [0, 1, 2, 3, 4],
        "preset": "pendulum",
        "algo": "sac",
        "set": LOGGING_10,
        "ci": CI_10,
    },
    "10_sac_pymunk": {
        "env": "ddpg_ref/PymunkPendulum-v0",
        "steps": 10000,
        "seeds": [0, 1, 2, 3, 4],
        "preset": "pendulum",
        "algo": "sac",
        "set": LOGGING_10,
        "ci": CI_10,
    },
}
MAP_N, MAP_MAX_SPEED, MAP_SAMPLES = 31, 8.0, 256  # the policy maps: n x n states, |θdot| <= 8, samples per state
MAPPED_10 = ("10_sac_pendulum",)  # the runs whose final policies are mapped (the notebook draws these)


def policy_map(actor, n: int = MAP_N, max_speed: float = MAP_MAX_SPEED, samples: int = MAP_SAMPLES) -> dict:
    """The tanh-Gaussian policy over the states (θ, θdot) of an n x n grid (rows follow θdot, columns θ, as
    ddpg_ref.plots draws them): its mean action c tanh(m(s)) + b and the standard deviation of its sampled actions
    a = c tanh(m(s) + σ(s) ξ) + b, ξ ~ N(0, 1), in N·m; each an n x n list, rounded to 2 decimals."""
    theta, theta_dot = np.linspace(-np.pi, np.pi, n), np.linspace(-max_speed, max_speed, n)
    th, td = np.meshgrid(theta, theta_dot)
    obs = torch.as_tensor(np.stack([np.cos(th), np.sin(th), td], axis=-1).reshape(-1, 3), dtype=torch.float32)
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        mean, log_std = actor.distribution(obs)  # (n*n, 1) each
        xi = torch.randn((samples, *mean.shape), generator=generator)
        actions = actor.action_scale * torch.tanh(mean + log_std.exp() * xi) + actor.action_bias  # (K, n*n, 1)
        mean_action = actor(obs)
    return {
        "mean": np.round(mean_action[:, 0].reshape(n, n).double().numpy(), 2).tolist(),
        "std": np.round(actions[..., 0].std(dim=0).reshape(n, n).double().numpy(), 2).tolist(),
    }


def _listed(values: np.ndarray) -> list:
    """A metrics column as JSON has it: NaN (a row without that column) becomes None."""
    return [None if np.isnan(v) else float(v) for v in values]


def run_10(budget: str = "default", names: list[str] | None = None, echo=print) -> dict:
    """Train the reference's SAC, five seeds per setting of RUNS_10 (the CI budget: its "ci" block); JSON-ready."""
    from ddpg_ref.config import DDPGConfig
    from ddpg_ref.metrics import rows_to_columns
    from ddpg_ref.studies import resolve_entry
    from ddpg_ref.train import start_values, train_seeds

    torch.set_num_threads(1)
    start = time.perf_counter()
    runs = {}
    for name in names or RUNS_10:
        settings = resolve_entry(RUNS_10[name], budget)
        config = DDPGConfig.from_dict(settings["config"])
        began = time.perf_counter()
        results = train_seeds(
            config,
            env_id=settings["env"],
            steps=settings["steps"],
            seeds=settings["seeds"],
            progress=False,
            env_kwargs=settings["env_kwargs"],
        )
        seconds = round(time.perf_counter() - began, 1)
        runs[name] = {
            "settings": settings,
            "engine": results[0].engine,
            "seconds": seconds,
            "curves": {
                str(seed): {k: _listed(v) for k, v in rows_to_columns(r.metrics).items()}
                for seed, r in zip(settings["seeds"], results)
            },
            "finals": {
                str(seed): start_values(r.agent, settings["env"], config.eval_episodes, settings["env_kwargs"])
                for seed, r in zip(settings["seeds"], results)
            },
        }
        if name in MAPPED_10:
            runs[name]["policy_maps"] = {
                str(seed): policy_map(r.agent.actor) for seed, r in zip(settings["seeds"], results)
            }
        finals = [runs[name]["finals"][str(s)]["eval_mean"] for s in settings["seeds"]]
        echo(
            f"{name:<16} {len(settings['seeds'])} seeds x {settings['steps']} steps in {seconds:.0f} s: "
            f"final greedy returns {np.round(finals).astype(int).tolist()}"
        )
    return {
        "notebook": "10_sac",
        "what": "the reference's SAC (ddpg_ref.train.train_seeds) over five seeds, with the final policy's maps",
        "map": {"n": MAP_N, "max_speed": MAP_MAX_SPEED, "samples": MAP_SAMPLES},
        "runs": runs,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "seconds": round(time.perf_counter() - start, 1),
        "created": time.strftime("%Y-%m-%d", time.gmtime()),
    }


NOTEBOOKS = {"09": ("09_bug_costs.json", run_09), "10": ("10_sac_runs.json", run_10)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebook", choices=sorted(NOTEBOOKS), help="the notebook whose results to compute")
    parser.add_argument("--budget", choices=sorted(BUDGETS), default="default")
    parser.add_argument("--out", type=Path, help="the JSON file to write (default: notebooks/results/<name>)")
    args = parser.parse_args(argv)
    filename, compute = NOTEBOOKS[args.notebook]
    out = args.out or RESULTS / filename
    if args.budget != "default" and args.out is None:
        parser.error("only the default budget is written into notebooks/results/: name a file with --out")
    results = compute(args.budget, echo=lambda line: print(line, flush=True))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {out} ({results['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
