"""Exercise 6: the TD target and the losses, compared with ddpg_ref.losses."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.registry import graded
from ddpg_ref import losses as ref

EX = "ex06"
GAMMA = 0.9


def _inputs(terminated=(0, 0, 0, 0, 0, 0)):
    g = torch.Generator().manual_seed(0)
    reward = torch.randn(6, generator=g)
    next_q = (torch.randn(6, generator=g) * 5).requires_grad_(True)
    return reward, torch.tensor(terminated, dtype=torch.float32), next_q


def _expect_value_error(call, what: str, hint: str) -> None:
    try:
        out = call()
    except ValueError:
        return
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001
        C.fail(f"{what} raised {type(e).__name__}: {e}; expected a ValueError", hint)
    C.fail(f"{what} returned {C.fmt(out)} instead of raising a ValueError: (B, 1) broadcast against (B,), and "
           "the result is silently wrong", hint)


@graded(EX, 2, "td_target = r + gamma * next_q when nothing terminates",
        hint="y = reward + gamma * (1 - terminated) * next_q")
def test_td_target_matches_reference(m):
    reward, terminated, next_q = _inputs()
    got = m.td_target(reward, terminated, next_q, GAMMA)
    C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))
    expected = ref.td_target(reward, terminated, next_q, GAMMA)
    if C.close(got, reward + next_q) and not C.close(got, expected):
        C.fail(f"td_target with gamma={GAMMA} returned r + next_q: the discount gamma is missing")
    if C.close(got, reward + GAMMA**2 * next_q):
        C.fail(f"td_target with gamma={GAMMA} returned r + gamma^2 next_q: the discount is applied twice")
    C.expect_close(got, expected, f"td_target(reward, terminated=0, next_q, gamma={GAMMA})", atol=1e-5,
                   hint="y = reward + gamma * (1 - terminated) * next_q: check the discount gamma.")


@graded(EX, 2, "td_target does not bootstrap where terminated = 1 (and does elsewhere)",
        hint="Multiply the bootstrap term by (1 - terminated): where terminated is 1, y = r.")
def test_td_target_terminated_mask(m):
    reward, terminated, next_q = _inputs((0, 1, 0, 1, 1, 0))
    got = m.td_target(reward, terminated, next_q, GAMMA)
    expected = ref.td_target(reward, terminated, next_q, GAMMA)
    inverted = (reward + GAMMA * terminated * next_q).detach()
    if C.close(got, inverted):
        C.fail("td_target bootstraps only where terminated = 1: the mask is inverted; use (1 - terminated)")
    if C.close(got, ref.td_target(reward, torch.zeros(6), next_q, GAMMA)):
        C.fail("td_target ignores terminated: where terminated = 1 the target must be the reward alone")
    C.expect_close(got, expected, "td_target with terminated = [0, 1, 0, 1, 1, 0]", atol=1e-5)


@graded(EX, 1, "the TD target carries no gradient (it is detached)",
        hint="return y.detach(), or compute it under torch.no_grad(): the critic loss must not push on the target.")
def test_td_target_no_gradient(m):
    reward, terminated, next_q = _inputs()
    got = m.td_target(reward, terminated, next_q, GAMMA)
    if isinstance(got, torch.Tensor) and got.requires_grad:
        C.fail("the TD target still requires grad (next_q did): the critic loss's gradient would flow into the "
               "target networks. Detach it: return y.detach()")


@graded(EX, 1, "td_target raises a ValueError when next_q is (B, 1) instead of broadcasting",
        hint="Call check_same_shape(\"reward\", reward, \"next_q\", next_q) (and the same for terminated) first.")
def test_td_target_refuses_broadcast(m):
    reward, terminated, next_q = _inputs()
    _expect_value_error(lambda: m.td_target(reward, terminated, next_q.detach().unsqueeze(-1), GAMMA),
                        "td_target with reward (6,) and next_q (6, 1)",
                        "Use check_same_shape, given in the module, before computing.")


@graded(EX, 2, "critic_loss = mean((q - y)^2), with no gradient into y",
        hint="check_same_shape, then ((q - target.detach()) ** 2).mean(): a scalar.")
def test_critic_loss(m):
    g = torch.Generator().manual_seed(1)
    q = torch.randn(6, generator=g).requires_grad_(True)
    y = torch.randn(6, generator=g).requires_grad_(True)
    got = m.critic_loss(q, y)
    C.expect_tensor(got, "critic_loss(q (6,), y (6,))", shape=())
    C.expect_close(got, ref.critic_loss(q, y), "critic_loss(q, y)", atol=1e-6)
    got.backward()
    C.expect_close(q.grad, 2 * (q - y).detach() / 6, "the gradient of critic_loss with respect to q", atol=1e-6)
    if y.grad is not None and y.grad.abs().sum() > 0:
        C.fail("critic_loss sends gradient into the target y: use target.detach()")


@graded(EX, 1, "critic_loss raises a ValueError when q is (B, 1) instead of broadcasting",
        hint="Call check_same_shape(\"q\", q, \"target\", target) first.")
def test_critic_loss_refuses_broadcast(m):
    q, y = torch.zeros(6, 1), torch.ones(6)
    _expect_value_error(lambda: m.critic_loss(q, y), "critic_loss with q (6, 1) and target (6,)",
                        "A (B, 1) Q minus a (B,) target is (B, B): the loss would average 36 wrong differences.")


@graded(EX, 2, "actor_loss = -mean Q(s, mu(s)), with its gradient",
        hint="return -q_of_policy.mean(): the optimiser minimises, and we want Q high.")
def test_actor_loss(m):
    q = torch.tensor([1.0, 2.0, -0.5, 4.0]).requires_grad_(True)
    got = m.actor_loss(q)
    C.expect_tensor(got, "actor_loss(q (4,))", shape=())
    if C.close(got, -ref.actor_loss(q)) and not C.close(got, ref.actor_loss(q)):
        C.fail(f"actor_loss returned {float(got):.4g} = +mean Q: the sign is wrong. Minimising +mean Q would teach the "
               "actor to pick the actions the critic rates WORST; return -q.mean()")
    C.expect_close(got, ref.actor_loss(q), "actor_loss([1, 2, -0.5, 4])", atol=1e-6)
    if not got.requires_grad:
        C.fail("actor_loss is detached from the graph: the actor could not learn from it (do not .detach() or .item())")
