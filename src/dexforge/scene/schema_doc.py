"""Generate docs/scene_yaml.md from the pydantic schema (field docstrings are the single source)."""

from __future__ import annotations

from pydantic import BaseModel

from dexforge.scene import config as C

_SECTIONS: list[tuple[str, type[BaseModel]]] = [
    ("top level", C.SceneConfig),
    ("robot", C.RobotConfig),
    ("table", C.TableConfig),
    ("objects[i]", C.ObjectConfig),
    ("cameras[i] (when not a preset name)", C.CameraConfig),
    ("sim", C.SimConfig),
    ("randomization", C.RandomizationConfig),
    ("stages[i]", C.StageConfig),
]


def _type_name(tp) -> str:
    s = str(tp).replace("typing.", "")
    for a, b in (("dexforge.scene.config.", ""), ("<class '", ""), ("'>", "")):
        s = s.replace(a, b)
    return s


def render_markdown() -> str:
    lines = [
        "# Scene YAML",
        "",
        "Generated from `dexforge/scene/config.py` by `python -m dexforge.scene.schema_doc` (a test checks it is",
        "current). Frame: +X forward, +Y left, +Z up, metres; quaternions `[w, x, y, z]`; the table top is at",
        "`table.top_z` (default 0). Unknown keys are errors (except inside `stages`, which round-trip extra",
        "keys). Validation errors name the field path, e.g. `objects[2].scale: must be > 0`; YAML syntax errors",
        "name the file and line; a missing mesh names the resolved path. Mesh paths are relative to the YAML file.",
        "",
        "Camera presets: " + ", ".join(
            f"`{k}` (pos {list(v.pos)}, looking at {list(v.lookat)})" for k, v in C.DEFAULT_CAMERAS.items()
        ) + ".",
        "",
    ]
    for title, model in _SECTIONS:
        lines += [f"## {title}", "", "| key | type | default | meaning |", "|---|---|---|---|"]
        for name, field in model.model_fields.items():
            if field.is_required():
                default = "required"
            else:
                value = field.get_default(call_default_factory=True)
                default = "see below" if isinstance(value, BaseModel) else repr(value)
            if len(default) > 60:
                default = default[:57] + "..."
            desc = (field.description or "").replace("\n", " ")
            tp = "list[str | CameraConfig]" if name == "cameras" else _type_name(field.annotation)
            lines.append(f"| `{name}` | `{tp}` | `{default}` | {desc} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/scene_yaml.md")
    out.write_text(render_markdown())
    print(out)
