"""`dexforge assets --json` contract: robots and objects from the live registries."""

import json
import subprocess
import sys

from dexforge.assets import OBJECTS, ROBOTS

KINDS = {"primitive", "everyday", "mesh", "articulated", "functional"}


def test_assets_json_lists_live_registries():
    r = subprocess.run([sys.executable, "-m", "dexforge.cli", "assets", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert [x["id"] for x in data["robots"]] == ROBOTS.names()
    assert [x["id"] for x in data["objects"]] == OBJECTS.names()
    for o in data["objects"]:
        assert o["kind"] in KINDS, o
        assert isinstance(o["category"], str) and o["category"]
        assert len(o["size"]) == 3 and all(s > 0 for s in o["size"])
        assert o["mass"] > 0
    for rb in data["robots"]:
        assert rb["dof"] == len(rb["joints"]) > 0
        assert "hand" in rb["joint_groups"]


def test_python_dash_m_dexforge_is_the_cli():
    r = subprocess.run([sys.executable, "-m", "dexforge", "assets", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert [x["id"] for x in json.loads(r.stdout)["robots"]] == ROBOTS.names()
