"""``dexforge generate`` exits non-zero when a task fails (issue 11 item 6: "a run keeps its budget or stops
and says why"): a scene that stays kinematically infeasible is reported on the command line and by the exit
status, and a store proposal of eight steps is accepted (the old five-step limit rejected it and exited 0)."""

from __future__ import annotations

from typer.testing import CliRunner


def test_generate_exits_1_naming_a_kinematically_infeasible_task(tmp_path):
    from dexforge.cli import app

    # franka_leap, no refinement round: the drawer stays where the pull cannot end (test_families_poses)
    r = CliRunner().invoke(app, ["generate", "--out", str(tmp_path / "g"), "--instruction", "open the drawer",
                                 "--robot", "franka_leap", "--no-render", "--max-refine", "0"])
    assert r.exit_code == 1, r.output
    assert "kinematically infeasible" in r.output and "02_pull_drawer" in r.output and "1 of 1 task(s) failed" in r.output


def test_generate_store_in_the_drawer_writes_eight_stages_carrying_into_the_drawer(tmp_path):
    from dexforge.cli import app
    from dexforge.scene.io import load_scene

    r = CliRunner().invoke(app, ["generate", "--out", str(tmp_path / "s"), "--instruction",
                                 "store the rubik cube in the drawer", "--no-render", "--max-refine", "1"])
    assert r.exit_code == 0, r.output
    (task,) = (tmp_path / "s").glob("*/task.yaml")
    cfg = load_scene(task)
    assert len(cfg.stages) == 8
    move = next(s for s in cfg.stages if s.name.startswith("06_move"))
    assert move.target["object"] == "drawer" and move.target["inside"] == "drawer_slide"
    assert 0.0 < move.target["open_q"] <= 0.28
