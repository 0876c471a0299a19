"""``dexforge llm``: check a model backend, list prompt templates."""

from __future__ import annotations

import secrets
import time

import typer


def register(app: typer.Typer) -> None:
    llm = typer.Typer(help="Foundation-model backends: check connectivity, list prompts.", no_args_is_help=True)

    @llm.command("check")
    def check(
        spec: str = typer.Option(None, "--llm", help="heuristic | openai:<model> | anthropic:<model> | replay:<file> "
                                 "(default: $DEXFORGE_LLM or heuristic)"),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON object."),
        use_cache: bool = typer.Option(False, "--cache/--no-cache", help="Allow a cached answer (default: no)."),
    ) -> None:
        """Send the `ping` prompt; print backend, model and round-trip latency."""
        from dexforge.cli._common import echo_json
        from dexforge.fm import get_client

        client = get_client(spec, cache=use_cache)
        nonce = "replay" if client.backend_name == "replay" else secrets.token_hex(3)
        t0 = time.perf_counter()
        reply = client.ask("ping", {"nonce": nonce})
        rtt = time.perf_counter() - t0
        ok = "pong" in reply.text.lower()
        out = {
            "backend": client.backend_name, "model": reply.model or client.model, "spec": str(client.spec),
            "latency_s": round(rtt, 4), "reply": reply.text.strip()[:200], "ok": ok, "cached": reply.cached,
            "usage": reply.usage,
        }
        if json_out:
            echo_json(out)
        else:
            typer.echo(f"backend: {out['backend']}\nmodel:   {out['model']}\nlatency: {rtt * 1000:.1f} ms"
                       f"\nreply:   {out['reply']}\nok:      {ok}")
        if not ok:
            raise typer.Exit(1)

    @llm.command("prompts")
    def prompts(json_out: bool = typer.Option(False, "--json", help="Print a JSON list.")) -> None:
        """List prompt templates with placeholders and default temperatures."""
        from dexforge.cli._common import echo_json
        from dexforge.fm import PROMPTS

        rows = [
            {"id": t.id, "output": t.output, "temperature": t.default_temperature, "placeholders": list(t.placeholders),
             "optional": list(t.optional), "description": t.description}
            for _, t in PROMPTS.items()
        ]
        if json_out:
            echo_json(rows)
            return
        for r in rows:
            opt = f" [{', '.join(r['optional'])}]" if r["optional"] else ""
            typer.echo(f"{r['id']:<26} {r['output']:<7} T={r['temperature']:<4} {', '.join(r['placeholders'])}{opt}")

    app.add_typer(llm, name="llm")
