"""Trial runs: execute generated code once in a separate, resource-limited process."""

from __future__ import annotations

import os
import pickle
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from dexforge.sandbox.errors import SandboxRejection
from dexforge.sandbox.policy import DEFAULT_ALLOWED
from dexforge.sandbox.transport import safe_loads, unbox
from dexforge.sandbox.validate import validate_source

_CHILD_ENV_KEEP = ("PATH", "LANG", "LC_ALL", "HOME", "PYTHONHASHSEED", "VIRTUAL_ENV", "TMPDIR")
MAX_RESULT_BYTES = 256 * 1024 * 1024
READY = b"DEXFORGE-SANDBOX-READY\n"


def _drain(stream, buf: list[bytes], limit: int = 1 << 20) -> None:
    """Keep reading the child's stderr so it never blocks; keep the last ``limit`` bytes."""
    size = 0
    for chunk in iter(lambda: stream.read1(65536), b""):
        buf.append(chunk)
        size += len(chunk)
        while size > limit and len(buf) > 1:
            size -= len(buf.pop(0))


def _read_until(stream, marker: bytes | None, deadline: float) -> tuple[bytes, bool]:
    """Read until ``marker`` (returns data after it, True) or EOF when marker is None (data, True).

    Returns (data so far, False) at the deadline. A marker that never comes before EOF returns (data, False).
    """
    fd = stream.fileno()
    data = b""
    while True:
        if marker is not None and marker in data:
            return data.split(marker, 1)[1], True
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return data, False
        r, _, _ = select.select([fd], [], [], remaining)
        if not r:
            continue
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return data, marker is None
        data += chunk
        if len(data) > MAX_RESULT_BYTES + len(READY):
            return data, marker is None


def _child_env() -> dict[str, str]:
    env = {k: os.environ[k] for k in _CHILD_ENV_KEEP if k in os.environ}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMEXPR_NUM_THREADS="1",
               PYTHONDONTWRITEBYTECODE="1", PYTHONUNBUFFERED="1", MUJOCO_GL="disabled")
    # the child imports dexforge.sandbox; keep a source checkout importable
    src = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = src
    return env


def _uses_torch(tree) -> bool:
    import ast

    for n in ast.walk(tree):
        if isinstance(n, ast.Name) and n.id in ("torch", "F"):
            return True
        if isinstance(n, ast.Import) and any(a.name.split(".")[0] == "torch" for a in n.names):
            return True
        if isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "torch":
            return True
    return False


def trial_run(
    code: str,
    fn_name: str,
    make_args: Callable[[], Any] | tuple = (),
    *,
    timeout_s: float = 10.0,
    cpu_s: float = 10,
    mem_mb: int = 1024,
    check: Callable[..., None] | None = None,
    allowed_modules: Iterable[str] = DEFAULT_ALLOWED,
    needs_torch: bool | None = None,
    startup_timeout_s: float = 120.0,
) -> Any:
    """Run ``fn_name(*args)`` from ``code`` in a subprocess and return its (unpickled) result.

    ``make_args``: a tuple of arguments, or a picklable zero-argument callable (module-level function or
    ``functools.partial``) that builds them inside the child (so inputs can be torch tensors with grad).
    ``check(result, *args)``: optional picklable callable run in the child on the live result; it raises
    to reject. ``startup_timeout_s`` bounds the child's start (interpreter, numpy/torch import, inputs);
    ``timeout_s`` starts when the generated code is about to run. Limits: ``cpu_s`` CPU seconds (RLIMIT_CPU), ``mem_mb`` MB of address space on top of what
    the interpreter and numpy/torch already map (RLIMIT_AS), no file writes (RLIMIT_FSIZE=0), and a wall
    ``timeout_s`` after which the whole process group is killed. Raises :class:`SandboxRejection`.
    """
    allowed = frozenset(allowed_modules)
    tree = validate_source(code, required=[fn_name], allowed_modules=allowed)
    if needs_torch is None:
        needs_torch = _uses_torch(tree) and any(m.startswith("torch") for m in allowed)
    job = {
        "code": code, "fn_name": fn_name, "make_args": make_args, "check": check, "allowed": allowed,
        "mem_mb": int(mem_mb), "cpu_s": float(cpu_s), "needs_torch": bool(needs_torch),
    }
    try:
        payload = pickle.dumps(job, protocol=4)
    except Exception as exc:
        raise TypeError(f"trial_run: make_args/check must be picklable ({exc})") from exc
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-I", "-m", "dexforge.sandbox._child"] if _isolated_ok() else
        [sys.executable, "-m", "dexforge.sandbox._child"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env=_child_env(), cwd="/", start_new_session=True, close_fds=True,
    )
    err_buf: list[bytes] = []
    drain = threading.Thread(target=_drain, args=(proc.stderr, err_buf), daemon=True)
    drain.start()
    try:
        try:
            proc.stdin.write(payload)
            proc.stdin.close()
        except BrokenPipeError:
            pass
        # phase 1: interpreter start, imports, input building (not the code's fault if slow)
        head, ready = _read_until(proc.stdout, READY, time.monotonic() + startup_timeout_s)
        if not ready and proc.poll() is None and not head:
            _kill_group(proc)
            raise SandboxRejection(
                f"trial process did not start within {startup_timeout_s:g} s (machine overloaded?)", stage="crash"
            )
        # phase 2: the generated code itself, under the wall timeout
        rest, eof = _read_until(proc.stdout, None, time.monotonic() + timeout_s) if ready else (b"", True)
        if not eof:
            _kill_group(proc)
            raise SandboxRejection(
                f"trial run of '{fn_name}' exceeded the wall timeout of {timeout_s:g} s (infinite loop or far too "
                "slow for the hot loop)", stage="timeout",
            )
        out = head + rest if ready else head
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            proc.wait()
    finally:
        if proc.poll() is None:
            _kill_group(proc)
            proc.wait()
        drain.join(timeout=5)
    err = b"".join(err_buf)
    elapsed = time.monotonic() - t0
    if not out:
        rc = proc.returncode
        if rc is not None and rc < 0:
            sig = signal.Signals(-rc).name if -rc in signal.Signals._value2member_map_ else str(-rc)
            why = {"SIGXCPU": f"CPU time limit of {cpu_s:g} s exceeded", "SIGKILL": "killed (memory or time limit)",
                   "SIGXFSZ": "tried to write a file", "SIGSEGV": "crashed (segmentation fault)"}.get(sig, sig)
            raise SandboxRejection(f"trial run of '{fn_name}' was stopped: {why}", stage="limit")
        tail = err.decode("utf-8", "replace").strip().splitlines()[-8:]
        raise SandboxRejection(
            f"trial run of '{fn_name}' died without a result (exit code {rc}): " + " | ".join(tail),
            stage="crash",
        )
    if len(out) > MAX_RESULT_BYTES:
        raise SandboxRejection(f"result of '{fn_name}' is too large ({len(out)} bytes)", stage="output")
    try:
        res = safe_loads(out)
    except Exception as exc:
        raise SandboxRejection(f"trial run of '{fn_name}' returned an unreadable result ({exc})", stage="output") from None
    if not isinstance(res, dict) or "ok" not in res:
        raise SandboxRejection("trial run returned a malformed payload", stage="output")
    if not res["ok"]:
        raise SandboxRejection(str(res.get("reason", "trial run failed")), stage=str(res.get("stage", "run")))
    trial_run.last_elapsed_s = elapsed  # type: ignore[attr-defined]
    return unbox(res["result"])


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        try:
            proc.kill()
        except ProcessLookupError:
            pass


_ISOLATED: bool | None = None


def _isolated_ok() -> bool:
    """``python -I`` ignores PYTHONPATH; use it only when dexforge is importable that way (installed)."""
    global _ISOLATED
    if _ISOLATED is None:
        try:
            r = subprocess.run([sys.executable, "-I", "-c", "import dexforge.sandbox"], capture_output=True,
                               timeout=30, cwd="/")
            _ISOLATED = r.returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            _ISOLATED = False
    return _ISOLATED
