"""The object library as the proposal and configuration prompts see it ("available objects")."""

from __future__ import annotations

from dataclasses import dataclass

from dexforge.assets.objects import OBJECTS, ObjectInfo

EXCLUDED_KINDS = ("primitive", "mesh")
"""Kinds without semantics (shapes, user meshes) are not offered to proposals."""

LARGE_EXTENT_M = 0.25
"""Objects whose largest extent exceeds this are 'large' (0.1 m clearance, can hide others)."""


@dataclass(frozen=True)
class LibraryObject:
    """One library entry with the facts task generation needs."""

    id: str
    info: ObjectInfo

    @property
    def basename(self) -> str:
        return self.id.rsplit("/", 1)[-1]

    @property
    def articulated(self) -> bool:
        return bool(self.info.joints)

    @property
    def large(self) -> bool:
        return max(self.info.size) > LARGE_EXTENT_M

    def prompt_dict(self) -> dict:
        d = self.info.as_prompt_dict()
        d["upright"] = self.info.upright
        d["fixed_base"] = self.info.fixed_base
        if self.info.joints:
            d["articulated_joints"] = [
                {**j, "closed": jt.closed} for j, jt in zip(d["articulated_joints"], self.info.joints, strict=True)
            ]
        if self.info.activation is not None:
            d["activation_joint"] = self.info.activation.joint
        return d


def library_objects(ids: list[str] | None = None) -> list[LibraryObject]:
    """Every semantic library object (or the given ids), sorted by id."""
    out = []
    for oid, asset in OBJECTS.items():
        if ids is not None and oid not in ids:
            continue
        if ids is None and (asset.info.kind in EXCLUDED_KINDS or oid.startswith("primitive/")):
            continue
        out.append(LibraryObject(oid, asset.info))
    return out


def library_context(ids: list[str] | None = None) -> list[dict]:
    """The structured 'available objects' list (what responders read and prompts show)."""
    return [o.prompt_dict() for o in library_objects(ids)]


def format_library(objs: list[dict]) -> str:
    """Compact text listing for prompts, grouped by kind."""
    groups: dict[str, list[str]] = {}
    for d in objs:
        bits = [f"size {'x'.join(f'{s:g}' for s in d['size_m'])} m", f"{d['mass_kg']:g} kg"]
        if d.get("graspable"):
            bits.append("graspable")
        if d.get("container"):
            bits.append("container")
        if d.get("upright"):
            bits.append("must stand upright")
        if d.get("articulated_joints"):
            bits.append("joints: " + ", ".join(f"{j['name']} ({j['type']}, handle {j.get('handle')})"
                                               for j in d["articulated_joints"]))
        if d.get("affordances"):
            bits.append("affordances: " + ", ".join(d["affordances"]))
        line = f"- {d['id']} ({d['category']}): " + "; ".join(bits)
        if d.get("description"):
            line += f". {d['description']}"
        groups.setdefault(d["kind"], []).append(line)
    return "\n".join(f"{kind}:\n" + "\n".join(lines) for kind, lines in sorted(groups.items()))
