"""Jobs of a batch: one per instruction (a line of ``INSTRUCTIONS.txt``) or per task directory.

A job's id is a stable slug (``003_open_the_cabinet_door``): the same input file gives the same ids, so a
resumed batch finds the run directories it already wrote. Each job's run directory holds
``job_status.json`` (written by the driver, atomically) once the job ended:
``{"status": "done" | "failed", "attempts", "seconds", "error", "result"}``.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dexforge.errors import ConfigError
from dexforge.utils.io import atomic_write_json

STATUS_FILE = "job_status.json"
STAGES = ("generate", "train", "eval", "collect")
"""How far a job goes: ``generate`` stops after task generation; ``collect`` is a full ``dexforge run``."""


@dataclass
class Resources:
    """What one job asks of the executor (Ray schedules on these; the local pool sizes itself with them)."""

    num_cpus: float = 1.0
    """CPU cores per job; also the simulator's thread count inside the job."""
    num_gpus: float = 0.0
    """GPUs per job (``--sim-backend warp`` jobs ask for one)."""


@dataclass
class JobSpec:
    """One unit of a batch. Plain data, so it pickles to any worker."""

    id: str
    """Stable id, also the job's run-directory name under the batch directory."""
    kind: str
    """``instruction`` (generate, then train/eval/collect) or ``task`` (an existing task directory)."""
    source: str
    """The instruction text, or the task directory's path."""
    until: str = "collect"
    """Last stage run (one of :data:`STAGES`)."""
    resources: Resources = field(default_factory=Resources)
    options: dict[str, Any] = field(default_factory=dict)
    """Budget and backend passed to the recipe: ``timesteps``, ``num_envs``, ``episodes``, ``collect``, ``mode``,
    ``llm``, ``seed``, ``robot``, ``sim_backend``."""
    fail_attempts: int = 0
    """Fault injection for testing retries and resume: the first ``fail_attempts`` attempts raise
    :class:`InjectedFault` before doing any work. 0 (the default) in every real batch."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> JobSpec:
        d = dict(d)
        d["resources"] = Resources(**d.get("resources", {}))
        return JobSpec(**d)


class InjectedFault(RuntimeError):
    """Raised by a job whose :attr:`JobSpec.fail_attempts` is not used up yet."""


def slug(text: str, limit: int = 48) -> str:
    s = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")
    return (s[:limit].rstrip("_")) or "job"


def read_instructions(path: Path) -> list[str]:
    """Instructions of a text file: one per line; blank lines and ``#`` comments skipped."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            out.append(line)
    if not out:
        raise ConfigError(f"{path} holds no instruction (one per line; '#' starts a comment)", "INSTRUCTIONS")
    return out


def jobs_from_input(src: str | Path, *, until: str = "collect", resources: Resources | None = None,
                    options: dict[str, Any] | None = None) -> list[JobSpec]:
    """Jobs from an ``INSTRUCTIONS.txt`` file or a ``TASKS_DIR`` (every child directory with a ``task.yaml``,
    as ``dexforge generate`` writes them; a task directory itself is a batch of one)."""
    if until not in STAGES:
        raise ConfigError(f"must be one of {', '.join(STAGES)}, got {until!r}", "until")
    src = Path(src)
    res = resources or Resources()
    opts = dict(options or {})
    if src.is_file():
        texts = read_instructions(src)
        width = max(3, len(str(len(texts) - 1)))
        return [JobSpec(id=f"{i:0{width}d}_{slug(t)}", kind="instruction", source=t, until=until,
                        resources=Resources(**asdict(res)), options=dict(opts)) for i, t in enumerate(texts)]
    if src.is_dir():
        dirs = [src] if (src / "task.yaml").is_file() else sorted(p for p in src.iterdir()
                                                                   if (p / "task.yaml").is_file())
        if not dirs:
            raise ConfigError(f"{src} has no task directory (a folder with task.yaml, from `dexforge generate`)",
                              "TASKS_DIR")
        if until == "generate":
            raise ConfigError("a TASKS_DIR is already generated: use --until train|eval|collect", "until")
        return [JobSpec(id=slug(p.name), kind="task", source=str(p.resolve()), until=until,
                        resources=Resources(**asdict(res)), options=dict(opts)) for p in dirs]
    raise ConfigError(f"{src} is neither an instructions file nor a directory of tasks", "INPUT")


def read_status(job_dir: Path) -> dict[str, Any] | None:
    p = job_dir / STATUS_FILE
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None  # a torn or foreign file: the job is treated as not finished


def write_status(job_dir: Path, status: dict[str, Any]) -> Path:
    job_dir.mkdir(parents=True, exist_ok=True)
    return atomic_write_json(job_dir / STATUS_FILE, status)
