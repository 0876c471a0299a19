"""YAML load/save for scene configs with errors that name the field path or the file line."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from dexforge.errors import ConfigError
from dexforge.scene.config import SceneConfig
from dexforge.utils.io import atomic_write_text


def format_loc(loc: tuple[Any, ...]) -> str:
    """('objects', 2, 'scale') -> 'objects[2].scale'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(part, str) and part.startswith(("function-", "str", "CameraConfig", "tagged-union")):
            continue  # pydantic's internal union/validator markers
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"


def _message(err: dict) -> str:
    typ = err.get("type", "")
    ctx = err.get("ctx") or {}
    if typ == "greater_than":
        return f"must be > {ctx.get('gt')}"
    if typ == "greater_than_equal":
        return f"must be >= {ctx.get('ge')}"
    if typ == "extra_forbidden":
        return "unknown field"
    if typ == "missing":
        return "field required"
    msg = err.get("msg", "invalid")
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix) :]
    return msg


def validation_error_to_config_error(exc: ValidationError, source: str | None = None) -> ConfigError:
    lines = []
    first_path = None
    for err in exc.errors():
        loc = format_loc(tuple(err.get("loc", ())))
        msg = _message(err)
        # model-level validators embed their own path ("objects[1].name: ...")
        if loc == "<root>" and ": " in msg and msg.split(": ", 1)[0].replace("[", "").replace("]", "").replace(".", "").replace("_", "").isalnum():
            loc, msg = msg.split(": ", 1)
        first_path = first_path or loc
        lines.append(f"{loc}: {msg}")
    head = f"{source}: " if source else ""
    err = ConfigError(head + "; ".join(lines))
    err.path = first_path
    err.errors = lines  # type: ignore[attr-defined]
    return err


def parse_scene_dict(data: Any, base_dir: str | os.PathLike | None = None, source: str | None = None) -> SceneConfig:
    """Validate a plain dict into a :class:`SceneConfig`; resolve mesh paths against ``base_dir``."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source + ': ' if source else ''}the scene must be a mapping of keys, got {type(data).__name__}")
    try:
        cfg = SceneConfig.model_validate(data)
    except ValidationError as exc:
        raise validation_error_to_config_error(exc, source) from None
    if base_dir is not None:
        for i, obj in enumerate(cfg.objects):
            if obj.mesh:
                p = Path(obj.mesh)
                if not p.is_absolute():
                    p = (Path(base_dir) / p).resolve()
                if not p.is_file():
                    raise ConfigError(f"mesh file not found: {p}", f"objects[{i}].mesh")
                obj.mesh = str(p)
    return cfg


def loads_scene(text: str, base_dir: str | os.PathLike | None = None, source: str = "<string>") -> SceneConfig:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else source
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"YAML syntax error: {problem}", where) from None
    return parse_scene_dict(data, base_dir=base_dir, source=source)


def load_scene(path: str | os.PathLike) -> SceneConfig:
    path = Path(path)
    if not path.is_file():
        raise ConfigError("scene file not found", str(path))
    return loads_scene(path.read_text(encoding="utf-8"), base_dir=path.parent, source=str(path))


def scene_to_dict(cfg: SceneConfig) -> dict:
    return cfg.model_dump(mode="json", exclude_none=True)


def dump_scene(cfg: SceneConfig) -> str:
    return yaml.safe_dump(scene_to_dict(cfg), sort_keys=False, default_flow_style=None, width=100)


def save_scene(cfg: SceneConfig, path: str | os.PathLike) -> Path:
    return atomic_write_text(path, dump_scene(cfg))
