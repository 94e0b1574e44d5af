"""Helpers for graded tests, on both sides of the process boundary.

In the student's process (a test's `run`): `seen(x)` describes whatever the student's code returned as plain data
(kind, type, shape, dtype, requires_grad, values) for the grading process; `params`, `set_params`, `param_shapes`
move network weights in and out as arrays. In the grading process (a test's `judge`): comparisons whose
AssertionError says what was expected and what came back. They accept a Seen, a NumPy array, a tensor or a number.
"""

from __future__ import annotations

import importlib
from types import ModuleType

import numpy as np
import torch
from torch import nn

from autograder.codec import Seen

MAX_SEEN_ITEMS = 12  # elements of a tuple or list described one by one
MAX_TEXT = 200


def fail(message: str, hint: str = "") -> None:
    raise AssertionError(message + (f"\n{hint}" if hint else ""))


# ---- describing the student's values (in the student's process) ----------------------------------------------------

def _short(text: str) -> str:
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 3] + "..."


def seen(x, depth: int = 0) -> Seen:
    """A plain-data description of x, a value the student's code returned."""
    if isinstance(x, Seen):
        return x
    type_name = type(x).__name__
    if x is None:
        return Seen("none", type_name, text="None")
    if isinstance(x, torch.Tensor):
        d = x.detach()
        value = d.cpu().numpy() if d.dtype != torch.bfloat16 else d.float().cpu().numpy()
        return Seen("tensor", type_name, value=value.copy(), shape=tuple(x.shape), dtype=str(x.dtype),
                    requires_grad=bool(x.requires_grad), grad_fn=type(x.grad_fn).__name__ if x.grad_fn else None,
                    text=f"tensor of shape {tuple(x.shape)}")
    if isinstance(x, np.ndarray):
        value = x if x.dtype.kind in "biuf" else None
        return Seen("array", type_name, value=None if value is None else np.array(value), shape=tuple(x.shape),
                    dtype=x.dtype.name, text=f"array of shape {tuple(x.shape)}")
    if isinstance(x, bool | np.bool_):
        return Seen("bool", type_name, value=bool(x), text=repr(bool(x)))
    if isinstance(x, int | float | np.integer | np.floating):
        return Seen("number", type_name, value=float(x) if isinstance(x, float | np.floating) else int(x),
                    dtype=getattr(x, "dtype", None) and x.dtype.name, text=repr(x) if not isinstance(
                        x, np.generic) else f"{type_name}({x})")
    if isinstance(x, str):
        return Seen("str", type_name, value=_short(x), text=_short(repr(x)))
    if isinstance(x, dict):
        keys = [str(k) for k in list(x)[:50]]
        items = None
        if depth < 2:
            items = [seen(x[k], depth + 1) for k in list(x)[:MAX_SEEN_ITEMS]]
        return Seen("mapping", type_name, length=len(x), keys=keys, items=items, text=_short(f"{type_name} "
                                                                                             f"with keys {keys}"))
    if isinstance(x, list | tuple):
        items = [seen(v, depth + 1) for v in x[:MAX_SEEN_ITEMS]] if depth < 2 else None
        value = None
        if len(x) and all(isinstance(v, int | float | bool | np.number | np.bool_) for v in x):
            value = np.asarray(x, dtype=np.float64)
        elif len(x) == 0:
            value = np.zeros(0)
        return Seen("sequence", type_name, value=value, length=len(x), items=items,
                    text=_short(f"{type_name} of length {len(x)}"))
    try:
        text = _short(repr(x))
    except Exception:  # noqa: BLE001  (a student's __repr__ may raise)
        text = f"<{type_name}>"
    return Seen("object", type_name, text=text)


def params(net: nn.Module) -> list[np.ndarray]:
    """The network's parameters, in order, as arrays."""
    return [p.detach().cpu().numpy().copy() for p in net.parameters()]


def buffers(net: nn.Module) -> list[np.ndarray]:
    return [b.detach().cpu().numpy().copy() for b in net.buffers()]


def param_shapes(net) -> list[tuple]:
    """Shapes of a network's parameters (or of a list of arrays)."""
    if isinstance(net, nn.Module):
        return [tuple(p.shape) for p in net.parameters()]
    return [tuple(np.shape(p)) for p in net]


def set_params(dest: nn.Module, arrays, what: str) -> None:
    """Copy arrays into dest's parameters, in order, after checking that their shapes agree (buffers are kept)."""
    if not isinstance(dest, nn.Module):
        fail(f"{what}: expected an nn.Module, got {type(dest).__name__}")
    want, got = param_shapes(arrays), param_shapes(dest)
    if want != got:
        fail(f"{what}: its parameters should have shapes {want} (Linear layers in order, weight then bias), "
             f"got {got}")
    with torch.no_grad():
        for d, s in zip(dest.parameters(), arrays):
            d.copy_(torch.as_tensor(np.asarray(s)))


def random_params(shapes, seed: int, std: float = 0.5) -> list[np.ndarray]:
    """N(0, std^2) draws of the given shapes from torch's generator seeded with `seed` (what randomize() writes)."""
    g = torch.Generator().manual_seed(seed)
    return [(torch.randn(tuple(s), generator=g) * std).numpy() for s in shapes]


def randomize(net: nn.Module, seed: int, std: float = 0.5) -> nn.Module:
    """Overwrite net's parameters with N(0, std^2) draws (the tiny final-layer init would hide scaling mistakes)."""
    with torch.no_grad():
        for p, v in zip(net.parameters(), random_params(param_shapes(net), seed, std)):
            p.copy_(torch.as_tensor(v))
    return net


def saturating(net: nn.Module, seed: int) -> nn.Module:
    """Overwrite net's parameters with large weights that drive its tanh into saturation, exactly on every CPU.

    Large N(0, 4) weights would saturate too, but their float32 sums then differ by 1e-5 from one CPU to another
    (measured: x86 with and without AVX-512), more than the tests' tolerance. These weights are multiples of 1/4 in
    [-1, 1]: with inputs from grid_batch(), every product and sum of a small network's forward pass is exact in
    float32, so only the last tanh may differ between CPUs, by a rounding.
    """
    g = np.random.default_rng(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.as_tensor(g.integers(-4, 5, size=tuple(p.shape)) / 4, dtype=p.dtype))
    return net


def grid_batch(n: int, dim: int, seed: int) -> torch.Tensor:
    """(n, dim) float32 draws of N(0, 1) rounded to multiples of 1/4 and clipped to [-3, 3] (see saturating())."""
    x = np.random.default_rng(seed).normal(size=(n, dim))
    return torch.as_tensor(np.clip(np.round(x * 4) / 4, -3.0, 3.0), dtype=torch.float32)


def sibling(module: ModuleType, name: str) -> ModuleType:
    """Another module of the same submission (e.g. the ex03_networks next to an ex07_ddpg)."""
    return importlib.import_module(f"{module.__package__}.{name}")


# ---- comparing (in the grading process) ----------------------------------------------------------------------------

def to_numpy(x) -> np.ndarray:
    if isinstance(x, Seen):
        if x.value is None or isinstance(x.value, str):
            fail(f"expected numbers, got {describe(x)}")
        return np.asarray(x.value)
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def describe(x) -> str:
    """'a tensor of shape (6, 1)', 'a list of length 3', 'None': what a Seen is, in words."""
    if isinstance(x, Seen):
        if x.kind in ("tensor", "array"):
            return f"a {x.kind} of shape {x.shape}"
        if x.kind == "sequence":
            return f"a {x.type} of length {x.length}"
        if x.kind == "none":
            return "None"
        return f"{x.type} {x.text}"
    return type(x).__name__


def fmt(x, max_items: int = 6) -> str:
    """A short, readable description of a value: its shape and its first values."""
    if isinstance(x, Seen):
        if x.kind in ("tensor", "array") and x.value is not None:
            return _fmt_values("tensor" if x.kind == "tensor" else "array", np.asarray(x.value), max_items)
        if x.kind in ("number", "bool"):
            return f"{x.value:.6g}" if isinstance(x.value, float) else repr(x.value)
        return x.text or describe(x)
    if isinstance(x, torch.Tensor | np.ndarray):
        return _fmt_values("tensor" if isinstance(x, torch.Tensor) else "array", to_numpy(x), max_items)
    if isinstance(x, float):
        return f"{x:.6g}"
    return repr(x)


def _fmt_values(kind: str, a: np.ndarray, max_items: int) -> str:
    flat = a.reshape(-1)
    values = ", ".join(f"{v:.6g}" if np.issubdtype(a.dtype, np.floating) else str(v) for v in flat[:max_items])
    more = ", ..." if flat.size > max_items else ""
    return f"{kind} of shape {tuple(a.shape)} [{values}{more}]"


def shape_of(x) -> tuple | None:
    if isinstance(x, Seen):
        return tuple(x.shape) if x.shape is not None else None
    return tuple(x.shape) if hasattr(x, "shape") else None


def expect_shape(got, shape: tuple, what: str, hint: str = "") -> None:
    if shape_of(got) != tuple(shape):
        got_shape = shape_of(got) if shape_of(got) is not None else (
            got.type if isinstance(got, Seen) else type(got).__name__)
        fail(f"{what}: expected shape {tuple(shape)}, got {got_shape}", hint)


def expect_tensor(got, what: str, shape: tuple | None = None, dtype: torch.dtype | None = torch.float32,
                  hint: str = "") -> None:
    kind = got.kind if isinstance(got, Seen) else ("tensor" if isinstance(got, torch.Tensor) else "other")
    if kind != "tensor":
        name = got.type if isinstance(got, Seen) else type(got).__name__
        fail(f"{what}: expected a torch.Tensor, got {name}", hint)
    if shape is not None:
        expect_shape(got, shape, what, hint)
    got_dtype = got.dtype if isinstance(got, Seen) else str(got.dtype)
    if dtype is not None and got_dtype != str(dtype):
        fail(f"{what}: expected dtype {dtype}, got {got_dtype}", hint)


def expect_array(got, what: str, shape: tuple | None = None, dtype=np.float32, hint: str = "") -> None:
    kind = got.kind if isinstance(got, Seen) else ("array" if isinstance(got, np.ndarray) else "other")
    if kind != "array":
        name = got.type if isinstance(got, Seen) else type(got).__name__
        fail(f"{what}: expected a NumPy array, got {name}", hint)
    if shape is not None:
        expect_shape(got, shape, what, hint)
    got_dtype = got.dtype if isinstance(got, Seen) else got.dtype.name
    if dtype is not None and got_dtype != np.dtype(dtype).name:
        fail(f"{what}: expected dtype {np.dtype(dtype).name}, got {got_dtype}", hint)


def close(got, expected, atol: float = 1e-5) -> bool:
    try:
        g, e = to_numpy(got).astype(np.float64), to_numpy(expected).astype(np.float64)
    except (AssertionError, TypeError, ValueError):
        return False
    return g.shape == e.shape and bool(np.allclose(g, e, atol=atol, rtol=0.0))


def expect_close(got, expected, what: str, atol: float = 1e-5, hint: str = "") -> None:
    """Fail unless got and expected have the same shape and agree within atol, describing both if not."""
    try:
        g = to_numpy(got).astype(np.float64)
    except (TypeError, ValueError):
        fail(f"{what}: expected numbers, got {describe(got)}", hint)
    e = to_numpy(expected).astype(np.float64)
    if g.shape != e.shape:
        fail(f"{what}: expected shape {e.shape}, got {g.shape}", hint)
    if not np.allclose(g, e, atol=atol, rtol=0.0) or np.isnan(g).any() != np.isnan(e).any():
        diff = np.abs(g - e)
        where = np.unravel_index(int(np.nanargmax(diff)), diff.shape) if diff.size > 1 and not np.isnan(
            diff).all() else ()
        at = f" at index {tuple(int(i) for i in where)}" if where else ""
        largest = np.nanmax(diff) if not np.isnan(diff).all() else float("nan")
        fail(f"{what}: expected {fmt(expected)}, got {fmt(got)} (largest difference {largest:.3g}{at})", hint)


def max_diff(a, b) -> float:
    """The largest absolute difference between two lists of arrays (networks' parameters); inf if shapes differ."""
    a, b = list(a), list(b)
    if len(a) != len(b) or any(np.shape(x) != np.shape(y) for x, y in zip(a, b)):
        return float("inf")
    if not a:
        return 0.0
    return max(float(np.max(np.abs(np.asarray(x, dtype=np.float64) - np.asarray(y, dtype=np.float64))))
               if np.size(x) else 0.0 for x, y in zip(a, b))


def number(x, what: str) -> float:
    """A Seen number (or bool) as a float; fails, describing x, if it is not one."""
    if isinstance(x, Seen):
        if x.kind in ("number", "bool"):
            return float(x.value)
        if x.kind in ("tensor", "array") and x.shape == () and x.value is not None:
            return float(np.asarray(x.value))
        fail(f"{what}: expected a number, got {describe(x)}")
    return float(x)


def answers(m, name: str, cases) -> list[Seen]:
    """What the student's question function m.<name> returns for each case (a tuple of arguments), as Seens."""
    question = getattr(m, name, None)
    if question is None:
        fail(f"there is no function {name}() in your {m.__name__.rsplit('.', 1)[-1]}.py")
    return [seen(question(*case)) for case in cases]


# ---- networks (both sides) ------------------------------------------------------------------------------------------

def max_param_diff(a: nn.Module, b: nn.Module) -> float:
    return max(float((p.detach() - q.detach()).abs().max()) for p, q in zip(a.parameters(), b.parameters()))


def clone(module: nn.Module) -> nn.Module:
    """An independent copy of a module (the grader's, for comparisons)."""
    import copy

    return copy.deepcopy(module)
