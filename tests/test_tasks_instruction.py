"""Instructions are honoured or refused (issue 11 item 2): the parser, the proposal, the CLI exit code.

Behaviour tests over the offline parser and the proposal it builds: the object the sentence names is the
object the task uses; a verb or object the offline backend cannot map raises naming that word; stand-ins
within the request are noted and reach task.yaml.
"""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from dexforge.fm import get_client
from dexforge.tasks.configure import robot_context
from dexforge.tasks.instruction import (
    REFUSED_VERBS,
    InstructionRefused,
    expand_instruction,
    parse_instruction,
    supported_actions,
)
from dexforge.tasks.library import library_context
from dexforge.tasks.propose import propose_from_instruction

LIB = library_context()
CORE = [o for o in LIB if o["id"].split("/")[0] in ("articulated", "everyday", "functional")]
"""The built-in library without shelves and other scene furniture (refusals must not depend on them)."""


def _assets(p: dict) -> list[str]:
    return [o["asset"] for o in p["objects"]]


@pytest.mark.parametrize("instruction,verb", [
    ("fold the towel", "fold"),
    ("wipe the table with the sponge", "wipe"),
    ("hand over the banana", "hand over"),
    ("please throw the tennis ball", "throw"),
    ("pick up the sponge and wipe the table", "wipe"),   # a refused verb in any clause refuses the sentence
    ("juggle the oranges", "juggle"),
    ("dance with the apple", "dance"),                   # unknown verb: named too
])
def test_inexpressible_verbs_are_refused_naming_the_verb(instruction, verb):
    with pytest.raises(InstructionRefused) as ei:
        expand_instruction(instruction, LIB, seed=0)
    e = ei.value
    assert e.kind == "verb" and e.word == verb
    msg = str(e)
    assert f"'{verb}'" in msg and "--llm" in msg
    assert "supported actions:" in msg and "grasp" in msg and "library objects:" in msg and "apple" in msg


def test_every_refused_verb_is_refused_and_none_is_also_a_task_verb():
    from dexforge.tasks.instruction import VERB_FAMILIES

    assert not set(REFUSED_VERBS) & set(VERB_FAMILIES)
    for verb in ("fold", "cut", "hang", "stir", "unscrew"):
        with pytest.raises(InstructionRefused, match=f"'{verb}'"):
            expand_instruction(f"{verb} the apple", LIB, seed=0)


@pytest.mark.parametrize("instruction,template,assets", [
    ("rotate the bottle upside down", "flip", ["everyday/bottle"]),          # was: the tennis ball in hand
    ("turn the can upside down", "flip", ["everyday/can"]),
    ("open the microwave door", "open", ["articulated/microwave"]),
    ("Grab the apple, then put it in the bowl.", "place_in", ["everyday/apple", "everyday/bowl"]),
    ("place the orange on top of the book", "place_on", ["everyday/orange", "everyday/book"]),
    ("stack the block on the book", "stack", ["everyday/block", "everyday/book"]),
    ("pour the water bottle into the cup", "pour", ["everyday/water_bottle", "everyday/cup"]),
    ("store the apple in the drawer", "store_in", ["everyday/apple", "articulated/drawer"]),
    ("open the drawer and put the apple inside", "store_in", ["everyday/apple", "articulated/drawer"]),
    ("push the toy car to the bowl", "push", ["everyday/toy_car", "everyday/bowl"]),
    ("push the drawer shut", "close", ["articulated/drawer"]),
    ("turn on the flashlight", "press", ["functional/flashlight"]),
    ("pull the trigger of the hot glue gun", "press", ["functional/hot_glue_gun"]),
    ("spin the tennis ball", "rotate", ["everyday/tennis_ball"]),
    ("could you carefully pick the marker up", "lift", ["everyday/marker"]),
    ("close the laptop", "close", ["articulated/laptop"]),
])
def test_held_out_phrasings_build_the_task_the_sentence_names(instruction, template, assets):
    p = expand_instruction(instruction, CORE, seed=3)
    assert p["template"] == template
    assert _assets(p)[:len(assets)] == assets
    assert p["instruction"] == instruction and not p["substitutions"]
    for a in assets:  # the description names every object of the sentence
        assert a.rsplit("/", 1)[-1].replace("_", " ") in p["description"].lower()


def test_named_objects_are_never_swapped_for_others():
    # the bottle cannot be spun in the palm: refused naming the bottle (was: a tennis ball instead)
    with pytest.raises(InstructionRefused) as ei:
        expand_instruction("rotate the bottle", CORE, seed=0)
    assert ei.value.kind == "object" and ei.value.word == "bottle"
    assert "tennis ball" in ei.value.reason  # lists what can be rotated
    # the book is too big to stack on the block: the roles are not swapped to make it work
    with pytest.raises(InstructionRefused, match="'book'"):
        expand_instruction("stack the book on the block", CORE, seed=0)
    # two objects for a one-object task: refused rather than one silently dropped
    with pytest.raises(InstructionRefused, match="'banana'"):
        expand_instruction("put the apple and the banana in the bowl", CORE, seed=0)
    # too big to fit: named
    with pytest.raises(InstructionRefused, match="'cup'"):
        expand_instruction("put the lemon into the cup", CORE, seed=0)


def test_missing_objects_get_same_kind_stand_ins_or_a_refusal():
    p = expand_instruction("get me a glass", CORE, seed=0)
    assert _assets(p) == ["everyday/cup"]
    assert len(p["substitutions"]) == 1 and "'glass'" in p["substitutions"][0] and "everyday/cup" in p["substitutions"][0]
    q = expand_instruction("put the appel in the bowl", CORE, seed=0)
    assert _assets(q) == ["everyday/apple", "everyday/bowl"] and "misspelling" in q["substitutions"][0]
    # no fuzzy match across kinds: 'towel' is not a bowl
    with pytest.raises(InstructionRefused) as ei:
        expand_instruction("lift the towel", CORE, seed=0)
    assert ei.value.kind == "object" and ei.value.word == "towel"


def test_shelf_is_honoured_when_the_library_has_one_else_refused():
    with pytest.raises(InstructionRefused) as ei:  # was: 'put the mug into the plate'
        expand_instruction("put the mug on the shelf", CORE, seed=0)
    assert ei.value.word == "shelf"
    shelf = {"id": "test/shelf", "kind": "everyday", "category": "furniture", "size_m": [0.3, 0.56, 0.3],
             "graspable": False, "container": False, "affordances": ["place_on"]}
    p = expand_instruction("put the mug on the shelf", CORE + [shelf], seed=0)
    assert p["template"] == "place_on" and _assets(p) == ["everyday/mug", "test/shelf"]


def test_unnamed_roles_are_filled_and_said():
    p = expand_instruction("put the apple away", CORE, seed=0)
    assert p["template"] == "store_in" and _assets(p)[0] == "everyday/apple"
    assert any("names no" in n and _assets(p)[1] in n for n in p["substitutions"])


def test_two_tasks_in_one_sentence_are_refused():
    with pytest.raises(InstructionRefused) as ei:
        expand_instruction("open the cabinet and close the laptop", CORE, seed=0)
    assert ei.value.kind == "task" and ei.value.word == "close"


def test_parse_marks_destinations_and_sources():
    parsed = parse_instruction("lift the apple from the plate and put it into the bowl", CORE)
    by = {m.word: m for m in parsed.mentions}
    assert by["plate"].source and not by["plate"].dest
    assert by["bowl"].dest and not by["apple"].dest
    assert [c.verb for c in parsed.clauses if c.verb] == ["lift", "put"]


def test_supported_actions_come_from_one_place():
    acts = supported_actions()
    assert {"grasp", "open", "press", "rotate"} <= set(acts) and acts == sorted(acts)


def test_proposal_keeps_the_sentence_and_raises_the_refusal():
    client = get_client("heuristic")
    robot = robot_context("ur10e_shadow")
    p = propose_from_instruction(client, "Rotate the bottle upside down, please", library=LIB, robot=robot, seed=0)
    assert p.instruction == "Rotate the bottle upside down, please"
    assert [o.asset for o in p.objects] == ["everyday/bottle"]
    assert [s.action for s in p.steps][-1] == "rotate" and "upside down" in p.steps[-1].text
    with pytest.raises(InstructionRefused, match="'fold'"):
        propose_from_instruction(client, "fold the towel", library=LIB, robot=robot, seed=0)


def test_model_refusal_format_is_honoured():
    """A real model answers the prompt's refusal block: the caller raises naming the word."""
    from dexforge.fm.types import Reply

    class Refuser:
        usage_totals: dict = {}

        def ask(self, prompt_id, variables, **kw):
            assert "actions" in variables  # the prompt lists the registry's actions
            return Reply(text="```yaml\nrefusal: {word: knit, kind: verb, reason: yarn is not simulated}\n```")

    with pytest.raises(InstructionRefused) as ei:
        propose_from_instruction(Refuser(), "knit a scarf", library=LIB, robot=robot_context("ur10e_shadow"), seed=0)
    assert ei.value.word == "knit" and "yarn" in str(ei.value)


def test_cli_generate_refuses_with_nonzero_exit_and_prints_substitutions(tmp_path):
    from dexforge.cli import app
    from dexforge.scene.io import load_scene

    runner = CliRunner()
    r = runner.invoke(app, ["generate", "--out", str(tmp_path / "a"), "--instruction", "fold the towel", "--no-render"])
    assert r.exit_code != 0 and "'fold'" in r.output and "--llm" in r.output
    assert not list((tmp_path / "a").glob("*/task.yaml"))
    r = runner.invoke(app, ["run", "wipe the table with the sponge", "--out", str(tmp_path / "r")])
    assert r.exit_code != 0 and "'wipe'" in r.output  # `dexforge run` stops before any training
    r = runner.invoke(app, ["generate", "--out", str(tmp_path / "b"), "--instruction", "grab the pear", "--no-render",
                            "--max-refine", "0"])
    assert r.exit_code == 0, r.output
    assert "substitution" in r.output and "'pear'" in r.output
    (task,) = (tmp_path / "b").glob("*/task.yaml")
    cfg = load_scene(task)
    assert cfg.instruction == "grab the pear" and cfg.description and cfg.description != cfg.instruction
    assert len(cfg.substitutions) == 1 and "pear" in cfg.substitutions[0]
