"""The training loop's two engines (ddpg_ref/engines.py): the plain one (N autograd DDPGAgents) and the stacked one
(ddpg_ref/stacked.py: N seeds' networks stacked, gradients by hand) give the same runs, and N seeds side by side give
the runs of N single seeds.

The plain engine with N seeds is exactly N single runs, bit for bit. A batched matmul may add its products in
another order than a plain one, so a stacked seed matches its single run to float rounding, not bit for bit; RL
amplifies such differences over time, so runs are compared over a few hundred steps only (by 400 steps the gap has
grown from ~1e-7 to ~1e-5 in the weights; later it can be anything).
"""

import numpy as np
import pytest
import torch

from ddpg_ref import Batch, DDPGAgent, ReplayBuffer, load_agent, preset, train, train_seeds, with_algo
from ddpg_ref.__main__ import main as cli
from ddpg_ref.__main__ import parse_seeds
from ddpg_ref.engines import resolve_engine
from ddpg_ref.stacked import FlatAdam, StackedDDPG, flat_views

TINY = preset(
    "pendulum", hidden=(32, 32), batch_size=32, learning_starts=100, eval_every=100, eval_episodes=2, checkpoint_every=0
)
WEIGHT_ATOL = 1e-4  # what "the same run" means here: the observed gap at 300 steps is about 3e-6
RETURN_RTOL = 1e-4
RETURN_ATOL = 0.05  # on returns of about -1500 (and their std across episodes); the observed gap is about 0.01


def assert_same_weights(a: torch.nn.Module, b: torch.nn.Module, atol: float = WEIGHT_ATOL) -> None:
    for p, q in zip(a.parameters(), b.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=atol)


def assert_same_run(single, stacked) -> None:
    """Same weights (to tolerance), same rows and columns in metrics, same numbers (to tolerance)."""
    assert_same_weights(single.agent.actor, stacked.agent.actor)
    assert_same_weights(single.agent.critic, stacked.agent.critic)
    assert stacked.steps == single.steps and stacked.agent.updates == single.agent.updates
    assert [sorted(r) for r in stacked.metrics] == [sorted(r) for r in single.metrics]
    for r1, r2 in zip(single.metrics, stacked.metrics):
        assert (r1["step"], r1["episode"]) == (r2["step"], r2["episode"])
        for key in r1.keys() - {"step", "episode", "time_s"}:
            tolerance = RETURN_ATOL if key in ("episode_return", "eval_mean", "eval_std") else 1e-5
            assert r2[key] == pytest.approx(r1[key], rel=RETURN_RTOL, abs=tolerance), (key, r1, r2)
    np.testing.assert_allclose(stacked.final_returns, single.final_returns, rtol=RETURN_RTOL)


def test_parse_seeds():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,2,5") == [0, 2, 5]
    assert parse_seeds("0-2,7") == [0, 1, 2, 7]
    assert parse_seeds("3") == [3]
    for bad in ("", "a", "1,1", "3-1", "-2"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_one_flat_adam_over_stacked_tensors_is_n_independent_torch_adams():
    torch.manual_seed(0)
    shapes = [torch.Size([4, 3]), torch.Size([4])]
    singles = [[torch.randn(s, requires_grad=True) for s in shapes] for _ in range(3)]
    single_opts = [torch.optim.Adam(p, lr=1e-2, weight_decay=1e-2) for p in singles]  # the textbook Adam
    flat, grad = torch.empty(3 * 16), torch.zeros(3 * 16)
    views, grad_views = flat_views(flat, 3, shapes), flat_views(grad, 3, shapes)
    for k, view in enumerate(views):
        view.copy_(torch.stack([p[k].detach() for p in singles]))
    flat_opt = FlatAdam(flat, grad, lr=1e-2, weight_decay=1e-2)
    for _ in range(5):
        grads = [[torch.randn_like(t) for t in p] for p in singles]
        for params, g, opt in zip(singles, grads, single_opts):
            for t, gt in zip(params, g):
                t.grad = gt
            opt.step()
        for k, view in enumerate(grad_views):
            view.copy_(torch.stack([g[k] for g in grads]))
        flat_opt.step()
    for i, params in enumerate(singles):
        for k, t in enumerate(params):
            torch.testing.assert_close(views[k][i], t, rtol=1e-6, atol=1e-7)
    assert not torch.equal(views[0][0], views[0][1])  # each seed moved by its own gradients


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_stacked_forward_and_update_match_separate_agents(algo):
    config = with_algo(TINY, algo)
    agents = [DDPGAgent(3, 1, [-2.0], [2.0], config, seed=s) for s in range(3)]
    generators = [torch.Generator().manual_seed(100 + i) for i in range(3)]
    stacked = StackedDDPG([DDPGAgent(3, 1, [-2.0], [2.0], config, seed=s) for s in range(3)], generators)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, 5, 3)).astype(np.float32)
    expected = np.stack([a.act(o) for a, o in zip(agents, obs)])
    np.testing.assert_allclose(stacked.act(obs), expected, rtol=1e-5, atol=1e-6)

    buffers = [ReplayBuffer(100, 3, 1, seed=s) for s in range(3)]
    for buf in buffers:
        for _ in range(64):
            buf.add(rng.normal(size=3), rng.uniform(-2, 2, 1), rng.normal(), rng.normal(size=3), False)
    rng_states = [torch.Generator().manual_seed(100 + i).get_state() for i in range(3)]
    for _ in range(2):  # two updates: TD3 steps its actor on the second only
        batches = [buf.sample(32) for buf in buffers]
        infos = []
        for i, (agent, batch) in enumerate(zip(agents, batches)):
            torch.set_rng_state(rng_states[i])  # TD3's target noise: agent i draws what generators[i] draws
            infos.append(agent.update(batch))
            rng_states[i] = torch.get_rng_state()
        info = stacked.update(Batch(*(torch.stack(f) for f in zip(*batches))))
        for key in info:
            expected = torch.stack([x[key] for x in infos])
            torch.testing.assert_close(info[key], expected, rtol=1e-5, atol=1e-6, equal_nan=True)
    copies = [DDPGAgent(3, 1, [-2.0], [2.0], config, seed=99) for _ in range(3)]
    stacked.write_back(copies)
    for agent, copy in zip(agents, copies):
        for mine, theirs in [(agent.actor, copy.actor), (agent.actor_target, copy.actor_target)] + list(
            zip(agent.critics + agent.critic_targets, copy.critics + copy.critic_targets)
        ):
            assert_same_weights(mine, theirs, atol=1e-6)
        assert copy.updates == agent.updates == 2


def assert_identical_runs(a, b, extra_rows_at: tuple[int, ...] = ()) -> None:
    """Bit for bit: every weight and target, the final returns, and the metrics but the clock. b may hold extra rows
    at the steps extra_rows_at (a resumed run: the first call's final evaluation); the loss means of the row after
    one differ then, as they average over fewer updates, so only returns are compared."""
    for x, y in zip(
        [a.agent.actor, a.agent.actor_target] + a.agent.critics + a.agent.critic_targets,
        [b.agent.actor, b.agent.actor_target] + b.agent.critics + b.agent.critic_targets,
        strict=True,
    ):
        for p, q in zip(x.parameters(), y.parameters(), strict=True):
            assert torch.equal(p, q)
    keys = {"step", "episode", "episode_return", "eval_mean", "eval_std"}
    keys |= set() if extra_rows_at else {"critic_loss", "actor_loss", "mean_q"}
    rows_b = [r for r in b.metrics if r["step"] not in extra_rows_at or "episode_return" in r]
    assert len(b.metrics) - len(rows_b) == len(extra_rows_at)
    assert [{k: v for k, v in r.items() if k in keys} for r in a.metrics] == [
        {k: v for k, v in r.items() if k in keys} for r in rows_b
    ]
    assert a.final_returns == b.final_returns and a.steps == b.steps and a.agent.updates == b.agent.updates


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_the_two_engines_give_the_same_runs(algo):
    config = with_algo(TINY, algo)
    stacked = train_seeds(config, "Pendulum-v1", steps=300, seeds=[1, 2], progress=False, engine="stacked")
    plain = train_seeds(config, "Pendulum-v1", steps=300, seeds=[1, 2], progress=False, engine="plain")
    assert [r.engine for r in stacked + plain] == ["stacked"] * 2 + ["plain"] * 2
    for p, s in zip(plain, stacked):
        assert_same_run(p, s)


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_n_plain_seeds_side_by_side_are_n_single_runs_bit_for_bit(algo):
    config = with_algo(TINY, algo)
    together = train_seeds(config, "Pendulum-v1", steps=250, seeds=[4, 1], progress=False, engine="plain")
    for seed, result in zip([4, 1], together):
        assert_identical_runs(
            train(config, "Pendulum-v1", steps=250, seed=seed, progress=False, engine="plain"), result
        )


def test_one_stacked_seed_equals_the_single_plain_run():
    (stacked,) = train_seeds(TINY, "Pendulum-v1", steps=200, seeds=[5], progress=False, engine="stacked")
    single = train(TINY, "Pendulum-v1", steps=200, seed=5, progress=False, engine="plain")
    assert_same_run(single, stacked)
    assert_same_weights(single.agent.actor, stacked.agent.actor, atol=1e-6)


def test_the_fast_engine_is_the_default_and_a_bad_name_is_refused():
    assert resolve_engine("auto", TINY) == "stacked" == train(TINY, steps=5, progress=False).engine
    assert resolve_engine("plain", with_algo(TINY, "td3")) == "plain"
    with pytest.raises(ValueError, match="unknown engine 'fast'"):
        train(TINY, steps=5, progress=False, engine="fast")


@pytest.mark.parametrize("engine", ["plain", "stacked"])
@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_several_seeds_resume_exactly(tmp_path, engine, algo):
    config = with_algo(TINY.replace(checkpoint_every=100), algo)
    straight = train_seeds(config, "Pendulum-v1", steps=260, seeds=[0, 3], progress=False, engine=engine)
    train_seeds(config, "Pendulum-v1", steps=130, seeds=[0, 3], out_dir=tmp_path, progress=False, engine=engine)
    resumed = train_seeds(config, "Pendulum-v1", steps=260, seeds=[0, 3], out_dir=tmp_path, resume=True,
                          progress=False, engine=engine)  # fmt: skip
    for a, b in zip(straight, resumed):
        assert_identical_runs(a, b, extra_rows_at=(130,))
    assert len((tmp_path / "seed_3" / "metrics.csv").read_text().splitlines()) == 1 + len(resumed[1].metrics)


def test_stacked_seeds_differ_from_each_other():
    results = train_seeds(TINY, "Pendulum-v1", steps=200, seeds=[0, 1, 2], progress=False)
    finals = [tuple(r.final_returns) for r in results]
    assert len(set(finals)) == 3
    first_weights = [next(r.agent.actor.parameters()) for r in results]
    assert not torch.allclose(first_weights[0], first_weights[1])
    assert not torch.allclose(first_weights[1], first_weights[2])


def test_stacked_checkpoint_resumes_as_a_single_run(tmp_path):
    # Each seed's checkpoint holds what train(seed=s) would have saved: weights, Adam moments, buffer, env, RNGs.
    train_seeds(TINY, "Pendulum-v1", steps=250, seeds=[0, 3], out_dir=tmp_path, progress=False)
    agent, meta = load_agent(tmp_path / "seed_3" / "checkpoint.pt")
    assert meta["step"] == 250
    resumed = train(TINY, "Pendulum-v1", steps=300, seed=3, out_dir=tmp_path / "seed_3", resume=True, progress=False)
    straight = train(TINY, "Pendulum-v1", steps=300, seed=3, progress=False)
    assert_same_weights(straight.agent.actor, resumed.agent.actor)
    assert_same_weights(straight.agent.critic_targets[0], resumed.agent.critic_targets[0])
    np.testing.assert_allclose(resumed.final_returns, straight.final_returns, rtol=RETURN_RTOL)


def test_cli_train_seeds(tmp_path, capsys):
    out = tmp_path / "runs"
    args = ["train", "--steps", "200", "--out", str(out), "--no-progress"]
    args += ["--set", "learning_starts=100", "--set", "eval_every=100", "--set", "eval_episodes=2"]
    args += ["--set", "hidden=16,16", "--set", "batch_size=16"]
    assert cli(args + ["--seeds", "0,2"]) == 0
    assert (out / "learning_curve.png").stat().st_size > 1000
    for s in (0, 2):
        assert {"metrics.csv", "checkpoint.pt"} <= {p.name for p in (out / f"seed_{s}").iterdir()}
    printed = capsys.readouterr().out
    assert "seed 2: Final evaluation" in printed and "Mean over 2 seeds" in printed and "stacked engine" in printed
    assert cli(args[:1] + ["--steps", "300"] + args[3:] + ["--seeds", "0,2", "--resume", "--engine", "stacked"]) == 0
    assert "300 steps x 2 seed(s)" in capsys.readouterr().out
    assert cli(args + ["--seeds", "0-1", "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    assert cli(args + ["--seeds", "1,1"]) == 2
    with pytest.raises(SystemExit):
        cli(args + ["--seeds", "0-1", "--seed", "3"])
