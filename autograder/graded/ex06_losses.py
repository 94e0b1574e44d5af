"""Exercise 6: the TD target and the losses, compared with ddpg_ref.losses."""

from __future__ import annotations

import torch

from autograder import checks as C
from autograder.registry import graded

EX = "ex06"
GAMMA = 0.9
MASK = (0, 1, 0, 1, 1, 0)


def _inputs(terminated=(0, 0, 0, 0, 0, 0)):
    g = torch.Generator().manual_seed(0)
    reward = torch.randn(6, generator=g)
    next_q = (torch.randn(6, generator=g) * 5).requires_grad_(True)
    return reward, torch.tensor(terminated, dtype=torch.float32), next_q


def _ref():
    from ddpg_ref import losses

    return losses


def _raises_value_error(call) -> dict:
    """Run call(); describe whether it raised a ValueError, another exception, or returned."""
    try:
        out = call()
    except ValueError:
        return {"raised": "ValueError"}
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001
        return {"raised": type(e).__name__, "message": str(e)[:300]}
    return {"raised": None, "returned": C.seen(out)}


def _expect_value_error(got: dict, what: str, hint: str) -> None:
    if got["raised"] == "ValueError":
        return
    if got["raised"]:
        C.fail(f"{what} raised {got['raised']}: {got.get('message', '')}; expected a ValueError", hint)
    C.fail(f"{what} returned {C.fmt(got['returned'])} instead of raising a ValueError: (B, 1) broadcast against (B,), "
           "and the result is silently wrong", hint)


@graded(EX, 2, "td_target = r + gamma * next_q when nothing terminates",
        hint="y = reward + gamma * (1 - terminated) * next_q")
class test_td_target_matches_reference:
    def reference():
        reward, terminated, next_q = _inputs()
        return {}, {"y": _ref().td_target(reward, terminated, next_q, GAMMA), "no_gamma": (reward + next_q).detach(),
                    "gamma2": (reward + GAMMA**2 * next_q).detach()}

    def run(m, given):
        return C.seen(m.td_target(*_inputs(), GAMMA))

    def judge(got, given, expected):
        C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))
        if C.close(got, expected["no_gamma"]) and not C.close(got, expected["y"]):
            C.fail(f"td_target with gamma={GAMMA} returned r + next_q: the discount gamma is missing")
        if C.close(got, expected["gamma2"]):
            C.fail(f"td_target with gamma={GAMMA} returned r + gamma^2 next_q: the discount is applied twice")
        C.expect_close(got, expected["y"], f"td_target(reward, terminated=0, next_q, gamma={GAMMA})", atol=1e-5,
                       hint="y = reward + gamma * (1 - terminated) * next_q: check the discount gamma.")


@graded(EX, 2, "td_target does not bootstrap where terminated = 1 (and does elsewhere)",
        hint="Multiply the bootstrap term by (1 - terminated): where terminated is 1, y = r.")
class test_td_target_terminated_mask:
    def reference():
        reward, terminated, next_q = _inputs(MASK)
        return {}, {"y": _ref().td_target(reward, terminated, next_q, GAMMA),
                    "inverted": (reward + GAMMA * terminated * next_q).detach(),
                    "ignored": _ref().td_target(reward, torch.zeros(6), next_q, GAMMA)}

    def run(m, given):
        return C.seen(m.td_target(*_inputs(MASK), GAMMA))

    def judge(got, given, expected):
        if C.close(got, expected["inverted"]):
            C.fail("td_target bootstraps only where terminated = 1: the mask is inverted; use (1 - terminated)")
        if C.close(got, expected["ignored"]):
            C.fail("td_target ignores terminated: where terminated = 1 the target must be the reward alone")
        C.expect_close(got, expected["y"], "td_target with terminated = [0, 1, 0, 1, 1, 0]", atol=1e-5)


@graded(EX, 1, "the TD target carries no gradient (it is detached)",
        hint="return y.detach(), or compute it under torch.no_grad(): the critic loss must not push on the target.")
class test_td_target_no_gradient:
    def run(m, given):
        return C.seen(m.td_target(*_inputs(), GAMMA))

    def judge(got, given, expected):
        if got.kind == "tensor" and got.requires_grad:
            C.fail("the TD target still requires grad (next_q did): the critic loss's gradient would flow into the "
                   "target networks. Detach it: return y.detach()")
        C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))


@graded(EX, 1, "td_target raises a ValueError when next_q is (B, 1) instead of broadcasting",
        hint="Call check_same_shape(\"reward\", reward, \"next_q\", next_q) (and the same for terminated) first.")
class test_td_target_refuses_broadcast:
    def run(m, given):
        reward, terminated, next_q = _inputs()
        return _raises_value_error(lambda: m.td_target(reward, terminated, next_q.detach().unsqueeze(-1), GAMMA))

    def judge(got, given, expected):
        _expect_value_error(got, "td_target with reward (6,) and next_q (6, 1)",
                            "Use check_same_shape, given in the module, before computing.")


def _q_and_y():
    g = torch.Generator().manual_seed(1)
    return torch.randn(6, generator=g).requires_grad_(True), torch.randn(6, generator=g).requires_grad_(True)


@graded(EX, 2, "critic_loss = mean((q - y)^2), with no gradient into y",
        hint="check_same_shape, then ((q - target.detach()) ** 2).mean(): a scalar.")
class test_critic_loss:
    def reference():
        q, y = _q_and_y()
        return {}, {"loss": _ref().critic_loss(q, y), "grad": 2 * (q - y).detach() / 6}

    def run(m, given):
        q, y = _q_and_y()
        loss = m.critic_loss(q, y)
        out = {"loss": C.seen(loss), "q_grad": None, "y_grad": None}
        if isinstance(loss, torch.Tensor) and loss.requires_grad and loss.numel() == 1:
            loss.backward()
            out["q_grad"] = C.seen(q.grad)
            out["y_grad"] = C.seen(y.grad)
        return out

    def judge(got, given, expected):
        C.expect_tensor(got["loss"], "critic_loss(q (6,), y (6,))", shape=())
        C.expect_close(got["loss"], expected["loss"], "critic_loss(q, y)", atol=1e-6)
        if got["q_grad"] is None or got["q_grad"].kind != "tensor":
            C.fail("critic_loss has no gradient with respect to q: keep it in the graph (no .detach() or .item())")
        C.expect_close(got["q_grad"], expected["grad"], "the gradient of critic_loss with respect to q", atol=1e-6)
        y_grad = got["y_grad"]
        if y_grad is not None and y_grad.kind == "tensor" and abs(C.to_numpy(y_grad)).sum() > 0:
            C.fail("critic_loss sends gradient into the target y: use target.detach()")


@graded(EX, 1, "critic_loss raises a ValueError when q is (B, 1) instead of broadcasting",
        hint="Call check_same_shape(\"q\", q, \"target\", target) first.")
class test_critic_loss_refuses_broadcast:
    def run(m, given):
        return _raises_value_error(lambda: m.critic_loss(torch.zeros(6, 1), torch.ones(6)))

    def judge(got, given, expected):
        _expect_value_error(got, "critic_loss with q (6, 1) and target (6,)",
                            "A (B, 1) Q minus a (B,) target is (B, B): the loss would average 36 wrong differences.")


@graded(EX, 2, "actor_loss = -mean Q(s, mu(s)), with its gradient",
        hint="return -q_of_policy.mean(): the optimiser minimises, and we want Q high.")
class test_actor_loss:
    Q = [1.0, 2.0, -0.5, 4.0]

    def reference():
        return {}, _ref().actor_loss(torch.tensor(test_actor_loss.Q))

    def run(m, given):
        got = m.actor_loss(torch.tensor(test_actor_loss.Q).requires_grad_(True))
        return C.seen(got)

    def judge(got, given, expected):
        C.expect_tensor(got, "actor_loss(q (4,))", shape=())
        if C.close(got, -expected) and not C.close(got, expected):
            C.fail(f"actor_loss returned {C.fmt(got)} = +mean Q: the sign is wrong. Minimising +mean Q would teach "
                   "the actor to pick the actions the critic rates WORST; return -q.mean()")
        C.expect_close(got, expected, "actor_loss([1, 2, -0.5, 4])", atol=1e-6)
        if not got.requires_grad:
            C.fail("actor_loss is detached from the graph: the actor could not learn from it (do not .detach() or "
                   ".item())")
