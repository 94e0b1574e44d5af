"""The stacked engine: the learners of N seeds (DDPG or TD3) as stacked tensors, gradients written out by hand.

This module is a speed trick behind the same small interface as the plain engine (ddpg_ref/engines.py); the
training loop (ddpg_ref/train.py) runs either. agent.py is the plain version the notebooks teach; read that first.

Why it pays: one DDPG update on small networks is overhead-bound on a CPU. Each of its ~150 tensor operations
costs some microseconds whatever its size, so one operation on N seeds' tensors costs little more than on one.
Measured in benchmarks/multiseed.py: five seeds of the "pendulum" preset against one seed of train().

What is shared and what is not:
- Each seed keeps its own env, ReplayBuffer, exploration noise, torch RNG (for TD3's target noise) and weights,
  all seeded by the training loop as for the plain engine. So seed s here follows the same run as the plain
  engine's, up to float rounding: a batched matmul may add up its products in another order than a plain
  one. The differences start near 1e-7 and, RL being chaotic, can grow over a long run (tests/test_multiseed.py
  compares a few hundred steps).
- The weights of the N actors are stacked along a new first axis: a Linear layer's weight (out, in) becomes a
  tensor (N, out, in) and its bias (N, out); the layer is then one batched matmul, torch.baddbmm, on inputs of
  shape (N, B, in). The same for the critic(s) and all the target networks.
- The gradients are written out by hand (mlp_backward: the chain rule as matmuls), seed i's from seed i's loss
  only; on networks this small that is cheaper than autograd's bookkeeping. Tests check them against
  DDPGAgent.update, which uses autograd.
- One Adam over the stacked tensors is exactly N independent Adams: Adam works elementwise, and seed i's
  gradient only sits in seed i's slice.

Shapes: obs (N, B, obs_dim), actions (N, B, act_dim), rewards / terminated / Q (N, B), per-seed losses (N,).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from ddpg_ref.agent import DDPGAgent, noisy_action
from ddpg_ref.buffer import Batch
from ddpg_ref.speed import adam_step_, threshold_backward_

# ----- stacked networks, forward and backward by hand -------------------------------------------------------------
#
# The update below computes its gradients with explicit matmuls (the chain rule written out) instead of autograd.
# On these small networks autograd's bookkeeping costs more than the arithmetic; by hand the update does only the
# matmuls and elementwise ops it needs, into preallocated gradient buffers. tests/test_multiseed.py checks it
# against DDPGAgent.update (autograd) on the same batches.
#
# Each network's stacked parameters (and their gradients and Adam moments) are views into one flat tensor, so Adam
# is one fused kernel call per optimiser and a soft update one lerp per network group, whatever the layer count.


def flat_views(flat: torch.Tensor, n: int, shapes: Sequence[torch.Size]) -> list[torch.Tensor]:
    """Views (n, *shape) into the 1-D tensor `flat`, one contiguous block per shape, in order."""
    views, start = [], 0
    for shape in shapes:
        size = n * math.prod(shape)
        views.append(flat[start : start + size].view(n, *shape))
        start += size
    return views


def stack_flat(networks: Sequence[Sequence[nn.Module]]) -> tuple[torch.Tensor, list[list[torch.Tensor]]]:
    """The parameters of several networks, each given as N modules of one architecture, stacked in one flat tensor.

    networks[k] holds N modules (one per seed). Returns the flat tensor and, per network k, one view (N, *p.shape)
    per parameter p, in the module's parameter order: [W1 (N, out, in), b1 (N, out), W2, b2, ...].
    """
    shapes = [[p.shape for p in modules[0].parameters()] for modules in networks]
    n = len(networks[0])
    total = sum(n * math.prod(shape) for group in shapes for shape in group)
    flat = torch.empty(total, device=next(networks[0][0].parameters()).device)
    views, start = [], 0
    for modules, group in zip(networks, shapes):
        size = sum(n * math.prod(shape) for shape in group)
        views.append(flat_views(flat[start : start + size], n, group))
        start += size
        for view, per_seed in zip(views[-1], zip(*(m.parameters() for m in modules))):
            view.copy_(torch.stack([p.detach() for p in per_seed]))
    return flat, views


class FlatAdam:
    """torch.optim.Adam (PyTorch's defaults: betas 0.9, 0.999, eps 1e-8; L2 weight decay) over one flat tensor.

    step() is a single call of the fused kernel torch.optim.Adam(fused=True) itself runs (speed.adam_step_), without
    the optimiser's per-step Python bookkeeping (about 0.1 ms, as much as the arithmetic here). Adam is elementwise,
    so one Adam over N seeds' stacked parameters is N independent Adams. The gradient is read from `grad`, a tensor
    like `param`.
    """

    def __init__(self, param: torch.Tensor, grad: torch.Tensor, lr: float, weight_decay: float = 0.0):
        self.param, self.grad, self.lr, self.weight_decay = param, grad, lr, weight_decay
        self.exp_avg, self.exp_avg_sq = torch.zeros_like(param), torch.zeros_like(param)
        self.steps = torch.zeros((), device=param.device)  # a float tensor, as the fused kernel wants it

    def step(self) -> None:
        self.steps += 1
        adam_step_(self.param, self.grad, self.exp_avg, self.exp_avg_sq, self.steps, self.lr, self.weight_decay)


def mlp_forward(params: Sequence[torch.Tensor], x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """networks.mlp (Linear, ReLU, ..., Linear) for N weight sets at once.

    params: [W1 (N, out, in), b1 (N, out), W2, b2, ...]; x (N, B, in).
    Returns the output (N, B, out) and the input of every layer [x, h1, h2, ...], which mlp_backward needs.
    """
    inputs = []
    for i in range(len(params) // 2):
        weight, bias = params[2 * i], params[2 * i + 1]
        inputs.append(x)
        x = torch.bmm(x, weight.transpose(1, 2)).add_(bias.unsqueeze(1))  # per seed: x @ W.T + b, like nn.Linear
        if i < len(params) // 2 - 1:
            x = x.relu_()
    return x, inputs


def mlp_backward(
    params: Sequence[torch.Tensor],
    inputs: Sequence[torch.Tensor],
    grad_out: torch.Tensor,
    grads: Sequence[torch.Tensor] | None = None,
    input_columns: slice | None = None,
) -> torch.Tensor | None:
    """Backpropagate grad_out = dL/d(output) (N, B, out) through the MLP that mlp_forward ran.

    Writes dL/dW and dL/db into `grads` (same shapes as params) unless it is None (a frozen network), and
    returns dL/d(input) for the columns input_columns of the first layer's input (None: no input gradient).
    """
    d = grad_out
    for i in reversed(range(len(params) // 2)):
        weight, x = params[2 * i], inputs[i]
        if grads is not None:
            torch.bmm(d.transpose(1, 2), x, out=grads[2 * i])  # dL/dW = d^T x, (N, out, in)
            torch.sum(d, dim=1, out=grads[2 * i + 1])  # dL/db, (N, out)
        if i > 0:
            # Through the Linear (d @ W) and the ReLU before it: the gradient passes where its output was > 0.
            # For a layer with one output (the critic's last) d @ W is an outer product: a broadcast multiply is
            # one pass over memory where a (B, 1) @ (1, H) matmul costs several times more. In place: no new buffer.
            through_linear = d * weight if weight.shape[1] == 1 else torch.bmm(d, weight)
            d = threshold_backward_(through_linear, x)
        elif input_columns is not None:
            return torch.bmm(d, weight[:, :, input_columns])
    return None


class StackedDDPG:
    """The networks, targets and optimisers of N DDPGAgents as stacked tensors; act() and update() do all N at once.

    Build it from N agents (same config and env sizes, freshly built or restored from checkpoints); it starts from
    their exact weights, targets, Adam moments and update count. sync() copies the trained state back into those
    agents (to save, evaluate or keep training one alone) and returns them.
    generators: one torch.Generator per seed for TD3's target policy noise (default: each agent's own).
    """

    name = "stacked"

    def __init__(self, agents: Sequence[DDPGAgent], generators: Sequence[torch.Generator | None] | None = None):
        self.agents = list(agents)
        first = agents[0]
        self.config = config = first.config
        for agent in agents[1:]:
            if agent.config != config or (agent.obs_dim, agent.act_dim) != (first.obs_dim, first.act_dim):
                raise ValueError("StackedDDPG: all agents must share one config and one env's sizes")
        self.n, self.device, self.updates = len(agents), first.device, first.updates
        self.obs_dim, self.act_dim = first.obs_dim, first.act_dim
        n_critics = len(first.critics)
        critics = [[a.critics[k] for a in agents] for k in range(n_critics)]
        critic_targets = [[a.critic_targets[k] for a in agents] for k in range(n_critics)]
        # Online and target parameters: per network a list of views [W1, b1, ...], all of a group in one flat tensor.
        self._actor_flat, (self.actor,) = stack_flat([[a.actor for a in agents]])
        self._actor_target_flat, (self.actor_target,) = stack_flat([[a.actor_target for a in agents]])
        self._critics_flat, self.critics = stack_flat(critics)
        self._critic_targets_flat, self.critic_targets = stack_flat(critic_targets)
        # The gradients: the same layout, written by mlp_backward, read by the optimisers.
        self._actor_grad = torch.zeros_like(self._actor_flat)
        self._critics_grad = torch.zeros_like(self._critics_flat)
        self.actor_grads = flat_views(self._actor_grad, self.n, [p.shape[1:] for p in self.actor])
        shapes = [p.shape[1:] for critic in self.critics for p in critic]
        grads = flat_views(self._critics_grad, self.n, shapes)
        self.critic_grads = [grads[k * len(c) : (k + 1) * len(c)] for k, c in enumerate(self.critics)]
        # The same optimiser as each agent's (agent.make_adam), over the flat tensors.
        self.actor_optimizer = FlatAdam(self._actor_flat, self._actor_grad, config.actor_lr)
        self.critic_optimizer = FlatAdam(
            self._critics_flat, self._critics_grad, config.critic_lr, config.critic_weight_decay
        )
        self.action_scale = torch.stack([a.actor.action_scale for a in agents]).unsqueeze(1)  # (N, 1, act_dim)
        self.action_bias = torch.stack([a.actor.action_bias for a in agents]).unsqueeze(1)
        self._low = torch.as_tensor(np.stack([a.action_low for a in agents]), device=self.device).unsqueeze(1)
        self._high = torch.as_tensor(np.stack([a.action_high for a in agents]), device=self.device).unsqueeze(1)
        self.generators = list(generators) if generators is not None else [a.generator for a in agents]
        self._read_adam_moments()

    def policy(self, params: Sequence[torch.Tensor], obs: torch.Tensor) -> torch.Tensor:
        """Actor.forward for N seeds: obs (N, B, obs_dim) -> actions (N, B, act_dim) inside the bounds."""
        return torch.addcmul(self.action_bias, self.action_scale, torch.tanh(mlp_forward(params, obs)[0]))

    @staticmethod
    def q_value(params: Sequence[torch.Tensor], obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Critic.forward for N seeds: obs (N, B, obs_dim), action (N, B, act_dim) -> Q (N, B)."""
        return mlp_forward(params, torch.cat([obs, action], dim=-1))[0].squeeze(-1)

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """The N policies: obs (N, M, obs_dim) -> actions (N, M, act_dim), seed i's actor on row i; explore=True adds
        each seed's exploration noise (agent.noisy_action, one draw per row) as DDPGAgent.act(explore=True) does."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        if obs_t.ndim != 3 or obs_t.shape[0] != self.n or obs_t.shape[2] != self.obs_dim:
            raise ValueError(f"act expects obs of shape ({self.n}, M, {self.obs_dim}), got {tuple(obs_t.shape)}")
        mu = self.policy(self.actor, obs_t).cpu().numpy()
        if not explore:
            return mu
        return np.stack([np.stack([noisy_action(row, a.noise, a.action_low, a.action_high) for row in rows])
                         for a, rows in zip(self.agents, mu)])  # fmt: skip

    @torch.no_grad()
    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """DDPGAgent.update for all N seeds: batch fields (N, B, ...) -> per-seed losses, each (N,)."""
        cfg = self.config
        obs, actions, rewards, next_obs, terminated = batch
        n_batch = obs.shape[1]
        # 1. The TD target y = r + gamma * (1 - terminated) * Q'(s', mu'(s')), (N, B).
        next_actions = self.policy(self.actor_target, next_obs)
        if cfg.target_policy_noise > 0:  # TD3: target policy smoothing, each seed from its own RNG
            noise = torch.stack(
                [torch.randn(next_actions.shape[1:], generator=g, device=self.device) for g in self.generators]
            )
            eps = (noise * cfg.target_policy_noise).clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
            next_actions = torch.max(torch.min(next_actions + eps * self.action_scale, self._high), self._low)
        next_q = self.q_value(self.critic_targets[0], next_obs, next_actions)
        for target in self.critic_targets[1:]:  # TD3: clipped double Q
            next_q = torch.min(next_q, self.q_value(target, next_obs, next_actions))
        y = torch.addcmul(rewards, 1.0 - terminated, next_q, value=cfg.gamma)
        # 2. The critic(s): L = mean_B (Q(s, a) - y)^2 per seed, so dL/dQ = 2 (Q - y) / B.
        obs_actions = torch.cat([obs, actions], dim=-1)
        loss_q, mean_q = 0.0, None
        for critic, grads in zip(self.critics, self.critic_grads):
            q, inputs = mlp_forward(critic, obs_actions)
            td_error = q.squeeze(-1) - y
            if mean_q is None:
                mean_q = q.mean(dim=(1, 2))
            loss_q = loss_q + td_error.square().mean(dim=1)
            mlp_backward(critic, inputs, td_error.mul_(2.0 / n_batch).unsqueeze(-1), grads)
        self.critic_optimizer.step()
        self.updates += 1
        loss_pi = torch.full((self.n,), float("nan"), device=self.device)
        # 3. The actor, every policy_delay updates: L = -mean_B Q(s, mu(s)), with mu(s) = scale * tanh(u) + bias.
        #    Chain rule: dL/dQ = -1/B -> dL/da through the (frozen) critic -> dL/du = dL/da * scale * (1 - tanh^2).
        if self.updates % cfg.policy_delay == 0:
            u, actor_inputs = mlp_forward(self.actor, obs)
            tanh_u = torch.tanh(u)
            pi = torch.addcmul(self.action_bias, self.action_scale, tanh_u)
            q_pi, critic_inputs = mlp_forward(self.critics[0], torch.cat([obs, pi], dim=-1))
            loss_pi = -q_pi.mean(dim=(1, 2))
            grad_q = torch.full_like(q_pi, -1.0 / n_batch)
            grad_a = mlp_backward(self.critics[0], critic_inputs, grad_q, None, slice(self.obs_dim, None))
            grad_u = grad_a.mul_(self.action_scale).mul_(1.0 - tanh_u.square_())
            mlp_backward(self.actor, actor_inputs, grad_u, self.actor_grads)
            self.actor_optimizer.step()
            # soft_update, on all of a group's stacked parameters at once: target <- tau * online + (1 - tau) * target
            self._actor_target_flat.lerp_(self._actor_flat, cfg.tau)
            self._critic_targets_flat.lerp_(self._critics_flat, cfg.tau)
        return {"critic_loss": loss_q, "actor_loss": loss_pi, "mean_q": mean_q}

    def _adam_pairs(self, agent: DDPGAgent) -> list[tuple[FlatAdam, torch.optim.Optimizer]]:
        return [(self.actor_optimizer, agent.actor_optimizer), (self.critic_optimizer, agent.critic_optimizer)]

    @torch.no_grad()
    def _read_adam_moments(self) -> None:
        """Start each FlatAdam from the agents' Adam state (none for fresh agents: zeros, as torch's Adam starts)."""
        for i, agent in enumerate(self.agents):
            for mine, theirs in self._adam_pairs(agent):
                state = theirs.state_dict()["state"]
                if not state:
                    continue
                shapes = [p.shape for group in theirs.param_groups for p in group["params"]]
                moments = [flat_views(m, self.n, shapes) for m in (mine.exp_avg, mine.exp_avg_sq)]
                for j in range(len(shapes)):
                    moments[0][j][i].copy_(state[j]["exp_avg"])
                    moments[1][j][i].copy_(state[j]["exp_avg_sq"])
                mine.steps.fill_(float(state[0]["step"]))

    def sync(self) -> list[DDPGAgent]:
        """The N agents, holding the current weights, targets, Adam moments and update count."""
        self.write_back(self.agents)
        return self.agents

    @torch.no_grad()
    def write_back(self, agents: Sequence[DDPGAgent]) -> None:
        """Copy seed i's weights, targets, Adam moments and update count into agents[i]."""
        for i, agent in enumerate(agents):
            pairs = [(agent.actor, self.actor), (agent.actor_target, self.actor_target)]
            pairs += list(zip(agent.critics, self.critics)) + list(zip(agent.critic_targets, self.critic_targets))
            for module, stacked in pairs:
                for p, s in zip(module.parameters(), stacked):
                    p.copy_(s[i])
            for mine, theirs in self._adam_pairs(agent):
                params = [p for group in theirs.param_groups for p in group["params"]]
                shapes = [p.shape for p in params]
                moments = [flat_views(m, self.n, shapes) for m in (mine.exp_avg, mine.exp_avg_sq)]
                state = {
                    j: {"step": mine.steps.clone(), "exp_avg": moments[0][j][i].clone(),
                        "exp_avg_sq": moments[1][j][i].clone()}
                    for j in range(len(params))
                }  # fmt: skip
                theirs.load_state_dict({"state": state, "param_groups": theirs.state_dict()["param_groups"]})
            agent.updates = self.updates
