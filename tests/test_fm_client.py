"""Client plumbing: specs, prompt registry, heuristic dispatch, replay misses, transcripts, CLI."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from dexforge.fm import (
    PROMPTS,
    FMConfigError,
    FMPromptError,
    NoResponderError,
    ReplayMissError,
    get_client,
    parse_spec,
    register_prompt_file,
    render_prompt,
)
from dexforge.fm.responders import _is_missing_module, load_responders
from dexforge.fm.retry import RetryPolicy
from dexforge.fm.templates import PLACEHOLDER_RE

PAPER_IDS = {
    "ping", "task_propose", "task_propose_instruction", "scene_config", "scene_select", "scene_critique",
    "task_decompose", "reward_code", "success_code", "obs_code", "keypoint_program", "pose_program",
    "functional_object", "activation_point", "effect_point", "pointing", "goal_propose", "goal_score",
    "guidance_template", "guidance_code",
}


def test_all_prompt_kinds_are_registered():
    assert PAPER_IDS <= set(PROMPTS.names())


@pytest.mark.parametrize("pid", sorted(PAPER_IDS))
def test_every_template_renders_with_its_placeholders(pid):
    tpl = PROMPTS.get(pid)
    values = {n: f"<{n.upper()}>" for n in tpl.placeholders}
    msgs = render_prompt(pid, values)
    text = "\n".join(m["content"] for m in msgs)
    for n in tpl.placeholders:
        assert f"<{n.upper()}>" in text
    assert not PLACEHOLDER_RE.search(text), "unfilled placeholder left in the rendered prompt"
    assert msgs[-1]["role"] == "user"


def test_paper_requirements_are_carried():
    assert PROMPTS.get("task_propose").default_temperature == 1.2
    assert PROMPTS.get("scene_config").default_temperature == 0.3
    crit = PROMPTS.get("scene_critique").user
    for token in ("scale <factor>", "move_x", "move_y", "move_z", "rotate_x", "rotate_y", "rotate_z"):
        assert token in crit
    prop = PROMPTS.get("task_propose").user
    for token in ("hand", "arm", "both", "success_criteria", "scene_context", "objects:"):
        assert token in prop
    assert "get_interaction_data(keypoint_coordinates)" in PROMPTS.get("keypoint_program").user
    assert "guidance_energy(traj, ctx)" in PROMPTS.get("guidance_code").user


def test_missing_and_unknown_variables_are_named():
    with pytest.raises(FMPromptError, match="missing variable.*instruction"):
        render_prompt("task_propose_instruction", {"object_catalog": "x", "robot": "y"})
    with pytest.raises(FMPromptError, match="unknown variable.*colour"):
        render_prompt("ping", {"nonce": "1", "colour": "red"})
    with pytest.raises(FMPromptError, match="unknown prompt 'pnig'.*did you mean 'ping'"):
        render_prompt("pnig", {})


def test_template_file_errors(tmp_path):
    bad = tmp_path / "bad_one.md"
    bad.write_text("---\nid: bad_one\nplaceholders: {a: x}\n---\n## user\nuses {{b}}\n")
    with pytest.raises(FMPromptError, match="not declared: b"):
        register_prompt_file(bad)


def test_spec_parsing(monkeypatch):
    assert parse_spec("openai:gpt-4o-mini").arg == "gpt-4o-mini"
    assert parse_spec("replay:/x/c.jsonl").backend == "replay"
    monkeypatch.setenv("DEXFORGE_LLM", "anthropic:claude-x")
    assert str(parse_spec(None)) == "anthropic:claude-x"
    for bad, msg in (("gpt4", "unknown model backend"), ("openai", "needs a model"), ("replay:", "cassette")):
        with pytest.raises(FMConfigError, match=msg):
            parse_spec(bad)


def test_heuristic_ping_is_deterministic():
    a = get_client("heuristic").ask("ping", {"nonce": "q1"})
    b = get_client("heuristic").ask("ping", {"nonce": "q1"})
    assert a.text == b.text == "pong q1" and a.request_hash == b.request_hash and a.backend == "heuristic"


def test_no_responder_is_a_clear_error(tmp_path):
    p = tmp_path / "orphan_prompt_xyz.md"
    p.write_text("---\nid: orphan_prompt_xyz\n---\n## user\nhello\n")
    if "orphan_prompt_xyz" not in PROMPTS:
        register_prompt_file(p)
    with pytest.raises(NoResponderError, match="orphan_prompt_xyz.*register_responder"):
        get_client("heuristic").ask("orphan_prompt_xyz")


def test_responder_module_skipping_is_exact():
    missing_self = ModuleNotFoundError("x", name="dexforge.tasks.responders")
    missing_pkg = ModuleNotFoundError("x", name="dexforge.tasks")
    missing_dep = ModuleNotFoundError("x", name="scipy.special")
    assert _is_missing_module(missing_self, "dexforge.tasks.responders")
    assert _is_missing_module(missing_pkg, "dexforge.tasks.responders")
    assert not _is_missing_module(missing_dep, "dexforge.tasks.responders")
    assert "dexforge.fm.builtin_responders" in load_responders()


def test_responder_modules_are_discovered_and_all_exist():
    import importlib.util

    from dexforge.fm.responders import discover_responder_modules

    mods = discover_responder_modules()
    assert mods[0] == "dexforge.fm.builtin_responders" and "dexforge.tasks.responders" in mods
    assert all(importlib.util.find_spec(m) is not None for m in mods)  # no module named that does not exist
    assert set(mods) <= set(load_responders())


def test_replay_miss_names_prompt_and_hash(tmp_path):
    cassette = tmp_path / "c.jsonl"
    get_client("heuristic", record=cassette).ask("ping", {"nonce": "a"})
    rep = get_client(f"replay:{cassette}")
    assert rep.ask("ping", {"nonce": "a"}).text == "pong a"
    with pytest.raises(ReplayMissError, match="prompt 'ping'.*request [0-9a-f]{16}") as ei:
        rep.ask("ping", {"nonce": "b"})
    assert ei.value.prompt_id == "ping" and len(ei.value.request_hash) == 64
    with pytest.raises(FMConfigError, match="not found"):
        get_client(f"replay:{tmp_path / 'none.jsonl'}")


def test_transcript_records_errors_too(tmp_path):
    c = get_client("heuristic", transcript=tmp_path)
    c.ask("ping", {"nonce": "t"})
    with pytest.raises(FMPromptError):
        c.ask("ping", {})
    rows = [json.loads(x) for x in (tmp_path / "transcript.jsonl").read_text().splitlines()]
    assert len(rows) == 1  # rendering errors happen before an exchange exists
    assert rows[0]["reply"] == "pong t" and rows[0]["cached"] is False and rows[0]["usage"]["completion_tokens"] > 0


def test_heuristic_cache_opt_in(tmp_path):
    c = get_client("heuristic", cache_heuristic=True, cache_dir=tmp_path)
    assert not c.ask("ping", {"nonce": "z"}).cached
    assert c.ask("ping", {"nonce": "z"}).cached
    assert (tmp_path / "fm.sqlite").is_file()


def test_backoff_delays_are_bounded_and_jittered():
    p = RetryPolicy(base_delay_s=0.5, max_delay_s=4.0)
    ds = [p.delay(i) for i in range(8) for _ in range(20)]
    assert all(0 <= d <= 4.0 for d in ds) and len(set(ds)) > 100
    assert p.delay(0, retry_after=100.0) == 4.0


def test_llm_check_cli_json():
    from dexforge.cli import app

    r = CliRunner().invoke(app, ["llm", "check", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["backend"] == "heuristic" and out["ok"] and out["latency_s"] >= 0 and out["reply"].startswith("pong")
    r = CliRunner().invoke(app, ["llm", "prompts", "--json"])
    assert r.exit_code == 0 and {x["id"] for x in json.loads(r.stdout)} >= PAPER_IDS
