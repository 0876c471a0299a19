"""Trial-run child: ``python -m dexforge.sandbox._child`` reads a pickled job on stdin.

Order: build the inputs (trusted) -> apply resource limits -> load and call the untrusted code ->
run the output check (trusted) -> write a flattened, pickled result on the saved stdout descriptor.
Anything the code prints goes to stderr.
"""

from __future__ import annotations

import os
import pickle
import sys
import traceback

READY = b"DEXFORGE-SANDBOX-READY\n"  # must match dexforge.sandbox.trial.READY


def _vm_bytes() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover
        pass
    return 0


def _limit(mem_mb: int, cpu_s: float) -> None:
    import resource

    cpu_used = resource.getrusage(resource.RUSAGE_SELF)
    used = cpu_used.ru_utime + cpu_used.ru_stime
    cpu = int(used + max(1.0, cpu_s)) + 1
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    as_bytes = _vm_bytes() + int(mem_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (as_bytes, as_bytes))
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _tail(exc: BaseException, code: str, n: int = 6) -> str:
    """The generated code's frames (line numbers + source) and the error line."""
    src = code.splitlines()
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == "<generated>"]
    lines = []
    for f in frames[-n:]:
        text = src[f.lineno - 1].strip() if f.lineno and 0 < f.lineno <= len(src) else ""
        lines.append(f"  line {f.lineno}, in {f.name}: {text}")
    return "\n".join(lines)


def main() -> int:
    out_fd = os.dup(1)
    os.dup2(2, 1)  # stray prints cannot corrupt the result channel
    sys.stdout = sys.stderr
    job = pickle.loads(sys.stdin.buffer.read())

    def send(payload: dict) -> None:
        from dexforge.sandbox.transport import flatten

        try:
            if payload.get("ok"):
                payload["result"] = flatten(payload["result"])
            data = pickle.dumps(payload, protocol=4)
        except Exception as exc:  # noqa: BLE001
            data = pickle.dumps({"ok": False, "stage": "output", "reason": f"result cannot be returned: {exc}"})
        with os.fdopen(out_fd, "wb") as f:
            f.write(data)

    try:
        import numpy  # noqa: F401  (imported before the memory limit: its address space is the baseline)

        if job["needs_torch"]:
            import torch

            torch.set_num_threads(1)
        make_args = job["make_args"]
        args = make_args() if callable(make_args) else make_args
        if not isinstance(args, tuple):
            args = (args,)
        from dexforge.sandbox.runtime import load_functions

        _limit(job["mem_mb"], job["cpu_s"])
        os.write(out_fd, READY)
    except BaseException as exc:  # noqa: BLE001
        send({"ok": False, "stage": "setup", "reason": f"trial setup failed: {type(exc).__name__}: {exc}"})
        return 0
    try:
        fns = load_functions(job["code"], [job["fn_name"]], allowed_modules=job["allowed"])
        result = fns[job["fn_name"]](*args)
    except MemoryError:
        send({"ok": False, "stage": "run", "reason": f"memory limit of {job['mem_mb']} MB exceeded"})
        return 0
    except RecursionError:
        send({"ok": False, "stage": "run", "reason": "recursion too deep (RecursionError)"})
        return 0
    except BaseException as exc:  # noqa: BLE001
        reason = getattr(exc, "reason", None) or f"{type(exc).__name__}: {exc}"
        send({"ok": False, "stage": "run", "reason": f"{reason}\n{_tail(exc, job['code'])}".strip()})
        return 0
    check = job.get("check")
    if check is not None:
        try:
            check(result, *args)
        except BaseException as exc:  # noqa: BLE001
            send({"ok": False, "stage": "check", "reason": str(getattr(exc, "reason", None) or exc)})
            return 0
    send({"ok": True, "result": result})
    return 0


if __name__ == "__main__":
    sys.exit(main())
