"""``dexforge sandbox check FILE --kind ...``: accept (exit 0) or reject (exit 1, with the reason)."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    sb = typer.Typer(help="Validate model-written code in the sandbox.", no_args_is_help=True)

    @sb.command("check")
    def check(
        file: Path = typer.Argument(..., exists=True, dir_okay=False, readable=True, help="Python file to check."),
        kind: str = typer.Option(..., "--kind", help="reward | success | obs | keypoint | pose | guidance"),
        keypoints: Path = typer.Option(None, "--keypoints", exists=True, dir_okay=False,
                                       help='JSON {"1": [x, y, z], ...} for keypoint programs (default: 8 random).'),
        state: Path = typer.Option(None, "--state", exists=True, dir_okay=False,
                                   help='JSON {"attr": ["N", 3], ...}: extra synthetic env attributes (reward kinds).'),
        timeout: float = typer.Option(20.0, "--timeout", help="Wall-clock limit of the trial run, seconds."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON object."),
    ) -> None:
        """Static checks, a limited trial run on documented synthetic inputs, and the output contract."""
        from dexforge.cli._common import echo_json, fail
        from dexforge.sandbox import KINDS, check_program

        if kind not in KINDS:
            fail(f"unknown --kind '{kind}'; use one of: {', '.join(KINDS)}")
        kp = _load_json(keypoints, "--keypoints") if keypoints else None
        if kp is not None and not (isinstance(kp, dict) and all(isinstance(v, list) and len(v) == 3 for v in kp.values())):
            fail('--keypoints must be a JSON object {"1": [x, y, z], ...}')
        spec = _load_json(state, "--state") if state else None
        res = check_program(file.read_text(encoding="utf-8"), kind, keypoints=kp, state_spec=spec, timeout_s=timeout)
        if json_out:
            echo_json({"file": str(file), "kind": kind, "accepted": res.accepted, "stage": res.stage,
                       "reason": res.reason, "elapsed_s": round(res.elapsed_s, 3), "summary": res.summary})
        elif res.accepted:
            typer.echo(f"accepted: {file} ({KINDS[kind].signature}) in {res.elapsed_s:.2f} s")
        else:
            typer.echo(f"rejected ({res.stage}): {res.reason}", err=True)
        if not res.accepted:
            raise typer.Exit(1)

    app.add_typer(sb, name="sandbox")


def _load_json(path: Path, flag: str):
    from dexforge.cli._common import fail

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        fail(f"{flag} {path}: invalid JSON ({exc})")
