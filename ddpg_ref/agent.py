"""DDPGAgent: the actor, the critic(s), their target copies, optimisers, exploration noise and one update step.

The update, two ways: ddpg_update (Lillicrap et al., 2016) and td3_update (Fujimoto et al., 2018). TD3 is not a
subclass: it is DDPG's update with three differences, each a field of the config (config.ALGORITHMS) and each
marked "TD3 difference" below, so the two functions read side by side.
Shapes: obs (B, obs_dim), actions (B, act_dim), rewards / terminated / Q (B,).
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import torch
from torch import nn

from ddpg_ref.buffer import Batch
from ddpg_ref.config import DDPGConfig
from ddpg_ref.losses import actor_loss, critic_loss, td_target
from ddpg_ref.networks import Actor, Critic
from ddpg_ref.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_ref.targets import soft_update


def resolve_device(device: str = "auto") -> torch.device:
    """ "auto" picks CUDA when present, else the CPU."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if str(device).startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} was asked for, but CUDA is not available here; use 'auto' or 'cpu'")
    return torch.device(device)


def make_noise(config: DDPGConfig, act_dim: int, seed: int | None) -> GaussianNoise | OrnsteinUhlenbeckNoise:
    """The exploration noise the config names, in normalised action units."""
    if config.noise == "ou":
        return OrnsteinUhlenbeckNoise(
            act_dim, theta=config.ou_theta, sigma=config.noise_sigma, dt=config.ou_dt, seed=seed
        )
    return GaussianNoise(act_dim, sigma=config.noise_sigma, seed=seed)


def make_adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam with PyTorch's defaults (betas 0.9, 0.999, eps 1e-8), run as one fused kernel where the device has one.

    Speed (benchmarks/speed.py): fused=True does the whole step, for every tensor, in a single pass over memory,
    about 0.15 ms less per optimiser step than foreach on a CPU. Same maths as the textbook Adam, elementwise.
    """
    params = list(params)
    if all(p.device.type in ("cpu", "cuda") for p in params):
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, foreach=True)


class DDPGAgent:
    """Everything that learns. Build it with the env's sizes and bounds; `act` picks actions, `update` learns."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        action_low,
        action_high,
        config: DDPGConfig | None = None,
        seed: int | None = None,
        *,
        actor: nn.Module | None = None,
        critics: list[nn.Module] | None = None,
        actor_target: nn.Module | None = None,
        critic_targets: list[nn.Module] | None = None,
        actor_optimizer: torch.optim.Optimizer | None = None,
        critic_optimizer: torch.optim.Optimizer | None = None,
        generator: torch.Generator | None = None,
    ):
        """Networks, targets and optimisers are built from the config unless given (given ones are used as they are;
        targets not given start as copies of the networks). generator: the torch RNG of TD3's target noise (default:
        torch's global one)."""
        self.config = config = config or DDPGConfig()
        self.device = resolve_device(config.device)
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.action_low = np.asarray(action_low, dtype=np.float32).reshape(act_dim)
        self.action_high = np.asarray(action_high, dtype=np.float32).reshape(act_dim)
        if seed is not None:
            torch.manual_seed(seed)  # the initial weights
        self.actor = actor if actor is not None else Actor(obs_dim, act_dim, self.action_low, self.action_high,
                                                            config.hidden).to(self.device)
        n_critics = 2 if config.twin_critics else 1
        self.critics = critics if critics is not None else [
            Critic(obs_dim, act_dim, config.hidden).to(self.device) for _ in range(n_critics)
        ]
        if len(self.critics) != n_critics:
            raise ValueError(f"DDPGAgent: the config asks for {n_critics} critic(s), {len(self.critics)} were given")
        # Target networks start as exact copies and are only ever moved by soft_update, never by an optimiser.
        if actor_target is None:
            actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        if critic_targets is None:
            critic_targets = [copy.deepcopy(c).requires_grad_(False) for c in self.critics]
        self.actor_target, self.critic_targets = actor_target, critic_targets
        if actor_optimizer is None:
            actor_optimizer = make_adam(self.actor.parameters(), config.actor_lr)
        if critic_optimizer is None:
            critic_params = [p for c in self.critics for p in c.parameters()]
            critic_optimizer = make_adam(critic_params, config.critic_lr, config.critic_weight_decay)
        self.actor_optimizer, self.critic_optimizer = actor_optimizer, critic_optimizer
        self.noise = make_noise(config, act_dim, seed)
        self.updates = 0  # critic updates done so far
        self.generator = generator
        self._low = torch.as_tensor(self.action_low, device=self.device)
        self._high = torch.as_tensor(self.action_high, device=self.device)

    @property
    def critic(self) -> Critic:
        """The (first) critic, the one the actor follows."""
        return self.critics[0]

    def start_episode(self) -> None:
        """Called when an episode starts: the exploration noise starts again from its mean (OU carries state)."""
        self.noise.reset()

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """The policy's action for one observation (obs_dim,) -> (act_dim,), or a batch (N, obs_dim) -> (N, act_dim).

        explore=True adds the exploration noise (scaled from normalised units to the env's) and clips to the bounds.
        """
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        if obs_t.shape[-1] != self.obs_dim or obs_t.ndim not in (1, 2):
            raise ValueError(
                f"act expects obs of shape ({self.obs_dim},) or (N, {self.obs_dim}), got {tuple(obs_t.shape)}"
            )
        action = self.actor(obs_t.reshape(-1, self.obs_dim)).cpu().numpy().reshape(*obs_t.shape[:-1], self.act_dim)
        return noisy_action(action, self.noise, self.action_low, self.action_high) if explore else action

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One update step: td3_update when any TD3 difference is switched on in the config, else ddpg_update."""
        return (ddpg_update if self.config.algo == "ddpg" else td3_update)(self, batch)

    def state_dict(self) -> dict:
        """Weights, targets, optimiser moments, noise state and update count (for exact resume)."""
        return {
            "actor": self.actor.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critics": [c.state_dict() for c in self.critics],
            "critic_targets": [c.state_dict() for c in self.critic_targets],
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "noise": {k: v for k, v in vars(self.noise).items() if k != "rng"}
            | {"rng": self.noise.rng.bit_generator.state},
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict, weights_only: bool = False) -> None:
        """Restore from state_dict(); weights_only=True loads just the networks (enough to evaluate)."""
        load_networks(self, state, weights_only)
        if weights_only:
            return
        self.actor_target.load_state_dict(state["actor_target"])
        noise = dict(state["noise"])
        self.noise.rng.bit_generator.state = noise.pop("rng")
        vars(self.noise).update(noise)
        self.updates = state["updates"]


def load_networks(agent, state: dict, weights_only: bool) -> None:
    """What DDPGAgent and sac.SACAgent load alike: the actor and the critics (enough to evaluate) and, unless
    weights_only, the target critics and both optimisers."""
    agent.actor.load_state_dict(state["actor"])
    if len(state["critics"]) != len(agent.critics):
        raise ValueError(f"the saved agent has {len(state['critics'])} critic(s), this one has {len(agent.critics)}")
    for critic, saved in zip(agent.critics, state["critics"]):
        critic.load_state_dict(saved)
    if weights_only:
        return
    for target, saved in zip(agent.critic_targets, state["critic_targets"]):
        target.load_state_dict(saved)
    agent.actor_optimizer.load_state_dict(state["actor_optimizer"])
    agent.critic_optimizer.load_state_dict(state["critic_optimizer"])


def noisy_action(action: np.ndarray, noise, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """a = clip(mu(s) + scale * noise, low, high): the noise is in normalised units, scale = (high - low) / 2."""
    return np.clip(action + (high - low) / 2 * noise(), low, high).astype(np.float32)


# ----- the update: DDPG, and TD3 as DDPG with three differences ---------------------------------------------------
#
# Both return detached scalars: critic_loss, actor_loss (NaN on steps without an actor update) and mean_q.


def ddpg_update(agent: DDPGAgent, batch: Batch) -> dict[str, torch.Tensor]:
    """One DDPG update: the critic regresses onto y = r + gamma (1 - d) Q'(s', mu'(s')), the actor climbs
    Q(s, mu(s)), the targets follow by Polyak averaging."""
    obs, actions, rewards, next_obs, terminated = batch
    with torch.no_grad():  # 1. The TD target, from the target networks, without gradients.
        next_q = agent.critic_targets[0](next_obs, agent.actor_target(next_obs))
        y = td_target(rewards, terminated, next_q, agent.config.gamma)
    loss_q, mean_q = critic_step(agent, obs, actions, y)  # 2. The critic.
    loss_pi = actor_step(agent, obs)  # 3. The actor, then the targets.
    follow_targets(agent)
    return {"critic_loss": loss_q, "actor_loss": loss_pi, "mean_q": mean_q}


def td3_update(agent: DDPGAgent, batch: Batch) -> dict[str, torch.Tensor]:
    """One TD3 update: ddpg_update with target policy smoothing, clipped double Q and delayed actor updates."""
    obs, actions, rewards, next_obs, terminated = batch
    with torch.no_grad():  # 1. The TD target, from the target networks, without gradients.
        next_actions = smoothed(agent, agent.actor_target(next_obs))  # TD3 difference 1: target policy smoothing
        next_q = functools.reduce(torch.min, [t(next_obs, next_actions) for t in agent.critic_targets])  # 2: min Q
        y = td_target(rewards, terminated, next_q, agent.config.gamma)
    loss_q, mean_q = critic_step(agent, obs, actions, y)  # 2. The critic(s).
    loss_pi = torch.tensor(float("nan"))
    if agent.updates % agent.config.policy_delay == 0:  # TD3 difference 3: the actor and targets every d updates
        loss_pi = actor_step(agent, obs)  # 3. The actor, then the targets.
        follow_targets(agent)
    return {"critic_loss": loss_q, "actor_loss": loss_pi, "mean_q": mean_q}


def smoothed(agent: DDPGAgent, next_actions: torch.Tensor) -> torch.Tensor:
    """a' + clip(eps, -c, c) * scale, clipped to the bounds, eps ~ N(0, target_policy_noise^2) (normalised units).

    next_actions (B, act_dim) -> (B, act_dim); unchanged when target_policy_noise is 0."""
    cfg = agent.config
    if cfg.target_policy_noise == 0:
        return next_actions
    eps = torch.randn(next_actions.shape, generator=agent.generator, device=next_actions.device)
    eps = (eps * cfg.target_policy_noise).clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
    return torch.max(torch.min(next_actions + eps * agent.actor.action_scale, agent._high), agent._low)


def critic_step(
    agent: DDPGAgent, obs: torch.Tensor, actions: torch.Tensor, y: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """One gradient step of every critic on sum_k mean (Q_k(s, a) - y)^2; returns that loss and mean Q_1(s, a)."""
    qs = [critic(obs, actions) for critic in agent.critics]
    loss_q = sum(critic_loss(q, y) for q in qs)
    agent.critic_optimizer.zero_grad(set_to_none=True)
    loss_q.backward()
    agent.critic_optimizer.step()
    agent.updates += 1
    return loss_q.detach(), qs[0].detach().mean()


def actor_step(agent: DDPGAgent, obs: torch.Tensor) -> torch.Tensor:
    """One gradient step of the actor on -mean Q_1(s, mu(s)); returns that loss."""
    # The actor's gradient flows *through* the critic to the action, but the critic's own weight gradients
    # would be thrown away: freeze it so backward() does not compute them (less work, the same actor step).
    agent.critic.requires_grad_(False)
    try:
        loss_pi = actor_loss(agent.critic(obs, agent.actor(obs)))
        agent.actor_optimizer.zero_grad(set_to_none=True)
        loss_pi.backward()
    finally:
        agent.critic.requires_grad_(True)
    agent.actor_optimizer.step()
    return loss_pi.detach()


def follow_targets(agent: DDPGAgent) -> None:
    """theta' <- tau theta + (1 - tau) theta' for the target actor and every target critic."""
    soft_update(agent.actor_target, agent.actor, agent.config.tau)
    for target, critic in zip(agent.critic_targets, agent.critics):
        soft_update(target, critic, agent.config.tau)
