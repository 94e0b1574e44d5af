"""DDPGConfig: every hyperparameter in one place, and the named presets.

Presets (pick one with `preset("name")` or `--preset name` on the command line):
- "pendulum" (the default): tuned here to solve Pendulum-v1 in a few thousand steps on a laptop CPU.
- "paper": the settings of Lillicrap et al., "Continuous control with deep reinforcement learning" (ICLR 2016),
  section 7 (Adam, lr 1e-4 / 1e-3, L2 1e-2 on the critic, tau 1e-3, 400-300 nets, batch 64, OU noise).
- "article": the settings of the seed article's PyTorch listing (its learning rates are swapped relative to
  the paper; its noise is Gaussian 0.1 N*m), for comparison. Only its settings: none of its bugs.
Algorithms are data (ALGORITHMS): TD3 (Fujimoto et al., 2018) is DDPG's config with three differences, each one
field; SAC (Haarnoja et al., 2018) is twin critics plus a stochastic, entropy-regularised policy (max_entropy).
`with_algo(config, "td3")` / `"sac"` sets them, `with_algo(config, "ddpg")` resets them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

# Each algorithm as the values it gives the fields where it differs from another. TD3's three differences:
# clipped double Q (twin_critics), target policy smoothing (target_policy_noise, clipped at target_noise_clip)
# and delayed actor and target updates (policy_delay). The values are those of Fujimoto et al. (2018), section 5.
# SAC keeps TD3's twin critics, drops the target actor and the smoothing (its next action is sampled from the policy
# itself) and updates every step, as Haarnoja et al. (2018b) do.
ALGORITHMS: dict[str, dict[str, object]] = {
    "ddpg": {"twin_critics": False, "target_policy_noise": 0.0, "target_noise_clip": 0.5, "policy_delay": 1,
             "max_entropy": False},
    "td3": {"twin_critics": True, "target_policy_noise": 0.2, "target_noise_clip": 0.5, "policy_delay": 2,
            "max_entropy": False},
    "sac": {"twin_critics": True, "target_policy_noise": 0.0, "target_noise_clip": 0.5, "policy_delay": 1,
            "max_entropy": True},
}  # fmt: skip
ALGOS = tuple(ALGORITHMS)
NOISE_TYPES = ("gaussian", "ou")


@dataclass(frozen=True)
class DDPGConfig:
    """Hyperparameters of DDPG (and TD3). Action-noise sigmas are in normalised units (fraction of (high - low) / 2)."""

    # Networks and optimisers
    hidden: tuple[int, ...] = (256, 256)  # hidden layer sizes of the actor and of each critic
    actor_lr: float = 1e-3  # Adam learning rate of the actor
    critic_lr: float = 1e-3  # Adam learning rate of the critic(s)
    critic_weight_decay: float = 0.0  # L2 penalty on the critic's weights (the paper used 1e-2)
    # The Bellman backup
    gamma: float = 0.99  # discount factor
    tau: float = 0.005  # soft target update rate: target <- tau * online + (1 - tau) * target
    # Experience replay
    buffer_size: int = 100_000  # replay capacity in transitions
    batch_size: int = 256  # transitions per gradient step
    learning_starts: int = 1_000  # env steps with uniform random actions before any update
    updates_per_step: int = 1  # gradient steps per env step once learning has started
    # Exploration
    noise: str = "gaussian"  # "gaussian" or "ou" (Ornstein-Uhlenbeck)
    noise_sigma: float = 0.1  # std of the action noise (Gaussian) or sigma of the OU process, normalised units
    ou_theta: float = 0.15  # OU mean-reversion rate
    ou_dt: float = 1.0  # OU time step; correlation time is about 1 / (ou_theta * ou_dt) env steps
    # TD3 (Fujimoto et al., 2018); all off gives plain DDPG
    twin_critics: bool = False  # learn two critics and bootstrap from the smaller target Q (clipped double Q)
    target_policy_noise: float = 0.0  # std of the noise added to the target action (target policy smoothing)
    target_noise_clip: float = 0.5  # that noise is clipped to +-target_noise_clip (normalised units)
    policy_delay: int = 1  # update the actor and the targets once every policy_delay critic updates
    # SAC (Haarnoja et al., 2018); off gives DDPG or TD3
    max_entropy: bool = False  # a tanh-Gaussian policy maximising return + alpha * entropy (SAC); noise_* unused
    init_alpha: float = 1.0  # SAC: the temperature alpha at the start
    alpha_lr: float = 1e-3  # SAC: Adam learning rate of log(alpha), tuned towards target_entropy (0: alpha stays)
    target_entropy: float | None = None  # SAC: the policy entropy alpha is tuned towards; None: -act_dim
    # Evaluation, logging, checkpoints
    eval_every: int = 1_000  # env steps between deterministic evaluations (0: only at the end)
    eval_episodes: int = 20  # episodes per evaluation, on fixed seeds independent of the training seed
    checkpoint_every: int = 5_000  # env steps between checkpoints (one is always written at the end)
    # Where to run
    device: str = "auto"  # "auto" (CUDA if present, else CPU), "cpu" or "cuda"
    torch_threads: int = 1  # CPU threads for torch; 1 is fastest for these small networks on 2 cores
    name: str = field(default="custom", compare=False)  # which preset this came from (for logs only)

    def __post_init__(self) -> None:
        problems = []
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            problems.append(f"hidden must be a non-empty tuple of positive sizes, got {self.hidden!r}")
        for name in ("actor_lr", "critic_lr"):
            if not getattr(self, name) > 0:
                problems.append(f"{name} must be > 0, got {getattr(self, name)}")
        if self.critic_weight_decay < 0:
            problems.append(f"critic_weight_decay must be >= 0, got {self.critic_weight_decay}")
        if not 0 <= self.gamma <= 1:
            problems.append(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0 <= self.tau <= 1:
            problems.append(f"tau must be in [0, 1], got {self.tau}")
        for name in ("buffer_size", "batch_size", "updates_per_step", "policy_delay", "eval_episodes", "torch_threads"):
            if int(getattr(self, name)) < 1:
                problems.append(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("learning_starts", "eval_every", "checkpoint_every"):
            if int(getattr(self, name)) < 0:
                problems.append(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.batch_size > self.buffer_size:
            problems.append(f"batch_size ({self.batch_size}) cannot exceed buffer_size ({self.buffer_size})")
        if self.noise not in NOISE_TYPES:
            problems.append(f"noise must be one of {NOISE_TYPES}, got {self.noise!r}")
        for name in ("noise_sigma", "ou_theta", "target_policy_noise", "target_noise_clip"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.init_alpha <= 0 or self.alpha_lr < 0:
            problems.append(f"init_alpha must be > 0 and alpha_lr >= 0, got {self.init_alpha} and {self.alpha_lr}")
        if self.max_entropy and self.target_policy_noise > 0:
            problems.append("target_policy_noise must be 0 with max_entropy (SAC samples its next action instead)")
        if self.ou_dt <= 0:
            problems.append(f"ou_dt must be > 0, got {self.ou_dt}")
        if self.device not in ("auto", "cpu", "cuda") and not str(self.device).startswith("cuda:"):
            problems.append(f"device must be 'auto', 'cpu' or 'cuda', got {self.device!r}")
        if problems:
            raise ValueError("invalid DDPGConfig: " + "; ".join(problems))
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @property
    def algo(self) -> str:
        """ "sac" with max_entropy; else "ddpg" when none of TD3's differences is on, else "td3" (an ablation, with
        only some on, is a TD3 too: it runs agent.td3_update)."""
        if self.max_entropy:
            return "sac"
        ddpg = ALGORITHMS["ddpg"]
        differs = [k for k in ("twin_critics", "target_policy_noise", "policy_delay") if getattr(self, k) != ddpg[k]]
        return "td3" if differs else "ddpg"

    def replace(self, **changes) -> DDPGConfig:
        """A copy with some fields changed (unknown field names raise a clear error)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            valid = ", ".join(f.name for f in dataclasses.fields(self))
            raise ValueError(f"unknown DDPGConfig field(s) {unknown}; valid fields: {valid}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> DDPGConfig:
        return cls().replace(**{k: (tuple(v) if k == "hidden" else v) for k, v in values.items()})


PRESETS: dict[str, DDPGConfig] = {
    # Tuned on Pendulum-v1 here (see benchmarks/pendulum.py): small nets keep each update cheap on a CPU,
    # gamma 0.98 as in the RL Zoo (a 50-step horizon is plenty for a swing-up), a short random warm-up.
    "pendulum": DDPGConfig(
        name="pendulum",
        hidden=(64, 64),
        actor_lr=1e-3,
        critic_lr=1e-3,
        gamma=0.98,
        tau=0.005,
        buffer_size=100_000,
        batch_size=128,
        learning_starts=1_000,
        noise="gaussian",
        noise_sigma=0.1,
    ),
    "paper": DDPGConfig(
        name="paper",
        hidden=(400, 300),
        actor_lr=1e-4,
        critic_lr=1e-3,
        critic_weight_decay=1e-2,
        gamma=0.99,
        tau=0.001,
        buffer_size=1_000_000,
        batch_size=64,
        learning_starts=64,
        noise="ou",
        noise_sigma=0.2,
        ou_theta=0.15,
        ou_dt=1.0,
    ),
    "article": DDPGConfig(
        name="article",
        hidden=(256, 256),
        actor_lr=1e-3,
        critic_lr=1e-4,
        gamma=0.99,
        tau=0.001,
        buffer_size=1_000_000,
        batch_size=64,
        learning_starts=64,
        noise="gaussian",
        noise_sigma=0.05,
    ),
}


def preset(name: str = "pendulum", algo: str | None = None, **overrides) -> DDPGConfig:
    """The named preset, as an algorithm of ALGORITHMS if algo is given, with optional field overrides:
    preset("pendulum", "td3", batch_size=64). The one way a preset, an algorithm and changes make a config."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}")
    config = with_algo(PRESETS[name], algo) if algo is not None else PRESETS[name]
    return config.replace(**overrides) if overrides else config


def with_algo(config: DDPGConfig, algo: str) -> DDPGConfig:
    """The config with the fields of ALGORITHMS[algo] set ("td3": its three differences on; "ddpg": all off)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGORITHMS)}")
    return config.replace(**ALGORITHMS[algo])
