"""What generated code may touch: modules, names, attributes."""

from __future__ import annotations

# Modules generated code may import (and the submodules reachable through attribute access).
DEFAULT_ALLOWED: frozenset[str] = frozenset(
    {
        "math",
        "numpy",
        "numpy.linalg",
        "numpy.random",
        "numpy.fft",
        "torch",
        "torch.linalg",
        "torch.fft",
        "torch.special",
        "torch.nn",
        "torch.nn.functional",
        "torch.autograd",
    }
)
NUMPY_ONLY: frozenset[str] = frozenset(m for m in DEFAULT_ALLOWED if not m.startswith("torch"))

# Names that are never allowed as identifiers (reading or binding).
BANNED_NAMES: frozenset[str] = frozenset(
    {
        "eval", "exec", "compile", "open", "input", "breakpoint", "help", "exit", "quit",
        "globals", "locals", "vars", "dir", "type", "object", "super", "memoryview", "bytearray",
        "classmethod", "staticmethod", "property", "setattr", "delattr", "id", "copyright", "credits",
        "license", "format", "__import__", "__builtins__", "__loader__", "__spec__", "__build_class__",
        "__file__", "__name__", "__package__", "__dict__", "__class__",
    }
)

# Attribute names refused everywhere (on any object), besides any name starting with "__".
BANNED_ATTRS: frozenset[str] = frozenset(
    {
        # string formatting can walk attributes: "{0.__class__}".format(x)
        "format", "format_map",
        # frames, code objects, generators, coroutines, tracebacks
        "gi_frame", "gi_code", "gi_yieldfrom", "gi_running", "gi_suspended", "cr_frame", "cr_code",
        "cr_await", "cr_origin", "ag_frame", "ag_code", "ag_await", "f_back", "f_builtins", "f_code",
        "f_globals", "f_locals", "f_lasti", "f_lineno", "f_trace", "tb_frame", "tb_next", "tb_lasti",
        "tb_lineno", "co_code", "co_consts", "co_names", "co_varnames", "co_filename", "func_globals",
        "func_code", "mro", "with_traceback",
        # file / process / native access through numpy and torch
        "load", "loads", "save", "savez", "savez_compressed", "savetxt", "loadtxt", "genfromtxt",
        "fromfile", "tofile", "fromregex", "memmap", "open_memmap", "DataSource", "dump", "dumps",
        "from_file", "ctypes", "ctypeslib", "cffi", "lib", "distutils", "f2py", "testing", "test",
        "show_config", "show_runtime", "get_include", "hub", "ops", "classes", "library", "utils", "jit",
        "package", "compile", "export", "onnx", "cuda", "mps", "xpu", "backends", "distributed",
        "multiprocessing", "storage", "untyped_storage", "share_memory_", "data_ptr", "from_dlpack",
        "to_dlpack", "pin_memory", "fx", "profiler", "overrides", "serialization",
        # global interpreter / library state
        "manual_seed", "seed", "use_deterministic_algorithms", "os", "sys", "subprocess", "builtins",
        "importlib", "shutil", "socket", "pickle", "inspect", "gc", "threading", "signal",
    }
)

MAX_SOURCE_CHARS = 100_000
MAX_INT_LITERAL = 10**8
MAX_RANGE = 10**6


def attr_refusal(name: str) -> str | None:
    """Why attribute ``name`` may not be read, or None when it may."""
    if name.startswith("__"):
        return f"dunder attribute '{name}' is not allowed"
    if name in BANNED_ATTRS:
        return f"attribute '{name}' is not allowed (file, process, introspection or global-state access)"
    if name.startswith("set") and (name == "set" or name.startswith("set_") or name.startswith("seterr")):
        return f"attribute '{name}' is not allowed (it changes library-wide state)"
    return None
