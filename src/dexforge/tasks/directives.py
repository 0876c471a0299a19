"""The refinement directive grammar, parsed and applied numerically (the model never edits the file).

Grammar (one directive per line; ``#`` starts a comment; a leading bullet ``-``/``*`` and a separator
``-`` or ``:`` after the object name are tolerated, as in GenDexHand's ``object - scale value``)::

    <object> scale <factor>                      # multiply the object's current scale by factor (> 0)
    <object> move_x|move_y|move_z <metres>       # translate along a world axis
    <object> rotate_x|rotate_y|rotate_z <deg>    # rotate about a world axis through the object's origin
    <object> open [<joint>]                      # set an articulated joint (all if omitted) to open (70%)
    <object> close [<joint>]                     # set an articulated joint (all if omitted) to closed

Units may follow the number (``m``, ``deg``, ``°``). ``none`` / ``no correction needed`` mean no directive.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from dexforge.scene.config import SceneConfig
from dexforge.tasks.errors import DirectiveError
from dexforge.utils.quat import quat_from_axis_angle, quat_mul

OPS_NUMERIC = ("scale", "move_x", "move_y", "move_z", "rotate_x", "rotate_y", "rotate_z")
OPS_JOINT = ("open", "close")
OPS = OPS_NUMERIC + OPS_JOINT

MAX_SCALE_FACTOR = 10.0
"""A single scale directive may change the size by at most this factor (either way)."""
MAX_MOVE_M = 3.0
"""A single move directive may translate by at most this many metres."""
MAX_ROTATE_DEG = 360.0

_NONE_RE = re.compile(r"^\s*(none|no (issues?|corrections?|directives?)( needed| found)?|no obvious issues found)\.?\s*$", re.I)
_LINE_RE = re.compile(
    r"^\s*(?:[-*•]\s*|\d+[.)]\s*)?`?(?P<obj>[A-Za-z_][A-Za-z0-9_]*)`?(?:\s*[-:=]\s*|\s+)(?P<op>[A-Za-z_]+)\b(?P<rest>.*)$"
)
_UNIT_RE = re.compile(r"^(?P<num>[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*(?P<unit>m|meters?|metres?|deg|degrees?|°|x)?$")
_FENCE_RE = re.compile(r"```[ \t]*([A-Za-z_-]*)[ \t]*\n(.*?)```", re.S)


@dataclass(frozen=True)
class Directive:
    """One parsed directive."""

    object: str
    """Object name as in the scene's ``objects[].name``."""
    op: str
    """One of :data:`OPS`."""
    value: float | None = None
    """Factor (scale), metres (move_*), degrees (rotate_*); None for open/close."""
    joint: str | None = None
    """Joint name for open/close (None = every joint of the object)."""

    def __str__(self) -> str:
        if self.op in OPS_JOINT:
            return f"{self.object} {self.op}" + (f" {self.joint}" if self.joint else "")
        return f"{self.object} {self.op} {self.value:g}"

    def to_dict(self) -> dict:
        d = {"object": self.object, "op": self.op, "text": str(self)}
        if self.value is not None:
            d["value"] = self.value
        if self.joint is not None:
            d["joint"] = self.joint
        return d


def parse_directive(line: str, lineno: int = 0) -> Directive:
    """Parse one directive line; raises :class:`DirectiveError` with the reason when malformed."""
    text = line.split("#", 1)[0].strip()
    where = f"directive line {lineno}" if lineno else "directive"
    m = _LINE_RE.match(text)
    if not m:
        raise DirectiveError(
            f"{where} {line.strip()!r}: expected '<object> <op> <value>' (ops: {', '.join(OPS)})",
            line=lineno, reason="not of the form '<object> <op> <value>'",
        )
    obj, op, rest = m.group("obj"), m.group("op").lower(), m.group("rest").strip()
    if op not in OPS:
        raise DirectiveError(f"{where} {line.strip()!r}: unknown operation '{op}' (ops: {', '.join(OPS)})",
                             line=lineno, reason=f"unknown operation '{op}'")
    if op in OPS_JOINT:
        if rest and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", rest):
            raise DirectiveError(f"{where} {line.strip()!r}: '{op}' takes an optional joint name, got {rest!r}",
                                 line=lineno, reason="bad joint name")
        return Directive(obj, op, None, rest or None)
    if not rest:
        raise DirectiveError(f"{where} {line.strip()!r}: '{op}' needs a number", line=lineno, reason="missing value")
    um = _UNIT_RE.match(rest)
    if not um:
        raise DirectiveError(f"{where} {line.strip()!r}: {rest!r} is not a number", line=lineno,
                             reason="value is not a number")
    value = float(um.group("num"))
    if not math.isfinite(value):
        raise DirectiveError(f"{where}: value must be finite", line=lineno, reason="non-finite value")
    if op == "scale":
        if value <= 0:
            raise DirectiveError(f"{where} {line.strip()!r}: scale factor must be > 0", line=lineno,
                                 reason="scale factor must be > 0")
        if not 1 / MAX_SCALE_FACTOR <= value <= MAX_SCALE_FACTOR:
            raise DirectiveError(
                f"{where} {line.strip()!r}: scale factor {value:g} outside [{1 / MAX_SCALE_FACTOR:g}, {MAX_SCALE_FACTOR:g}]",
                line=lineno, reason="scale factor out of range")
    elif op.startswith("move"):
        if abs(value) > MAX_MOVE_M:
            raise DirectiveError(f"{where} {line.strip()!r}: |move| must be <= {MAX_MOVE_M} m", line=lineno,
                                 reason="move too large")
    elif abs(value) > MAX_ROTATE_DEG:
        raise DirectiveError(f"{where} {line.strip()!r}: |rotation| must be <= {MAX_ROTATE_DEG} degrees",
                             line=lineno, reason="rotation too large")
    return Directive(obj, op, value)


def _candidate_lines(text: str) -> tuple[list[str], bool]:
    """(lines, strict): a ```directives fence or a ``DIRECTIVES:`` section is strict, else scan all lines."""
    fences = _FENCE_RE.findall(text)
    for lang, body in fences:
        if lang.lower() in ("directives", "directive", "text", ""):
            return body.splitlines(), True
    m = re.search(r"^\s*#*\s*\**directives\**\s*:?\s*$", text, re.I | re.M)
    if m:
        return text[m.end():].splitlines(), True
    return text.splitlines(), False


def parse_directives(text: str, *, strict: bool | None = None) -> list[Directive]:
    """Every directive in a reply.

    In a fenced ```directives block (or after a ``DIRECTIVES:`` header) every non-empty line must be a
    directive, so one malformed line raises :class:`DirectiveError`. Without such a block, lines that do
    not start like a directive are prose and are skipped; a line ``<object> <op> <number>`` that is still
    malformed (out-of-range value) raises.
    """
    lines, block = _candidate_lines(text)
    strict = block if strict is None else strict
    out: list[Directive] = []
    for i, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line or _NONE_RE.match(line):
            continue
        if strict:
            out.append(parse_directive(line, i))
            continue
        m = _LINE_RE.match(line)
        if not m or m.group("op").lower() not in OPS:
            continue
        op, rest = m.group("op").lower(), m.group("rest").strip()
        if op in OPS_NUMERIC and not re.match(r"^[-+]?[\d.]", rest):
            continue  # prose such as "apple scale looks wrong"
        if op in OPS_JOINT and rest and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", rest):
            continue
        out.append(parse_directive(line, i))
    return out


def _rotate_world(quat, axis: int, degrees: float) -> tuple[float, float, float, float]:
    ax = np.zeros(3)
    ax[axis] = 1.0
    q = quat_mul(quat_from_axis_angle(ax, math.radians(degrees)), np.asarray(quat, dtype=float))
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return tuple(float(round(c, 10)) for c in q)  # type: ignore[return-value]


def apply_directives(cfg: SceneConfig, directives: list[Directive]) -> SceneConfig:
    """A new config with the directives applied in order. Unknown objects/joints raise DirectiveError."""
    from dexforge.assets.objects import OBJECTS

    new = cfg.model_copy(deep=True)
    names = [o.name for o in new.objects]
    for d in directives:
        if d.object not in names:
            raise DirectiveError(f"directive '{d}': no object named '{d.object}' (objects: {', '.join(names)})",
                                 reason=f"unknown object '{d.object}'")
        obj = new.objects[names.index(d.object)]
        if d.op == "scale":
            obj.scale = float(round(obj.scale * d.value, 6))
        elif d.op.startswith("move_"):
            pos = list(obj.pos)
            pos["xyz".index(d.op[-1])] += d.value
            obj.pos = tuple(round(p, 6) for p in pos)
        elif d.op.startswith("rotate_"):
            obj.quat = _rotate_world(obj.quat, "xyz".index(d.op[-1]), d.value)
        else:
            joints = {j.name: j for j in OBJECTS.get(obj.asset).info.joints} if obj.asset in OBJECTS else {}
            if not joints:
                raise DirectiveError(f"directive '{d}': '{d.object}' ({obj.asset}) has no articulated joints",
                                     reason="object has no joints")
            if d.joint is not None and d.joint not in joints:
                raise DirectiveError(f"directive '{d}': '{d.object}' has no joint '{d.joint}' "
                                     f"(joints: {', '.join(joints)})", reason=f"unknown joint '{d.joint}'")
            state = dict(obj.joint_state)
            for jn in [d.joint] if d.joint else list(joints):
                state[jn] = joint_target(joints[jn], d.op)
            obj.joint_state = state
    return new


OPEN_FRACTION = 0.7
"""'open' sets a joint this far (fraction of its range) from closed: clearly open, but a door does not
swing all the way into the workspace."""


def joint_target(joint, op: str) -> float:
    """The value meaning closed (``op='close'``) or open (``'open'``, :data:`OPEN_FRACTION`) for a JointInfo."""
    lo, hi = joint.range
    if op == "close":
        return float(joint.closed)
    far = hi if abs(hi - joint.closed) >= abs(lo - joint.closed) else lo
    return float(round(joint.closed + OPEN_FRACTION * (far - joint.closed), 6))
