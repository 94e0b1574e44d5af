"""DDPGAgent: the actor, the critic(s), their target copies, optimisers, exploration noise and one update step.

TD3 is not a subclass: it is three switches in the config (twin_critics, target_policy_noise, policy_delay).
Shapes: obs (B, obs_dim), actions (B, act_dim), rewards / terminated / Q (B,).
"""

from __future__ import annotations

import copy

import numpy as np
import torch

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
    ):
        self.config = config = config or DDPGConfig()
        self.device = resolve_device(config.device)
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.action_low = np.asarray(action_low, dtype=np.float32).reshape(act_dim)
        self.action_high = np.asarray(action_high, dtype=np.float32).reshape(act_dim)
        if seed is not None:
            torch.manual_seed(seed)  # the initial weights
        self.actor = Actor(obs_dim, act_dim, self.action_low, self.action_high, config.hidden).to(self.device)
        self.critics = [
            Critic(obs_dim, act_dim, config.hidden).to(self.device) for _ in range(2 if config.twin_critics else 1)
        ]
        # Target networks start as exact copies and are only ever moved by soft_update, never by an optimiser.
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_targets = [copy.deepcopy(c).requires_grad_(False) for c in self.critics]
        self.actor_optimizer = make_adam(self.actor.parameters(), config.actor_lr)
        self.critic_optimizer = make_adam(
            [p for c in self.critics for p in c.parameters()], config.critic_lr, config.critic_weight_decay
        )
        self.noise = make_noise(config, act_dim, seed)
        self.updates = 0  # critic updates done so far
        self._low = torch.as_tensor(self.action_low, device=self.device)
        self._high = torch.as_tensor(self.action_high, device=self.device)

    @property
    def critic(self) -> Critic:
        """The (first) critic, the one the actor follows."""
        return self.critics[0]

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
        if explore:
            scale = (self.action_high - self.action_low) / 2
            action = np.clip(action + scale * self.noise(), self.action_low, self.action_high).astype(np.float32)
        return action

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step of the critic(s), and (every policy_delay steps) of the actor and the targets.

        Returns detached scalars: critic_loss, actor_loss (NaN on steps without an actor update), mean_q.
        """
        cfg = self.config
        obs, actions, rewards, next_obs, terminated = batch
        # 1. The TD target, computed without gradients from the target networks.
        with torch.no_grad():
            next_actions = self.actor_target(next_obs)
            if cfg.target_policy_noise > 0:  # TD3: target policy smoothing
                scale = self.actor.action_scale
                eps = (torch.randn_like(next_actions) * cfg.target_policy_noise).clamp(
                    -cfg.target_noise_clip, cfg.target_noise_clip
                )
                next_actions = torch.max(torch.min(next_actions + eps * scale, self._high), self._low)
            next_q = self.critic_targets[0](next_obs, next_actions)
            for target in self.critic_targets[1:]:  # TD3: clipped double Q, the smaller of the two
                next_q = torch.min(next_q, target(next_obs, next_actions))
            y = td_target(rewards, terminated, next_q, cfg.gamma)
        # 2. The critic(s): regress Q(s, a) onto y.
        qs = [critic(obs, actions) for critic in self.critics]
        loss_q = sum(critic_loss(q, y) for q in qs)
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_optimizer.step()
        self.updates += 1
        loss_pi = torch.tensor(float("nan"))
        # 3. The actor and the targets, every policy_delay critic updates (1 for DDPG).
        if self.updates % cfg.policy_delay == 0:
            # The actor's gradient flows *through* the critic to the action, but the critic's own weight gradients
            # would be thrown away: freeze it so backward() does not compute them (less work, the same actor step).
            self.critic.requires_grad_(False)
            try:
                loss_pi = actor_loss(self.critic(obs, self.actor(obs)))
                self.actor_optimizer.zero_grad(set_to_none=True)
                loss_pi.backward()
            finally:
                self.critic.requires_grad_(True)
            self.actor_optimizer.step()
            soft_update(self.actor_target, self.actor, cfg.tau)
            for target, critic in zip(self.critic_targets, self.critics):
                soft_update(target, critic, cfg.tau)
        return {"critic_loss": loss_q.detach(), "actor_loss": loss_pi.detach(), "mean_q": qs[0].detach().mean()}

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
        self.actor.load_state_dict(state["actor"])
        if len(state["critics"]) != len(self.critics):
            raise ValueError(f"the saved agent has {len(state['critics'])} critic(s), this one has {len(self.critics)}")
        for critic, saved in zip(self.critics, state["critics"]):
            critic.load_state_dict(saved)
        if weights_only:
            return
        self.actor_target.load_state_dict(state["actor_target"])
        for target, saved in zip(self.critic_targets, state["critic_targets"]):
            target.load_state_dict(saved)
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        noise = dict(state["noise"])
        self.noise.rng.bit_generator.state = noise.pop("rng")
        vars(self.noise).update(noise)
        self.updates = state["updates"]
