"""Exercise 6: the TD target and the losses, compared with ddpg_ref.losses."""

from __future__ import annotations

import math

import torch

from autograder import checks as C
from autograder.registry import graded

EX = "ex06"
GAMMA = 0.9
MASK = (0, 1, 0, 1, 1, 0)
CONSTANT = ("The TD target is a fixed number to regress onto: the critic loss may move Q(s, a), never the target "
            "networks that produced next_q.")
SHAPES = ("Q-values, rewards and flags are all (B,). A (B, 1) tensor against a (B,) one broadcasts to (B, B) "
          "without any error, so the losses must refuse mismatched shapes rather than compute.")
SHAPES_CODE = "Call the given check_same_shape on each pair of inputs before computing anything."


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


def _expect_value_error(got: dict, what: str, hint: str,
                        why: str = "(B, 1) broadcast against (B,), and the result is silently wrong") -> None:
    if got["raised"] == "ValueError":
        return
    if got["raised"]:
        C.fail(f"{what} raised {got['raised']}: {got.get('message', '')}; expected a ValueError", hint)
    C.fail(f"{what} returned {C.fmt(got['returned'])} instead of raising a ValueError: {why}", hint)


@graded(EX, 2, "td_target = r + gamma * next_q when nothing terminates",
        hint="y is one reward plus the discounted value of what follows: the discount applies once, to next_q only.",
        code_hint="In td_target: which of the terms does gamma multiply, and how many times?")
class test_td_target_matches_reference:
    def reference():
        reward, terminated, next_q = _inputs()
        return {}, {"y": _ref().td_target(reward, terminated, next_q, GAMMA), "no_gamma": (reward + next_q).detach(),
                    "gamma2": (reward + GAMMA**2 * next_q).detach(),
                    "gamma_all": (GAMMA * (reward + next_q)).detach()}

    def run(m, given):
        return C.seen(m.td_target(*_inputs(), GAMMA))

    def judge(got, given, expected):
        C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))
        if C.close(got, expected["no_gamma"]) and not C.close(got, expected["y"]):
            C.fail(f"td_target with gamma={GAMMA} returned r + next_q: the discount gamma is missing")
        if C.close(got, expected["gamma2"]):
            C.fail(f"td_target with gamma={GAMMA} returned r + gamma^2 next_q: the discount is applied twice")
        if C.close(got, expected["gamma_all"]):
            C.fail(f"td_target with gamma={GAMMA} returned gamma (r + next_q): the reward now is not discounted")
        C.expect_close(got, expected["y"], f"td_target(reward, terminated=0, next_q, gamma={GAMMA})", atol=1e-5)


@graded(EX, 2, "td_target does not bootstrap where terminated = 1 (and does elsewhere)",
        hint="A terminal s' has no future, so its value is 0 and y is the reward alone; everywhere else y bootstraps.",
        code_hint="In td_target: build a factor from terminated that is 0 where terminated is 1 and 1 where it is 0, "
                  "and put it on the bootstrap term only.")
class test_td_target_terminated_mask:
    def reference():
        reward, terminated, next_q = _inputs(MASK)
        return {}, {"y": _ref().td_target(reward, terminated, next_q, GAMMA),
                    "inverted": (reward + GAMMA * terminated * next_q).detach(),
                    "ignored": _ref().td_target(reward, torch.zeros(6), next_q, GAMMA),
                    "masked_reward": ((1 - terminated) * (reward + GAMMA * next_q)).detach()}

    def run(m, given):
        return C.seen(m.td_target(*_inputs(MASK), GAMMA))

    def judge(got, given, expected):
        C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))
        if C.close(got, expected["inverted"]):
            C.fail("td_target bootstraps only where terminated = 1: the mask is inverted (the bootstrap must be off "
                   "exactly where terminated = 1)")
        if C.close(got, expected["ignored"]):
            C.fail("td_target ignores terminated: where terminated = 1 the target must be the reward alone")
        if C.close(got, expected["masked_reward"]):
            C.fail("td_target gives 0 where terminated = 1: the mask switched off the reward too; a terminal "
                   "transition still earns its reward")
        C.expect_close(got, expected["y"], "td_target with terminated = [0, 1, 0, 1, 1, 0]", atol=1e-5)


@graded(EX, 1, "the TD target carries no gradient (it is detached)",
        hint=CONSTANT,
        code_hint="In td_target: next_q arrives with requires_grad=True. Look at what you return: does it still "
                  "belong to next_q's autograd graph?")
class test_td_target_no_gradient:
    def run(m, given):
        return C.seen(m.td_target(*_inputs(), GAMMA))

    def judge(got, given, expected):
        if got.kind == "tensor" and got.requires_grad:
            C.fail("the TD target still requires grad (next_q did): the critic loss's gradient would flow into the "
                   "target networks, and the target would chase the critic")
        C.expect_tensor(got, "td_target on (6,) inputs", shape=(6,))


@graded(EX, 1, "td_target at B = 1 and B = 5 with gamma 0, 0.99 and 1: (B,) float32 values, caller's next_q untouched",
        hint="Nothing may assume a batch size or a discount; y keeps the inputs' shape (B,) and dtype even for B = 1.",
        code_hint="In td_target: no squeeze, sum or indexing that changes the shape; and cut the result, not the "
                  "caller's next_q, from the graph (a method ending in an underscore changes the caller's tensor).")
class test_td_target_batch_sizes:
    CASES = ((1, 0.99, (1,)), (5, 0.0, (0, 1, 0, 0, 1)), (5, 1.0, (1, 0, 0, 1, 0)), (1, 0.99, (0,)))

    @staticmethod
    def _case(size: int, terminated, seed: int):
        g = torch.Generator().manual_seed(seed)
        return (torch.randn(size, generator=g), torch.tensor(terminated, dtype=torch.float32),
                (torch.randn(size, generator=g) * 3).requires_grad_(True))

    def reference():
        out = []
        for i, (size, gamma, terminated) in enumerate(test_td_target_batch_sizes.CASES):
            out.append(_ref().td_target(*test_td_target_batch_sizes._case(size, terminated, 40 + i), gamma))
        return {}, out

    def run(m, given):
        out = []
        for i, (size, gamma, terminated) in enumerate(test_td_target_batch_sizes.CASES):
            reward, done, next_q = test_td_target_batch_sizes._case(size, terminated, 40 + i)
            y = m.td_target(reward, done, next_q, gamma)
            out.append({"y": C.seen(y), "next_q_grad": bool(next_q.requires_grad)})
        return out

    def judge(got, given, expected):
        for (size, gamma, terminated), mine, want in zip(test_td_target_batch_sizes.CASES, got, expected):
            what = f"td_target with B={size}, gamma={gamma}, terminated={list(terminated)}"
            C.expect_tensor(mine["y"], what, shape=(size,), dtype=torch.float32)
            C.expect_close(mine["y"], want, what, atol=1e-5)
            if not mine["next_q_grad"]:
                C.fail(f"{what} switched off requires_grad on the caller's next_q (an in-place detach): cut the "
                       "result from the graph, and leave the caller's tensors as they were")


@graded(EX, 1, "td_target raises a ValueError when next_q is (B, 1) instead of broadcasting",
        hint=SHAPES, code_hint=SHAPES_CODE)
class test_td_target_refuses_broadcast:
    def run(m, given):
        reward, terminated, next_q = _inputs()
        return {"next_q": _raises_value_error(lambda: m.td_target(reward, terminated, next_q.detach().unsqueeze(-1),
                                                                  GAMMA)),
                "terminated": _raises_value_error(lambda: m.td_target(reward, terminated.unsqueeze(-1), next_q,
                                                                      GAMMA))}

    def judge(got, given, expected):
        _expect_value_error(got["next_q"], "td_target with reward (6,) and next_q (6, 1)",
                            "Check every input's shape before computing.")
        _expect_value_error(got["terminated"], "td_target with reward (6,), terminated (6, 1) and next_q (6,)",
                            "terminated must be checked too: (6, 1) * (6,) broadcasts just the same.")


def _q_and_y(size: int = 6, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(size, generator=g).requires_grad_(True), torch.randn(size, generator=g).requires_grad_(True)


@graded(EX, 2, "critic_loss = mean((q - y)^2), with no gradient into y",
        hint="The critic loss is regression of Q(s, a) onto a fixed target: its gradient moves q, never y.",
        code_hint="In critic_loss: of the two inputs, cut the target (not q) from the graph, and average over the "
                  "batch into a 0-d tensor.")
class test_critic_loss:
    CASES = ((6, 1), (1, 2), (7, 3))  # B, seed

    def reference():
        out = []
        for size, seed in test_critic_loss.CASES:
            q, y = _q_and_y(size, seed)
            out.append({"loss": _ref().critic_loss(q, y), "grad": 2 * (q - y).detach() / size})
        return {}, out

    def run(m, given):
        out = []
        for size, seed in test_critic_loss.CASES:
            q, y = _q_and_y(size, seed)
            loss = m.critic_loss(q, y)
            case = {"loss": C.seen(loss), "q_grad": None, "y_grad": None}
            if isinstance(loss, torch.Tensor) and loss.requires_grad and loss.numel() == 1:
                loss.backward()
                case["q_grad"] = C.seen(q.grad)
                case["y_grad"] = C.seen(y.grad)
            out.append(case)
        return out

    def judge(got, given, expected):
        for (size, _), mine, want in zip(test_critic_loss.CASES, got, expected):
            what = f"critic_loss(q ({size},), y ({size},))"
            C.expect_tensor(mine["loss"], what, shape=())
            if C.close(mine["loss"], C.to_numpy(want["loss"]) * size) and size > 1:
                C.fail(f"{what} returned {C.fmt(mine['loss'])}, the SUM of the squared errors: average them, or the "
                       "step size grows with the batch size")
            C.expect_close(mine["loss"], want["loss"], what, atol=1e-6)
            y_grad = mine["y_grad"]
            y_moved = y_grad is not None and y_grad.kind == "tensor" and abs(C.to_numpy(y_grad)).sum() > 0
            if mine["q_grad"] is None or mine["q_grad"].kind != "tensor":
                if y_moved:
                    C.fail(f"{what} cut q from the graph and left y in it: the wrong tensor. The critic learns "
                           "through q = Q(s, a); y is the fixed thing it fits")
                C.fail(f"{what} has no gradient with respect to q: the loss must stay in q's graph (no .detach() or "
                       ".item() on it)")
            C.expect_close(mine["q_grad"], want["grad"], f"the gradient of {what} with respect to q", atol=1e-6)
            if y_moved:
                C.fail(f"{what} sends gradient into the target y: even when the caller's y carries a graph, the loss "
                       "must treat it as a constant")


@graded(EX, 1, "critic_loss raises a ValueError when q is (B, 1) instead of broadcasting",
        hint=SHAPES, code_hint=SHAPES_CODE)
class test_critic_loss_refuses_broadcast:
    def run(m, given):
        return _raises_value_error(lambda: m.critic_loss(torch.zeros(6, 1), torch.ones(6)))

    def judge(got, given, expected):
        _expect_value_error(got, "critic_loss with q (6, 1) and target (6,)",
                            "A (B, 1) Q minus a (B,) target is (B, B): the loss would average 36 wrong differences.")


@graded(EX, 2, "actor_loss = -mean Q(s, mu(s)) at B = 4 and B = 1, with its gradient; refuses (B, 1)",
        hint="The optimiser minimises; the actor must make Q as large as possible, on average over the batch.",
        code_hint="In actor_loss: which sign turns 'minimise this' into 'raise Q'? Average, do not sum, and refuse "
                  "a q_of_policy that is not one-dimensional.")
class test_actor_loss:
    Q = [1.0, 2.0, -0.5, 4.0]
    ONE = [-3.0]

    def reference():
        return {}, _ref().actor_loss(torch.tensor(test_actor_loss.Q))

    def run(m, given):
        out = {}
        for name, values in (("four", test_actor_loss.Q), ("one", test_actor_loss.ONE)):
            q = torch.tensor(values).requires_grad_(True)
            loss = m.actor_loss(q)
            out[name] = C.seen(loss)
            out[name + "_grad"] = None
            if isinstance(loss, torch.Tensor) and loss.requires_grad and loss.numel() == 1:
                loss.backward()
                out[name + "_grad"] = C.seen(q.grad)
        out["column"] = _raises_value_error(lambda: m.actor_loss(torch.tensor(test_actor_loss.Q).reshape(4, 1)))
        return out

    def judge(got, given, expected):
        four = got["four"]
        C.expect_tensor(four, "actor_loss(q (4,))", shape=())
        if C.close(four, -expected) and not C.close(four, expected):
            C.fail(f"actor_loss returned {C.fmt(four)} = +mean Q: the sign is wrong. Minimising +mean Q would teach "
                   "the actor to pick the actions the critic rates WORST")
        if C.close(four, 4 * C.to_numpy(expected)):
            C.fail(f"actor_loss([1, 2, -0.5, 4]) returned {C.fmt(four)}: a sum over the batch, not a mean, so the "
                   "actor's step size would grow with the batch size")
        C.expect_close(four, expected, "actor_loss([1, 2, -0.5, 4])", atol=1e-6)
        if not four.requires_grad or got["four_grad"] is None:
            C.fail("actor_loss is detached from the graph: the actor could not learn from it (no .detach() or "
                   ".item())")
        C.expect_close(got["four_grad"], torch.full((4,), -0.25), "the gradient of actor_loss(q (4,)) with respect "
                       "to q", atol=1e-6)
        C.expect_tensor(got["one"], "actor_loss(q (1,))", shape=())
        C.expect_close(got["one"], 3.0, "actor_loss([-3]) (a batch of one)", atol=1e-6)
        _expect_value_error(got["column"], "actor_loss with q_of_policy (4, 1)",
                            "Check that q_of_policy is one-dimensional before computing.",
                            why="a (B, 1) Q-value comes from a critic that does not return (B,), and the critic loss "
                                "beside this one would broadcast")


# ---- the questions ---------------------------------------------------------------------------------------------------

GAMMAS = (0.0, 0.9, 0.99, 0.999)


@graded(EX, 1, "question_effective_horizon(gamma): how many rewards a discounted return counts, in effect",
        hint="A return weights the reward k steps ahead by gamma^k; add up all the weights, from the reward now on.",
        code_hint="In question_effective_horizon: the weights form a geometric series starting at 1.")
class test_question_effective_horizon:
    def reference():
        return {}, [1 / (1 - gamma) for gamma in GAMMAS]

    def run(m, given):
        return C.answers(m, "question_effective_horizon", [(gamma,) for gamma in GAMMAS])

    def judge(got, given, expected):
        for gamma, mine, want in zip(GAMMAS, got, expected):
            value = C.number(mine, f"question_effective_horizon({gamma})")
            if math.isclose(value, want, rel_tol=1e-6):
                continue
            if math.isclose(value, want - 1, rel_tol=1e-6, abs_tol=1e-9):
                C.fail(f"question_effective_horizon({gamma}) returned {value:.6g}: one short. The reward now counts "
                       "too, with weight 1")
            C.fail(f"question_effective_horizon({gamma}) returned {value:.6g}; that is not the sum of the discount "
                   "weights gamma^k over k = 0, 1, 2, ...")


@graded(EX, 1, "question_pendulum_q_bound(gamma): the largest |Q| Pendulum's rewards allow",
        hint="|Q| can be no larger than the largest |reward| of one step, received at every step of an episode that "
             "never ends (the critic bootstraps through the time limit), discounted.",
        code_hint="In question_pendulum_q_bound: put the extremes of angle, speed and torque into the reward, then "
                  "multiply by the sum of the discount weights.")
class test_question_pendulum_q_bound:
    def reference():
        largest = math.pi**2 + 0.1 * 64 + 0.001 * 4
        return {}, {"bound": [largest / (1 - gamma) for gamma in GAMMAS], "largest": largest}

    def run(m, given):
        return C.answers(m, "question_pendulum_q_bound", [(gamma,) for gamma in GAMMAS])

    def judge(got, given, expected):
        largest = expected["largest"]
        for gamma, mine, want in zip(GAMMAS, got, expected["bound"]):
            value = C.number(mine, f"question_pendulum_q_bound({gamma})")
            if math.isclose(value, want, rel_tol=1e-3):
                continue
            what = f"question_pendulum_q_bound({gamma}) returned {value:.6g}"
            if gamma and math.isclose(value, largest, rel_tol=1e-3):
                C.fail(f"{what}: the largest |reward| of ONE step; Q adds up the rewards of all the steps to come")
            if gamma and math.isclose(value, want * (1 - gamma**200), rel_tol=1e-3):
                C.fail(f"{what}: a sum over 200 steps only. The time limit is not part of the MDP the critic learns: "
                       "it bootstraps through it, so the sum never ends")
            if math.isclose(value, want * gamma, rel_tol=1e-3):
                C.fail(f"{what}: the reward now is discounted too; it has weight 1")
            C.fail(f"{what}; that is not the largest |Q| that Pendulum's rewards allow with this gamma (look at the "
                   "reward's largest size in one step, then at how many steps Q adds up)")
