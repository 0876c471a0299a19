"""The openai and anthropic SDK paths against an OpenAI/Anthropic-compatible mock server written by
someone else (``fakellm`` from PyPI, run as a subprocess on 127.0.0.1)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("fakellm", reason="pip install fakellm==0.3.5 (test-only dependency)")

from dexforge.fm import BackendOptions, FMRateLimitError, RetryPolicy, get_client  # noqa: E402

CONFIG = """\
version: 1
defaults:
  fallback: deterministic_echo
rules:
  - name: limited
    when:
      messages_contain: "token: limited"
    respond:
      status: 429
      error: "slow down"
  - name: ping
    when:
      messages_contain: "pong"
    respond:
      content: "pong from fakellm"
"""


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


@pytest.fixture(scope="module")
def fakellm(tmp_path_factory):
    cfg = tmp_path_factory.mktemp("fakellm") / "fakellm.yaml"
    cfg.write_text(CONFIG)
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-c", "from fakellm.cli import main; main()", "serve", "--host", "127.0.0.1",
         "--port", str(port), "--config", str(cfg)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            if proc.poll() is not None:
                pytest.fail("fakellm exited during start-up")
            time.sleep(0.1)
    else:
        proc.kill()
        pytest.fail("fakellm did not start within 30 s")
    yield f"http://127.0.0.1:{port}"
    proc.terminate()
    proc.wait(timeout=10)


def test_openai_sdk_against_fakellm(fakellm, tmp_path):
    c = get_client("openai:gpt-4o-mini", cache_dir=tmp_path,
                   options=BackendOptions(timeout_s=10, base_url=fakellm + "/v1", api_key="sk-x"))
    r = c.ask("ping", {"nonce": "abc"})
    assert r.text == "pong from fakellm" and r.usage["prompt_tokens"] > 0 and r.usage["completion_tokens"] > 0
    assert c.ask("ping", {"nonce": "abc"}).cached
    t = c.usage_totals
    assert t["calls"] == 1 and t["cache_hits"] == 1 and t["cost_usd"] > 0


def test_anthropic_sdk_against_fakellm(fakellm, tmp_path):
    c = get_client("anthropic:claude-sonnet-4-5", cache=False,
                   options=BackendOptions(timeout_s=10, base_url=fakellm, api_key="sk-ant-x"))
    r = c.ask("ping", {"nonce": "abc"}, temperature=1.2)  # clamped to the API's [0, 1]
    assert r.text == "pong from fakellm" and r.backend == "anthropic" and r.usage["completion_tokens"] > 0


def test_third_party_429_is_retried_then_reported(fakellm, tmp_path):
    c = get_client("openai:gpt-4o-mini", cache=False, retry=RetryPolicy(max_retries=2, base_delay_s=0.01),
                   options=BackendOptions(timeout_s=10, base_url=fakellm + "/v1", api_key="sk-x"))
    with pytest.raises(FMRateLimitError, match="after 3 tries"):
        c.ask("ping", {"nonce": "limited"})
    assert c.usage_totals["retries"] == 2
