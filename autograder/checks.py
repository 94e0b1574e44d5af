"""Helpers for graded tests: comparisons whose AssertionError says what was expected and what came back."""

from __future__ import annotations

import copy
import importlib
from types import ModuleType

import numpy as np
import torch
from torch import nn


def fail(message: str, hint: str = "") -> None:
    raise AssertionError(message + (f"\n{hint}" if hint else ""))


def to_numpy(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def fmt(x, max_items: int = 6) -> str:
    """A short, readable description of an array, a tensor or a number: its shape and its first values."""
    if isinstance(x, torch.Tensor | np.ndarray):
        kind = "tensor" if isinstance(x, torch.Tensor) else "array"
        a = to_numpy(x)
        flat = a.reshape(-1)
        values = ", ".join(f"{v:.6g}" if np.issubdtype(a.dtype, np.floating) else str(v) for v in flat[:max_items])
        more = ", ..." if flat.size > max_items else ""
        return f"{kind} of shape {tuple(a.shape)} [{values}{more}]"
    if isinstance(x, float):
        return f"{x:.6g}"
    return repr(x)


def shape_of(x) -> tuple | None:
    return tuple(x.shape) if hasattr(x, "shape") else None


def expect_shape(got, shape: tuple, what: str, hint: str = "") -> None:
    if shape_of(got) != tuple(shape):
        got_shape = shape_of(got) if shape_of(got) is not None else type(got).__name__
        fail(f"{what}: expected shape {tuple(shape)}, got {got_shape}", hint)


def expect_tensor(got, what: str, shape: tuple | None = None, dtype: torch.dtype = torch.float32,
                  hint: str = "") -> None:
    if not isinstance(got, torch.Tensor):
        fail(f"{what}: expected a torch.Tensor, got {type(got).__name__}", hint)
    if shape is not None:
        expect_shape(got, shape, what, hint)
    if dtype is not None and got.dtype != dtype:
        fail(f"{what}: expected dtype {dtype}, got {got.dtype}", hint)


def expect_array(got, what: str, shape: tuple | None = None, dtype=np.float32, hint: str = "") -> None:
    if not isinstance(got, np.ndarray):
        fail(f"{what}: expected a NumPy array, got {type(got).__name__}", hint)
    if shape is not None:
        expect_shape(got, shape, what, hint)
    if dtype is not None and got.dtype != dtype:
        fail(f"{what}: expected dtype {np.dtype(dtype).name}, got {got.dtype}", hint)


def close(got, expected, atol: float = 1e-5) -> bool:
    g, e = to_numpy(got).astype(np.float64), to_numpy(expected).astype(np.float64)
    return g.shape == e.shape and bool(np.allclose(g, e, atol=atol, rtol=0.0))


def expect_close(got, expected, what: str, atol: float = 1e-5, hint: str = "") -> None:
    """Fail unless got and expected have the same shape and agree within atol, describing both if not."""
    g, e = to_numpy(got).astype(np.float64), to_numpy(expected).astype(np.float64)
    if g.shape != e.shape:
        fail(f"{what}: expected shape {e.shape}, got {g.shape}", hint)
    if not np.allclose(g, e, atol=atol, rtol=0.0) or np.isnan(g).any() != np.isnan(e).any():
        diff = np.abs(g - e)
        where = np.unravel_index(int(np.nanargmax(diff)), diff.shape) if diff.size > 1 else ()
        at = f" at index {tuple(int(i) for i in where)}" if where else ""
        fail(f"{what}: expected {fmt(expected)}, got {fmt(got)} (largest difference {np.nanmax(diff):.3g}{at})", hint)


def sibling(module: ModuleType, name: str) -> ModuleType:
    """Another module of the same submission (e.g. the ex03_networks next to an ex07_ddpg)."""
    return importlib.import_module(f"{module.__package__}.{name}")


# ---- networks -------------------------------------------------------------------------------------------------------

def param_shapes(net: nn.Module) -> list[tuple]:
    return [tuple(p.shape) for p in net.parameters()]


def copy_weights(source: nn.Module, dest: nn.Module, what: str) -> None:
    """Copy source's parameters into dest, in order, after checking that their shapes agree (buffers are kept)."""
    if not isinstance(dest, nn.Module):
        fail(f"{what}: expected an nn.Module, got {type(dest).__name__}")
    want, got = param_shapes(source), param_shapes(dest)
    if want != got:
        fail(f"{what}: its parameters should have shapes {want} (Linear layers in order, weight then bias), "
             f"got {got}")
    with torch.no_grad():
        for d, s in zip(dest.parameters(), source.parameters()):
            d.copy_(s)


def randomize(net: nn.Module, seed: int, std: float = 0.5) -> nn.Module:
    """Overwrite net's parameters with N(0, std^2) draws (the tiny final-layer init would hide scaling mistakes)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * std)
    return net


def max_param_diff(a: nn.Module, b: nn.Module) -> float:
    return max(float((p.detach() - q.detach()).abs().max()) for p, q in zip(a.parameters(), b.parameters()))


def clone(net: nn.Module) -> nn.Module:
    return copy.deepcopy(net)
