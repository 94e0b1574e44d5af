"""The agent, train(), checkpoints and the CLI: behaviour on small runs."""

import csv
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import torch

from ddpg_ref import CheckpointError, DDPGAgent, ReplayBuffer, evaluate, load_agent, preset, train, with_algo
from ddpg_ref.__main__ import main as cli

TINY = preset(
    "pendulum", hidden=(32, 32), batch_size=32, learning_starts=100, eval_every=200, eval_episodes=2, checkpoint_every=0
)


def agent_and_batch(config, seed=0):
    agent = DDPGAgent(3, 1, [-2.0], [2.0], config, seed=seed)
    buf = ReplayBuffer(100, 3, 1, seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(64):
        buf.add(rng.normal(size=3), rng.uniform(-2, 2, 1), rng.normal(), rng.normal(size=3), False)
    return agent, buf.sample(32)


def params(module):
    return [p.detach().clone() for p in module.parameters()]


def test_update_moves_online_nets_and_targets_only_by_tau():
    agent, batch = agent_and_batch(TINY.replace(tau=0.1))
    actor0, critic0, target0 = params(agent.actor), params(agent.critic), params(agent.critic_targets[0])
    info = agent.update(batch)
    assert set(info) == {"critic_loss", "actor_loss", "mean_q"} and info["critic_loss"] > 0
    assert any(not torch.equal(a, b) for a, b in zip(actor0, params(agent.actor)))
    assert any(not torch.equal(a, b) for a, b in zip(critic0, params(agent.critic)))
    # target <- 0.1 * new online + 0.9 * old target; no gradient ever reaches the target.
    for t, t0, c in zip(agent.critic_targets[0].parameters(), target0, agent.critic.parameters()):
        torch.testing.assert_close(t, 0.1 * c + 0.9 * t0)
        assert t.grad is None


def test_td3_delays_the_actor_and_uses_two_critics():
    agent, batch = agent_and_batch(with_algo(TINY, "td3"))
    assert len(agent.critics) == 2 and agent.config.algo == "td3"
    actor0 = params(agent.actor)
    first = agent.update(batch)
    assert torch.isnan(first["actor_loss"])
    assert all(torch.equal(a, b) for a, b in zip(actor0, params(agent.actor)))  # no actor step yet
    second = agent.update(batch)
    assert not torch.isnan(second["actor_loss"])
    assert any(not torch.equal(a, b) for a, b in zip(actor0, params(agent.actor)))


def test_act_stays_inside_bounds_with_noise():
    agent = DDPGAgent(3, 1, [-2.0], [2.0], TINY.replace(noise_sigma=5.0), seed=0)
    actions = np.stack([agent.act(np.zeros(3), explore=True) for _ in range(200)])
    assert actions.shape == (200, 1) and actions.min() >= -2 and actions.max() <= 2
    assert (np.abs(actions) == 2).mean() > 0.5  # big noise saturates at the bounds
    assert agent.act(np.zeros((4, 3))).shape == (4, 1)
    with pytest.raises(ValueError, match="act expects obs"):
        agent.act(np.zeros(5))


def test_same_seed_same_numbers_and_other_seed_differs():
    runs = [train(TINY, "Pendulum-v1", steps=600, seed=s, progress=False) for s in (3, 3, 4)]
    assert runs[0].metrics == [{**r, "time_s": runs[0].metrics[i]["time_s"]} for i, r in enumerate(runs[1].metrics)]
    for a, b in zip(runs[0].agent.actor.parameters(), runs[1].agent.actor.parameters()):
        assert torch.equal(a, b)
    assert runs[0].final_returns == runs[1].final_returns != runs[2].final_returns


def test_resume_is_exact(tmp_path):
    config = TINY.replace(checkpoint_every=300)
    straight = train(config, "Pendulum-v1", steps=700, seed=1, out_dir=tmp_path / "a", progress=False)
    train(config, "Pendulum-v1", steps=300, seed=1, out_dir=tmp_path / "b", progress=False)  # mid-episode stop
    resumed = train(config, "Pendulum-v1", steps=700, seed=1, out_dir=tmp_path / "b", resume=True, progress=False)
    assert resumed.final_returns == straight.final_returns
    for a, b in zip(straight.agent.critic.parameters(), resumed.agent.critic.parameters()):
        assert torch.equal(a, b)
    # The 300-step run ended with a final evaluation at step 300, a row the straight run has not. That row also
    # closes the window the next row's mean losses are taken over, so losses are compared from step 600 on.
    rows = [r for r in resumed.metrics if r["step"] != 300]
    keep = ("step", "episode", "episode_return", "eval_mean", "eval_std")
    assert [{k: r.get(k) for k in keep} for r in rows] == [{k: r.get(k) for k in keep} for r in straight.metrics]
    assert [{**r, "time_s": 0} for r in rows if r["step"] >= 600] == [
        {**r, "time_s": 0} for r in straight.metrics if r["step"] >= 600
    ]
    with open(tmp_path / "b" / "metrics.csv") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [r["step"] for r in resumed.metrics]


def test_checkpoint_errors_are_clear(tmp_path):
    train(TINY, "Pendulum-v1", steps=200, seed=0, out_dir=tmp_path, progress=False)
    agent, meta = load_agent(tmp_path / "checkpoint.pt")
    assert meta["env_id"] == "Pendulum-v1" and len(evaluate(agent, "Pendulum-v1", episodes=2)) == 2
    with pytest.raises(CheckpointError, match="different config"):
        train(TINY.replace(batch_size=16), "Pendulum-v1", steps=300, out_dir=tmp_path, resume=True, progress=False)
    with pytest.raises(CheckpointError, match="was trained on Pendulum-v1"):
        train(TINY, "ddpg_ref/PymunkPendulum-v0", steps=300, out_dir=tmp_path, resume=True, progress=False)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes((tmp_path / "checkpoint.pt").read_bytes()[:500])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_agent(corrupt)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="not a ddpg_ref checkpoint"):
        load_agent(other)
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(TINY, "Pendulum-v1", steps=300, out_dir=tmp_path / "empty", resume=True, progress=False)


def test_a_version_1_checkpoint_is_still_read_and_resumed_exactly(tmp_path):
    from ddpg_ref import checkpoint

    train(TINY, "Pendulum-v1", steps=200, seed=0, out_dir=tmp_path, progress=False, engine="plain")
    payload = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    loop = {key: payload.pop(key) for key in ("step", "episode", "episode_return", "elapsed")}
    torch.save(payload | {"version": 1, "loop": loop}, tmp_path / "checkpoint.pt")  # as the first format wrote it
    assert checkpoint.load(tmp_path / "checkpoint.pt").step == 200
    resumed = train(TINY, "Pendulum-v1", steps=300, seed=0, out_dir=tmp_path, resume=True, progress=False,
                    engine="plain")  # fmt: skip
    straight = train(TINY, "Pendulum-v1", steps=300, seed=0, progress=False, engine="plain")
    assert resumed.final_returns == straight.final_returns
    torch.save(payload | {"version": 7}, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="version 7"):
        load_agent(tmp_path / "future.pt")


class ConstantRewardEnv(gym.Env):
    """Reward 1 at every step, a constant observation, and no terminal state: the true Q is 1 / (1 - gamma)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, truncation_is_terminal: bool = False):
        self.truncation_is_terminal, self.t = truncation_is_terminal, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        # The bug under test: reporting the time limit (20 steps) as a terminal state.
        terminated = self.truncation_is_terminal and self.t >= 20
        return np.zeros(1, np.float32), 1.0, terminated, False, {}


gym.register("ddpg_ref_test/ConstantReward-v0", entry_point=ConstantRewardEnv, max_episode_steps=20)


@pytest.mark.slow
@pytest.mark.parametrize("bug", [False, True])
def test_infinite_horizon_q_needs_truncation_bootstrapped(bug):
    config = preset(
        "pendulum",
        hidden=(32, 32),
        gamma=0.9,
        tau=0.05,
        batch_size=64,
        learning_starts=100,
        eval_every=0,
        eval_episodes=1,
        checkpoint_every=0,
    )
    result = train(
        config,
        "ddpg_ref_test/ConstantReward-v0",
        steps=2500,
        seed=0,
        progress=False,
        env_kwargs={"truncation_is_terminal": bug},
    )
    with torch.no_grad():
        s0 = torch.zeros(1, 1)
        q0 = result.agent.critic(s0, result.agent.actor(s0)).item()
    if bug:  # averaged over the 20 positions in an episode the learned value is about 6, far from 10
        assert q0 < 8.0
    else:
        assert q0 == pytest.approx(1 / (1 - 0.9), rel=0.1)


@pytest.mark.slow
def test_learns_pendulum_clearly_better_than_random():
    result = train(preset("pendulum"), "Pendulum-v1", steps=5000, seed=0, progress=False)
    assert result.final_mean > -600  # random torque scores about -1220; a solved swing-up about -150


def test_cli_train_evaluate_plot(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli(
        [
            "train",
            "--steps",
            "300",
            "--out",
            str(out),
            "--no-progress",
            "--set",
            "learning_starts=100",
            "--set",
            "eval_every=150",
            "--set",
            "eval_episodes=2",
            "--set",
            "hidden=16,16",
            "--algo",
            "td3",
        ]
    )
    assert code == 0
    assert {"metrics.csv", "checkpoint.pt", "learning_curve.png"} <= {p.name for p in out.iterdir()}
    assert "Final evaluation" in capsys.readouterr().out
    assert (
        cli(["evaluate", str(out / "checkpoint.pt"), "--episodes", "2", "--json", "--gif", str(tmp_path / "a.gif")])
        == 0
    )
    assert '"episodes": 2' in capsys.readouterr().out and (tmp_path / "a.gif").stat().st_size > 1000
    assert cli(["plot", str(out), str(out), "--out", str(tmp_path / "both.png")]) == 0
    assert (tmp_path / "both.png").exists()


def test_cli_bad_input_gives_one_clear_line(tmp_path, capsys):
    assert cli(["train", "--steps", "10", "--out", str(tmp_path), "--set", "batch_sise=3"]) == 2
    assert "unknown DDPGConfig field(s) ['batch_sise']" in capsys.readouterr().err
    assert cli(["train", "--steps", "10", "--out", str(tmp_path), "--env", "CartPole-v1"]) == 2
    assert "continuous (Box)" in capsys.readouterr().err
    assert cli(["evaluate", str(tmp_path / "missing.pt")]) == 2
    with pytest.raises(SystemExit):
        cli(["train", "--preset", "nope"])


def test_unknown_preset_and_invalid_values_list_the_valid_ones():
    with pytest.raises(ValueError, match="valid presets: pendulum, paper, article"):
        preset("fast")
    with pytest.raises(ValueError, match="gamma must be in"):
        preset("pendulum", gamma=1.5)
    with pytest.raises(ValueError, match="noise must be one of"):
        preset("pendulum", noise="pink")


def test_cli_trains_mountain_car(tmp_path):
    assert (
        cli(
            [
                "train",
                "--env",
                "MountainCarContinuous-v0",
                "--steps",
                "250",
                "--out",
                str(tmp_path),
                "--no-progress",
                "--set",
                "learning_starts=100",
                "--set",
                "eval_every=0",
                "--set",
                "eval_episodes=1",
                "--set",
                "hidden=16,16",
            ]
        )
        == 0
    )


def test_ctrl_c_saves_checkpoint_and_metrics(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ddpg_ref",
            "train",
            "--steps",
            "200000",
            "--out",
            str(out),
            "--no-progress",
            "--set",
            "eval_every=400",
            "--set",
            "eval_episodes=2",
            "--set",
            "checkpoint_every=0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    deadline = time.time() + 60
    while time.time() < deadline:  # wait until training has logged a few rows
        if (out / "metrics.csv").exists() and len((out / "metrics.csv").read_text().splitlines()) >= 4:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, output
    assert "Interrupted at step" in output and "--resume" in output
    agent, meta = load_agent(out / "checkpoint.pt")
    rows = list(csv.DictReader((out / "metrics.csv").read_text().splitlines()))
    assert meta["step"] >= int(rows[-1]["step"]) >= 400


@pytest.mark.parametrize("engine", ["plain", "stacked"])
def test_nan_action_stops_training_with_a_clear_error(tmp_path, monkeypatch, engine):
    from ddpg_ref.stacked import StackedDDPG

    monkeypatch.setattr(DDPGAgent, "act", lambda self, obs, explore=False: np.full(1, np.nan, np.float32))
    nan_actions = lambda self, obs, explore=False: np.full((*obs.shape[:2], 1), np.nan, np.float32)  # noqa: E731
    monkeypatch.setattr(StackedDDPG, "act", nan_actions)
    with pytest.raises(ValueError, match="non-finite action"):
        train(TINY, "Pendulum-v1", steps=300, seed=0, out_dir=tmp_path, progress=False, engine=engine)
    assert (tmp_path / "metrics.csv").exists()
