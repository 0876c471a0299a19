"""The real openai SDK path against a local OpenAI-protocol server: answers, 429, 5xx, timeouts, auth."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from dexforge.fm import (
    BackendOptions,
    FMAuthError,
    FMConnectionError,
    FMRateLimitError,
    FMTimeoutError,
    RetryPolicy,
    get_client,
)
from fm_server import ChatServer  # tests/ is on sys.path under pytest's default import mode

FAST = RetryPolicy(max_retries=3, base_delay_s=0.01, max_delay_s=0.5)


@pytest.fixture()
def server():
    with ChatServer() as s:
        yield s


def client(server, tmp_path, *, timeout=5.0, retry=FAST, cache=True, **kw):
    return get_client("openai:test-model", cache=cache, cache_dir=tmp_path / "cache",
                      options=BackendOptions(timeout_s=timeout, base_url=server.url, api_key="sk-test"),
                      retry=retry, **kw)


def test_normal_answer_through_sdk(server, tmp_path):
    server.script = [("ok", "pong abc")]
    c = client(server, tmp_path, transcript=tmp_path / "run")
    img = np.zeros((8, 6, 3), np.uint8)
    img[2, 3] = (255, 0, 0)
    r = c.ask("ping", {"nonce": "abc"}, images=[img])
    assert r.text == "pong abc" and r.model == "test-model" and not r.cached
    assert r.usage == {"prompt_tokens": 11, "completion_tokens": 7}
    body = server.requests[0]
    assert body["model"] == "test-model" and body["temperature"] == 0.0
    assert server.headers[0].get("authorization") == "Bearer sk-test"
    assert body["messages"][0]["role"] == "system"
    parts = body["messages"][-1]["content"]
    assert parts[0]["type"] == "text" and "abc" in parts[0]["text"]
    assert parts[1]["image_url"]["url"].startswith("data:image/png;base64,")
    # transcript line + PNG file next to it
    lines = (tmp_path / "run" / "transcript.jsonl").read_text().splitlines()
    assert len(lines) == 1 and '"prompt_id": "ping"' in lines[0]
    pngs = list((tmp_path / "run" / "transcript_images").glob("*.png"))
    assert len(pngs) == 1
    import imageio.v3 as iio

    assert np.array_equal(iio.imread(pngs[0])[:, :, :3], img)


def test_second_call_is_a_cache_hit(server, tmp_path):
    c = client(server, tmp_path)
    a = c.ask("ping", {"nonce": "x"})
    b = c.ask("ping", {"nonce": "x"})
    assert not a.cached and b.cached and a.text == b.text
    assert len(server.requests) == 1
    # a new client (a rerun of the pipeline) costs zero calls too
    c2 = client(server, tmp_path)
    assert c2.ask("ping", {"nonce": "x"}).cached and len(server.requests) == 1
    t = c.usage_totals
    assert t["calls"] == 1 and t["cache_hits"] == 1 and t["prompt_tokens"] == 11
    # different variables / sample index / no-cache -> real calls
    c.ask("ping", {"nonce": "y"})
    c.ask("ping", {"nonce": "x"}, sample=1)
    client(server, tmp_path, cache=False).ask("ping", {"nonce": "x"})
    assert len(server.requests) == 4


def test_429_then_success_is_retried_with_backoff(server, tmp_path):
    server.script = [("status", 429, "0.05"), ("status", 503, None), ("ok", "fine")]
    c = client(server, tmp_path)
    t0 = time.perf_counter()
    r = c.ask("ping", {"nonce": "n"})
    assert r.text == "fine" and len(server.requests) == 3
    assert time.perf_counter() - t0 >= 0.05  # honoured Retry-After
    assert c.usage_totals["retries"] == 2


def test_429_forever_gives_up_after_bounded_retries(server, tmp_path):
    server.script = [("status", 429, None)] * 10
    c = client(server, tmp_path, retry=RetryPolicy(max_retries=2, base_delay_s=0.01, max_delay_s=0.02))
    with pytest.raises(FMRateLimitError, match="after 3 tries"):
        c.ask("ping", {"nonce": "n"})
    assert len(server.requests) == 3


def test_timeout_is_bounded_and_retried(server, tmp_path):
    server.script = [("sleep", 1.5, "late"), ("sleep", 1.5, "late")]
    c = client(server, tmp_path, timeout=0.3, retry=RetryPolicy(max_retries=1, base_delay_s=0.01))
    t0 = time.perf_counter()
    with pytest.raises(FMTimeoutError, match="did not answer in time"):
        c.ask("ping", {"nonce": "n"})
    assert time.perf_counter() - t0 < 3.0
    assert len(server.requests) == 2


def test_timeout_then_success(server, tmp_path):
    server.script = [("sleep", 1.0, "late"), ("ok", "on time")]
    c = client(server, tmp_path, timeout=0.3)
    assert c.ask("ping", {"nonce": "n"}).text == "on time"


def test_auth_failure_is_not_retried_and_names_the_key(server, tmp_path):
    server.script = [("status", 401, None)]
    with pytest.raises(FMAuthError, match="OPENAI_API_KEY"):
        client(server, tmp_path).ask("ping", {"nonce": "n"})
    assert len(server.requests) == 1


def test_connection_refused_is_a_clear_error(tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    c = get_client("openai:m", cache=False,
                   options=BackendOptions(timeout_s=2, base_url=f"http://127.0.0.1:{port}/v1", api_key="k"),
                   retry=FAST)
    t0 = time.perf_counter()
    with pytest.raises(FMConnectionError, match="cannot reach"):
        c.ask("ping", {"nonce": "n"})
    assert time.perf_counter() - t0 < 5


def test_record_then_replay_without_server(server, tmp_path):
    cassette = tmp_path / "cassette.jsonl"
    server.script = [("ok", "pong r1")]
    rec = client(server, tmp_path, cache=False, record=cassette)
    first = rec.ask("ping", {"nonce": "r1"})
    replay = get_client(f"replay:{cassette}")
    again = replay.ask("ping", {"nonce": "r1"})
    assert again.text == first.text == "pong r1" and again.backend == "replay"
    assert replay.usage_totals["replayed"] == 1 and replay.usage_totals["calls"] == 0
