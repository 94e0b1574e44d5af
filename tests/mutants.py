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
           "    buffer.add(obs, action, reward, next_obs, terminated)",
           "    buffer.add(obs, action, reward, next_obs, terminated or truncated)",
           "ex07.store_transition", r"time limit.*stored as terminal"),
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
    Mutant("ex09: critic returns (B, 1): broadcasting against (B,)", "ex09_debugging.py",
           "        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)",
           "        return self.net(torch.cat([obs, action], dim=-1))",
           "ex09.fixed_critic_shape", r"\(B, 1\).*broadcasts"),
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
           "        next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))\n"
           "    y = fixed_td_target(",
           "    next_q = critic_target(batch.next_obs, actor_target(batch.next_obs))\n"
           "    y = buggy_td_target(",
           "ex09.fixed_update_leaves_target_alone", r"target networks have gradients"),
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
           "        noise.reset()  # a fresh episode starts the noise afresh",
           "        pass",
           "ex07.end_of_step", r"noise was reset 0 time"),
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
           "    state.obs = next_obs  # move on: the next action is chosen in s'",
           "    pass",
           "ex07.loop_trace", r"did not move on to s'"),
    Mutant("TD target from the online networks", "ex07_ddpg.py",
           "        next_q = agent.critic_target(next_obs, agent.actor_target(next_obs))",
           "        next_q = agent.critic(next_obs, agent.actor(next_obs))",
           "ex07.update_matches_reference", r"ONLINE actor and critic"),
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
    # ---- issue 12: exercises 02 and 03 ----
    Mutant("sampling from rows never written (capacity instead of size)", "ex02_replay_buffer.py",
           "        idx = self.rng.integers(0, self.size, size=batch_size)",
           "        idx = self.rng.integers(0, self.capacity, size=batch_size)",
           "ex02.sample_uniform_with_replacement", r"never written"),
    Mutant("sampling without replacement", "ex02_replay_buffer.py",
           "        idx = self.rng.integers(0, self.size, size=batch_size)",
           "        idx = self.rng.choice(self.size, size=batch_size, replace=False)",
           "ex02.sample_uniform_with_replacement", r"without replacement"),
    Mutant("off by one: the last stored row is never drawn", "ex02_replay_buffer.py",
           "        idx = self.rng.integers(0, self.size, size=batch_size)",
           "        idx = self.rng.integers(0, self.size - 1, size=batch_size)",
           "ex02.sample_uniform_with_replacement", r"never drawn.*leaves out a stored row"),
    Mutant("the process-wide NumPy RNG instead of self.rng", "ex02_replay_buffer.py",
           "        idx = self.rng.integers(0, self.size, size=batch_size)",
           "        idx = np.random.randint(0, self.size, size=batch_size)",
           "ex02.sample_reproducible", r"random source the whole process shares"),
    Mutant("fields gathered with different row numbers", "ex02_replay_buffer.py",
           "            obs=torch.from_numpy(self.obs[idx]),",
           "            obs=torch.from_numpy(self.obs[self.rng.integers(0, self.size, size=batch_size)]),",
           "ex02.sample_uniform_with_replacement", r"mix different transitions"),
    Mutant("refuses a batch as large as what is stored", "ex02_replay_buffer.py",
           "        if batch_size > self.size:", "        if batch_size >= self.size:",
           "ex02.sample_refuses_too_few", r"exactly 5 transitions"),
    Mutant("size grows past the capacity", "ex02_replay_buffer.py",
           "        self.size = min(self.size + 1, self.capacity)", "        self.size = self.size + 1",
           "ex02.len", r"grows past the capacity"),
    Mutant("float64 storage", "ex02_replay_buffer.py",
           "        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)",
           "        self.obs = np.zeros((capacity, obs_dim))",
           "ex02.storage_preallocated", r"expected dtype float32, got float64"),
    Mutant("ring index wraps one row early", "ex02_replay_buffer.py",
           "        self.index = (i + 1) % self.capacity", "        self.index = (i + 1) % (self.capacity - 1)",
           "ex02.ring_overwrites_oldest", r"3\.\.7 remain|\[5, 6, 7, 3, 4\]"),
    Mutant("question: draws per update instead of per lifetime", "ex02_replay_buffer.py",
           "    return float(batch_size * updates_per_step)",
           "    return float(batch_size * updates_per_step / capacity)",
           "ex02.question_expected_replays", r"in one update"),
    Mutant("question: distinct transitions as if drawn without replacement", "ex02_replay_buffer.py",
           "    return n_stored * (1.0 - (1.0 - 1.0 / n_stored) ** batch_size)",
           "    return float(min(n_stored, batch_size))",
           "ex02.question_distinct_in_batch", r"without replacement"),
    Mutant("every mlp layer starts small", "ex03_networks.py",
           "    last = layers[-1]\n",
           "    for layer in layers[:-1]:\n        if isinstance(layer, nn.Linear):\n"
           "            nn.init.uniform_(layer.weight, -final_init, final_init)\n    last = layers[-1]\n",
           "ex03.mlp", r"only the\s+last layer starts small"),
    Mutant("the last layer's bias keeps its default init", "ex03_networks.py",
           "    nn.init.uniform_(last.bias, -final_init, final_init)\n", "",
           "ex03.mlp", r"biases up to"),
    Mutant("squeeze() without a dimension: Q loses the batch dimension at B = 1", "ex03_networks.py",
           "        return self.net(x).squeeze(-1)", "        return self.net(x).squeeze()",
           "ex03.critic_output_shape", r"batch of 1 \(B = 1\)"),
    Mutant("the critic detaches the action (no dQ/da for the actor)", "ex03_networks.py",
           "        x = torch.cat([obs, action], dim=-1)", "        x = torch.cat([obs, action.detach()], dim=-1)",
           "ex03.gradients_flow", r"no\s+gradient back to the action"),
    Mutant("the actor's forward under torch.no_grad", "ex03_networks.py",
           "        return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias",
           "        with torch.no_grad():\n"
           "            return self.action_scale * torch.tanh(self.net(obs)) + self.action_bias",
           "ex03.gradients_flow", r"carry no gradient"),
    Mutant("critic input in the order [action, obs]", "ex03_networks.py",
           "        x = torch.cat([obs, action], dim=-1)", "        x = torch.cat([action, obs], dim=-1)",
           "ex03.critic_matches_reference", r"observation first"),
    Mutant("action scale twice too large (the full width)", "ex03_networks.py",
           '        self.register_buffer("action_scale", (high - low) / 2)',
           '        self.register_buffer("action_scale", high - low)',
           "ex03.actor_respects_bounds", r"twice too large"),
    Mutant("action bias forgotten (no shift)", "ex03_networks.py",
           '        self.register_buffer("action_bias", (high + low) / 2)',
           '        self.register_buffer("action_bias", torch.zeros_like(low))',
           "ex03.actor_respects_bounds", r"not shifted"),
    Mutant("action bias with a sign slip (the half-width)", "ex03_networks.py",
           '        self.register_buffer("action_bias", (high + low) / 2)',
           '        self.register_buffer("action_bias", (high - low) / 2)',
           "ex03.actor_respects_bounds", r"send tanh = -1 to"),
    Mutant("action scale and bias as plain tensor attributes", "ex03_networks.py",
           '        self.register_buffer("action_scale", (high - low) / 2)\n'
           '        self.register_buffer("action_bias", (high + low) / 2)',
           "        self.action_scale = (high - low) / 2\n        self.action_bias = (high + low) / 2",
           "ex03.actor_scale_is_buffer", r"state_dict has no"),
    Mutant("action scale and bias as trained parameters", "ex03_networks.py",
           '        self.register_buffer("action_scale", (high - low) / 2)\n'
           '        self.register_buffer("action_bias", (high + low) / 2)',
           "        self.action_scale = nn.Parameter((high - low) / 2)\n"
           "        self.action_bias = nn.Parameter((high + low) / 2)",
           "ex03.actor_scale_is_buffer", r"parameters of the actor"),
    Mutant("question: tanh's slope taken at the action itself", "ex03_networks.py",
           "    u = (2.0 * action - (high + low)) / (high - low)", "    u = action",
           "ex03.question_tanh_slope", r"treats the action itself"),
    Mutant("question: parameter count without the biases", "ex03_networks.py",
           "    return sum((n_in + 1) * n_out for n_in, n_out in zip(sizes[:-1], sizes[1:]))",
           "    return sum(n_in * n_out for n_in, n_out in zip(sizes[:-1], sizes[1:]))",
           "ex03.question_parameter_count", r"weights only"),
    # ---- issue 12: exercises 04, 05 and 06 ----
    Mutant("soft update recorded by autograd", "ex04_target_networks.py",
           "    with torch.no_grad():\n        for t, s in zip(target.parameters(), source.parameters()):\n"
           "            t.mul_(1.0 - tau)",
           "    if True:\n        for t, s in zip(target.parameters(), source.parameters()):\n"
           "            t.mul_(1.0 - tau)",
           "ex04.soft_update_in_place_without_grad", r"autograd recorded the update"),
    Mutant("soft update rebinds the loop variable", "ex04_target_networks.py",
           "            t.mul_(1.0 - tau).add_(s, alpha=tau)", "            t = (1.0 - tau) * t + tau * s",
           "ex04.soft_update_matches_reference", r"left the target unchanged"),
    Mutant("soft update replaces the tensors (t.data = ...)", "ex04_target_networks.py",
           "            t.mul_(1.0 - tau).add_(s, alpha=tau)", "            t.data = (1.0 - tau) * t + tau * s",
           "ex04.soft_update_in_place_without_grad", r"new tensors"),
    Mutant("soft update forgets the buffers", "ex04_target_networks.py",
           "            t.mul_(1.0 - tau).add_(s, alpha=tau)\n        for t, s in zip(target.buffers(), "
           "source.buffers()):\n            t.copy_(s)\n",
           "            t.mul_(1.0 - tau).add_(s, alpha=tau)\n",
           "ex04.soft_update_copies_buffers", r"buffers were not copied"),
    Mutant("hard update forgets the buffers", "ex04_target_networks.py",
           "            t.copy_(s)\n        for t, s in zip(target.buffers(), source.buffers()):\n            "
           "t.copy_(s)\n    # END SOLUTION\n\n\n# ---- questions",
           "            t.copy_(s)\n    # END SOLUTION\n\n\n# ---- questions",
           "ex04.hard_update", r"buffers were not copied"),
    Mutant("target network not frozen", "ex04_target_networks.py",
           "    target.requires_grad_(False)\n", "",
           "ex04.make_target", r"still require grad"),
    Mutant("target network as a shallow copy", "ex04_target_networks.py",
           "    target = copy.deepcopy(net)", "    target = copy.copy(net)",
           "ex04.make_target", r"share tensors"),
    Mutant("half-life answered with the time constant 1/tau", "ex04_target_networks.py",
           "    return math.log(0.5) / math.log(1.0 - tau)", "    return 1.0 / tau",
           "ex04.question_half_life", r"time constant"),
    Mutant("target lag answered with tau", "ex04_target_networks.py",
           "    return (1.0 - tau) / tau", "    return tau",
           "ex04.question_lag", r"weight of the update"),
    Mutant("Gaussian noise not scaled by sigma", "ex05_noise.py",
           "        return self.sigma * self.rng.standard_normal(self.act_dim)",
           "        return self.rng.standard_normal(self.act_dim)",
           "ex05.gaussian_matches_reference", r"not scaled by sigma"),
    Mutant("OU kick proportional to dt", "ex05_noise.py",
           "        diffusion = self.sigma * np.sqrt(self.dt)", "        diffusion = self.sigma * self.dt",
           "ex05.ou_matches_reference", r"about sigma \* dt"),
    Mutant("OU kick independent of dt", "ex05_noise.py",
           "        diffusion = self.sigma * np.sqrt(self.dt)", "        diffusion = self.sigma",
           "ex05.ou_small_dt", r"whatever dt"),
    Mutant("OU pull without dt", "ex05_noise.py",
           "        drift = self.theta * (self.mu - self.x) * self.dt",
           "        drift = self.theta * (self.mu - self.x)",
           "ex05.ou_stationary_spread", r"settled variance"),
    Mutant("OU noise returns its own state", "ex05_noise.py",
           "        return self.x.copy()", "        return self.x",
           "ex05.ou_matches_reference", r"returns self\.x itself"),
    Mutant("exploration noise added in normalised units", "ex05_noise.py",
           "    noisy = np.asarray(action) + scale * noise()", "    noisy = np.asarray(action) + noise()",
           "ex05.explore", r"normalised units, without"),
    Mutant("exploration clips before adding the noise", "ex05_noise.py",
           "    noisy = np.asarray(action) + scale * noise()\n"
           "    return np.clip(noisy, action_low, action_high).astype(np.float32)",
           "    noisy = np.clip(np.asarray(action), action_low, action_high) + scale * noise()\n"
           "    return noisy.astype(np.float32)",
           "ex05.explore", r"outside the bounds"),
    Mutant("exploratory action left float64", "ex05_noise.py",
           "    return np.clip(noisy, action_low, action_high).astype(np.float32)",
           "    return np.clip(noisy, action_low, action_high)",
           "ex05.explore", r"expected dtype float32"),
    Mutant("OU variance answered with the standard deviation", "ex05_noise.py",
           "    return sigma**2 / (2.0 * theta)", "    return (sigma**2 / (2.0 * theta)) ** 0.5",
           "ex05.question_ou_variance", r"standard deviation"),
    Mutant("OU correlation of the continuous process", "ex05_noise.py",
           "    return (1.0 - theta * dt) ** k", "    return float(np.exp(-theta * dt * k))",
           "ex05.question_ou_correlation", r"continuous-time"),
    Mutant("TD target mask inverted", "ex06_losses.py",
           "    y = reward + gamma * (1.0 - terminated) * next_q", "    y = reward + gamma * terminated * next_q",
           "ex06.td_target_terminated_mask", r"mask is inverted"),
    Mutant("TD target mask on the reward too", "ex06_losses.py",
           "    y = reward + gamma * (1.0 - terminated) * next_q",
           "    y = (1.0 - terminated) * (reward + gamma * next_q)",
           "ex06.td_target_terminated_mask", r"switched off the reward too"),
    Mutant("TD target detaches the caller's next_q in place", "ex06_losses.py",
           "    y = reward + gamma * (1.0 - terminated) * next_q\n    return y.detach()",
           "    next_q.detach_()\n    y = reward + gamma * (1.0 - terminated) * next_q\n    return y",
           "ex06.td_target_batch_sizes", r"in-place detach"),
    Mutant("TD target checks the shape of next_q only", "ex06_losses.py",
           "    check_same_shape(\"terminated\", terminated, \"next_q\", next_q)\n", "",
           "ex06.td_target_refuses_broadcast", r"terminated must be checked too"),
    Mutant("critic loss detaches q instead of the target", "ex06_losses.py",
           "    return ((q - target.detach()) ** 2).mean()", "    return ((q.detach() - target) ** 2).mean()",
           "ex06.critic_loss", r"the wrong tensor"),
    Mutant("critic loss lets gradient into the target", "ex06_losses.py",
           "    return ((q - target.detach()) ** 2).mean()", "    return ((q - target) ** 2).mean()",
           "ex06.critic_loss", r"sends gradient into the target"),
    Mutant("critic loss sums instead of averaging", "ex06_losses.py",
           "    return ((q - target.detach()) ** 2).mean()", "    return ((q - target.detach()) ** 2).sum()",
           "ex06.critic_loss", r"SUM of the squared errors"),
    Mutant("critic loss without a shape check", "ex06_losses.py",
           "    check_same_shape(\"q\", q, \"target\", target)\n", "",
           "ex06.critic_loss_refuses_broadcast", r"instead of raising a ValueError"),
    Mutant("actor loss sums instead of averaging", "ex06_losses.py",
           "    return -q_of_policy.mean()", "    return -q_of_policy.sum()",
           "ex06.actor_loss", r"a sum over the batch"),
    Mutant("actor loss accepts (B, 1)", "ex06_losses.py",
           "    if q_of_policy.ndim != 1:\n", "    if False:\n",
           "ex06.actor_loss", r"q_of_policy \(4, 1\)"),
    Mutant("effective horizon one short", "ex06_losses.py",
           "    return 1.0 / (1.0 - gamma)", "    return gamma / (1.0 - gamma)",
           "ex06.question_effective_horizon", r"one short"),
    Mutant("Pendulum's Q bound summed over 200 steps only", "ex06_losses.py",
           "    return largest_reward / (1.0 - gamma)",
           "    return largest_reward * (1.0 - gamma**200) / (1.0 - gamma)",
           "ex06.question_pendulum_q_bound", r"200 steps only"),
    # ---- issue 12: exercises 07 and 08 ----
    Mutant("ex07: stores the actor's noiseless action, not the executed one", "ex07_ddpg.py",
           "        store_transition(buffer, state.obs, action, reward, next_obs, terminated, truncated)",
           "        store_transition(buffer, state.obs, select_action(agent, state.obs), reward, next_obs, terminated,"
           " truncated)",
           "ex07.loop_trace", r"stored action is .* but the env executed"),
    Mutant("ex07: no warm-up (the actor acts from step 0)", "ex07_ddpg.py",
           "    if step < config.learning_starts:\n        return np.asarray(action_space.sample(), dtype=np.float32)",
           "    if step < 0:\n        return np.asarray(action_space.sample(), dtype=np.float32)",
           "ex07.loop_trace", r"noise was drawn at step 0, during the warm-up"),
    Mutant("ex07: noise drawn during the warm-up", "ex07_ddpg.py",
           "    if step < config.learning_starts:\n        return np.asarray(action_space.sample(), dtype=np.float32)",
           "    noisy = select_action(agent, obs, noise)\n    if step < config.learning_starts:\n"
           "        return np.asarray(action_space.sample(), dtype=np.float32)",
           "ex07.explore_action", r"drew the noise 1 time"),
    Mutant("ex07: updates start one step late (step >= learning_starts)", "ex07_ddpg.py",
           "    return step + 1 >= config.learning_starts and len(buffer) >= config.batch_size",
           "    return step >= config.learning_starts and len(buffer) >= config.batch_size",
           "ex07.should_update", r"steps are done, and the buffer holds a minibatch"),
    Mutant("ex07: updates before learning starts", "ex07_ddpg.py",
           "    return step + 1 >= config.learning_starts and len(buffer) >= config.batch_size",
           "    return len(buffer) >= config.batch_size",
           "ex07.should_update", r"learning has not started"),
    Mutant("ex07: updates without a full minibatch", "ex07_ddpg.py",
           "    return step + 1 >= config.learning_starts and len(buffer) >= config.batch_size",
           "    return step + 1 >= config.learning_starts",
           "ex07.should_update", r"fewer transitions than a minibatch"),
    Mutant("ex07: episode return not reset", "ex07_ddpg.py",
           "        state.episode_return = 0.0\n", "        pass\n",
           "ex07.end_of_step", r"running return must start again from 0"),
    Mutant("ex07: the time limit does not end the episode", "ex07_ddpg.py",
           "    if terminated or truncated:\n        state.episode_returns.append",
           "    if terminated:\n        state.episode_returns.append",
           "ex07.end_of_step", r"reset the env when the episode ends"),
    Mutant("ex07: the env reset with the seed at every episode end", "ex07_ddpg.py",
           "        state.obs, _ = env.reset()", "        state.obs, _ = env.reset(seed=0)",
           "ex07.end_of_step", r"reset with seed=0"),
    Mutant("ex07: evaluate with exploration noise", "ex07_ddpg.py",
           "            obs, reward, terminated, truncated, _ = env.step(select_action(agent, obs))",
           "            obs, reward, terminated, truncated, _ = env.step(select_action(agent, obs, ex05_noise."
           "GaussianNoise(len(agent.action_low), sigma=0.1, seed=episode)))",
           "ex07.evaluate", r"without exploration noise"),
    Mutant("ex07: evaluate not resetting with seed + i", "ex07_ddpg.py",
           "        obs, _ = env.reset(seed=seed + episode)", "        obs, _ = env.reset(seed=seed)",
           "ex07.evaluate", r"reset the env with seeds"),
    Mutant("ex07: actor step before the critic step", "ex07_ddpg.py",
           "    q = agent.critic(obs, actions)\n    loss_q = ex06_losses.critic_loss(q, y)\n"
           "    agent.critic_optimizer.zero_grad()\n    loss_q.backward()\n    agent.critic_optimizer.step()\n\n"
           "    loss_pi = ex06_losses.actor_loss(agent.critic(obs, agent.actor(obs)))\n"
           "    agent.actor_optimizer.zero_grad()\n    loss_pi.backward()\n    agent.actor_optimizer.step()\n",
           "    loss_pi = ex06_losses.actor_loss(agent.critic(obs, agent.actor(obs)))\n"
           "    agent.actor_optimizer.zero_grad()\n    loss_pi.backward()\n    agent.actor_optimizer.step()\n\n"
           "    q = agent.critic(obs, actions)\n    loss_q = ex06_losses.critic_loss(q, y)\n"
           "    agent.critic_optimizer.zero_grad()\n    loss_q.backward()\n    agent.critic_optimizer.step()\n",
           "ex07.update_matches_reference", r"actor stepped BEFORE the critic"),
    Mutant("ex07: missing zero_grad of the critic", "ex07_ddpg.py",
           "    agent.critic_optimizer.zero_grad()\n    loss_q.backward()", "    loss_q.backward()",
           "ex07.update_matches_reference", r"critic's gradients accumulate"),
    Mutant("ex07: targets updated before the actor step", "ex07_ddpg.py",
           "    loss_pi = ex06_losses.actor_loss(agent.critic(obs, agent.actor(obs)))\n",
           "    ex04_target_networks.soft_update(agent.actor_target, agent.actor, tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target, agent.critic, tau)\n"
           "    tau = 0.0  # (the mutant: the soft updates above happen before the actor step)\n"
           "    loss_pi = ex06_losses.actor_loss(agent.critic(obs, agent.actor(obs)))\n",
           "ex07.update_matches_reference", r"soft-updated before the actor's step"),
    Mutant("ex07: tau and 1 - tau swapped in the update", "ex07_ddpg.py",
           "    ex04_target_networks.soft_update(agent.actor_target, agent.actor, tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target, agent.critic, tau)\n    return",
           "    ex04_target_networks.soft_update(agent.actor_target, agent.actor, 1 - tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target, agent.critic, 1 - tau)\n    return",
           "ex07.update_matches_reference", r"wrong way round"),
    Mutant("ex07: losses returned as tensors", "ex07_ddpg.py",
           '    return {"critic_loss": loss_q.item(), "actor_loss": loss_pi.item()}',
           '    return {"critic_loss": loss_q, "actor_loss": loss_pi}',
           "ex07.update_matches_reference", r"plain float"),
    Mutant("ex07: question, the update count off by one", "ex07_ddpg.py",
           "    return max(0, steps - max(learning_starts, batch_size, 1) + 1)",
           "    return max(0, steps - max(learning_starts, batch_size, 1))",
           "ex07.question_update_count", r"off by one"),
    Mutant("TD3: targets updated at every step", "ex08_td3.py",
           "        ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, config.tau)\n"
           "        ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, config.tau)\n",
           "    if True:\n"
           "        ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, config.tau)\n"
           "        ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, config.tau)\n",
           "ex08.td3_update_matches_reference", r"critic targets moved at every update"),
    Mutant("TD3: smoothing noise not clipped", "ex08_td3.py",
           "    eps = (torch.randn_like(actions) * noise_std).clamp(-noise_clip, noise_clip)",
           "    eps = torch.randn_like(actions) * noise_std",
           "ex08.smoothing_noise_clipped", r"must be clipped to \+-0\.3"),
    Mutant("TD3: smoothing noise clipped after scaling", "ex08_td3.py",
           "    return (actions + eps * scale).clamp(action_low, action_high)",
           "    return (actions + (torch.randn_like(actions) * noise_std * scale).clamp(-noise_clip, noise_clip))"
           ".clamp(action_low, action_high)",
           "ex08.smoothing_noise_clipped", r"clipped after it was scaled"),
    Mutant("TD3: smoothing noise not scaled to the action range", "ex08_td3.py",
           "    return (actions + eps * scale).clamp(action_low, action_high)",
           "    return (actions + eps).clamp(action_low, action_high)",
           "ex08.smoothing_matches_reference", r"not scaled by \(high - low\) / 2"),
    Mutant("TD3: no smoothing in the update", "ex08_td3.py",
           "        next_actions = target_policy_smoothing(agent.actor_target, next_obs, config.target_policy_noise,",
           "        next_actions = target_policy_smoothing(agent.actor_target, next_obs, 0.0,",
           "ex08.td3_update_with_smoothing", r"without target policy smoothing"),
    Mutant("TD3: only the first target critic", "ex08_td3.py",
           "    return torch.min(critic_target_1(next_obs, next_actions), critic_target_2(next_obs, next_actions))",
           "    return critic_target_1(next_obs, next_actions)",
           "ex08.clipped_double_q", r"only the first critic"),
    Mutant("TD3: the actor moves at the first update (delay phase)", "ex08_td3.py",
           "    agent.updates += 1\n\n    loss_pi = math.nan\n    if agent.updates % config.policy_delay == 0:",
           "    loss_pi = math.nan\n    agent.updates += 1\n    if (agent.updates - 1) % config.policy_delay == 0:",
           "ex08.td3_update_matches_reference", r"actor moved at the first update"),
    Mutant("TD3: only critic_1 learns", "ex08_td3.py",
           "    loss_q = ex06_losses.critic_loss(agent.critic_1(obs, actions), y) + ex06_losses.critic_loss(\n"
           "        agent.critic_2(obs, actions), y)",
           "    loss_q = ex06_losses.critic_loss(agent.critic_1(obs, actions), y)",
           "ex08.td3_update_matches_reference", r"only critic_1 learned"),
    Mutant("TD3: question, the smoothing shift not scaled", "ex08_td3.py",
           "    return noise_clip * (action_high - action_low) / 2", "    return noise_clip",
           "ex08.questions", r"normalised\s+units"),
    # ---- issue 12: exercise 09 ----
    Mutant("ex09: OU kick scaled by dt instead of sqrt(dt) (the seventh bug)", "ex09_debugging.py",
           "        diffusion = self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.act_dim)",
           "        diffusion = self.sigma * self.dt * self.rng.standard_normal(self.act_dim)",
           "ex09.fixed_ou_time_step", r"shrinks like dt"),
    Mutant("ex09: OU pull not scaled by dt", "ex09_debugging.py",
           "        drift = self.theta * (self.mu - self.x) * self.dt",
           "        drift = self.theta * (self.mu - self.x)",
           "ex09.fixed_ou_time_step", r"does not shrink with the step"),
    Mutant("ex09: TD target not detached", "ex09_debugging.py",
           "    return y.detach()", "    return y",
           "ex09.fixed_td_target_no_gradient", r"requires grad"),
    Mutant("ex09: TD target mask inverted", "ex09_debugging.py",
           "    y = reward + gamma * (1.0 - terminated) * next_q",
           "    y = reward + gamma * terminated * next_q",
           "ex09.fixed_td_target_matches_reference", r"wrong way round"),
    Mutant("ex09: buffer rewards stored as (capacity, 1)", "ex09_debugging.py",
           "        self.rewards = np.zeros(capacity, dtype=np.float32)",
           "        self.rewards = np.zeros((capacity, 1), dtype=np.float32)",
           "ex09.fixed_buffer_sample_shapes", r"expected shape \(8,\)"),
    Mutant("ex09: buffer index stops at the last row (no ring)", "ex09_debugging.py",
           "        self.index = (i + 1) % self.capacity",
           "        self.index = min(i + 1, self.capacity - 1)",
           "ex09.fixed_buffer_samples_like_reference", r"replace the oldest"),
    Mutant("ex09: actor constants as plain attributes, not buffers", "ex09_debugging.py",
           '        self.register_buffer("action_scale", (high - low) / 2)\n'
           '        self.register_buffer("action_bias", (high + low) / 2)',
           "        self.action_scale, self.action_bias = (high - low) / 2, (high + low) / 2",
           "ex09.fixed_actor_matches_reference", r"not in the state_dict"),
    Mutant("ex09: actor scaled but not shifted", "ex09_debugging.py",
           '        self.register_buffer("action_bias", (high + low) / 2)',
           '        self.register_buffer("action_bias", torch.zeros_like(low))',
           "ex09.fixed_actor_range", r"not shifted"),
    Mutant("ex09: critic input in the order [action, obs]", "ex09_debugging.py",
           "        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)",
           "        return self.net(torch.cat([action, obs], dim=-1)).squeeze(-1)",
           "ex09.fixed_critic_matches_reference", r"\[obs, action\]"),
    # ---- issue 16: exercise 10 (SAC) ----
    Mutant("SAC: log-probability without the tanh correction", "ex10_sac.py",
           "    return (gaussian - correction).sum(dim=-1)", "    return gaussian.sum(dim=-1)",
           "ex10.squashed_log_prob_matches_torch", r"tanh correction is missing"),
    Mutant("SAC: tanh correction as log(1 - tanh(u)^2), -inf in the tails", "ex10_sac.py",
           "    correction = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))",
           "    correction = torch.log(1 - torch.tanh(u) ** 2)",
           "ex10.squashed_log_prob_tails", r"log\(0\) = -inf"),
    Mutant("SAC: sampling without reparameterisation (.sample())", "ex10_sac.py",
           "        eps = torch.randn(mean.shape, generator=generator, device=mean.device)\n"
           "        u = mean + log_std.exp() * eps\n",
           "        u = torch.distributions.Normal(mean, log_std.exp()).sample()\n",
           "ex10.sample_reparameterised", r"no gradient.*reparameteri"),
    Mutant("SAC: wrong sign of the entropy term in the soft target", "ex10_sac.py",
           "    y = reward + gamma * (1.0 - terminated) * (next_q - alpha * next_log_prob)",
           "    y = reward + gamma * (1.0 - terminated) * (next_q + alpha * next_log_prob)",
           "ex10.soft_td_target_matches_reference", r"entropy term has the wrong sign"),
    Mutant("SAC: gradient through the soft target (not detached)", "ex10_sac.py",
           "    return y.detach()", "    return y",
           "ex10.soft_td_target_no_gradient", r"still requires grad"),
    Mutant("SAC: the actor climbs the first critic only (no min)", "ex10_sac.py",
           "    return (alpha * log_prob - torch.min(q1_pi, q2_pi)).mean()",
           "    return (alpha * log_prob - q1_pi).mean()",
           "ex10.sac_actor_loss", r"first critic only"),
    Mutant("SAC: temperature loss with its sign flipped", "ex10_sac.py",
           "    return -(log_alpha * (log_prob.detach() + target_entropy)).mean()",
           "    return (log_alpha * (log_prob.detach() + target_entropy)).mean()",
           "ex10.temperature_loss", r"sign is flipped"),
    Mutant("SAC: temperature loss not detached from the actor", "ex10_sac.py",
           "    return -(log_alpha * (log_prob.detach() + target_entropy)).mean()",
           "    return -(log_alpha * (log_prob + target_entropy)).mean()",
           "ex10.temperature_loss", r"not detached.*reach the actor"),
    Mutant("SAC: alpha not exponentiated (log_alpha used as alpha)", "ex10_sac.py",
           "    alpha = agent.log_alpha.detach().exp()", "    alpha = agent.log_alpha.detach()",
           "ex10.sac_update_matches_reference", r"log_alpha was used as alpha"),
    Mutant("SAC: a' from a target actor", "ex10_sac.py",
           "        next_actions, next_log_prob = agent.actor.sample(next_obs)\n",
           '        actor_target = agent.__dict__.setdefault("actor_target",\n'
           "                                                 ex04_target_networks.make_target(agent.actor))\n"
           "        next_actions, next_log_prob = actor_target.sample(next_obs)\n"
           "        ex04_target_networks.soft_update(actor_target, agent.actor, config.tau)\n",
           "ex10.sac_update_matches_reference", r"target actor"),
    Mutant("SAC: target critics never updated", "ex10_sac.py",
           "    ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, config.tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, config.tau)\n",
           "",
           "ex10.sac_update_matches_reference", r"target critics never moved"),
    Mutant("SAC: target critics updated with tau swapped", "ex10_sac.py",
           "    ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, config.tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, config.tau)\n",
           "    ex04_target_networks.soft_update(agent.critic_target_1, agent.critic_1, 1 - config.tau)\n"
           "    ex04_target_networks.soft_update(agent.critic_target_2, agent.critic_2, 1 - config.tau)\n",
           "ex10.sac_update_matches_reference", r"tau and 1 - tau\s+swapped"),
    Mutant("SAC: target entropy +act_dim", "ex10_sac.py",
           "    target_entropy = -float(act_dim) if config.target_entropy is None else config.target_entropy",
           "    target_entropy = float(act_dim) if config.target_entropy is None else config.target_entropy",
           "ex10.sac_update_matches_reference", r"tuned towards \+act_dim"),
    Mutant("SAC: question, the temperature gradient's sign", "ex10_sac.py",
           "    return entropy - target_entropy", "    return target_entropy - entropy",
           "ex10.questions", r"sign is flipped"),
]
