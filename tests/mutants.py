"""Mutants: copies of solutions/ with one classic DDPG bug each, and the graded test that must catch it.

Each mutant replaces one exact snippet of one solution file (the snippet must occur exactly once, so a mutant whose
snippet was edited away fails loudly instead of silently testing nothing). tests/test_grader.py grades every mutant
on the exercise it breaks and checks that `catches` fails with a message matching `message`.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Mutant:
    name: str  # the bug, as a student would name it
    file: str  # the solution module it changes
    original: str  # an exact snippet of that file (occurs once)
    replacement: str
    catches: str  # id of the graded test that must lose its points
    message: str  # a regex the failure message must match (it names the mistake)

    @property
    def exercise(self) -> str:
        return self.file[:4]

    def apply(self, solutions: Path, dest: Path) -> Path:
        """Copy solutions/ to dest with this mutation applied; returns dest."""
        shutil.copytree(solutions, dest, ignore=shutil.ignore_patterns("__pycache__"))
        path = dest / self.file
        text = path.read_text()
        count = text.count(self.original)
        if count != 1:
            raise AssertionError(f"mutant {self.name!r}: its snippet occurs {count} times in solutions/{self.file}, "
                                 "expected exactly once; update the mutant to match the solution")
        path.write_text(text.replace(self.original, self.replacement))
        return dest


_DEQUE_BUFFER = '''class ReplayBuffer:
    """The classic slow buffer: a deque of tuples, sampled with random.sample."""

    def __init__(self, capacity, obs_dim, act_dim, seed=None):
        import collections
        import random

        self.memory = collections.deque(maxlen=capacity)
        self.rng = random.Random(seed)

    def __len__(self):
        return len(self.memory)

    def add(self, obs, action, reward, next_obs, terminated):
        self.memory.append((obs, action, reward, next_obs, float(terminated)))

    def sample(self, batch_size):
        rows = self.rng.sample(self.memory, batch_size)
        return Batch(*(torch.as_tensor(np.array(column), dtype=torch.float32) for column in zip(*rows)))


class _ReplacedReplayBuffer:'''

MUTANTS: list[Mutant] = [
    # ---- the six bugs of exercise 9, in the exercise that teaches each part ----
    Mutant("critic returns (B, 1): broadcasting against (B,)", "ex03_networks.py",
           "        return self.net(x).squeeze(-1)", "        return self.net(x)",
           "ex03.critic_output_shape", r"\(B, 1\).*broadcasts"),
    Mutant("time limit stored as terminal", "ex07_ddpg.py",
           "        buffer.add(obs, action, reward, next_obs, terminated)",
           "        buffer.add(obs, action, reward, next_obs, terminated or truncated)",
           "ex07.truncation_is_not_terminal", r"time limit.*stored as terminal"),
    Mutant("unscaled tanh output", "ex03_networks.py",
           "        return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias",
           "        return torch.tanh(self.net(obs))",
           "ex03.actor_respects_bounds", r"not scaled"),
    Mutant("uniform OU increments", "ex05_noise.py",
           "        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.act_dim)",
           "        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.random(self.act_dim)",
           "ex05.ou_increments_gaussian", r"uniform"),
    Mutant("gradients flow into the target (TD target not detached)", "ex06_losses.py",
           "    return y.detach()", "    return y",
           "ex06.td_target_no_gradient", r"gradient would flow into the\s+target"),
    Mutant("deque replay buffer (O(n) sampling)", "ex02_replay_buffer.py",
           "class ReplayBuffer:", _DEQUE_BUFFER,
           "ex02.storage_preallocated", r"deque.*O\(n\)"),
    # ---- the same six, in exercise 9's fixes ----
    Mutant("ex09: TD target broadcasts (B,) + (B, 1)", "ex09_debugging.py",
           "        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs)).reshape(-1)",
           "        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))",
           "ex09.fixed_td_target_shape", r"\(8, 8\).*broadcast"),
    Mutant("ex09: time limit treated as terminal", "ex09_debugging.py",
           "    return bool(terminated)", "    return bool(terminated or truncated)",
           "ex09.truncation_bootstraps", r"time limit.*not a terminal state"),
    Mutant("ex09: unscaled tanh output", "ex09_debugging.py",
           "        return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias",
           "        return torch.tanh(self.net(obs))",
           "ex09.fixed_actor_range", r"not scaled"),
    Mutant("ex09: uniform OU increments", "ex09_debugging.py",
           "        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.act_dim)",
           "        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.random(self.act_dim)",
           "ex09.fixed_ou_gaussian", r"uniform"),
    Mutant("ex09: gradients flow into the target networks", "ex09_debugging.py",
           "    with torch.no_grad():\n"
           "        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs)).reshape(-1)\n"
           "        return batch.rewards + gamma * (1.0 - batch.terminated) * next_q",
           "    next_q = critic_target(batch.next_obs, actor_target(batch.next_obs)).reshape(-1)\n"
           "    return batch.rewards + gamma * (1.0 - batch.terminated) * next_q",
           "ex09.fixed_update_leaves_target_alone", r"target networks have gradients.*no_grad"),
    Mutant("ex09: deque replay buffer", "ex09_debugging.py",
           "class FixedReplayBuffer:",
           "class FixedReplayBuffer(BuggyReplayBuffer):\n"
           "    def __init__(self, capacity, obs_dim, act_dim, seed=None):\n"
           "        super().__init__(capacity, seed)\n\n\n"
           "class _ReplacedFixedReplayBuffer:",
           "ex09.fixed_buffer_preallocated", r"deque.*O\(n\)"),
    # ---- the other classic bugs the issue names ----
    Mutant("reversed soft update (tau and 1 - tau swapped)", "ex04_target_networks.py",
           "        t.mul_(1.0 - tau).add_(s, alpha=tau)", "        t.mul_(tau).add_(s, alpha=1.0 - tau)",
           "ex04.soft_update_matches_reference", r"swapped\s+tau and 1 - tau"),
    Mutant("OU noise never reset", "ex05_noise.py",
           "        self.x = np.full(self.act_dim, self.mu, dtype=np.float64)", "        pass",
           "ex05.ou_reset", r"reset\(\) must put it back at mu"),
    Mutant("noise not reset at episode ends (training loop)", "ex07_ddpg.py",
           "            noise.reset()  # Pitfall: OU noise has memory; start every episode from mu.",
           "            pass",
           "ex07.loop_resets_noise", r"noise\.reset\(\) was called 0 time"),
    Mutant("replay buffer that never overwrites", "ex02_replay_buffer.py",
           "        i = self.index\n        self.obs[i] = obs",
           "        if self.size == self.capacity:\n            return  # full: new transitions are dropped\n"
           "        i = self.index\n        self.obs[i] = obs",
           "ex02.ring_overwrites_oldest", r"never overwrites"),
    Mutant("wrong discount: the return discounts the first reward", "ex01_mdp.py",
           "        g = float(r) + gamma * g", "        g = gamma * (float(r) + g)",
           "ex01.discounted_return", r"off by\s+one step"),
    Mutant("wrong discount: gamma missing from the TD target", "ex06_losses.py",
           "    y = reward + gamma * (1.0 - terminated) * next_q", "    y = reward + (1.0 - terminated) * next_q",
           "ex06.td_target_matches_reference", r"gamma is missing"),
    Mutant("actor loss with the wrong sign", "ex06_losses.py",
           "    return -q_of_policy.mean()", "    return q_of_policy.mean()",
           "ex06.actor_loss", r"sign is wrong"),
    # ---- a few more that students write ----
    Mutant("forgot obs = next_obs", "ex07_ddpg.py",
           "        obs = next_obs  # Pitfall: easy to forget, and then the agent keeps acting on the first "
           "observation.",
           "        pass",
           "ex07.loop_chains_observations", r"set obs = next_obs"),
    Mutant("TD target from the online networks", "ex07_ddpg.py",
           "        next_q = agent.critic_target(next_obs, agent.actor_target(next_obs))",
           "        next_q = agent.critic(next_obs, agent.actor(next_obs))",
           "ex07.update_matches_reference", r"TARGET actor and critic"),
    Mutant("actor optimiser also steps the critic", "ex07_ddpg.py",
           "    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=config.actor_lr)",
           "    actor_optimizer = torch.optim.Adam([*actor.parameters(), *critic.parameters()], lr=config.actor_lr)",
           "ex07.make_agent", r"actor_optimizer must hold exactly"),
    Mutant("TD3: max instead of min of the two critics", "ex08_td3.py",
           "    return torch.min(critic_target_1(next_obs, next_actions), critic_target_2(next_obs, next_actions))",
           "    return torch.max(critic_target_1(next_obs, next_actions), critic_target_2(next_obs, next_actions))",
           "ex08.clipped_double_q", r"MAXIMUM"),
    Mutant("TD3: no policy delay", "ex08_td3.py",
           "    if agent.updates % config.policy_delay == 0:", "    if True:",
           "ex08.policy_delay", r"wait for the second"),
]
