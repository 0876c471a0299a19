"""Pull code, JSON and YAML out of messy model replies, validate, and re-ask with the error text.

Replies arrive fenced or not, with prose before and after, trailing commas, Python literals in JSON,
truncated fences. Each ``extract_*`` either returns a value or raises ``ValueError`` with a reason
that can be fed back to the model.
"""

from __future__ import annotations

import ast
import json
import re
from collections.abc import Callable, Sequence
from typing import Any

import yaml

from dexforge.fm.errors import FMParseError

_FENCE_RE = re.compile(r"^[ \t]*(`{3,}|~{3,})[ \t]*([A-Za-z0-9_+.-]*)[^\n]*\n(.*?)(?:^[ \t]*\1[ \t]*$|\Z)", re.S | re.M)
_CODE_START_RE = re.compile(r"^(def |async def |import |from \w[\w.]* import |@|class |[A-Za-z_]\w*\s*=)")

PY_TAGS = {"python", "py", "python3", "py3", ""}
JSON_TAGS = {"json", "json5", "jsonc", "javascript", "js", ""}
YAML_TAGS = {"yaml", "yml", ""}


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """``[(language_tag, body), ...]`` for every fenced block (an unterminated last fence runs to the end)."""
    return [(m.group(2).lower(), m.group(3)) for m in _FENCE_RE.finditer(text)]


def _parses(src: str) -> bool:
    try:
        ast.parse(src)
        return True
    except SyntaxError:
        return False


def _trim_to_code(text: str) -> str | None:
    """Unfenced reply: from the first code-looking line, trim trailing prose until it parses."""
    lines = text.replace("\r\n", "\n").split("\n")
    starts = [i for i, ln in enumerate(lines) if _CODE_START_RE.match(ln)]
    for s in starts[:5]:
        chunk = lines[s:]
        for end in range(len(chunk), 0, -1):
            src = "\n".join(chunk[:end]).rstrip()
            if src and _parses(src):
                return src + "\n"
    return None


def extract_code(text: str, *, required: Sequence[str] = ()) -> str:
    """The Python in a reply. Several python blocks are joined; ``required`` names pick relevant blocks."""
    blocks = [b for tag, b in fenced_blocks(text) if tag in PY_TAGS]
    if blocks:
        if required:
            relevant = [b for b in blocks if any(re.search(rf"\bdef\s+{re.escape(n)}\s*\(", b) for n in required)]
            helpers = [b for b in blocks if b not in relevant and re.search(r"^(def |import |from )", b, re.M)]
            blocks = helpers + relevant if relevant else blocks
        src = "\n\n".join(b.strip("\n") for b in blocks) + "\n"
        if not _parses(src) and len(blocks) > 1:
            for b in blocks:
                if _parses(b) and (not required or all(f"def {n}" in b for n in required)):
                    return b.strip("\n") + "\n"
        return src
    code = _trim_to_code(text)
    if code is None:
        raise ValueError("no Python code found in the reply; answer with one ```python fenced block")
    return code


def _balanced_spans(text: str) -> list[str]:
    """Every top-level ``{...}`` / ``[...]`` span, string-aware, in order."""
    spans, depth, start, in_str, esc, quote = [], 0, -1, False, False, ""
    for i, ch in enumerate(text):
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == quote:
                in_str = False
            continue
        if ch in "\"'" and depth > 0:
            in_str, quote = True, ch
        elif ch in "{[":
            if depth == 0:
                start = i
            depth += 1
        elif ch in "}]" and depth > 0:
            depth -= 1
            if depth == 0:
                spans.append(text[start : i + 1])
    return spans


def _strip_comments(s: str) -> str:
    out, in_str, esc, quote, i = [], False, False, "", 0
    while i < len(s):
        ch = s[i]
        if in_str:
            out.append(ch)
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == quote:
                in_str = False
            i += 1
            continue
        if ch in "\"'":
            in_str, quote = True, ch
            out.append(ch)
        elif s.startswith("//", i):
            while i < len(s) and s[i] != "\n":
                i += 1
            continue
        elif s.startswith("/*", i):
            j = s.find("*/", i + 2)
            i = len(s) if j < 0 else j + 2
            continue
        else:
            out.append(ch)
        i += 1
    return "".join(out)


def _loads_lenient(s: str) -> Any:
    try:
        return json.loads(s)
    except json.JSONDecodeError as first:
        fixed = re.sub(r",(\s*[}\]])", r"\1", _strip_comments(s))
        try:
            return json.loads(fixed)
        except json.JSONDecodeError:
            pass
        try:  # Python-literal style: single quotes, True/False/None
            return ast.literal_eval(fixed)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            pass
        lit = re.sub(r"\btrue\b", "True", re.sub(r"\bfalse\b", "False", re.sub(r"\bnull\b", "None", fixed)))
        try:
            return ast.literal_eval(lit)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            raise ValueError(f"invalid JSON: {first.msg} at line {first.lineno} column {first.colno}") from None


def extract_json(text: str) -> Any:
    """The first JSON object/array in a reply (fenced or embedded in prose), leniently repaired."""
    candidates = [b for tag, b in fenced_blocks(text) if tag in JSON_TAGS and b.strip()[:1] in "{["]
    candidates += _balanced_spans(text)
    if not candidates:
        raise ValueError("no JSON object found in the reply; answer with a single JSON object")
    last_err: Exception | None = None
    for c in candidates:
        try:
            value = _loads_lenient(c.strip())
        except ValueError as exc:
            last_err = exc
            continue
        if isinstance(value, (dict, list)):
            return value
    raise ValueError(str(last_err) if last_err else "no JSON object found in the reply")


_YAML_KEY_RE = re.compile(r"^(---\s*$|[A-Za-z_][\w\-]*:(\s|$)|- )")


def extract_yaml(text: str) -> Any:
    """The YAML document (mapping or list) in a reply; prose around an unfenced document is trimmed."""
    blocks = [b for tag, b in fenced_blocks(text) if tag in YAML_TAGS]
    errors: list[str] = []
    for b in blocks:
        try:
            v = yaml.safe_load(b)
        except yaml.YAMLError as exc:
            errors.append(_yaml_msg(exc))
            continue
        if isinstance(v, (dict, list)):
            return v
    if not blocks:
        lines = text.replace("\r\n", "\n").split("\n")
        starts = [i for i, ln in enumerate(lines) if _YAML_KEY_RE.match(ln)]
        for s in starts[:3]:
            chunk = lines[s:]
            for end in range(len(chunk), 0, -1):
                try:
                    v = yaml.safe_load("\n".join(chunk[:end]))
                except yaml.YAMLError as exc:
                    if end == len(chunk):
                        errors.append(_yaml_msg(exc))
                    continue
                if isinstance(v, (dict, list)) and _looks_structured(v):
                    return v
    raise ValueError(
        ("invalid YAML: " + errors[0]) if errors else
        "no YAML mapping found in the reply; answer with one ```yaml fenced block"
    )


def _looks_structured(v: Any) -> bool:
    if isinstance(v, dict):
        return len(v) > 1 or any(isinstance(x, (dict, list)) for x in v.values())
    return len(v) > 0


def _yaml_msg(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
    return f"{getattr(exc, 'problem', None) or exc}{where}"


def _reason(exc: BaseException) -> str:
    return str(getattr(exc, "reason", "") or exc) or type(exc).__name__


def _ask_parsed(client, prompt_id, variables, extract, *, schema, validate, max_attempts, kind, ask_kwargs):
    feedback = ask_kwargs.pop("feedback", None)
    first_attempt = int(ask_kwargs.pop("attempt", 0))
    reason, last_text = "", ""
    for i in range(max(1, int(max_attempts))):
        reply = client.ask(prompt_id, variables, feedback=feedback, attempt=first_attempt + i, **ask_kwargs)
        last_text = reply.text
        try:
            value = extract(reply.text)
            if schema is not None:
                value = schema.model_validate(value)
            if validate is not None:
                validate(value)
            return value
        except Exception as exc:  # noqa: BLE001 - any validation failure becomes feedback for the model
            reason = _reason(exc)
            feedback = f"{reason}\n\nYour previous reply was:\n{_clip(reply.text)}"
    raise FMParseError(
        f"prompt '{prompt_id}': no valid {kind} after {max_attempts} attempt(s); last error: {reason}\n"
        f"--- last reply ---\n{_clip(last_text)}",
        reason=reason, last_reply=last_text, attempts=max_attempts,
    )


def _clip(s: str, n: int = 4000) -> str:
    return s if len(s) <= n else s[:n] + f"\n... [{len(s) - n} more characters]"


def ask_json(
    client,
    prompt_id: str,
    variables: dict | None = None,
    *,
    schema=None,
    validate: Callable[[Any], None] | None = None,
    max_attempts: int = 3,
    **ask_kwargs,
) -> Any:
    """Ask, extract JSON, validate (pydantic ``schema`` -> model instance; ``validate`` raises); re-ask on failure."""
    return _ask_parsed(client, prompt_id, variables, extract_json, schema=schema, validate=validate,
                       max_attempts=max_attempts, kind="JSON", ask_kwargs=ask_kwargs)


def ask_yaml(
    client,
    prompt_id: str,
    variables: dict | None = None,
    *,
    schema=None,
    validate: Callable[[Any], None] | None = None,
    max_attempts: int = 3,
    **ask_kwargs,
) -> Any:
    """Like :func:`ask_json` for YAML documents."""
    return _ask_parsed(client, prompt_id, variables, extract_yaml, schema=schema, validate=validate,
                       max_attempts=max_attempts, kind="YAML", ask_kwargs=ask_kwargs)


def ask_code(
    client,
    prompt_id: str,
    variables: dict | None = None,
    *,
    validate: Callable[[str], None] | None = None,
    max_attempts: int = 3,
    required: Sequence[str] = (),
    **ask_kwargs,
) -> str:
    """Ask for Python, extract it, ``validate(code)`` (raises with a reason); re-ask with reason + code."""
    feedback = ask_kwargs.pop("feedback", None)
    first_attempt = int(ask_kwargs.pop("attempt", 0))
    reason, last_text = "", ""
    for i in range(max(1, int(max_attempts))):
        reply = client.ask(prompt_id, variables, feedback=feedback, attempt=first_attempt + i, **ask_kwargs)
        last_text = reply.text
        code = None
        try:
            code = extract_code(reply.text, required=required)
            if validate is not None:
                validate(code)
            return code
        except Exception as exc:  # noqa: BLE001
            reason = _reason(exc)
            shown = code if code is not None else reply.text
            feedback = f"{reason}\n\nYour previous code was:\n```python\n{_clip(shown)}\n```"
    raise FMParseError(
        f"prompt '{prompt_id}': no acceptable code after {max_attempts} attempt(s); last error: {reason}\n"
        f"--- last reply ---\n{_clip(last_text)}",
        reason=reason, last_reply=last_text, attempts=max_attempts,
    )
