"""Plain data between the grading processes and in fixture files: JSON, with NumPy arrays kept bit for bit.

What the student's process sends back is untrusted, so this is deliberately not pickle (unpickling runs code): it
is JSON, whose only extension is an array {"__nd__": [dtype, shape, base64 bytes]} of an allowed dtype, and a
`Seen` (a description of a value the student's code returned, see checks.seen).

    encode(obj) -> JSON-able         decode(data) -> obj           dumps / loads: the same, to and from text

Encodable: None, bool, int, float (NaN and infinities included), str, lists and tuples (decoded as lists), dicts
with str keys, NumPy arrays and scalars, torch tensors (decoded as NumPy arrays) and Seen.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

ALLOWED_DTYPES = ("bool", "uint8", "int8", "int16", "int32", "int64", "float16", "float32", "float64")
MAX_ELEMENTS = 20_000_000  # one decoded array may hold at most this many elements


class CodecError(ValueError):
    """Data that cannot be encoded (a grader bug) or decoded (malformed or hostile input)."""


@dataclass
class Seen:
    """What a value returned by the student's code looked like, observed in the student's process.

    kind: "tensor", "array", "number", "bool", "none", "str", "sequence", "mapping" or "object".
    value: a NumPy array for tensors, arrays and numeric sequences; the number, bool or str itself; else None.
    """

    kind: str
    type: str  # the type's name, e.g. "Tensor", "ndarray", "float", "list", "Batch"
    value: Any = None
    shape: tuple | None = None
    dtype: str | None = None  # "torch.float32" for tensors, "float32" for arrays
    requires_grad: bool | None = None
    grad_fn: str | None = None  # the name of the autograd node that made a tensor, if any
    length: int | None = None  # len() of a sequence or mapping
    items: list | None = None  # Seen of each element of a short tuple or list
    keys: list | None = None  # a mapping's keys (as strings)
    text: str = ""  # a short repr, for messages

    @property
    def is_number(self) -> bool:
        return self.kind in ("number", "bool")


def _array(a: np.ndarray) -> dict:
    a = np.ascontiguousarray(a).reshape(a.shape)  # ascontiguousarray makes a 0-d array (1,): keep the shape
    if a.dtype.name not in ALLOWED_DTYPES:
        if np.issubdtype(a.dtype, np.floating):
            a = a.astype(np.float64)
        elif np.issubdtype(a.dtype, np.integer):
            a = a.astype(np.int64)
        else:
            raise CodecError(f"cannot encode an array of dtype {a.dtype}")
    return {"__nd__": [a.dtype.name, list(a.shape), base64.b64encode(a.tobytes()).decode("ascii")]}


def encode(obj: Any) -> Any:
    """A JSON-able form of obj (see the module docstring for what can be encoded)."""
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return _array(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, Seen):
        return {"__seen__": {f.name: encode(getattr(obj, f.name)) for f in fields(Seen)}}
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise CodecError(f"dict keys must be strings, got {type(key).__name__}")
            out[key] = encode(value)
        return out
    if isinstance(obj, list | tuple):
        return [encode(x) for x in obj]
    try:
        import torch
    except ImportError:  # pragma: no cover
        torch = None
    if torch is not None and isinstance(obj, torch.Tensor):
        return _array(obj.detach().cpu().numpy())
    raise CodecError(f"cannot encode a {type(obj).__module__}.{type(obj).__name__}")


def _decode_array(spec: Any) -> np.ndarray:
    if not (isinstance(spec, list) and len(spec) == 3 and isinstance(spec[0], str) and isinstance(spec[1], list)
            and isinstance(spec[2], str)):
        raise CodecError("malformed array")
    dtype, shape, payload = spec
    if dtype not in ALLOWED_DTYPES:
        raise CodecError(f"array dtype {dtype!r} is not allowed")
    if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
        raise CodecError("malformed array shape")
    count = math.prod(shape)
    if count > MAX_ELEMENTS:
        raise CodecError(f"array of {count} elements is too large")
    raw = base64.b64decode(payload.encode("ascii"), validate=True)
    if len(raw) != count * np.dtype(dtype).itemsize:
        raise CodecError("array data does not match its shape")
    return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()


def decode(data: Any) -> Any:
    """The object encode() made `data` from (arrays as NumPy arrays, tuples as lists)."""
    if data is None or isinstance(data, bool | int | float | str):
        return data
    if isinstance(data, list):
        return [decode(x) for x in data]
    if isinstance(data, dict):
        if "__nd__" in data and len(data) == 1:
            return _decode_array(data["__nd__"])
        if "__seen__" in data and len(data) == 1:
            raw = data["__seen__"]
            if not isinstance(raw, dict) or set(raw) - {f.name for f in fields(Seen)} or "kind" not in raw:
                raise CodecError("malformed Seen")
            values = {k: decode(v) for k, v in raw.items()}
            if not isinstance(values["kind"], str) or not isinstance(values.get("type", ""), str):
                raise CodecError("malformed Seen")
            if isinstance(values.get("shape"), list):
                values["shape"] = tuple(values["shape"])
            values.setdefault("type", "?")
            return Seen(**values)
        return {str(k): decode(v) for k, v in data.items()}
    raise CodecError(f"cannot decode a {type(data).__name__}")


def dumps(obj: Any, **kwargs) -> str:
    return json.dumps(encode(obj), **kwargs)


def loads(text: str | bytes) -> Any:
    return decode(json.loads(text))


__all__ = ["CodecError", "Seen", "decode", "dumps", "encode", "loads"]
