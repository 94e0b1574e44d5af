"""SAC: Soft Actor-Critic (Haarnoja et al., 2018a, 2018b), the third step after DDPG and TD3.

What SAC changes, relative to TD3 (agent.td3_update):
- The policy is stochastic: a = scale * tanh(u) + bias with u ~ N(m(s), sigma(s)^2), sampled by reparameterisation
  (u = m + sigma * eps, eps ~ N(0, 1)) so the actor's gradient flows through the sample. It explores by sampling,
  so there is no exploration noise, and it is evaluated by its mean action scale * tanh(m(s)) + bias.
- The objective adds the policy's entropy: maximise E[sum_t gamma^t (r_t + alpha * H(pi(.|s_t)))].
- The soft Bellman backup: y = r + gamma (1 - d) (min_k Q'_k(s', a') - alpha log pi(a'|s')), a' ~ pi(.|s') sampled
  from the current policy: no target actor, and no target smoothing (the sampling smooths).
- The actor minimises E[alpha log pi(a|s) - min_k Q_k(s, a)], a ~ pi(.|s): both critics, not only the first.
- The temperature alpha = exp(log_alpha) is tuned so the entropy stays near target_entropy (-act_dim, 2018b eq. 18):
  L(log_alpha) = -E[log_alpha * (log pi(a|s) + target_entropy)].
Shapes: obs (B, obs_dim), actions (B, act_dim), rewards / terminated / Q / log-probabilities (B,).

Log-probabilities are those of the squashed action tanh(u) in [-1, 1]^act_dim (as in Stable-Baselines3 and Spinning
Up): the constant log(scale) of the last affine map is left out, so target_entropy reads the same for every action
range.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ddpg_ref.agent import critic_step, load_networks, make_adam, resolve_device
from ddpg_ref.buffer import Batch
from ddpg_ref.config import DDPGConfig
from ddpg_ref.losses import check_same_shape
from ddpg_ref.networks import Critic, action_affine, mlp
from ddpg_ref.targets import soft_update

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # sigma(s) is kept in [2e-9, 7.4], as in Stable-Baselines3 and Spinning Up


# ----- the math, as small functions --------------------------------------------------------------------------------


def squashed_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) for u ~ N(mean, exp(log_std)^2): (B, act_dim) each -> (B,).

    Change of variables: log pi(a) = log N(u; mean, std) - sum_i log(1 - tanh(u_i)^2), and
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), which stays finite where tanh(u) rounds to +-1.
    """
    gaussian = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    correction = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))  # Pitfall: forgetting it overstates the entropy
    return (gaussian - correction).sum(dim=-1)


def soft_td_target(
    reward: torch.Tensor,
    terminated: torch.Tensor,
    next_q: torch.Tensor,
    next_log_prob: torch.Tensor,
    gamma: float,
    alpha: float | torch.Tensor,
) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * (Q'(s', a') - alpha * log pi(a'|s')), a' ~ pi(.|s'). All (B,) -> (B,)."""
    check_same_shape("reward", reward, "next_q", next_q)
    check_same_shape("next_log_prob", next_log_prob, "next_q", next_q)
    return (reward + gamma * (1.0 - terminated) * (next_q - alpha * next_log_prob)).detach()


def sac_actor_loss(q_of_sample: torch.Tensor, log_prob: torch.Tensor, alpha: float | torch.Tensor) -> torch.Tensor:
    """mean(alpha * log pi(a|s) - Q(s, a)) over a reparameterised sample a ~ pi(.|s): (B,), (B,) -> scalar."""
    check_same_shape("q_of_sample", q_of_sample, "log_prob", log_prob)
    return (alpha * log_prob - q_of_sample).mean()


def temperature_loss(log_alpha: torch.Tensor, log_prob: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """-mean(log_alpha * (log pi(a|s) + target_entropy)): alpha rises while the entropy -log pi is below the target.

    log_alpha: a scalar that requires grad; log_prob (B,), treated as a constant."""
    return -(log_alpha * (log_prob.detach() + target_entropy)).mean()


# ----- the policy ---------------------------------------------------------------------------------------------------


class GaussianActor(nn.Module):
    """pi(a|s): a = scale * tanh(u) + bias, u ~ N(m(s), sigma(s)^2); forward() gives the mean action (evaluation)."""

    def __init__(self, obs_dim: int, act_dim: int, action_low, action_high, hidden: Sequence[int] = (256, 256)):
        super().__init__()
        scale, bias = action_affine(action_low, action_high, act_dim, "GaussianActor")
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.net = mlp([obs_dim, *hidden, 2 * act_dim])  # the mean and the log std of u, side by side
        self.register_buffer("action_scale", scale)
        self.register_buffer("action_bias", bias)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (B, obs_dim) -> the mean and log std of u, each (B, act_dim)."""
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic (mean) action: obs (B, obs_dim) -> (B, act_dim)."""
        mean, _ = self.distribution(obs)
        return self.action_scale * torch.tanh(mean) + self.action_bias

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample: obs (B, obs_dim) -> actions (B, act_dim) and log pi(tanh(u)|s) (B,)."""
        mean, log_std = self.distribution(obs)
        eps = torch.randn(mean.shape, generator=generator, device=mean.device)
        u = mean + log_std.exp() * eps  # Pitfall: sampling without reparameterising cuts the actor's gradient
        return self.action_scale * torch.tanh(u) + self.action_bias, squashed_log_prob(u, mean, log_std)


# ----- the agent and its update --------------------------------------------------------------------------------------


class SACAgent:
    """SAC's learner, used by the training loop as a DDPGAgent is: act, update, state_dict, load_state_dict."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        action_low,
        action_high,
        config: DDPGConfig,
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        if not config.max_entropy:
            raise ValueError("SACAgent needs a SAC config: with_algo(config, 'sac')")
        self.config, self.device = config, resolve_device(config.device)
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.action_low = np.asarray(action_low, dtype=np.float32).reshape(act_dim)
        self.action_high = np.asarray(action_high, dtype=np.float32).reshape(act_dim)
        if seed is not None:
            torch.manual_seed(seed)  # the initial weights
        self.actor = GaussianActor(obs_dim, act_dim, self.action_low, self.action_high, config.hidden).to(self.device)
        n_critics = 2 if config.twin_critics else 1
        self.critics = [Critic(obs_dim, act_dim, config.hidden).to(self.device) for _ in range(n_critics)]
        # Target critics start as exact copies and are only ever moved by soft_update. SAC has no target actor.
        self.critic_targets = [copy.deepcopy(c).requires_grad_(False) for c in self.critics]
        self.actor_optimizer = make_adam(self.actor.parameters(), config.actor_lr)
        critic_params = [p for c in self.critics for p in c.parameters()]
        self.critic_optimizer = make_adam(critic_params, config.critic_lr, config.critic_weight_decay)
        self.log_alpha = torch.tensor(math.log(config.init_alpha), device=self.device, requires_grad=True)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr)  # lr 0: alpha stays
        self.target_entropy = float(-act_dim if config.target_entropy is None else config.target_entropy)
        self.updates = 0  # critic updates done so far
        self.generator = generator  # the torch RNG of the policy's samples (default: torch's global one)

    @property
    def critic(self) -> Critic:
        """The first critic (for Q-value maps and start values)."""
        return self.critics[0]

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def start_episode(self) -> None:
        """Called when an episode starts, as for DDPGAgent; SAC's samples carry no state from step to step."""

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """The mean action for one observation (obs_dim,) -> (act_dim,) or a batch (N, obs_dim) -> (N, act_dim);
        explore=True samples pi(.|s) instead (how SAC explores while training)."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        if obs_t.shape[-1] != self.obs_dim or obs_t.ndim not in (1, 2):
            raise ValueError(
                f"act expects obs of shape ({self.obs_dim},) or (N, {self.obs_dim}), got {tuple(obs_t.shape)}"
            )
        batch = obs_t.reshape(-1, self.obs_dim)
        action = self.actor.sample(batch, self.generator)[0] if explore else self.actor(batch)
        return action.cpu().numpy().reshape(*obs_t.shape[:-1], self.act_dim)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        return sac_update(self, batch)

    def state_dict(self) -> dict:
        """Weights, targets, optimiser moments, the temperature and update count (for exact resume)."""
        return {
            "actor": self.actor.state_dict(),
            "critics": [c.state_dict() for c in self.critics],
            "critic_targets": [c.state_dict() for c in self.critic_targets],
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "alpha_optimizer": self.alpha_optimizer.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict, weights_only: bool = False) -> None:
        """Restore from state_dict(); weights_only=True loads just the networks (enough to evaluate)."""
        load_networks(self, state, weights_only)
        if weights_only:
            return
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
        self.updates = state["updates"]


def sac_update(agent: SACAgent, batch: Batch) -> dict[str, torch.Tensor]:
    """One SAC update: the critics regress onto the soft target, the actor and the temperature take a step (every
    policy_delay updates; 1 in the paper), the target critics follow by Polyak averaging.

    Returns detached scalars: critic_loss, mean_q, the alpha this update used, and (NaN on steps without an actor
    update) actor_loss and entropy, the estimate -mean log pi(a|s) from the actor's sample."""
    cfg = agent.config
    obs, actions, rewards, next_obs, terminated = batch
    alpha = agent.log_alpha.detach().exp()
    with torch.no_grad():  # 1. The soft TD target: a' sampled from the current policy; min of the target critics.
        next_actions, next_log_prob = agent.actor.sample(next_obs, agent.generator)
        next_q = functools.reduce(torch.min, [t(next_obs, next_actions) for t in agent.critic_targets])
        y = soft_td_target(rewards, terminated, next_q, next_log_prob, cfg.gamma, alpha)
    loss_q, mean_q = critic_step(agent, obs, actions, y)  # 2. The critics (agent.critic_step, as in DDPG and TD3).
    nan = torch.tensor(float("nan"))
    loss_pi, entropy = nan, nan
    if agent.updates % cfg.policy_delay == 0:
        # 3. The actor, through both critics (frozen: their weight gradients would be thrown away).
        for critic in agent.critics:
            critic.requires_grad_(False)
        try:
            pi, log_prob = agent.actor.sample(obs, agent.generator)
            q_pi = functools.reduce(torch.min, [critic(obs, pi) for critic in agent.critics])
            loss_pi = sac_actor_loss(q_pi, log_prob, alpha)
            agent.actor_optimizer.zero_grad(set_to_none=True)
            loss_pi.backward()
        finally:
            for critic in agent.critics:
                critic.requires_grad_(True)
        agent.actor_optimizer.step()
        # 4. The temperature, towards the target entropy (alpha_lr 0: a fixed alpha).
        if cfg.alpha_lr > 0:
            loss_alpha = temperature_loss(agent.log_alpha, log_prob, agent.target_entropy)
            agent.alpha_optimizer.zero_grad(set_to_none=True)
            loss_alpha.backward()
            agent.alpha_optimizer.step()
        loss_pi, entropy = loss_pi.detach(), -log_prob.detach().mean()
    for target, critic in zip(agent.critic_targets, agent.critics):  # 5. The target critics (no target actor).
        soft_update(target, critic, cfg.tau)
    return {"critic_loss": loss_q, "actor_loss": loss_pi, "mean_q": mean_q, "alpha": alpha, "entropy": entropy}
