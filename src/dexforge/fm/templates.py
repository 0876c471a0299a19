"""Prompt templates: one file per prompt kind, with a YAML front matter and ``## system`` / ``## user``.

File layout (``src/dexforge/fm/prompts/<id>.md``)::

    ---
    id: scene_config
    description: one line
    source: which paper's prompt this carries
    output: yaml            # text | json | yaml | python
    default_temperature: 0.3
    placeholders:           # name -> what the caller must put there
      proposal: the task proposal text
    optional:               # name -> default used when the caller leaves it out
      feedback_history: ""
    ---
    ## system
    ...
    ## user
    ... {{proposal}} ...

Placeholders are ``{{name}}``; single braces are literal text (JSON/code examples need no escaping).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dexforge.fm.errors import FMPromptError
from dexforge.registry import Registry

PLACEHOLDER_RE = re.compile(r"\{\{\s*([A-Za-z_][A-Za-z0-9_]*)\s*\}\}")
OUTPUT_KINDS = ("text", "json", "yaml", "python")
BUILTIN_DIR = Path(__file__).parent / "prompts"


@dataclass(frozen=True)
class PromptTemplate:
    """One prompt kind."""

    id: str
    """Registry id; also what the heuristic backend dispatches on."""
    path: Path | None
    """Source file (None for templates built in code)."""
    placeholders: tuple[str, ...]
    """Required variable names, in declaration order."""
    system: str
    """System message template."""
    user: str
    """User message template."""
    default_temperature: float = 0.0
    """Temperature used when the caller passes none."""
    output: str = "text"
    """Expected answer format: text, json, yaml or python."""
    description: str = ""
    """One-line summary for docs and ``dexforge llm prompts``."""
    source: str = ""
    """Which paper requirement the prompt carries."""
    placeholder_docs: dict[str, str] = field(default_factory=dict)
    """Per-placeholder description."""
    optional: dict[str, str] = field(default_factory=dict)
    """Optional variable -> default value."""

    def all_names(self) -> set[str]:
        return set(self.placeholders) | set(self.optional)


PROMPTS: Registry[PromptTemplate] = Registry("prompt", error=FMPromptError)


def parse_template(text: str, path: Path | None = None) -> PromptTemplate:
    where = str(path) if path else "<template>"
    m = re.match(r"\A---\s*\n(.*?)\n---\s*\n(.*)\Z", text, re.S)
    if not m:
        raise FMPromptError(f"{where}: a prompt file must start with a '---' YAML front matter block")
    try:
        meta = yaml.safe_load(m.group(1)) or {}
    except yaml.YAMLError as exc:
        raise FMPromptError(f"{where}: bad front matter: {exc}") from None
    if not isinstance(meta, dict) or "id" not in meta:
        raise FMPromptError(f"{where}: front matter must be a mapping with an 'id'")
    body = m.group(2)
    parts = re.split(r"^##\s+(system|user)\s*$", body, flags=re.M)
    sections: dict[str, str] = {}
    for i in range(1, len(parts) - 1, 2):
        sections[parts[i]] = parts[i + 1].strip("\n")
    if "user" not in sections:
        raise FMPromptError(f"{where}: missing a '## user' section")
    ph = meta.get("placeholders") or {}
    if isinstance(ph, list):
        ph = {str(n): "" for n in ph}
    optional = {str(k): "" if v is None else str(v) for k, v in (meta.get("optional") or {}).items()}
    output = str(meta.get("output", "text"))
    if output not in OUTPUT_KINDS:
        raise FMPromptError(f"{where}: output must be one of {OUTPUT_KINDS}, got {output!r}")
    tpl = PromptTemplate(
        id=str(meta["id"]),
        path=path,
        placeholders=tuple(str(k) for k in ph),
        system=sections.get("system", ""),
        user=sections["user"],
        default_temperature=float(meta.get("default_temperature", 0.0)),
        output=output,
        description=str(meta.get("description", "")),
        source=str(meta.get("source", "")),
        placeholder_docs={str(k): str(v or "") for k, v in ph.items()},
        optional=optional,
    )
    used = set(PLACEHOLDER_RE.findall(tpl.system)) | set(PLACEHOLDER_RE.findall(tpl.user))
    undeclared = used - tpl.all_names()
    if undeclared:
        raise FMPromptError(f"{where}: placeholders used but not declared: {', '.join(sorted(undeclared))}")
    unused = set(tpl.placeholders) - used
    if unused:
        raise FMPromptError(f"{where}: placeholders declared but never used: {', '.join(sorted(unused))}")
    return tpl


def register_prompt_file(path: str | Path, *, overwrite: bool = False) -> PromptTemplate:
    path = Path(path)
    tpl = parse_template(path.read_text(encoding="utf-8"), path)
    if path.stem != tpl.id:
        raise FMPromptError(f"{path}: file name must match the id ({tpl.id!r})")
    return PROMPTS.register(tpl.id, tpl, overwrite=overwrite)


def register_prompt_dir(directory: str | Path, *, overwrite: bool = False) -> list[PromptTemplate]:
    """Register every ``*.md`` template in ``directory`` (other packages may ship their own)."""
    return [register_prompt_file(p, overwrite=overwrite) for p in sorted(Path(directory).glob("*.md"))]


def format_value(value: Any) -> str:
    """Variables become text: strings as-is, mappings/lists as YAML, numbers via ``str``."""
    if isinstance(value, str):
        return value
    if isinstance(value, (dict, list, tuple)):
        try:
            return yaml.safe_dump(_plain(value), sort_keys=False, default_flow_style=None).rstrip("\n")
        except yaml.YAMLError:  # pragma: no cover - _plain makes everything dumpable
            return json.dumps(value, default=str)
    return str(_plain(value))


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "tolist"):
        return v.tolist()
    if hasattr(v, "model_dump"):
        return _plain(v.model_dump())
    if isinstance(v, Path):
        return str(v)
    return v


def render_prompt(prompt_id: str, variables: dict[str, Any] | None = None) -> list[dict[str, str]]:
    """Fill a template -> chat messages. Missing or unknown variables raise :class:`FMPromptError`."""
    tpl = PROMPTS.get(prompt_id)
    variables = dict(variables or {})
    missing = [n for n in tpl.placeholders if n not in variables]
    if missing:
        docs = "; ".join(f"{n}: {tpl.placeholder_docs.get(n) or '?'}" for n in missing)
        raise FMPromptError(f"prompt '{prompt_id}' is missing variable(s) {', '.join(missing)} ({docs})")
    unknown = sorted(set(variables) - tpl.all_names())
    if unknown:
        raise FMPromptError(
            f"prompt '{prompt_id}' got unknown variable(s) {', '.join(unknown)}; "
            f"its placeholders are: {', '.join(sorted(tpl.all_names()))}"
        )
    values = {**tpl.optional, **{k: format_value(v) for k, v in variables.items()}}

    def fill(s: str) -> str:
        return PLACEHOLDER_RE.sub(lambda m: values[m.group(1)], s)

    messages = []
    if tpl.system.strip():
        messages.append({"role": "system", "content": fill(tpl.system).strip()})
    messages.append({"role": "user", "content": fill(tpl.user).strip()})
    return messages


def _load_builtin() -> None:
    for p in sorted(BUILTIN_DIR.glob("*.md")):
        if p.stem not in PROMPTS:
            register_prompt_file(p)


_load_builtin()
