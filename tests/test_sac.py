"""ddpg_ref/sac.py: SAC's math against torch.distributions and by hand, its update, and SAC on the one training loop."""

import math

import numpy as np
import pytest
import torch
from torch.distributions import Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

from ddpg_ref import load_agent, preset, train, train_seeds, with_algo
from ddpg_ref.__main__ import main as cli
from ddpg_ref.buffer import Batch
from ddpg_ref.engines import resolve_engine
from ddpg_ref.sac import (
    GaussianActor,
    SACAgent,
    sac_actor_loss,
    soft_td_target,
    squashed_log_prob,
    temperature_loss,
)

TINY = preset("pendulum", "sac", hidden=(32, 32), batch_size=32, learning_starts=100, eval_every=100,
              eval_episodes=2, checkpoint_every=0)  # fmt: skip


def test_squashed_log_prob_is_torch_distributions_tanh_normal():
    g = torch.Generator().manual_seed(0)
    mean, log_std = torch.randn(64, 2, generator=g), torch.randn(64, 2, generator=g).clamp(-2, 1)
    u = mean + log_std.exp() * torch.randn(64, 2, generator=g) * 3  # far into tanh's flat tails too
    tanh = TanhTransform(cache_size=1)  # the cache hands log_prob the exact u back (atanh of +-1 cannot)
    want = TransformedDistribution(Normal(mean, log_std.exp()), [tanh]).log_prob(tanh(u)).sum(-1)
    got = squashed_log_prob(u, mean, log_std)
    assert got.shape == (64,)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-4)
    assert torch.isfinite(squashed_log_prob(torch.full((1, 1), 30.0), torch.zeros(1, 1), torch.zeros(1, 1))).all()
    # Without the tanh correction the number is the Gaussian's alone, which is smaller wherever u is not 0.
    gaussian = Normal(mean, log_std.exp()).log_prob(u).sum(-1)
    assert (got > gaussian).all()


def test_soft_target_and_losses_by_hand():
    r, d = torch.tensor([1.0, -2.0]), torch.tensor([0.0, 1.0])
    next_q, next_logp = torch.tensor([10.0, 10.0]), torch.tensor([-1.0, 3.0])
    y = soft_td_target(r, d, next_q, next_logp, gamma=0.9, alpha=0.5)
    torch.testing.assert_close(y, torch.tensor([1.0 + 0.9 * (10.0 + 0.5), -2.0]))
    with pytest.raises(ValueError, match=r"\(B, B\)"):
        soft_td_target(r, d, next_q.unsqueeze(-1), next_logp, 0.9, 0.5)
    q, logp = torch.tensor([2.0, 4.0]), torch.tensor([-1.0, 1.0])
    assert float(sac_actor_loss(q, logp, 0.5)) == pytest.approx(((0.5 * -1 - 2) + (0.5 * 1 - 4)) / 2)
    # The temperature: entropy -log pi below the target (log pi too high) -> the loss falls as log_alpha rises.
    log_alpha = torch.tensor(0.0, requires_grad=True)
    temperature_loss(log_alpha, torch.tensor([1.5, 2.5]), target_entropy=-1.0).backward()
    assert log_alpha.grad < 0  # gradient descent raises alpha
    log_alpha.grad = None
    temperature_loss(log_alpha, torch.tensor([-3.0, -2.0]), target_entropy=-1.0).backward()
    assert log_alpha.grad > 0  # entropy above the target: alpha falls


def test_actor_sample_is_reparameterised_and_inside_the_bounds():
    actor = GaussianActor(3, 2, [-1.0, 0.0], [3.0, 2.0], hidden=(16,))
    obs = torch.randn(256, 3)
    actions, logp = actor.sample(obs, torch.Generator().manual_seed(1))
    assert actions.shape == (256, 2) and logp.shape == (256,)
    assert (actions[:, 0] >= -1).all() and (actions[:, 0] <= 3).all() and (actions[:, 1] >= 0).all()
    actions.sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())
    same = actor.sample(obs, torch.Generator().manual_seed(1))[0]
    torch.testing.assert_close(same, actions.detach())
    mean_action = actor(obs)
    assert not torch.allclose(mean_action, actions.detach())  # the mean action is not a sample


def test_one_update_moves_the_critics_actor_temperature_and_only_the_target_critics():
    agent = SACAgent(3, 1, [-2.0], [2.0], TINY, seed=0)
    nets = [("actor", agent.actor), ("critic", agent.critics[1]), ("target", agent.critic_targets[0])]
    before = {name: [p.detach().clone() for p in net.parameters()] for name, net in nets}
    g = torch.Generator().manual_seed(0)
    batch = Batch(torch.randn(32, 3, generator=g), torch.rand(32, 1, generator=g) * 4 - 2, torch.randn(32, generator=g),
                  torch.randn(32, 3, generator=g), torch.zeros(32))  # fmt: skip
    info = agent.update(batch)
    assert set(info) == {"critic_loss", "actor_loss", "mean_q", "alpha", "entropy"}
    assert all(torch.isfinite(v) for v in info.values()) and float(info["alpha"]) == pytest.approx(1.0)
    assert agent.alpha != 1.0 and agent.updates == 1
    for name, net in nets:
        moved = max(float((p - q).abs().max()) for p, q in zip(net.parameters(), before[name]))
        assert moved > 0, name
    # The targets move by tau of the gap only: target' - target = tau * (critic' - target).
    for t, b, c in zip(agent.critic_targets[0].parameters(), before["target"], agent.critics[0].parameters()):
        torch.testing.assert_close(t - b, TINY.tau * (c - b), rtol=1e-4, atol=1e-7)


def test_sac_runs_on_the_one_loop_with_the_plain_engine_and_resumes_exactly(tmp_path):
    assert resolve_engine("auto", TINY) == "plain"
    with pytest.raises(ValueError, match="stacked engine does not implement sac"):
        train(TINY, steps=5, progress=False, engine="stacked")
    straight = train_seeds(TINY, steps=260, seeds=[0, 2], progress=False)
    train_seeds(TINY, steps=130, seeds=[0, 2], out_dir=tmp_path, progress=False)
    resumed = train_seeds(TINY, steps=260, seeds=[0, 2], out_dir=tmp_path, resume=True, progress=False)
    for a, b in zip(straight, resumed):
        for p, q in zip(a.agent.actor.parameters(), b.agent.actor.parameters()):
            assert torch.equal(p, q)
        assert a.agent.alpha == b.agent.alpha and a.final_returns == b.final_returns
    rows = [r for r in straight[0].metrics if not math.isnan(r.get("alpha", math.nan))]
    assert rows and all(0 < r["alpha"] < 2 and np.isfinite(r["entropy"]) for r in rows)
    agent, meta = load_agent(tmp_path / "seed_2" / "checkpoint.pt")
    assert isinstance(agent, SACAgent) and meta["step"] == 260 and agent.act(np.zeros(3)).shape == (1,)
    # A single seed is the same run as that seed side by side with another (each has its own torch generator).
    alone = train(TINY, steps=260, seed=2, progress=False)
    assert alone.final_returns == straight[1].final_returns


def test_cli_trains_sac(tmp_path, capsys):
    out = tmp_path / "sac"
    args = ["train", "--algo", "sac", "--steps", "150", "--out", str(out), "--no-progress", "--set", "hidden=16,16",
            "--set", "learning_starts=100", "--set", "eval_episodes=2", "--set", "batch_size=16"]  # fmt: skip
    assert cli(args) == 0
    assert "plain engine" in capsys.readouterr().out and (out / "learning_curve.png").is_file()


def test_with_algo_turns_sac_on_and_off():
    sac = with_algo(preset("pendulum"), "sac")
    assert sac.algo == "sac" and sac.twin_critics and sac.max_entropy and sac.target_policy_noise == 0
    assert with_algo(sac, "ddpg").algo == "ddpg" and with_algo(sac, "td3").algo == "td3"
    with pytest.raises(ValueError, match="target_policy_noise must be 0 with max_entropy"):
        sac.replace(target_policy_noise=0.2)
