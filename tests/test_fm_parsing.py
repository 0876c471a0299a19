"""Messy-reply corpus, and the re-ask loop of ask_json / ask_yaml / ask_code."""

from __future__ import annotations

import ast
from pathlib import Path

import pydantic
import pytest
import yaml

from dexforge.fm import (
    FMParseError,
    FMRequest,
    ask_code,
    ask_json,
    ask_yaml,
    extract_code,
    extract_json,
    extract_yaml,
    get_client,
    register_prompt_file,
    register_responder,
)
from dexforge.fm.templates import PROMPTS

CORPUS = yaml.safe_load((Path(__file__).parent / "data" / "fm" / "messy_replies.yaml").read_text())
EXTRACT = {"json": extract_json, "yaml": extract_yaml}


@pytest.mark.parametrize("case", CORPUS, ids=[f"{i:02d}-{c['kind']}" for i, c in enumerate(CORPUS)])
def test_messy_reply_corpus(case):
    kind, text = case["kind"], case["text"]
    if "error" in case:
        with pytest.raises(ValueError, match=case["error"]):
            extract_code(text) if kind == "code" else EXTRACT[kind](text)
        return
    if kind == "code":
        code = extract_code(text, required=case.get("required", ()))
        ast.parse(code)
        for s in case.get("contains", []):
            assert s in code
        for s in case.get("not_contains", []):
            assert s not in code
    else:
        assert EXTRACT[kind](text) == case["expect"]


def test_corpus_is_large_enough():
    assert sum(1 for c in CORPUS if "error" in c) >= 6 and len(CORPUS) >= 20


# -- re-ask loop with a scripted heuristic responder -----------------------------------------------------

PROMPT_ID = "test_parsing_echo"


@pytest.fixture(scope="module", autouse=True)
def _echo_prompt(tmp_path_factory):
    if PROMPT_ID not in PROMPTS:
        p = tmp_path_factory.mktemp("prompts") / f"{PROMPT_ID}.md"
        p.write_text(f"---\nid: {PROMPT_ID}\noutput: json\nplaceholders:\n  mode: what to answer\n---\n"
                     "## user\nmode={{mode}}\n")
        register_prompt_file(p)
    seen: list[FMRequest] = []

    @register_responder(PROMPT_ID)
    def _answer(req: FMRequest) -> str:
        seen.append(req)
        mode = req.variables["mode"]
        if mode == "fix_on_retry":
            return '{"score": 2}' if req.feedback else "sorry, no json"
        if mode == "code_fix":
            if req.feedback and "while" in req.feedback:
                return "```python\ndef f(x):\n    return x\n```"
            return "```python\ndef f(x):\n    while True:\n        pass\n```"
        if mode == "yaml":
            return "```yaml\nname: a\nsize: 3\n```"
        return "always broken {"

    _answer.seen = seen
    yield


class Score(pydantic.BaseModel):
    score: float


def test_ask_json_reasks_with_feedback_then_succeeds():
    c = get_client("heuristic")
    out = ask_json(c, PROMPT_ID, {"mode": "fix_on_retry"}, schema=Score)
    assert isinstance(out, Score) and out.score == 2.0
    assert c.usage_totals["requests"] == 2


def test_ask_json_validate_failure_feeds_back_and_exhausts():
    c = get_client("heuristic")

    def must_be_small(v):
        if v.score > 1:
            raise ValueError("score must be in [0, 1]")

    with pytest.raises(FMParseError) as ei:
        ask_json(c, PROMPT_ID, {"mode": "fix_on_retry"}, schema=Score, validate=must_be_small, max_attempts=3)
    err = ei.value
    assert err.attempts == 3 and "score must be in [0, 1]" in str(err) and '{"score": 2}' in str(err)
    assert err.last_reply == '{"score": 2}' and c.usage_totals["requests"] == 3


def test_ask_json_gives_up_with_last_reply_in_message():
    with pytest.raises(FMParseError, match="always broken"):
        ask_json(get_client("heuristic"), PROMPT_ID, {"mode": "broken"}, max_attempts=2)


def test_ask_code_reasks_with_sandbox_reason_and_previous_code():
    from dexforge.sandbox import validate_source

    c = get_client("heuristic")
    code = ask_code(c, PROMPT_ID, {"mode": "code_fix"}, validate=lambda s: validate_source(s, required=["f"]))
    assert "return x" in code and "while" not in code
    reqs = [r for r in c.usage_totals["by_prompt"].values()]
    assert reqs[0]["requests"] == 2


def test_ask_yaml_returns_mapping():
    assert ask_yaml(get_client("heuristic"), PROMPT_ID, {"mode": "yaml"}) == {"name": "a", "size": 3}
