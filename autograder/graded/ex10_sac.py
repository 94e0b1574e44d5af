"""Exercise 10: SAC, compared with ddpg_ref.sac (and its log-probability with torch.distributions).

squashed_log_prob is checked against torch.distributions' TransformedDistribution(Normal, TanhTransform), also
where tanh rounds to +-1; GaussianActor.sample against the reference's sample from the same generator state, and by
its gradient (the reparameterisation). The losses and the soft target are checked on small tensors, each against the
classic mistakes. The update runs on the grader's probe networks (a tanh-Gaussian probe policy whose sample comes
from torch.distributions, so the update test does not depend on the student's sample) against ddpg_ref.sac's
sac_update with the same torch seed before each update; a wrong update is matched against the reference's update
with each classic mistake injected (computed in reference()), and told which one reproduces its numbers.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from autograder import checks as C
from autograder.graded.ex07_ddpg import FIELDS, as_batch
from autograder.probes import ProbeCritic, loaded, probe_weights
from autograder.registry import graded
from ddpg_ref.config import DDPGConfig, with_algo

EX = "ex10"
CONFIG = with_algo(
    DDPGConfig(
        hidden=(32, 32),
        actor_lr=1e-3,
        critic_lr=2e-3,
        gamma=0.95,
        tau=0.05,
        batch_size=16,
        init_alpha=0.5,
        alpha_lr=1e-2,
        device="cpu",
    ),
    "sac",
)
NETS = ("actor", "critic_1", "critic_2", "critic_target_1", "critic_target_2")
TRACKED = (*NETS, "log_alpha")
LOOP = with_algo(DDPGConfig(hidden=(16, 16), batch_size=32, buffer_size=1000, learning_starts=100, device="cpu"), "sac")
LOOP_STEPS = 130
SAMPLE_LOW, SAMPLE_HIGH = [-1.0, 0.0], [3.0, 2.0]  # two action dimensions, asymmetric bounds: scales 2 and 1
GLOBAL_SEED, SAMPLE_SEED = 123, 7
INFO_KEYS = ("critic_loss", "actor_loss", "alpha", "entropy")


class ProbeBody(nn.Module):
    """What a GaussianActor's net does (obs -> the mean and the log std side by side), the grader's own: one tanh
    hidden layer."""

    def __init__(self, obs_dim: int = 3, out_dim: int = 2, hidden: int = 16):
        super().__init__()
        self.inp = nn.Linear(obs_dim, hidden)
        self.out = nn.Linear(hidden, out_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.out(torch.tanh(self.inp(obs)))


class ProbeGaussianActor(nn.Module):
    """The grader's tanh-Gaussian policy with the exercise's interface (distribution, forward, sample), handed to the
    student's sac_update: its sample draws one torch.randn shaped like the mean (as the reference's does) and takes
    the squashed log-probability from torch.distributions."""

    def __init__(self, obs_dim: int = 3, act_dim: int = 1, low=(-2.0,), high=(2.0,), hidden: int = 16):
        super().__init__()
        low_t = torch.as_tensor(np.asarray(low, dtype=np.float32)).reshape(act_dim)
        high_t = torch.as_tensor(np.asarray(high, dtype=np.float32)).reshape(act_dim)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.body = ProbeBody(obs_dim, 2 * act_dim, hidden)
        self.register_buffer("action_scale", (high_t - low_t) / 2)
        self.register_buffer("action_bias", (high_t + low_t) / 2)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        centre, spread = self.body(obs).chunk(2, dim=-1)
        return centre, spread.clamp(-20.0, 2.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        centre, _ = self.distribution(obs)
        return self.action_bias + self.action_scale * torch.tanh(centre)

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None):
        centre, spread = self.distribution(obs)
        noise = torch.randn(centre.shape, generator=generator)
        squash = TanhTransform(cache_size=1)
        law = TransformedDistribution(Normal(centre, spread.exp(), validate_args=False), [squash], validate_args=False)
        unit = squash(torch.addcmul(centre, spread.exp(), noise))
        return self.action_bias + self.action_scale * unit, law.log_prob(unit).sum(dim=-1)


def torch_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) from torch.distributions (TanhTransform's cache hands it u back exactly): (B, A) -> (B,)."""
    squash = TanhTransform(cache_size=1)
    law = TransformedDistribution(Normal(mean, log_std.exp()), [squash])
    return law.log_prob(squash(u)).sum(dim=-1)


def _draws(shape: tuple, seed: int, scale: float = 1.0) -> torch.Tensor:
    return torch.randn(shape, generator=torch.Generator().manual_seed(seed)) * scale


def _gaussian_inputs(batch: int = 64, act_dim: int = 2, seed: int = 0) -> tuple:
    """u, mean, log_std (batch, act_dim): means around 0, log stds in [-1.5, 0.5], u a draw of N(mean, std^2)."""
    g = torch.Generator().manual_seed(seed)
    mean = torch.randn(batch, act_dim, generator=g)
    log_std = torch.rand(batch, act_dim, generator=g) * 2.0 - 1.5
    u = mean + log_std.exp() * torch.randn(batch, act_dim, generator=g)
    return u, mean, log_std


def _obs(n: int = 64, seed: int = 11) -> torch.Tensor:
    return _draws((n, 3), seed)


def _grads(value, net: nn.Module) -> list[np.ndarray] | None:
    """d sum(value) / d net's parameters, as arrays (zeros where unused); None if value carries no gradient."""
    if not isinstance(value, torch.Tensor) or not value.requires_grad:
        return None
    params = list(net.parameters())
    grads = torch.autograd.grad(value.sum(), params, retain_graph=True, allow_unused=True)
    return [
        np.zeros(tuple(p.shape), dtype=np.float32) if g is None else g.numpy().copy() for p, g in zip(params, grads)
    ]


# ---- the log-probability of the squashed action ----------------------------------------------------------------------


@graded(
    EX,
    2,
    "squashed_log_prob matches torch.distributions' TransformedDistribution(Normal, TanhTransform)",
    hint="The action is tanh(u), not u: tanh squeezes the Gaussian's mass towards +-1, so the density of tanh(u) "
    "is the Gaussian density of u divided by tanh's slope 1 - tanh(u)^2 there (the change of variables). "
    "In logs that is a correction subtracted per dimension; the dimensions are independent, so the log-"
    "probabilities add up.",
    code_hint="Per dimension: the Gaussian log-density of u (with its -log sigma and -log(2 pi)/2 terms) minus "
    "log(1 - tanh(u)^2); then one sum over the last dimension, giving (B,).",
)
class test_squashed_log_prob_matches_torch:
    def reference():
        u, mean, log_std = _gaussian_inputs()
        gaussian = Normal(mean, log_std.exp()).log_prob(u)
        correction = torch.log1p(-(torch.tanh(u.double()) ** 2)).float()
        one = _gaussian_inputs(1, 2, seed=3)
        return None, {
            "log_prob": torch_log_prob(u, mean, log_std),
            "one": torch_log_prob(*one),
            "no_correction": gaussian.sum(-1),
            "plus_correction": (gaussian + correction).sum(-1),
            "at_mean": (gaussian - torch.log1p(-(torch.tanh(mean) ** 2))).sum(-1),
            "no_log_std": (gaussian + log_std - correction).sum(-1),
            "per_dimension": gaussian - correction,
        }

    def run(m, given):
        return {
            "batch": C.seen(m.squashed_log_prob(*_gaussian_inputs())),
            "one": C.seen(m.squashed_log_prob(*_gaussian_inputs(1, 2, seed=3))),
        }

    def judge(got, given, expected):
        mine = got["batch"]
        if C.close(mine, expected["per_dimension"], atol=1e-4):
            C.fail(
                "squashed_log_prob returned one log-probability per action dimension, shape (64, 2): the "
                "dimensions are independent, so the log-probability of the action is their SUM, shape (B,)"
            )
        C.expect_tensor(mine, "squashed_log_prob on u, mean, log_std of shape (64, 2)", shape=(64,))
        if C.close(mine, expected["no_correction"], atol=1e-4):
            C.fail(
                "squashed_log_prob returned the Gaussian log-density of u alone: the tanh correction is missing "
                "(the action is tanh(u), whose density is that of u divided by 1 - tanh(u)^2); without it the "
                "entropy is overstated near the bounds"
            )
        if C.close(mine, expected["plus_correction"], atol=1e-4):
            C.fail(
                "squashed_log_prob ADDS log(1 - tanh(u)^2): the tanh correction has the wrong sign (tanh piles "
                "the density up where it is flat, so log pi(tanh(u)) is the Gaussian's minus that log)"
            )
        if C.close(mine, expected["at_mean"], atol=1e-4):
            C.fail("squashed_log_prob takes the tanh correction at the mean: it belongs at the sample u itself")
        if C.close(mine, expected["no_log_std"], atol=1e-4):
            C.fail("squashed_log_prob leaves out the -log sigma term of the Gaussian log-density")
        C.expect_close(
            mine, expected["log_prob"], "squashed_log_prob(u, mean, log_std), against torch.distributions", atol=1e-4
        )
        C.expect_tensor(got["one"], "squashed_log_prob on a batch of one, (1, 2) inputs", shape=(1,))
        C.expect_close(got["one"], expected["one"], "squashed_log_prob on a batch of one", atol=1e-4)


TAIL_U = [[-15.0, 12.0], [9.5, -30.0], [25.0, 0.5]]


@graded(
    EX,
    1,
    "squashed_log_prob stays finite and exact where tanh(u) rounds to +-1 (|u| of 9 to 30)",
    hint="In float32 tanh(u) is exactly +-1 once |u| passes about 9, so 1 - tanh(u)^2 is 0 and its log is -inf; "
    "a small epsilon inside the log keeps it finite but caps the correction at log(epsilon), far from the "
    "true value. log(1 - tanh(u)^2) has a form that never computes tanh at all.",
    code_hint="Rewrite 1 - tanh(u)^2 = 4 e^(-2u) / (1 + e^(-2u))^2 and take its log term by term: softplus(x) = "
    "log(1 + e^x) is computed stably by torch.nn.functional.softplus.",
)
class test_squashed_log_prob_tails:
    def reference():
        u = torch.tensor(TAIL_U)
        mean, log_std = u - 0.3, torch.zeros_like(u)
        return None, torch_log_prob(u, mean, log_std)

    def run(m, given):
        u = torch.tensor(TAIL_U)
        return C.seen(m.squashed_log_prob(u, u - 0.3, torch.zeros_like(u)))

    def judge(got, given, expected):
        C.expect_tensor(got, "squashed_log_prob on (3, 2) inputs", shape=(3,))
        values = C.to_numpy(got)
        if not np.all(np.isfinite(values)):
            C.fail(
                f"squashed_log_prob at u = {TAIL_U} gave {C.fmt(got)}: log(1 - tanh(u)^2) is log(0) = -inf where "
                "tanh(u) rounds to +-1, so the correction must be computed without forming 1 - tanh(u)^2"
            )
        diff = np.abs(values - C.to_numpy(expected))
        if diff.max() > 1e-3:
            C.fail(
                f"squashed_log_prob at u = {TAIL_U} gave {C.fmt(got)}, finite but not the log-probability "
                f"{C.fmt(expected)} (off by up to {diff.max():.3g}): an epsilon added inside the log caps the "
                "correction; use a form of log(1 - tanh(u)^2) that stays exact for large |u|"
            )


# ---- the reparameterised sample --------------------------------------------------------------------------------------


@graded(
    EX,
    2,
    "GaussianActor.sample is reparameterised: the reference's sample for the same generator, with its gradient",
    hint="SAC's actor learns by differentiating Q(s, a) - alpha log pi(a|s) THROUGH the sampled action: the "
    "sample must be a differentiable function of m(s) and sigma(s) and of noise drawn independently of "
    "them (the reparameterisation trick). torch.distributions' sample() gives values without that "
    "gradient.",
    code_hint="Draw the standard normal noise in one torch.randn call shaped like the mean, from the generator "
    "argument; build u from mean, std and the noise; squash and scale it; the log-probability comes "
    "from your squashed_log_prob at u.",
)
class test_sample_reparameterised:
    def reference():
        from ddpg_ref.sac import GaussianActor

        weights = probe_weights(ProbeBody(3, 4), 21, std=0.4)

        def ref_actor():
            actor = GaussianActor(3, 2, SAMPLE_LOW, SAMPLE_HIGH, hidden=(4,))
            actor.net = loaded(ProbeBody(3, 4), weights)
            return actor

        actor = ref_actor()
        actions, log_prob = actor.sample(_obs(), torch.Generator().manual_seed(SAMPLE_SEED))
        expected = {
            "actions": actions.detach(),
            "log_prob": log_prob.detach(),
            "a_grads": _grads(actions, actor.net),
            "lp_grads": _grads(log_prob, actor.net),
        }
        torch.manual_seed(GLOBAL_SEED)
        expected["global"] = actor.sample(_obs())[0].detach()
        with torch.no_grad():
            mean, log_std = actor.distribution(_obs())
            eps = torch.randn(mean.shape, generator=torch.Generator().manual_seed(SAMPLE_SEED))
            expected["no_scale"] = torch.tanh(mean + log_std.exp() * eps)
            expected["log_std_as_std"] = actor.action_scale * torch.tanh(mean + log_std * eps) + actor.action_bias
            expected["variance"] = actor.action_scale * torch.tanh(mean + (2 * log_std).exp() * eps) + actor.action_bias
        return {"weights": weights}, expected

    def run(m, given):
        body = loaded(ProbeBody(3, 4), given["weights"])
        actor = m.GaussianActor(3, 2, SAMPLE_LOW, SAMPLE_HIGH, hidden=(4,), net=body)
        torch.manual_seed(GLOBAL_SEED)
        out = actor.sample(_obs(), generator=torch.Generator().manual_seed(SAMPLE_SEED))
        if not isinstance(out, tuple | list) or len(out) != 2:
            C.fail(f"GaussianActor.sample returned {C.describe(C.seen(out))}; return (actions, log_prob)")
        actions, log_prob = out
        again = actor.sample(_obs(), generator=torch.Generator().manual_seed(SAMPLE_SEED))[0]
        return {
            "actions": C.seen(actions),
            "log_prob": C.seen(log_prob),
            "again": C.seen(again),
            "a_grads": _grads(actions, body),
            "lp_grads": _grads(log_prob, body),
        }

    def judge(got, given, expected):
        C.expect_tensor(got["actions"], "the actions of GaussianActor.sample on obs (64, 3), act_dim 2", shape=(64, 2))
        C.expect_tensor(got["log_prob"], "the log_prob of GaussianActor.sample on obs (64, 3)", shape=(64,))
        if got["a_grads"] is None or all(not np.any(g) for g in got["a_grads"]):
            C.fail(
                "the sampled actions carry no gradient back to the actor's mean and log std: a sample drawn "
                "without reparameterisation (torch.distributions' sample(), or a detached u) leaves the actor's "
                "loss nothing to differentiate through the action; reparameterise: u from m, sigma and "
                "independent N(0, 1) noise"
            )
        mine = got["actions"]
        if not C.close(mine, expected["actions"]):
            if C.close(mine, expected["global"]):
                C.fail(
                    "GaussianActor.sample drew its noise from torch's global generator although a generator was "
                    "passed: draw from the generator argument (when it is None, torch.randn uses the global one)"
                )
            if not C.close(mine, got["again"]):
                C.fail(
                    "GaussianActor.sample gave two different samples for two generators in the same state: draw "
                    "all of the noise from the generator argument"
                )
            if C.close(mine, expected["no_scale"]):
                C.fail(
                    "GaussianActor.sample returned tanh(u) in [-1, 1]: the action must be scaled and shifted to "
                    f"the bounds {SAMPLE_LOW} to {SAMPLE_HIGH}, like forward()'s mean action"
                )
            if C.close(mine, expected["log_std_as_std"]):
                C.fail("GaussianActor.sample used the log std as the std: sigma = exp(log_std)")
            if C.close(mine, expected["variance"]):
                C.fail(
                    "GaussianActor.sample scaled the noise by exp(2 log_std), the variance: the noise is scaled by "
                    "the std sigma = exp(log_std)"
                )
            C.expect_close(
                mine,
                expected["actions"],
                "GaussianActor.sample's actions for the same generator state "
                "(if the statistics are right, compare how your noise is drawn: one torch.randn call "
                "shaped like the mean, from the generator)",
                atol=1e-5,
            )
        C.expect_close(
            got["log_prob"],
            expected["log_prob"],
            "GaussianActor.sample's log_prob (your squashed_log_prob "
            "at the sample's u, with the mean and log std of the distribution)",
            atol=1e-4,
        )
        worst = C.max_diff(got["a_grads"], expected["a_grads"])
        if worst > 1e-4:
            C.fail(
                f"the gradient of the sampled actions with respect to the actor's parameters differs from the "
                f"reference's by up to {worst:.3g}: does all of u (the mean AND the std times the noise) stay in "
                "the autograd graph?"
            )
        if got["lp_grads"] is None or C.max_diff(got["lp_grads"], expected["lp_grads"]) > 1e-4:
            C.fail(
                "the gradient of log_prob with respect to the actor's parameters differs from the reference's: "
                "log pi must depend on the parameters through u as well as through the mean and log std"
            )


# ---- the soft TD target ----------------------------------------------------------------------------------------------

GAMMA, ALPHA = 0.9, 0.2
MASK = (0, 1, 0, 0, 1, 0)


def _target_inputs(mask=MASK, n: int = 6, seed: int = 5) -> tuple:
    g = torch.Generator().manual_seed(seed)
    reward = torch.randn(n, generator=g)
    next_q = (torch.randn(n, generator=g) * 4).requires_grad_(True)
    next_log_prob = (torch.randn(n, generator=g) * 2).requires_grad_(True)
    return reward, torch.tensor(mask, dtype=torch.float32)[:n], next_q, next_log_prob


@graded(
    EX,
    2,
    "soft_td_target = r + gamma (1 - terminated) (Q' - alpha log pi(a'|s'))",
    hint="The soft value of s' is what the critics say about (s', a') plus the entropy bonus -alpha log pi(a'|s') "
    "of the sampled next action: an unlikely a' (small log pi) earns a larger bonus. A terminal s' has no "
    "future at all, neither value nor entropy.",
    code_hint="The bracket (Q' minus alpha times the log-probability) is what the mask and gamma multiply; alpha "
    "may arrive as a float or as a 0-dimensional tensor.",
)
class test_soft_td_target_matches_reference:
    def reference():
        from ddpg_ref.sac import soft_td_target

        r, d, q, lp = _target_inputs()
        keep = 1 - d
        with torch.no_grad():
            return None, {
                "y": soft_td_target(r, d, q, lp, GAMMA, ALPHA),
                "plus": r + GAMMA * keep * (q + ALPHA * lp),
                "no_alpha": r + GAMMA * keep * (q - lp),
                "no_entropy": r + GAMMA * keep * q,
                "unmasked_entropy": r + GAMMA * (keep * q - ALPHA * lp),
                "undiscounted_entropy": r + keep * (GAMMA * q - ALPHA * lp),
                "inverted": r + GAMMA * d * (q - ALPHA * lp),
            }

    def run(m, given):
        return {
            "float": C.seen(m.soft_td_target(*_target_inputs(), GAMMA, ALPHA)),
            "tensor": C.seen(m.soft_td_target(*_target_inputs(), GAMMA, torch.tensor(ALPHA))),
        }

    def judge(got, given, expected):
        mine = got["float"]
        C.expect_tensor(mine, "soft_td_target on (6,) inputs", shape=(6,))
        what = f"soft_td_target with gamma = {GAMMA}, alpha = {ALPHA}, terminated = {list(MASK)}"
        if C.close(mine, expected["plus"]):
            C.fail(
                f"{what}: the entropy term has the wrong sign: the target adds -alpha log pi(a'|s'), the entropy "
                "bonus (an unlikely next action is worth more), not +alpha log pi"
            )
        if C.close(mine, expected["no_entropy"]):
            C.fail(
                f"{what} returned DDPG's target r + gamma (1 - d) Q': the entropy term -alpha log pi(a'|s') is missing"
            )
        if C.close(mine, expected["no_alpha"]):
            C.fail(f"{what}: the log-probability is not multiplied by alpha")
        if C.close(mine, expected["unmasked_entropy"]):
            C.fail(
                f"{what}: the entropy term is not masked where terminated = 1: a terminal s' has neither value nor "
                "entropy"
            )
        if C.close(mine, expected["undiscounted_entropy"]):
            C.fail(f"{what}: the entropy term is not discounted: it belongs to s', one step ahead, like Q'")
        if C.close(mine, expected["inverted"]):
            C.fail(f"{what}: the mask is inverted: bootstrap where terminated = 0, not where it is 1")
        C.expect_close(mine, expected["y"], what, atol=1e-5)
        C.expect_close(got["tensor"], expected["y"], f"{what} given as a 0-dimensional tensor", atol=1e-5)


@graded(
    EX,
    1,
    "the soft TD target carries no gradient (it is detached)",
    hint="The target is a fixed label for the critics' regression: no gradient of the critics' loss may flow "
    "through it into the target critics or into the actor that sampled a'.",
    code_hint="next_q and next_log_prob arrive with requires_grad=True here: does what you return still belong to "
    "their autograd graph?",
)
class test_soft_td_target_no_gradient:
    def run(m, given):
        return C.seen(m.soft_td_target(*_target_inputs(), GAMMA, ALPHA))

    def judge(got, given, expected):
        if got.kind == "tensor" and got.requires_grad:
            C.fail(
                "the soft TD target still requires grad (next_q and next_log_prob did): the critics' loss would "
                "send gradient through the target into the target critics and the actor"
            )
        C.expect_tensor(got, "soft_td_target on (6,) inputs", shape=(6,))


# ---- the losses ------------------------------------------------------------------------------------------------------


def _pair(n: int = 6, seed: int = 8) -> tuple:
    """Two critics' values that disagree both ways, a target or log-probabilities: (n,) each."""
    g = torch.Generator().manual_seed(seed)
    return tuple((torch.randn(n, generator=g) * 2).requires_grad_(True) for _ in range(3))


@graded(
    EX,
    1,
    "sac_critic_loss is the sum of both critics' mean squared errors against y",
    hint="Both critics regress onto the same target y, each with its own mean squared error; one optimiser "
    "steps both on the sum, as in TD3.",
    code_hint="Your ex06 critic_loss once per critic, added.",
)
class test_sac_critic_loss:
    def reference():
        q1, q2, y = (t.detach() for t in _pair())

        def mse(q: torch.Tensor) -> torch.Tensor:
            return ((q - y) ** 2).mean()

        return None, {
            "loss": mse(q1) + mse(q2),
            "mean": (mse(q1) + mse(q2)) / 2,
            "q1": mse(q1),
            "min": ((torch.min(q1, q2) - y) ** 2).mean(),
            "avg_q": (((q1 + q2) / 2 - y) ** 2).mean(),
        }

    def run(m, given):
        return C.seen(m.sac_critic_loss(*_pair()))

    def judge(got, given, expected):
        C.expect_tensor(got, "sac_critic_loss on (6,) inputs", shape=())
        if C.close(got, expected["mean"]):
            C.fail("sac_critic_loss is the mean of the two critics' losses: it is their sum")
        if C.close(got, expected["q1"]):
            C.fail("sac_critic_loss holds only the first critic's error: both critics learn, on the sum")
        if C.close(got, expected["min"]) or C.close(got, expected["avg_q"]):
            C.fail(
                "sac_critic_loss regressed a combination of the two critics onto y: each critic is regressed on "
                "its own (the minimum belongs in the target, not in the loss)"
            )
        C.expect_close(got, expected["loss"], "sac_critic_loss(q1, q2, y)", atol=1e-5)


ACTOR_ALPHA = 0.3


@graded(
    EX,
    2,
    "sac_actor_loss = mean(alpha log pi - min(Q1, Q2)), with gradient into both Q's and log pi",
    hint="The actor climbs the pessimistic value of its sample, min(Q1, Q2) (the actor could exploit one critic's "
    "errors as easily as the target could), and pays alpha log pi for being certain: minimising the loss "
    "trades value against entropy.",
    code_hint="One elementwise minimum of the two critics' values, subtracted from alpha times the log-"
    "probabilities, averaged; nothing detached.",
)
class test_sac_actor_loss:
    def reference():
        q1, q2, lp = (t.detach() for t in _pair(seed=9))
        assert (q1 > q2).any() and (q2 > q1).any(), "the critics must disagree both ways"
        low = torch.min(q1, q2)
        return None, {
            "loss": (ACTOR_ALPHA * lp - low).mean(),
            "q1": (ACTOR_ALPHA * lp - q1).mean(),
            "max": (ACTOR_ALPHA * lp - torch.max(q1, q2)).mean(),
            "mean": (ACTOR_ALPHA * lp - (q1 + q2) / 2).mean(),
            "sign": -(ACTOR_ALPHA * lp - low).mean(),
            "entropy_sign": (-ACTOR_ALPHA * lp - low).mean(),
            "no_alpha": (lp - low).mean(),
            "grad_lp": np.full(6, ACTOR_ALPHA / 6, dtype=np.float32),
            "grad_q1": (-(q1 <= q2).float() / 6).numpy(),
            "grad_q2": (-(q2 < q1).float() / 6).numpy(),
        }

    def run(m, given):
        q1, q2, lp = _pair(seed=9)
        loss = m.sac_actor_loss(q1, q2, lp, ACTOR_ALPHA)
        out = {"loss": C.seen(loss)}
        if isinstance(loss, torch.Tensor) and loss.requires_grad and loss.ndim == 0:
            loss.backward()
        out["grads"] = [None if t.grad is None else t.grad.numpy().copy() for t in (q1, q2, lp)]
        return out

    def judge(got, given, expected):
        mine = got["loss"]
        C.expect_tensor(mine, "sac_actor_loss on (6,) inputs", shape=())
        what = f"sac_actor_loss with alpha = {ACTOR_ALPHA}"
        if C.close(mine, expected["q1"]):
            C.fail(
                f"{what} used the first critic only: the actor climbs min(Q1, Q2), the smaller of the two critics' "
                "values, as the target does"
            )
        if C.close(mine, expected["max"]) or C.close(mine, expected["mean"]):
            C.fail(f"{what} used the maximum or the mean of the two critics: the actor climbs min(Q1, Q2)")
        if C.close(mine, expected["sign"]):
            C.fail(f"{what}: the loss has the wrong sign: minimising it must RAISE Q and LOWER log pi")
        if C.close(mine, expected["entropy_sign"]):
            C.fail(f"{what}: the entropy term has the wrong sign: the loss is alpha log pi - Q (certainty costs)")
        if C.close(mine, expected["no_alpha"]):
            C.fail(f"{what}: log pi is not multiplied by alpha")
        C.expect_close(mine, expected["loss"], what, atol=1e-5)
        q1_grad, q2_grad, lp_grad = got["grads"]
        if lp_grad is None:
            C.fail(
                f"{what}: no gradient reached log_prob: the actor learns its entropy through log pi, so it must "
                "not be detached here"
            )
        if q1_grad is None or q2_grad is None:
            C.fail(
                f"{what}: no gradient reached {'q1_pi' if q1_grad is None else 'q2_pi'}: the actor learns through "
                "the critics' values of its sample"
            )
        C.expect_close(lp_grad, expected["grad_lp"], f"d {what} / d log_prob", atol=1e-6)
        C.expect_close(
            q1_grad + q2_grad, expected["grad_q1"] + expected["grad_q2"], f"d {what} / d (q1_pi, q2_pi)", atol=1e-6
        )


TARGET_ENTROPY = -1.0
LOG_ALPHA = math.log(0.5)


@graded(
    EX,
    2,
    "temperature_loss = -mean(log_alpha (log pi + target_entropy)), log pi held constant",
    hint="alpha must rise when the policy is more certain than the target allows (entropy -log pi below "
    "target_entropy) and fall when it is less: the loss's gradient in log_alpha is the entropy gap. The "
    "log-probabilities only measure the policy here; the temperature's step must not move the actor.",
    code_hint="log_alpha (not alpha) times the gap (log_prob + target_entropy), with log_prob cut from the graph, "
    "averaged and negated.",
)
class test_temperature_loss:
    def reference():
        lp = _pair(seed=12)[2].detach()
        log_alpha = torch.tensor(LOG_ALPHA)
        return None, {
            "loss": -(log_alpha * (lp + TARGET_ENTROPY)).mean(),
            "grad": -(lp + TARGET_ENTROPY).mean(),
            "flipped": (log_alpha * (lp + TARGET_ENTROPY)).mean(),
            "alpha": -(log_alpha.exp() * (lp + TARGET_ENTROPY)).mean(),
            "no_target": -(log_alpha * lp).mean(),
            "minus_target": -(log_alpha * (lp - TARGET_ENTROPY)).mean(),
        }

    def run(m, given):
        lp = _pair(seed=12)[2]
        log_alpha = torch.tensor(LOG_ALPHA, requires_grad=True)
        loss = m.temperature_loss(log_alpha, lp, TARGET_ENTROPY)
        out = {"loss": C.seen(loss), "log_prob_grad": None, "log_alpha_grad": None}
        if isinstance(loss, torch.Tensor) and loss.requires_grad and loss.ndim == 0:
            loss.backward()
            out["log_prob_grad"] = None if lp.grad is None else C.seen(lp.grad)
            out["log_alpha_grad"] = None if log_alpha.grad is None else C.seen(log_alpha.grad)
        return out

    def judge(got, given, expected):
        mine = got["loss"]
        C.expect_tensor(mine, "temperature_loss on log_prob (6,)", shape=())
        what = f"temperature_loss with log_alpha = log(0.5), target_entropy = {TARGET_ENTROPY}"
        if C.close(mine, expected["flipped"]):
            C.fail(
                f"{what}: the sign is flipped: with it alpha would FALL while the policy is too certain, and the "
                "entropy would collapse; the loss is -mean(log_alpha (log pi + target_entropy))"
            )
        if C.close(mine, expected["alpha"]):
            C.fail(
                f"{what} multiplies alpha = exp(log_alpha): this course's loss (like Stable-Baselines3's) "
                "multiplies log_alpha itself"
            )
        if C.close(mine, expected["no_target"]):
            C.fail(f"{what}: target_entropy is missing from the gap log pi + target_entropy")
        if C.close(mine, expected["minus_target"]):
            C.fail(
                f"{what}: target_entropy has the wrong sign in the gap: log pi + target_entropy is -(entropy - target)"
            )
        C.expect_close(mine, expected["loss"], what, atol=1e-5)
        if got["log_prob_grad"] is not None and np.any(C.to_numpy(got["log_prob_grad"])):
            C.fail(
                f"{what}: backward() sent gradient into log_prob: the log-probabilities are not detached, so the "
                "temperature's step would reach the actor (and fail once the actor's backward has freed the graph)"
            )
        if got["log_alpha_grad"] is None:
            C.fail(f"{what}: backward() left no gradient on log_alpha")
        C.expect_close(got["log_alpha_grad"], expected["grad"], f"d {what} / d log_alpha", atol=1e-5)


# ---- the agent -------------------------------------------------------------------------------------------------------


@graded(
    EX,
    1,
    "make_sac_agent builds the actor, two independent critics and their targets, log_alpha and three optimisers",
    hint="SAC keeps TD3's two critics (independent initial weights, frozen target copies, one optimiser for "
    "both) but no target actor; the temperature is learnt as log_alpha, a scalar with its own optimiser, "
    "so that alpha = exp(log_alpha) stays positive.",
    code_hint="A GaussianActor, two ex03 Critics and make_target for each critic; log_alpha a scalar tensor "
    "created with requires_grad=True at log(config.init_alpha); Adam for the actor, for both critics "
    "together and for [log_alpha], each with its config learning rate.",
)
class test_make_sac_agent:
    def run(m, given):
        config = CONFIG.replace(critic_weight_decay=0.01, init_alpha=0.3, alpha_lr=3e-3)
        agent = m.make_sac_agent(3, 2, SAMPLE_LOW, SAMPLE_HIGH, config, seed=0)
        again = m.make_sac_agent(3, 2, SAMPLE_LOW, SAMPLE_HIGH, config, seed=0)
        out = {
            "critics_same": agent.critic_1 is agent.critic_2,
            "critics_diff": C.max_diff(C.params(agent.critic_1), C.params(agent.critic_2)),
            "targets": {},
        }
        for net, target in (("critic_1", "critic_target_1"), ("critic_2", "critic_target_2")):
            a, b = getattr(agent, net), getattr(agent, target)
            out["targets"][target] = [
                net,
                a is b or C.max_diff(C.params(a), C.params(b)) > 0 or any(p.requires_grad for p in b.parameters()),
            ]

        def held(optimizer) -> set[int]:
            return {id(p) for g in optimizer.param_groups for p in g["params"]}

        def settings(optimizer, key: str) -> list[float]:
            return [float(g.get(key, 0.0)) for g in optimizer.param_groups]

        both = {id(p) for c in (agent.critic_1, agent.critic_2) for p in c.parameters()}
        out["critic_opt"] = [
            held(agent.critic_optimizer) == both,
            settings(agent.critic_optimizer, "lr"),
            settings(agent.critic_optimizer, "weight_decay"),
        ]
        out["actor_opt"] = [
            held(agent.actor_optimizer) == {id(p) for p in agent.actor.parameters()},
            settings(agent.actor_optimizer, "lr"),
        ]
        out["alpha_opt"] = [held(agent.alpha_optimizer) == {id(agent.log_alpha)}, settings(agent.alpha_optimizer, "lr")]
        out["log_alpha"] = C.seen(agent.log_alpha)
        out["is_leaf"] = isinstance(agent.log_alpha, torch.Tensor) and agent.log_alpha.is_leaf
        with torch.no_grad():
            mean, log_std = agent.actor.distribution(_obs(5))
            out["distribution"] = [C.seen(mean), C.seen(log_std)]
        out["same_seed"] = max(
            C.max_diff(C.params(getattr(agent, n)), C.params(getattr(again, n)))
            for n in ("actor", "critic_1", "critic_2")
        )
        out["bounds"] = [C.seen(agent.action_low), C.seen(agent.action_high)]
        return out

    def judge(got, given, expected):
        if got["critics_same"] or got["critics_diff"] == 0:
            C.fail(
                "critic_1 and critic_2 are the same network (or start with the same weights): build two Critics, "
                "so that their errors differ and the minimum helps"
            )
        for target, (net, wrong) in got["targets"].items():
            if wrong:
                C.fail(f"agent.{target} must be a frozen copy of agent.{net} (make_target)")
        ok, lrs, decay = got["critic_opt"]
        if not ok:
            C.fail("critic_optimizer should hold exactly the parameters of both critics")
        if any(abs(x - CONFIG.critic_lr) > 1e-12 for x in lrs) or any(abs(d - 0.01) > 1e-12 for d in decay):
            C.fail(
                f"critic_optimizer has lr {lrs[0]} and weight_decay {decay[0]}; expected config.critic_lr = "
                f"{CONFIG.critic_lr} and config.critic_weight_decay = 0.01"
            )
        ok, lrs = got["actor_opt"]
        if not ok or any(abs(x - CONFIG.actor_lr) > 1e-12 for x in lrs):
            C.fail(
                f"actor_optimizer should hold exactly the actor's parameters, with lr config.actor_lr = "
                f"{CONFIG.actor_lr} (got lr {lrs[0] if lrs else None})"
            )
        log_alpha = got["log_alpha"]
        if log_alpha.kind != "tensor" or log_alpha.shape != () or not log_alpha.requires_grad or not got["is_leaf"]:
            C.fail(
                f"agent.log_alpha is {C.describe(log_alpha)}"
                f"{'' if log_alpha.kind != 'tensor' else f' with requires_grad={log_alpha.requires_grad}'}: it "
                "must be a 0-dimensional tensor created with requires_grad=True (a leaf an optimiser can move)"
            )
        if abs(C.number(log_alpha, "agent.log_alpha") - math.log(0.3)) > 1e-6:
            C.fail(
                f"with config.init_alpha = 0.3, agent.log_alpha starts at {C.fmt(log_alpha)}; expected log(0.3) = "
                f"{math.log(0.3):.6g} (alpha = exp(log_alpha) starts at init_alpha)"
            )
        ok, lrs = got["alpha_opt"]
        if not ok or any(abs(x - 3e-3) > 1e-12 for x in lrs):
            C.fail("alpha_optimizer should hold exactly agent.log_alpha, with lr config.alpha_lr = 0.003")
        for value, which in zip(got["distribution"], ("mean", "log std")):
            C.expect_tensor(value, f"the {which} of agent.actor.distribution(obs (5, 3)), act_dim 2", shape=(5, 2))
        if got["same_seed"] > 0:
            C.fail("make_sac_agent(..., seed=0) twice gave different initial weights: seed torch before building")
        for which, value in zip(("action_low", "action_high"), got["bounds"]):
            C.expect_tensor(value, f"agent.{which}", shape=(2,))


# ---- the update, and what each classic mistake does to it ----------------------------------------------------------

SAC_MISTAKES = {
    "entropy_sign": "the soft target ADDS alpha log pi(a'|s'): the entropy bonus is -alpha log pi",
    "no_entropy": "the target has no entropy term: SAC's target is r + gamma (1 - d) (min Q' - alpha log pi(a'|s'))",
    "log_alpha_as_alpha": "log_alpha was used as alpha: the temperature is alpha = exp(log_alpha)",
    "target_actor": "a' was sampled from a lagging copy of the actor (a target actor): SAC samples a' from the "
    "current policy",
    "target_actor_at_sampling": "a' was sampled from a lagging copy of the actor (a target actor): SAC samples a' "
    "from the current policy",
    "online_critics": "the target was computed from the ONLINE critics: it bootstraps from the target critics",
    "actor_q1_only": "the actor climbed the first critic only: it climbs min(Q1, Q2)",
    "one_critic_loss": "only critic_1 learned: one critic step on the SUM of both critics' losses",
    "no_target_update": "the target critics never moved: they follow the critics by a soft update at every update",
    "tau_swapped": "the target critics were soft-updated with tau and 1 - tau swapped: theta' <- tau theta + "
    "(1 - tau) theta'",
    "temperature_sign": "log_alpha moved the wrong way: the temperature loss is -mean(log_alpha (log pi + "
    "target_entropy))",
    "target_entropy_sign": "the temperature was tuned towards +act_dim: target_entropy is -act_dim (unless the "
    "config gives one)",
    "alpha_after_step": "the actor's loss used alpha after the temperature's step: this update's alpha is "
    "exp(log_alpha) as it was at its start",
    "resampled_for_alpha": "the temperature's loss used a new sample: it uses the log pi of the actor step's sample "
    "(two samples per update: a' and the actor's)",
    "actor_first": "the actor (or the temperature) stepped BEFORE the critics: the critics step first, then the actor "
    "on the critics just updated",
}


def _student_agent(m, weights: dict, settings: DDPGConfig, low, high):
    """The submission's SACAgent holding the probe networks, with fresh Adam optimisers (as the reference's)."""
    nets = _nets(weights, low, high)
    temperature = torch.tensor(math.log(settings.init_alpha), requires_grad=True)
    both = [*nets["critic_1"].parameters(), *nets["critic_2"].parameters()]
    optimisers = {
        "actor_optimizer": torch.optim.Adam(nets["actor"].parameters(), lr=settings.actor_lr),
        "critic_optimizer": torch.optim.Adam(both, lr=settings.critic_lr),
        "alpha_optimizer": torch.optim.Adam([temperature], lr=settings.alpha_lr),
    }
    bounds = {"action_low": torch.tensor(low), "action_high": torch.tensor(high)}
    return m.SACAgent(**nets, log_alpha=temperature, **optimisers, **bounds)


def _nets(weights: dict, low, high) -> dict:
    act_dim = len(low)
    nets = {
        name: loaded(ProbeGaussianActor(3, act_dim, low, high) if name == "actor" else ProbeCritic(3, act_dim), w)
        for name, w in weights.items()
    }
    for name in ("critic_target_1", "critic_target_2"):
        nets[name].requires_grad_(False)
    return nets


def sac_weights(seed: int, low=(-2.0,), high=(2.0,)) -> dict:
    act_dim = len(low)
    return {
        name: probe_weights(
            ProbeGaussianActor(3, act_dim, low, high) if name == "actor" else ProbeCritic(3, act_dim),
            seed + i,
            std=0.4 if name == "actor" else 0.5,
        )
        for i, name in enumerate(NETS)
    }


def sac_batches(
    seed: int = 0, batch: int = 16, count: int = 3, act_dim: int = 1, low=(-2.0,), high=(2.0,)
) -> list[dict]:
    """`count` minibatches of random transitions (actions inside the bounds), as arrays."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        out.append(
            {
                "obs": rng.normal(size=(batch, 3)),
                "actions": rng.uniform(low, high, size=(batch, act_dim)),
                "rewards": rng.normal(size=batch),
                "next_obs": rng.normal(size=(batch, 3)),
                "terminated": (rng.random(batch) < 0.2).astype(np.float64),
            }
        )
    return [{f: np.asarray(b[f], dtype=np.float32) for f in FIELDS} for b in out]


def run_sac_updates(m, given: dict, config: DDPGConfig) -> list[dict]:
    low, high = given["low"], given["high"]
    agent = _student_agent(m, given["weights"], config, low, high)
    out = []
    for b, torch_seed in zip(given["batches"], given["seeds"]):
        torch.manual_seed(torch_seed)
        info = m.sac_update(agent, as_batch(b), config)
        out.append(
            {
                "info": C.seen(info),
                **{name: C.params(getattr(agent, name)) for name in NETS},
                "log_alpha": [C.to_numpy(agent.log_alpha.detach()).copy()],
            }
        )
    return out


def judge_sac(got: list[dict], expected: dict, what: str) -> None:
    for mine in got:
        info = mine["info"]
        if info.kind != "mapping" or not set(INFO_KEYS) <= set(info.keys or []):
            C.fail(f"sac_update returned {C.fmt(info)}; return a dict with the floats {', '.join(INFO_KEYS)}")
    for step, (mine, want) in enumerate(zip(got, expected["steps"]), start=1):
        diffs = {name: C.max_diff(mine[name], want[name]) for name in TRACKED}
        if max(diffs.values()) <= 1e-5:
            continue
        for name, theirs in expected["variants"].items():
            if all(C.max_diff(got[-1][k], theirs[-1][k]) <= 1e-5 for k in TRACKED):  # (the last update is kept)
                C.fail(
                    f"{what}: after update {step} your networks differ from the reference's, and they are exactly "
                    f"what this mistake gives: {SAC_MISTAKES[name]}"
                )
        first = next(name for name in TRACKED if diffs[name] > 1e-5)
        C.fail(
            f"{what}: after update {step} agent.{first} differs from the reference's by up to {diffs[first]:.3g} "
            f"({', '.join(f'{k} {v:.2g}' for k, v in diffs.items())}); none of the usual mistakes (the entropy "
            "term, alpha, the source of a', the min, the order of the steps, the target updates) gives these "
            "numbers"
        )
    for step, (mine, want) in enumerate(zip(got, expected["infos"]), start=1):
        values = dict(zip(mine["info"].keys, mine["info"].items))
        for key in INFO_KEYS:
            value = values[key]
            if not value.is_number:
                C.fail(f"sac_update's '{key}' is {C.describe(value)}; return a plain float (.item())")
            if abs(value.value - want[key]) > 1e-4 * max(1.0, abs(want[key])):
                C.fail(
                    f"{what}: update {step} returned {key} = {value.value:.6g}; the reference's is {want[key]:.6g}"
                    + (" (the alpha this update used, before the temperature's step)" if key == "alpha" else "")
                    + (" (-mean log pi of the actor step's sample)" if key == "entropy" else "")
                )


@graded(
    EX,
    3,
    "sac_update matches ddpg_ref.sac's update over three steps on probe networks (same torch seeds)",
    hint="One SAC update: the soft target from a' sampled from the current policy and the smaller target critic, "
    "both critics' step, the actor's step through min(Q1, Q2) at a fresh sample, the temperature's step "
    "with that sample's log pi, and the Polyak update of both target critics. alpha is exp(log_alpha) as "
    "it was when the update began.",
    code_hint="Exactly two calls of agent.actor.sample per update, a' first (under no_grad), then the actor's; "
    "zero_grad before each of the three backward() calls; soft_update both target critics last.",
)
class test_sac_update_matches_reference:
    def reference(weights=None, batches=None, config: DDPGConfig | None = None, seeds=None, low=(-2.0,), high=(2.0,)):
        """ddpg_ref.sac's update on the probes (networks and log_alpha after each update, torch seeded before
        each), and what each mistake of SAC_MISTAKES gives (also the hidden tests', with their inputs)."""
        import copy

        from ddpg_ref.sac import SACAgent, sac_actor_loss, sac_update, soft_td_target, temperature_loss
        from ddpg_ref.targets import soft_update

        low, high = list(low), list(high)
        act_dim = len(low)
        weights = sac_weights(40, low, high) if weights is None else weights
        batches = sac_batches(count=3, act_dim=act_dim, low=low, high=high) if batches is None else batches
        config = CONFIG if config is None else config
        seeds = [101, 102, 103] if seeds is None else seeds
        nets = _nets(weights, low, high)
        ref = SACAgent(3, act_dim, low, high, config)
        ref.actor, ref.critics = nets["actor"], [nets["critic_1"], nets["critic_2"]]
        ref.critic_targets = [nets["critic_target_1"], nets["critic_target_2"]]
        ref.actor_optimizer = torch.optim.Adam(ref.actor.parameters(), lr=config.actor_lr)
        ref.critic_optimizer = torch.optim.Adam([p for c in ref.critics for p in c.parameters()], lr=config.critic_lr)
        ref.log_alpha = torch.tensor(math.log(config.init_alpha), requires_grad=True)
        ref.alpha_optimizer = torch.optim.Adam([ref.log_alpha], lr=config.alpha_lr)
        steps, infos = [], []
        for b, seed in zip(batches, seeds):
            torch.manual_seed(seed)
            info = sac_update(ref, as_batch(b))
            infos.append({k: float(info[k]) for k in INFO_KEYS})
            steps.append(
                {
                    **{name: C.params(net) for name, net in nets.items()},
                    "log_alpha": [ref.log_alpha.detach().numpy().copy()],
                }
            )
        target_entropy = -float(act_dim) if config.target_entropy is None else config.target_entropy
        out = {}
        for variant in ("correct", *SAC_MISTAKES):
            n = _nets(weights, low, high)
            actor, c1, c2, t1, t2 = (n[k] for k in NETS)
            log_alpha = torch.tensor(math.log(config.init_alpha), requires_grad=True)
            actor_opt = torch.optim.Adam(actor.parameters(), lr=config.actor_lr)
            critic_opt = torch.optim.Adam([*c1.parameters(), *c2.parameters()], lr=config.critic_lr)
            alpha_opt = torch.optim.Adam([log_alpha], lr=config.alpha_lr)
            lagging = copy.deepcopy(actor).requires_grad_(False)
            trail = []
            for arrays, seed in zip(batches, seeds):
                torch.manual_seed(seed)
                obs, actions, rewards, next_obs, terminated = as_batch(arrays)
                alpha = log_alpha.detach() if variant == "log_alpha_as_alpha" else log_alpha.detach().exp()

                order = ("actor", "critics") if variant == "actor_first" else ("critics", "actor")
                for part in order:
                    if part == "critics":
                        with torch.no_grad():
                            source = lagging if variant.startswith("target_actor") else actor
                            next_actions, next_lp = source.sample(next_obs)
                            if variant == "target_actor_at_sampling":
                                soft_update(lagging, actor, config.tau)
                            q1t, q2t = (c1, c2) if variant == "online_critics" else (t1, t2)
                            next_q = torch.min(q1t(next_obs, next_actions), q2t(next_obs, next_actions))
                            lp_term = {"entropy_sign": -next_lp, "no_entropy": 0 * next_lp}.get(variant, next_lp)
                            y = soft_td_target(rewards, terminated, next_q, lp_term, config.gamma, alpha)
                        loss = ((c1(obs, actions) - y) ** 2).mean()
                        if variant != "one_critic_loss":
                            loss = loss + ((c2(obs, actions) - y) ** 2).mean()
                        critic_opt.zero_grad()
                        loss.backward()
                        critic_opt.step()
                        continue
                    # the actor's step, then the temperature's (before it, in alpha_after_step)
                    pi, log_prob = actor.sample(obs)
                    q_pi = c1(obs, pi) if variant == "actor_q1_only" else torch.min(c1(obs, pi), c2(obs, pi))
                    entropy_target = -target_entropy if variant == "target_entropy_sign" else target_entropy
                    loss_alpha = temperature_loss(log_alpha, log_prob, entropy_target)
                    if variant == "temperature_sign":
                        loss_alpha = -loss_alpha
                    if variant == "alpha_after_step":
                        alpha_opt.zero_grad()
                        loss_alpha.backward()
                        alpha_opt.step()
                    used = log_alpha.detach().exp() if variant == "alpha_after_step" else alpha
                    loss_pi = sac_actor_loss(q_pi, log_prob, used)
                    actor_opt.zero_grad()
                    loss_pi.backward()
                    actor_opt.step()
                    if variant != "alpha_after_step":
                        if variant == "resampled_for_alpha":
                            loss_alpha = temperature_loss(log_alpha, actor.sample(obs)[1], entropy_target)
                        alpha_opt.zero_grad()
                        loss_alpha.backward()
                        alpha_opt.step()
                if variant != "no_target_update":
                    rate = 1.0 - config.tau if variant == "tau_swapped" else config.tau
                    soft_update(t1, c1, rate)
                    soft_update(t2, c2, rate)
                if variant == "target_actor":
                    soft_update(lagging, actor, config.tau)
                trail.append(
                    {**{name: C.params(n[name]) for name in NETS}, "log_alpha": [log_alpha.detach().numpy().copy()]}
                )
            out[variant] = trail
        correct = out.pop("correct")
        assert all(C.max_diff(a[k], b[k]) < 1e-6 for a, b in zip(correct, steps) for k in TRACKED), "variants drifted"
        out = {name: trail[-1:] for name, trail in out.items()}  # the last update tells them apart
        given = {"weights": weights, "batches": batches, "seeds": seeds, "low": low, "high": high}
        return given, {"steps": steps, "infos": infos, "variants": out}

    def run(m, given):
        return run_sac_updates(m, given, CONFIG)

    def judge(got, given, expected):
        judge_sac(got, expected, "sac_update")


# ---- questions -------------------------------------------------------------------------------------------------------

QUESTION_ENTROPIES = ((-1.0, 1), (-2.0, 2), (0.5, 1), (-3.0, 6))
QUESTION_GAPS = ((0.4, -1.0), (-2.5, -1.0), (-1.0, -1.0), (1.5, -3.0))


@graded(
    EX,
    1,
    "questions: how wide a Gaussian is SAC's target entropy, and which way does alpha move?",
    hint="A Gaussian's entropy grows with log sigma, by one per dimension and unit of log sigma; the temperature "
    "loss is linear in log_alpha, so its gradient is whatever multiplies log_alpha.",
    code_hint="Solve act_dim * (log(2 pi e) / 2 + log sigma) = target_entropy for sigma; differentiate "
    "-(log_alpha * (log pi + target)) in log_alpha with -log pi replaced by the entropy.",
)
class test_questions:
    def reference():
        half_log = 0.5 * math.log(2 * math.pi * math.e)
        return None, {
            "std": [math.exp(h / d - half_log) for h, d in QUESTION_ENTROPIES],
            "gaps": [e - t for e, t in QUESTION_GAPS],
        }

    def run(m, given):
        return {
            "std": C.answers(m, "question_std_at_target_entropy", QUESTION_ENTROPIES),
            "gaps": C.answers(m, "question_temperature_gradient", QUESTION_GAPS),
        }

    def judge(got, given, expected):
        for (entropy, act_dim), mine, want in zip(QUESTION_ENTROPIES, got["std"], expected["std"]):
            value = C.number(mine, "question_std_at_target_entropy")
            if abs(value - want) > 1e-6 * max(1.0, want):
                C.fail(
                    f"question_std_at_target_entropy({entropy}, {act_dim}) is {value:.6g}: for that sigma the "
                    f"Gaussian's entropy in {act_dim} dimension(s) is not {entropy}"
                )
        for (entropy, target), mine, want in zip(QUESTION_GAPS, got["gaps"], expected["gaps"]):
            value = C.number(mine, "question_temperature_gradient")
            if abs(value - want) > 1e-9:
                C.fail(
                    f"question_temperature_gradient({entropy}, {target}) is {value:.6g}: that is not d L / d "
                    "log_alpha when -mean log pi equals the entropy"
                    + (" (the sign is flipped)" if abs(value + want) < 1e-9 else "")
                )


# ---- SAC in the student's own loop -----------------------------------------------------------------------------------


@graded(
    EX,
    1,
    "your SAC trains in your ex07 loop: train_sac(config, ...) with make_sac_agent and sac_update",
    hint="SAC is not a new loop: exercise 7's train() runs it with the SAC agent and its update swapped in, and "
    "the actor's own sampling instead of added noise (train_sac does the swapping). This test needs your "
    "exercise 7 loop pieces too.",
    code_hint="train_sac is given: if it fails, look at your make_sac_agent and sac_update, and at your ex07 "
    "select_action, which reads the agent's bounds whether they are arrays or tensors.",
    timeout=30.0,
)
class test_sac_in_the_ddpg_loop:
    def reference():
        return None, sum(step + 1 >= LOOP.learning_starts and step + 1 >= LOOP.batch_size for step in range(LOOP_STEPS))

    def run(m, given):
        agent = m.make_sac_agent(3, 1, [-2.0], [2.0], LOOP, seed=0)
        start, log_alpha = C.params(agent.actor), float(agent.log_alpha.detach())
        out = m.train_sac(LOOP, env_id="Pendulum-v1", steps=LOOP_STEPS, seed=0, agent=agent)
        return {
            "same": out.agent is agent,
            "updates": C.seen(agent.updates),
            "moved": C.max_diff(start, C.params(agent.actor)),
            "alpha_moved": abs(float(agent.log_alpha.detach()) - log_alpha),
        }

    def judge(got, given, expected):
        if not got["same"]:
            C.fail("train_sac(..., agent=...) did not train the agent it was given")
        if not got["updates"].is_number or got["updates"].value != expected:
            C.fail(
                f"after train_sac(steps={LOOP_STEPS}, learning_starts={LOOP.learning_starts}) the SAC agent counts "
                f"{C.fmt(got['updates'])} updates; the loop calls sac_update {expected} times (count them in "
                "agent.updates)"
            )
        if got["moved"] == 0:
            C.fail("after the run the SAC actor has not moved")
        if got["alpha_moved"] == 0:
            C.fail("after the run log_alpha has not moved: the temperature takes a step at every update")
