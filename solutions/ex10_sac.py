"""Exercise 10: SAC, Soft Actor-Critic (Haarnoja et al., 2018a, 2018b), the step after TD3.

SAC keeps TD3's two critics and changes the rest:
    policy            a = scale * tanh(u) + bias,  u ~ N(m(s), sigma(s)^2): stochastic, sampled by reparameterisation
                      u = m + sigma * eps, eps ~ N(0, 1), so that gradients flow through the sample to m and sigma
    objective         maximise E[sum_t gamma^t (r_t + alpha * H(pi(.|s_t)))]: the return plus the policy's entropy
    soft target       y = r + gamma * (1 - terminated) * (min_k Q'_k(s', a') - alpha * log pi(a'|s')),
                      a' ~ pi(.|s') sampled from the CURRENT policy: no target actor, no target smoothing
    critic loss       L_Q = mean (Q_1(s, a) - y)^2 + mean (Q_2(s, a) - y)^2
    actor loss        L_pi = mean(alpha * log pi(a~|s) - min_k Q_k(s, a~)),  a~ ~ pi(.|s) reparameterised
    temperature       alpha = exp(log_alpha), tuned so the entropy stays near target_entropy (-act_dim by default):
                      L(log_alpha) = -mean(log_alpha * (log pi(a~|s) + target_entropy)), log pi a constant here
    targets           Polyak averaging of the two target critics with tau, at every update

log pi is the log-density of the squashed action tanh(u) in [-1, 1]^act_dim (as in Stable-Baselines3 and Spinning
Up): the constant log(scale) of the last affine map is left out, so target_entropy reads the same for every range.
Exploration needs no noise object: SAC explores by sampling pi, and is evaluated by its mean action. train_sac (given)
runs your SAC in your exercise 7 loop that way.
Shapes: obs (B, obs_dim), actions (B, act_dim), rewards, terminated, Q-values and log-probabilities (B,).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ddpg_ref.config import DDPGConfig

from . import ex03_networks, ex04_target_networks, ex06_losses

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # log sigma(s) is clamped to this range, as in Stable-Baselines3


def squashed_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) for u ~ N(mean, exp(log_std)^2), independent per dimension: (B, act_dim) each -> (B,).

    Change of variables for y = tanh(u), per dimension: log p(y) = log N(u; mean, sigma^2) - log(1 - tanh(u)^2),
    summed over the action dimensions. log N(u; m, sigma^2) = -(u - m)^2 / (2 sigma^2) - log sigma - log(2 pi) / 2.
    It must stay finite where tanh(u) rounds to +-1 in float32 (|u| > 9 or so): there
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) still has a value.
    """
    # Pitfall: is the density of the squashed action the Gaussian's density of u? Where does tanh pile it up?
    # BEGIN SOLUTION: the Gaussian log-density of u, minus the tanh correction, summed over the action dimensions
    gaussian = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    correction = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return (gaussian - correction).sum(dim=-1)
    # END SOLUTION


class GaussianActor(nn.Module):
    """pi(a|s): a = scale * tanh(u) + bias, u ~ N(m(s), sigma(s)^2), with m(s) and log sigma(s) from one network.

    forward(obs) is the mean action scale * tanh(m(s)) + bias (how SAC is evaluated). Inside `with sampling(actor):`
    forward samples pi(.|s) instead: that is how SAC explores in exercise 7's loop (see train_sac).
    `net` (default: your ex03 mlp of sizes [obs_dim, *hidden, 2 * act_dim]) maps obs (B, obs_dim) to (B, 2 * act_dim):
    the mean of u in the first act_dim columns, its log std in the others.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        action_low,
        action_high,
        hidden: Sequence[int] = (256, 256),
        net: nn.Module | None = None,
    ):
        super().__init__()
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32)).reshape(act_dim)
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32)).reshape(act_dim)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.net = ex03_networks.mlp([obs_dim, *hidden, 2 * act_dim]) if net is None else net
        half_range, middle = (high - low) / 2, (high + low) / 2
        self.register_buffer("action_scale", half_range)
        self.register_buffer("action_bias", middle)
        self.explore_by_sampling = False  # set by sampling(actor)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (B, obs_dim) -> the mean and the log std of u, each (B, act_dim), log std clamped to [-20, 2]."""
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean action scale * tanh(m(s)) + bias, (B, obs_dim) -> (B, act_dim); a sample inside sampling()."""
        if self.explore_by_sampling:
            return self.sample(obs)[0]
        mean, _ = self.distribution(obs)
        return self.action_scale * torch.tanh(mean) + self.action_bias

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample: obs (B, obs_dim) -> actions a (B, act_dim) and log pi(tanh(u)|s) (B,).

        u = m + sigma * eps with eps ~ N(0, 1) drawn in ONE torch.randn call shaped like the mean, from `generator`
        (torch's global generator when it is None), so that the same generator state gives the same sample as the
        reference's; a = scale * tanh(u) + bias; log pi from your squashed_log_prob.
        """
        mean, log_std = self.distribution(obs)
        # Pitfall: the actor learns through this sample: which ways of drawing it let the gradient reach m and sigma?
        # BEGIN SOLUTION: draw eps, form u by reparameterisation, squash and scale it, and its log-probability
        eps = torch.randn(mean.shape, generator=generator, device=mean.device)
        u = mean + log_std.exp() * eps
        return self.action_scale * torch.tanh(u) + self.action_bias, squashed_log_prob(u, mean, log_std)
        # END SOLUTION


def soft_td_target(
    reward: torch.Tensor,
    terminated: torch.Tensor,
    next_q: torch.Tensor,
    next_log_prob: torch.Tensor,
    gamma: float,
    alpha: float | torch.Tensor,
) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * (next_q - alpha * next_log_prob), carrying no gradient. All (B,) -> (B,).

    next_q is min_k Q'_k(s', a') and next_log_prob is log pi(a'|s'), for a' ~ pi(.|s'); either may require grad.
    """
    ex06_losses.check_same_shape("next_log_prob", next_log_prob, "next_q", next_q)
    # Pitfall: the entropy bonus is -alpha * log pi: is a likely next action (large log pi) worth more or less?
    # BEGIN SOLUTION: the soft value of s' (Q minus alpha log pi), masked where s' is terminal, discounted, detached
    y = reward + gamma * (1.0 - terminated) * (next_q - alpha * next_log_prob)
    return y.detach()
    # END SOLUTION


def sac_critic_loss(q1: torch.Tensor, q2: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """The sum of both critics' mean squared errors against the one target y: (B,) each -> scalar."""
    # BEGIN SOLUTION: each critic regressed onto y (your ex06 critic_loss), summed
    return ex06_losses.critic_loss(q1, y) + ex06_losses.critic_loss(q2, y)
    # END SOLUTION


def sac_actor_loss(
    q1_pi: torch.Tensor, q2_pi: torch.Tensor, log_prob: torch.Tensor, alpha: float | torch.Tensor
) -> torch.Tensor:
    """mean(alpha * log pi(a~|s) - min(Q_1(s, a~), Q_2(s, a~))) for a reparameterised sample a~: (B,) each -> scalar."""
    # BEGIN SOLUTION: the pessimistic value of the sample, traded against alpha log pi, averaged over the batch
    return (alpha * log_prob - torch.min(q1_pi, q2_pi)).mean()
    # END SOLUTION


def temperature_loss(log_alpha: torch.Tensor, log_prob: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """-mean(log_alpha * (log pi(a~|s) + target_entropy)): its gradient raises alpha while the entropy -log pi is
    below target_entropy, and lowers it while above. log_alpha: a scalar that requires grad; log_prob (B,), which the
    loss treats as a constant (no gradient may reach the actor through it)."""
    # Pitfall: which way must log_alpha move when the policy is too certain (log pi large), and which tensor here
    #   belongs to the actor's graph, not the temperature's?
    # BEGIN SOLUTION: log_alpha times the entropy gap, with the log-probabilities held constant, negated and averaged
    return -(log_alpha * (log_prob.detach() + target_entropy)).mean()
    # END SOLUTION


@dataclass
class SACAgent:
    """Everything that learns in SAC (no target actor: a' is sampled from the current policy)."""

    actor: GaussianActor
    critic_1: nn.Module
    critic_2: nn.Module
    critic_target_1: nn.Module
    critic_target_2: nn.Module
    log_alpha: torch.Tensor  # a scalar float32 tensor that requires grad: alpha = exp(log_alpha) stays positive
    actor_optimizer: torch.optim.Optimizer  # Adam over the actor's parameters
    critic_optimizer: torch.optim.Optimizer  # ONE Adam over the parameters of both critics
    alpha_optimizer: torch.optim.Optimizer  # Adam over [log_alpha]
    action_low: torch.Tensor  # (act_dim,) float32
    action_high: torch.Tensor  # (act_dim,) float32
    updates: int = 0  # updates done so far

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())


def make_sac_agent(
    obs_dim: int, act_dim: int, action_low, action_high, config: DDPGConfig, seed: int | None = None
) -> SACAgent:
    """Build the GaussianActor, two critics (your ex03 Critic), their two targets, log_alpha and three optimisers.

    With a seed, seed torch first, so that the same seed gives the same initial weights. log_alpha starts at
    log(config.init_alpha). Learning rates: config.actor_lr, config.critic_lr (weight decay
    config.critic_weight_decay) and config.alpha_lr. Hidden sizes config.hidden for the actor and each critic.
    """
    low = torch.as_tensor(np.asarray(action_low, dtype=np.float32)).reshape(act_dim)
    high = torch.as_tensor(np.asarray(action_high, dtype=np.float32)).reshape(act_dim)
    # Pitfall: an optimiser moves leaf tensors that require grad: what must log_alpha be for alpha_optimizer to move it?
    # BEGIN SOLUTION: seed, the actor, two critics and their targets, log_alpha, the three optimisers
    if seed is not None:
        torch.manual_seed(seed)
    actor = GaussianActor(obs_dim, act_dim, low, high, config.hidden)
    critic_1 = ex03_networks.Critic(obs_dim, act_dim, config.hidden)
    critic_2 = ex03_networks.Critic(obs_dim, act_dim, config.hidden)
    targets = [ex04_target_networks.make_target(critic) for critic in (critic_1, critic_2)]
    log_alpha = torch.tensor(math.log(config.init_alpha), requires_grad=True)
    critic_params = [*critic_1.parameters(), *critic_2.parameters()]
    actor_opt = torch.optim.Adam(actor.parameters(), lr=config.actor_lr)
    critic_opt = torch.optim.Adam(critic_params, lr=config.critic_lr, weight_decay=config.critic_weight_decay)
    alpha_opt = torch.optim.Adam([log_alpha], lr=config.alpha_lr)
    return SACAgent(actor, critic_1, critic_2, *targets, log_alpha, actor_opt, critic_opt, alpha_opt, low, high)
    # END SOLUTION


def sac_update(agent: SACAgent, batch, config: DDPGConfig) -> dict[str, float]:
    """One SAC update. Returns floats: critic_loss, actor_loss, alpha (the one this update used) and entropy (the
    estimate -mean log pi(a~|s) from the actor's sample).

    alpha = exp(log_alpha) as it is at the start of the update, a constant for steps 1 and 3.
    1. without gradients: a', log pi(a'|s') = agent.actor.sample(s') (the current policy); Q' = the smaller of the
       two target critics at (s', a'); y from your soft_td_target;
    2. one critic step on sac_critic_loss(Q_1(s, a), Q_2(s, a), y); count it in agent.updates;
    3. one actor step on sac_actor_loss at a fresh sample a~, log pi(a~|s) = agent.actor.sample(s);
    4. one temperature step on temperature_loss with that same log pi(a~|s) and target_entropy = -act_dim
       (config.target_entropy instead when it is not None);
    5. the soft updates of both target critics with config.tau.
    Sample with torch's global generator (no generator argument): two samples per update, in this order.
    """
    # Pitfall: TD3 bootstrapped from a target actor. Which policy does SAC's a' come from?
    # Pitfall: which of log_alpha and alpha enters the losses, and may the critic and actor steps move log_alpha?
    # BEGIN SOLUTION: soft target, both critics' step, the actor's step, the temperature's step, Polyak updates
    obs, actions, rewards, next_obs, terminated = batch
    alpha = agent.log_alpha.detach().exp()
    with torch.no_grad():
        next_actions, next_log_prob = agent.actor.sample(next_obs)
        next_q = torch.min(agent.critic_target_1(next_obs, next_actions), agent.critic_target_2(next_obs, next_actions))
        y = soft_td_target(rewards, terminated, next_q, next_log_prob, config.gamma, alpha)

    loss_q = sac_critic_loss(agent.critic_1(obs, actions), agent.critic_2(obs, actions), y)
    agent.critic_optimizer.zero_grad()
    loss_q.backward()
    agent.critic_optimizer.step()
    agent.updates += 1

    pi, log_prob = agent.actor.sample(obs)
    loss_pi = sac_actor_loss(agent.critic_1(obs, pi), agent.critic_2(obs, pi), log_prob, alpha)
    agent.actor_optimizer.zero_grad()
    loss_pi.backward()
    agent.actor_optimizer.step()

    act_dim = agent.action_low.numel()
    target_entropy = -float(act_dim) if config.target_entropy is None else config.target_entropy
    loss_alpha = temperature_loss(agent.log_alpha, log_prob, target_entropy)
    agent.alpha_optimizer.zero_grad()
    loss_alpha.backward()
    agent.alpha_optimizer.step()

    ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, config.tau)
    ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, config.tau)
    losses = {"critic_loss": loss_q.item(), "actor_loss": loss_pi.item()}
    return {**losses, "alpha": alpha.item(), "entropy": -log_prob.detach().mean().item()}
    # END SOLUTION


# ---- SAC in your exercise 7 loop (given) ----------------------------------------------------------------------------


class NoNoise:
    """A noise object that adds nothing (ex07's loop asks for one): SAC's exploration is its own sampling."""

    def __init__(self, act_dim: int):
        self.act_dim = act_dim

    def __call__(self) -> np.ndarray:
        return np.zeros(self.act_dim)

    def reset(self) -> None:
        pass


@contextmanager
def sampling(actor: GaussianActor) -> Iterator[GaussianActor]:
    """Inside `with sampling(agent.actor):` the actor's forward, which ex07's select_action calls, samples pi(.|s);
    after the block it gives the mean action again (what ex07's evaluate should see)."""
    actor.explore_by_sampling = True
    try:
        yield actor
    finally:
        actor.explore_by_sampling = False


def train_sac(
    config: DDPGConfig, env_id: str = "Pendulum-v1", steps: int = 10_000, seed: int = 0, agent: SACAgent | None = None
):
    """SAC trained by your exercise 7 loop: ex07_ddpg.train with a SAC agent (make_sac_agent's unless one is given),
    sac_update as its update and no added noise, the actor sampling pi(.|s) while it runs. Returns ex07's
    TrainOutput; evaluate its agent with ex07_ddpg.evaluate(out.agent), which sees the mean action."""
    from . import ex07_ddpg

    if agent is None:
        env = gym.make(env_id)
        agent = make_sac_agent(
            env.observation_space.shape[0],
            env.action_space.shape[0],
            env.action_space.low,
            env.action_space.high,
            config,
            seed=seed,
        )
        env.close()
    with sampling(agent.actor):
        return ex07_ddpg.train(
            config,
            env_id=env_id,
            steps=steps,
            seed=seed,
            noise=NoNoise(agent.actor.act_dim),
            agent=agent,
            update=sac_update,
        )


# ---- questions: answer each with a formula (checked by check("ex10")) -----------------------------------------------


def question_std_at_target_entropy(target_entropy: float, act_dim: int) -> float:
    """A Gaussian N(m, sigma^2 I) in act_dim dimensions has entropy act_dim * (log(2 pi e) / 2 + log sigma). Which
    sigma (the same in every dimension) gives it the entropy target_entropy? (Before the tanh: a rough guide to how
    wide SAC's target keeps u.)"""
    # BEGIN SOLUTION: solve the entropy formula for sigma
    return math.exp(target_entropy / act_dim - 0.5 * math.log(2 * math.pi * math.e))
    # END SOLUTION


def question_temperature_gradient(entropy: float, target_entropy: float) -> float:
    """d L(log_alpha) / d log_alpha for temperature_loss when the batch's entropy estimate -mean log pi is `entropy`.
    (Gradient descent moves log_alpha against it: does alpha fall or rise while the entropy is above the target?)"""
    # BEGIN SOLUTION: differentiate -mean(log_alpha * (log pi + target_entropy)) in log_alpha
    return entropy - target_entropy
    # END SOLUTION
