"""The only place where ddpg_ref calls private torch functions, each with a public fallback giving the same numbers.

Private torch APIs (names starting with an underscore, or raw `torch.ops.aten` kernels) can change or vanish
between torch releases. They are used here because on small networks each one saves Python overhead
(benchmarks/speed.py measures how much); if the installed torch lacks one, or PRIVATE_APIS is set to False,
the public fallback runs instead. tests/test_speed_paths.py checks that both give the same numbers.

    lerp_all_(targets, sources, weight)        targets[i] += weight * (sources[i] - targets[i]), in place
    threshold_backward_(grad, x)               grad where x > 0, else 0 (ReLU's backward), in place
    adam_step_(param, grad, exp_avg, ...)      one step of torch.optim.Adam's update, in place
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

# Set to False to run every function below on public torch APIs only (the tests compare the two).
PRIVATE_APIS = True


def _has(name: str) -> bool:
    return PRIVATE_APIS and hasattr(torch, name)


def lerp_all_(targets: Sequence[torch.Tensor], sources: Sequence[torch.Tensor], weight: float) -> None:
    """targets[i] <- targets[i] + weight * (sources[i] - targets[i]) for every i, in place (Polyak averaging).

    Private path: torch._foreach_lerp_, one fused call for the whole list.
    """
    if _has("_foreach_lerp_"):
        torch._foreach_lerp_(list(targets), list(sources), weight)
        return
    for target, source in zip(targets, sources, strict=True):
        target.lerp_(source, weight)


def threshold_backward_(grad: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """The gradient through a ReLU whose output was x: grad where x > 0, else 0. Writes into grad and returns it.

    Private path: aten.threshold_backward, the kernel autograd itself runs for ReLU, with grad as its output.
    """
    if PRIVATE_APIS and hasattr(torch.ops.aten, "threshold_backward"):
        return torch.ops.aten.threshold_backward.grad_input(grad, x, 0, grad_input=grad)
    return grad.masked_fill_(x <= 0, 0.0)


def adam_step_(
    param: torch.Tensor,
    grad: torch.Tensor,
    exp_avg: torch.Tensor,
    exp_avg_sq: torch.Tensor,
    step: torch.Tensor,
    lr: float,
    weight_decay: float = 0.0,
    beta1: float = 0.9,
    beta2: float = 0.999,
    eps: float = 1e-8,
) -> None:
    """One Adam step (Kingma & Ba 2015; torch.optim.Adam with L2 weight decay added to the gradient), in place.

    `step` is a float tensor holding the number of steps done, this one included (it is read, not changed).
    Private path: torch._fused_adam_, the single kernel that torch.optim.Adam(fused=True) calls.
    """
    if _has("_fused_adam_") and param.device.type in ("cpu", "cuda"):
        torch._fused_adam_(
            [param], [grad], [exp_avg], [exp_avg_sq], [], [step],
            lr=lr, beta1=beta1, beta2=beta2, weight_decay=weight_decay, eps=eps, amsgrad=False, maximize=False,
        )  # fmt: skip
        return
    if weight_decay:
        grad = grad.add(param, alpha=weight_decay)
    t = float(step)
    exp_avg.lerp_(grad, 1 - beta1)
    exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
    bias_correction1, bias_correction2 = 1 - beta1**t, 1 - beta2**t
    denom = (exp_avg_sq.sqrt() / bias_correction2**0.5).add_(eps)
    param.addcdiv_(exp_avg, denom, value=-lr / bias_correction1)
