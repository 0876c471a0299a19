"""Static validation of model-written Python: an AST allow-list with reasons a model can act on."""

from __future__ import annotations

import ast
import math
from collections.abc import Iterable, Mapping, Sequence

from dexforge.sandbox.errors import SandboxRejection
from dexforge.sandbox.policy import (
    BANNED_NAMES,
    DEFAULT_ALLOWED,
    MAX_INT_LITERAL,
    MAX_SOURCE_CHARS,
    attr_refusal,
)

FILENAME = "<generated>"

_REFUSED_NODES: dict[type, str] = {
    ast.While: "'while' loops are not allowed (they can spin forever); use vectorised numpy/torch "
    "operations or a 'for' loop over range(n)",
    ast.ClassDef: "class definitions are not allowed; write plain functions",
    ast.Global: "'global' is not allowed; keep state on the env object or in local variables",
    ast.Nonlocal: "'nonlocal' is not allowed",
    ast.AsyncFunctionDef: "async functions are not allowed",
    ast.Await: "'await' is not allowed",
    ast.AsyncFor: "'async for' is not allowed",
    ast.AsyncWith: "'async with' is not allowed",
    ast.Yield: "generators ('yield') are not allowed; return arrays",
    ast.YieldFrom: "generators ('yield from') are not allowed",
}
if hasattr(ast, "TryStar"):
    _REFUSED_NODES[ast.TryStar] = "'except*' is not allowed"

_MODULE_LEVEL_OK = (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.Assign, ast.AnnAssign, ast.Pass)


def _is_literal(node: ast.AST) -> bool:
    try:
        ast.literal_eval(node)
        return True
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return False


def _allowed_import(name: str, allowed: Iterable[str]) -> bool:
    return name in set(allowed)


class _Checker(ast.NodeVisitor):
    def __init__(self, src_lines: list[str], allowed: frozenset[str]):
        self.lines = src_lines
        self.allowed = allowed
        self.params: list[set[str]] = []  # per enclosing function: parameters never rebound

    def fail(self, node: ast.AST, msg: str) -> None:
        ln = getattr(node, "lineno", None)
        text = self.lines[ln - 1].strip() if ln and 0 < ln <= len(self.lines) else ""
        where = f"line {ln}: " if ln else ""
        shown = f"  [{text[:120]}]" if text else ""
        raise SandboxRejection(f"{where}{msg}{shown}", lineno=ln)

    def generic_visit(self, node: ast.AST) -> None:
        why = _REFUSED_NODES.get(type(node))
        if why:
            self.fail(node, why)
        super().generic_visit(node)

    # -- structure ---------------------------------------------------------------------------------
    def visit_Module(self, node: ast.Module) -> None:
        for stmt in node.body:
            is_doc = isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and isinstance(
                stmt.value.value, str
            )
            if not (isinstance(stmt, _MODULE_LEVEL_OK) or is_doc):
                self.fail(
                    stmt,
                    f"module-level '{type(stmt).__name__}' statement is not allowed; only imports, constants "
                    "and function definitions may appear outside functions",
                )
        self.generic_visit(node)

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        if node.decorator_list:
            self.fail(node, f"decorators are not allowed (on function '{node.name}')")
        if node.name.startswith("__"):
            self.fail(node, f"function name '{node.name}' may not start with '__'")
        args = node.args
        names = [a.arg for a in args.posonlyargs + args.args + args.kwonlyargs]
        names += [a.arg for a in (args.vararg, args.kwarg) if a is not None]
        for n in names:
            if n.startswith("__") or n in BANNED_NAMES:
                self.fail(node, f"parameter name '{n}' is not allowed")
        rebound = {
            t.id
            for sub in ast.walk(node)
            for t in ([sub] if isinstance(sub, ast.Name) else [])
            if isinstance(t.ctx, (ast.Store, ast.Del))
        }
        self.params.append({n for n in names if n not in rebound})
        for d in args.defaults + [d for d in args.kw_defaults if d is not None]:
            if not _is_literal(d):
                self.fail(d, f"default values of '{node.name}' must be literal constants (numbers, strings, "
                          "tuples); compute arrays inside the function")
            self.visit(d)
        for stmt in node.body:
            self.visit(stmt)
        self.params.pop()

    def visit_Lambda(self, node: ast.Lambda) -> None:
        self.params.append(set())
        self.generic_visit(node)
        self.params.pop()

    # -- imports -------------------------------------------------------------------------------------
    def visit_Import(self, node: ast.Import) -> None:
        for a in node.names:
            if not _allowed_import(a.name, self.allowed):
                self.fail(node, f"import of '{a.name}' is not allowed; allowed modules: {', '.join(sorted(self.allowed))}")
            if a.asname and (a.asname.startswith("__") or a.asname in BANNED_NAMES):
                self.fail(node, f"import alias '{a.asname}' is not allowed")

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            self.fail(node, "relative imports are not allowed")
        mod = node.module or ""
        if not _allowed_import(mod, self.allowed):
            self.fail(node, f"import from '{mod}' is not allowed; allowed modules: {', '.join(sorted(self.allowed))}")
        for a in node.names:
            if a.name == "*":
                self.fail(node, f"'from {mod} import *' is not allowed; import the names you use")
            why = attr_refusal(a.name) or (f"private name '{a.name}'" if a.name.startswith("_") else None)
            if why:
                self.fail(node, f"'from {mod} import {a.name}': {why}")
            if a.asname and (a.asname.startswith("__") or a.asname in BANNED_NAMES):
                self.fail(node, f"import alias '{a.asname}' is not allowed")

    # -- names and attributes ------------------------------------------------------------------------
    def visit_Name(self, node: ast.Name) -> None:
        if node.id in BANNED_NAMES or node.id.startswith("__"):
            self.fail(node, f"name '{node.id}' is not allowed")

    def visit_Attribute(self, node: ast.Attribute) -> None:
        why = attr_refusal(node.attr)
        if why:
            self.fail(node, why)
        if node.attr.startswith("_"):
            own = isinstance(node.value, ast.Name) and any(node.value.id in p for p in self.params[-1:])
            if not own:
                self.fail(
                    node,
                    f"private attribute '{node.attr}' is only allowed directly on a function parameter "
                    f"(e.g. env.{node.attr})",
                )
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        f = node.func
        if isinstance(f, ast.Name) and f.id in ("getattr", "hasattr") and len(node.args) >= 2:
            a = node.args[1]
            if isinstance(a, ast.Constant) and isinstance(a.value, str):
                why = attr_refusal(a.value)
                if why:
                    self.fail(node, f"{f.id}(..., {a.value!r}): {why}")
        if isinstance(f, ast.Name) and f.id == "iter" and len(node.args) > 1:
            self.fail(node, "iter(callable, sentinel) is not allowed (it can loop forever)")
        self.generic_visit(node)

    # -- resource bombs ------------------------------------------------------------------------------
    def visit_Constant(self, node: ast.Constant) -> None:
        v = node.value
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_INT_LITERAL:
            self.fail(node, f"integer literal {v} is too large (limit {MAX_INT_LITERAL})")

    def visit_BinOp(self, node: ast.BinOp) -> None:
        if isinstance(node.op, ast.Pow) and isinstance(node.right, ast.Constant):
            e = node.right.value
            if isinstance(e, (int, float)) and not isinstance(e, bool):
                b = node.left.value if isinstance(node.left, ast.Constant) else None
                if isinstance(b, (int, float)) and not isinstance(b, bool) and abs(b) > 1 and e > 0:
                    if e * math.log10(abs(b)) > math.log10(MAX_INT_LITERAL):
                        self.fail(node, f"constant {b}**{e} is too large (limit {MAX_INT_LITERAL})")
                elif isinstance(e, int) and abs(e) > 1000:
                    self.fail(node, f"exponent {e} is too large")
        if isinstance(node.op, (ast.LShift,)) and isinstance(node.right, ast.Constant):
            e = node.right.value
            if isinstance(e, int) and e > 30:
                self.fail(node, f"shift by {e} is too large")
        self.generic_visit(node)


def _check_required(tree: ast.Module, required: Sequence[str] | Mapping[str, int]) -> None:
    defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    for name in required:
        if name not in defs:
            have = ", ".join(sorted(defs)) or "none"
            sig = ""
            if isinstance(required, Mapping):
                sig = f" taking {required[name]} argument(s)"
            raise SandboxRejection(
                f"the code must define a top-level function '{name}'{sig}; defined functions: {have}"
            )
        if isinstance(required, Mapping):
            a = defs[name].args
            n_pos = len(a.posonlyargs) + len(a.args)
            n_req = n_pos - len(a.defaults)
            want = int(required[name])
            if not (n_req <= want <= n_pos or (a.vararg is not None and n_req <= want)):
                raise SandboxRejection(
                    f"line {defs[name].lineno}: function '{name}' must accept {want} positional argument(s), "
                    f"it declares {n_pos} ({n_req} required)",
                    lineno=defs[name].lineno,
                )


def validate_source(
    code: str,
    *,
    required: Sequence[str] | Mapping[str, int] = (),
    allowed_modules: Iterable[str] = DEFAULT_ALLOWED,
) -> ast.Module:
    """Parse and check ``code``; raise :class:`SandboxRejection` with a line-numbered reason.

    ``required``: names of top-level functions that must exist (a mapping name -> positional arity also
    checks the signature). ``allowed_modules``: importable modules (dotted names).
    """
    if not isinstance(code, str):
        raise SandboxRejection(f"code must be a string, got {type(code).__name__}")
    if len(code) > MAX_SOURCE_CHARS:
        raise SandboxRejection(f"code is {len(code)} characters; the limit is {MAX_SOURCE_CHARS}")
    if "\x00" in code:
        raise SandboxRejection("code contains a NUL byte")
    try:
        tree = ast.parse(code, filename=FILENAME, mode="exec")
    except SyntaxError as exc:
        line = (exc.text or "").strip()
        raise SandboxRejection(
            f"syntax error at line {exc.lineno}: {exc.msg}" + (f"  [{line[:120]}]" if line else ""),
            lineno=exc.lineno,
        ) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise SandboxRejection(f"code cannot be parsed: {type(exc).__name__}") from None
    try:
        _Checker(code.splitlines(), frozenset(allowed_modules)).visit(tree)
    except RecursionError:
        raise SandboxRejection("code is nested too deeply") from None
    _check_required(tree, required)
    return tree
