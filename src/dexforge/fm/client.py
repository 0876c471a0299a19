"""The one client interface: render a prompt, answer it (cache / backend / replay), account, record."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexforge.fm.backends.base import BackendOptions, RawReply
from dexforge.fm.cache import FMCache
from dexforge.fm.cassette import CassetteWriter
from dexforge.fm.errors import FMConfigError
from dexforge.fm.hashing import digest
from dexforge.fm.images import encode_images
from dexforge.fm.pricing import cost_usd
from dexforge.fm.retry import RetryPolicy, call_with_retry
from dexforge.fm.templates import PROMPTS, render_prompt
from dexforge.fm.transcript import Transcript
from dexforge.fm.types import FMRequest, Reply

BACKENDS = ("heuristic", "openai", "anthropic", "replay")
DEFAULT_SPEC = "heuristic"


@dataclass(frozen=True)
class BackendSpec:
    """A parsed ``--llm`` string."""

    backend: str
    """heuristic | openai | anthropic | replay."""
    arg: str
    """The model name (openai/anthropic), cassette path (replay), or variant (heuristic)."""

    def __str__(self) -> str:
        return f"{self.backend}:{self.arg}" if self.arg else self.backend


def parse_spec(spec: str | None) -> BackendSpec:
    """``None`` -> ``$DEXFORGE_LLM`` or ``heuristic``; ``openai:<model>``, ``anthropic:<model>``, ``replay:<file>``."""
    s = (spec if spec is not None else os.environ.get("DEXFORGE_LLM") or DEFAULT_SPEC).strip()
    backend, _, arg = s.partition(":")
    backend = backend.strip().lower()
    arg = arg.strip()
    if backend not in BACKENDS:
        raise FMConfigError(
            f"unknown model backend '{backend}' in --llm {s!r}; use one of: heuristic, openai:<model>, "
            "anthropic:<model>, replay:<cassette.jsonl>"
        )
    if backend in ("openai", "anthropic") and not arg:
        example = "gpt-4o-mini" if backend == "openai" else "claude-sonnet-4-5"
        raise FMConfigError(f"--llm {backend} needs a model name, e.g. --llm {backend}:{example}")
    if backend == "replay" and not arg:
        raise FMConfigError("--llm replay needs a cassette path, e.g. --llm replay:runs/x/cassette.jsonl")
    return BackendSpec(backend, arg)


def make_backend(spec: BackendSpec, options: BackendOptions | None = None):
    if spec.backend == "heuristic":
        from dexforge.fm.backends.heuristic import HeuristicBackend

        return HeuristicBackend(spec.arg or "heuristic-v1")
    if spec.backend == "openai":
        from dexforge.fm.backends.openai_backend import OpenAIBackend

        return OpenAIBackend(spec.arg, options)
    if spec.backend == "anthropic":
        from dexforge.fm.backends.anthropic_backend import AnthropicBackend

        return AnthropicBackend(spec.arg, options)
    from dexforge.fm.backends.replay import ReplayBackend

    return ReplayBackend(spec.arg)


class _Totals:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.data: dict[str, Any] = {
            "requests": 0, "calls": 0, "cache_hits": 0, "replayed": 0, "retries": 0, "errors": 0,
            "prompt_tokens": 0, "completion_tokens": 0, "cost_usd": 0.0, "cost_known": True,
            "cost_saved_usd": 0.0, "by_prompt": {},
        }

    def add(self, reply: Reply | None, backend: str, *, prompt_id: str, retries: int, error: bool) -> None:
        with self.lock:
            d = self.data
            d["requests"] += 1
            d["retries"] += retries
            bp = d["by_prompt"].setdefault(prompt_id, {"requests": 0, "calls": 0, "cache_hits": 0,
                                                        "prompt_tokens": 0, "completion_tokens": 0})
            bp["requests"] += 1
            if error or reply is None:
                d["errors"] += 1
                return
            c = cost_usd(backend, reply.model, reply.usage)
            if reply.cached:
                d["cache_hits"] += 1
                bp["cache_hits"] += 1
                d["cost_saved_usd"] += c or 0.0
                return
            if backend == "replay":
                d["replayed"] += 1
            else:
                d["calls"] += 1
                bp["calls"] += 1
            for k in ("prompt_tokens", "completion_tokens"):
                d[k] += int(reply.usage.get(k, 0))
                bp[k] += int(reply.usage.get(k, 0))
            if c is None:
                d["cost_known"] = False
            else:
                d["cost_usd"] += c

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.data.items()}
            d["by_prompt"] = {k: dict(v) for k, v in self.data["by_prompt"].items()}
        d["tokens"] = d["prompt_tokens"] + d["completion_tokens"]
        if not d.pop("cost_known"):
            d["cost_usd"] = None
        return d


class Client:
    """Ask prompts of one backend. Thread-safe; one per run (its ``usage_totals`` are the run's)."""

    def __init__(
        self,
        backend,
        *,
        spec: BackendSpec,
        cache: FMCache | None = None,
        record: CassetteWriter | None = None,
        transcript: Transcript | None = None,
        retry: RetryPolicy | None = None,
    ):
        self.backend = backend
        self.spec = spec
        self.cache = cache
        self.recorder = record
        self.transcript = transcript
        self.retry = retry or RetryPolicy()
        self._totals = _Totals()

    @property
    def backend_name(self) -> str:
        return self.backend.name

    @property
    def model(self) -> str:
        return self.backend.model

    @property
    def usage_totals(self) -> dict[str, Any]:
        """Requests, backend calls, cache hits, replayed answers, retries, tokens and estimated cost (USD)."""
        return self._totals.snapshot()

    def set_transcript(self, path: str | os.PathLike | None) -> None:
        self.transcript = Transcript(path) if path is not None else None

    def request_hash(self, req: FMRequest, image_hashes: Sequence[str]) -> str:
        return digest(
            {
                "prompt_id": req.prompt_id,
                "messages": req.messages,
                "images": list(image_hashes),
                "temperature": req.temperature,
                "attempt": req.attempt,
                "sample": req.sample,
                "feedback": req.feedback,
                "max_tokens": req.max_tokens,
                "context": req.context,
            }
        )

    def ask(
        self,
        prompt_id: str,
        variables: dict | None = None,
        *,
        images=(),
        context: dict | None = None,
        temperature: float | None = None,
        feedback: str | None = None,
        attempt: int = 0,
        sample: int = 0,
        max_tokens: int | None = None,
    ) -> Reply:
        """Render ``prompt_id`` with ``variables`` and answer it (see :class:`FMRequest` for the fields)."""
        tpl = PROMPTS.get(prompt_id)
        variables = dict(variables or {})
        req = FMRequest(
            prompt_id=prompt_id,
            variables=variables,
            messages=render_prompt(prompt_id, variables),
            images=list(images or ()),
            context=context,
            temperature=tpl.default_temperature if temperature is None else float(temperature),
            attempt=int(attempt),
            feedback=feedback,
            sample=int(sample),
            max_tokens=max_tokens,
        )
        encoded = encode_images(req.images)
        rhash = self.request_hash(req, [e.sha256 for e in encoded])
        retries = 0

        def _count_retry(*_):
            nonlocal retries
            retries += 1

        reply: Reply | None = None
        error: Exception | None = None
        try:
            if self.backend.name == "replay":
                t0 = time.perf_counter()
                raw = self.backend.lookup(req, rhash)
                reply = self._reply(raw, req, rhash, cached=False, latency=time.perf_counter() - t0)
            else:
                key = digest({"backend": self.backend.name, "model": self.backend.model, "request": rhash})
                hit = self.cache.get(key) if self.cache is not None else None
                if hit is not None:
                    raw = RawReply(text=hit["text"], usage=hit["usage"], model=hit["model"])
                    reply = self._reply(raw, req, rhash, cached=True, latency=0.0)
                else:
                    t0 = time.perf_counter()
                    raw = call_with_retry(
                        lambda: self.backend.complete(req, encoded), self.retry,
                        what=f"{self.backend.name}:{self.backend.model} prompt '{prompt_id}'",
                        on_retry=_count_retry,
                    )
                    reply = self._reply(raw, req, rhash, cached=False, latency=time.perf_counter() - t0)
                    if self.cache is not None:
                        self.cache.put(key, backend=self.backend.name, model=reply.model, prompt_id=prompt_id,
                                       text=reply.text, usage=reply.usage, latency_s=reply.latency_s)
            if self.recorder is not None:
                self.recorder.write(
                    {
                        "request_hash": rhash, "prompt_id": prompt_id, "backend": self.backend.name,
                        "model": reply.model, "temperature": req.temperature, "attempt": req.attempt,
                        "sample": req.sample, "messages": req.messages, "feedback": req.feedback,
                        "images": [e.sha256 for e in encoded], "reply": reply.text, "usage": reply.usage,
                    }
                )
            return reply
        except Exception as exc:
            error = exc
            raise
        finally:
            self._totals.add(reply, self.backend.name, prompt_id=prompt_id, retries=retries, error=error is not None)
            if self.transcript is not None:
                self.transcript.append(
                    {
                        "prompt_id": prompt_id, "backend": self.backend.name,
                        "model": reply.model if reply else self.backend.model, "request_hash": rhash,
                        "attempt": req.attempt, "sample": req.sample, "temperature": req.temperature,
                        "messages": req.messages, "feedback": req.feedback,
                        "reply": reply.text if reply else None, "latency_s": reply.latency_s if reply else None,
                        "usage": reply.usage if reply else None, "cached": reply.cached if reply else False,
                        "retries": retries, "error": f"{type(error).__name__}: {error}" if error else None,
                    },
                    encoded,
                )

    def _reply(self, raw: RawReply, req: FMRequest, rhash: str, *, cached: bool, latency: float) -> Reply:
        usage = {"prompt_tokens": int(raw.usage.get("prompt_tokens", 0)),
                 "completion_tokens": int(raw.usage.get("completion_tokens", 0))}
        return Reply(text=raw.text, usage=usage, cached=cached, latency_s=float(latency),
                     model=raw.model or self.backend.model, backend=self.backend.name,
                     prompt_id=req.prompt_id, request_hash=rhash)


def get_client(
    spec: str | None = None,
    *,
    cache: bool = True,
    cache_dir: str | os.PathLike | None = None,
    record: str | os.PathLike | None = None,
    transcript: str | os.PathLike | None = None,
    options: BackendOptions | None = None,
    retry: RetryPolicy | None = None,
    cache_heuristic: bool = False,
) -> Client:
    """Build a client from a spec string (``None`` -> ``$DEXFORGE_LLM`` or ``heuristic``).

    ``cache=False`` (``--no-cache``, or ``DEXFORGE_NO_CACHE=1``) bypasses the sqlite cache. The heuristic
    backend is deterministic and free, so it is not cached unless ``cache_heuristic=True`` (a cached
    heuristic answer would hide responder code changes). ``replay`` never uses the cache.
    """
    parsed = parse_spec(spec)
    backend = make_backend(parsed, options)
    if os.environ.get("DEXFORGE_NO_CACHE", "").strip() not in ("", "0", "false"):
        cache = False
    use_cache = cache and parsed.backend != "replay" and (parsed.backend != "heuristic" or cache_heuristic)
    return Client(
        backend,
        spec=parsed,
        cache=FMCache(cache_dir) if use_cache else None,
        record=CassetteWriter(record) if record else None,
        transcript=Transcript(transcript) if transcript else None,
        retry=retry,
    )


def client_for_run(
    out_dir: str | os.PathLike | None,
    llm: str | None = None,
    *,
    record: str | os.PathLike | None = None,
    no_cache: bool = False,
) -> Client:
    """What a CLI verb calls: ``--llm``, ``--record``, ``--no-cache``, transcript under ``--out``."""
    if record is not None and str(record).strip() == "":
        raise FMConfigError("--record needs a file path, e.g. --record runs/x/cassette.jsonl")
    return get_client(
        llm,
        cache=not no_cache,
        record=record,
        transcript=Path(out_dir) / "transcript.jsonl" if out_dir is not None else None,
    )
