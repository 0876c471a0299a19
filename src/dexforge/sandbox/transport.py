"""Moving trial-run results out of the child process safely.

The child flattens results to plain data (tensors become ndarrays in a box); the parent unpickles with
an allow-list of globals, so bytes written by a (hypothetically) compromised child cannot run code.
"""

from __future__ import annotations

import io
import pickle
import sys
from dataclasses import dataclass
from typing import Any

MAX_DEPTH = 20
MAX_ITEMS = 100_000


@dataclass
class TensorBox:
    """A torch tensor, carried as a numpy array."""

    array: Any
    requires_grad: bool = False


class Unsupported(TypeError):
    pass


def flatten(obj: Any, depth: int = 0, counter: list[int] | None = None) -> Any:
    """Result -> plain data: None/bool/int/float/complex/str/bytes, ndarrays (non-object), TensorBox, containers."""
    import numpy as np

    counter = counter if counter is not None else [0]
    counter[0] += 1
    if counter[0] > MAX_ITEMS:
        raise Unsupported(f"result has more than {MAX_ITEMS} items")
    if depth > MAX_DEPTH:
        raise Unsupported(f"result is nested deeper than {MAX_DEPTH}")
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        return obj
    if isinstance(obj, np.generic):
        return obj.item() if obj.dtype != object else flatten(obj.item(), depth + 1, counter)
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            return [flatten(x, depth + 1, counter) for x in obj.tolist()]
        return np.array(obj, copy=True)
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(obj, torch.Tensor):
        return TensorBox(obj.detach().cpu().numpy().copy(), bool(obj.requires_grad))
    if isinstance(obj, (list, tuple)):
        items = [flatten(x, depth + 1, counter) for x in obj]
        return tuple(items) if isinstance(obj, tuple) else items
    if isinstance(obj, dict):
        return {flatten(k, depth + 1, counter): flatten(v, depth + 1, counter) for k, v in obj.items()}
    if isinstance(obj, (set, frozenset)):
        return [flatten(x, depth + 1, counter) for x in obj]
    raise Unsupported(f"unsupported return type {type(obj).__name__}")


_ALLOWED_GLOBALS = {
    ("builtins", "complex"), ("builtins", "set"), ("builtins", "frozenset"), ("builtins", "slice"),
    ("builtins", "bytearray"), ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.dtypes", "Float64DType"), ("numpy.dtypes", "Float32DType"), ("numpy.dtypes", "Int64DType"),
    ("numpy.dtypes", "Int32DType"), ("numpy.dtypes", "BoolDType"), ("numpy.dtypes", "UInt8DType"),
    ("numpy.dtypes", "Float16DType"), ("numpy.dtypes", "Int8DType"), ("numpy.dtypes", "Int16DType"),
    ("numpy.dtypes", "UInt16DType"), ("numpy.dtypes", "UInt32DType"), ("numpy.dtypes", "UInt64DType"),
    ("numpy.dtypes", "Complex64DType"), ("numpy.dtypes", "Complex128DType"),
    ("dexforge.sandbox.transport", "TensorBox"),
}


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED_GLOBALS:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to unpickle {module}.{name} from a sandbox child")


def safe_loads(data: bytes) -> Any:
    return _SafeUnpickler(io.BytesIO(data)).load()


def unbox(obj: Any) -> Any:
    """Parent side: TensorBox -> torch.Tensor (if torch is importable), recursively."""
    if isinstance(obj, TensorBox):
        try:
            import torch

            return torch.from_numpy(obj.array)
        except ImportError:  # pragma: no cover
            return obj.array
    if isinstance(obj, list):
        return [unbox(x) for x in obj]
    if isinstance(obj, tuple):
        return tuple(unbox(x) for x in obj)
    if isinstance(obj, dict):
        return {unbox(k) if not isinstance(k, TensorBox) else k: unbox(v) for k, v in obj.items()}
    return obj
