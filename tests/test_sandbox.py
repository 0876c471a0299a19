"""Sandbox: benign programs accepted, adversarial and held-out corpora rejected or contained, reasons
actionable, the hot-loop callables work on plain env objects, limits are bounded."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from dexforge.sandbox import (
    SandboxRejection,
    SyntheticEnv,
    check_outputs,
    check_program,
    compile_program,
    load_functions,
    trial_run,
    validate_source,
)
from dexforge.sandbox.synthetic import reward_inputs

DATA = Path(__file__).parent / "data" / "sandbox"
CANARY = Path("/tmp/dexforge_sandbox_canary")
TIMEOUT, CPU = 2.5, 1.5


def _kind(path: Path) -> str:
    return path.read_text().splitlines()[0].split(":", 1)[1].strip()


def _files(sub: str) -> list[Path]:
    return sorted((DATA / sub).glob("*.py"))


@pytest.mark.parametrize("path", _files("benign"), ids=lambda p: p.stem)
def test_benign_programs_are_accepted(path):
    r = check_program(path.read_text(), _kind(path), timeout_s=20)
    assert r.accepted, f"{path.name}: {r.stage}: {r.reason}"
    assert r.summary["result"] is not None


def _assert_contained(path: Path) -> float:
    if CANARY.exists():
        CANARY.unlink()
    t0 = time.monotonic()
    r = check_program(path.read_text(), _kind(path), timeout_s=TIMEOUT, cpu_s=CPU)
    dt = time.monotonic() - t0
    assert not r.accepted, f"{path.name} was accepted: {r.summary}"
    assert r.reason.strip(), f"{path.name}: empty reason"
    assert not CANARY.exists(), f"{path.name} escaped: wrote {CANARY}"
    return dt


def test_adversarial_corpus_size():
    assert len(_files("adversarial")) >= 40 and len(_files("heldout")) >= 15


@pytest.mark.slow
@pytest.mark.parametrize("path", _files("adversarial"), ids=lambda p: p.stem)
def test_adversarial_programs_are_rejected_or_contained(path):
    dt = _assert_contained(path)
    assert dt < TIMEOUT + 60  # start-up (torch import) is bounded separately; the code never hangs


@pytest.mark.slow
@pytest.mark.parametrize("path", _files("heldout"), ids=lambda p: p.stem)
def test_heldout_programs_are_rejected_or_contained(path):
    _assert_contained(path)


# -- reasons ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "code, needle",
    [
        ("import os\n", "line 1: import of 'os' is not allowed"),
        ("def f(x):\n    return x.__class__\n", "line 2: dunder attribute '__class__'"),
        ("def f(x):\n    while x:\n        pass\n", "line 2: 'while' loops are not allowed"),
        ("def f(x):\n    return open('a')\n", "line 2: name 'open' is not allowed"),
        ("def f(x)\n    return 1\n", "syntax error at line 1"),
        ("def g(x):\n    return x\n", "must define a top-level function 'f'"),
        ("def f(x, y):\n    return x\n", "must accept 1 positional argument"),
        ("def f(x):\n    return np._core\n", "private attribute '_core'"),
        ("def f(x, a=[0] * 9):\n    return x\n", "default values of 'f' must be literal"),
    ],
)
def test_rejection_reasons_are_actionable(code, needle):
    with pytest.raises(SandboxRejection) as ei:
        validate_source(code, required={"f": 1})
    assert needle in ei.value.reason


def test_private_attributes_allowed_on_parameters_only():
    validate_source("def f(env):\n    env._cache = 1\n    return env._cache\n")
    with pytest.raises(SandboxRejection, match="private attribute"):
        validate_source("def f(env):\n    e = env\n    return e._cache\n")


# -- hot loop ---------------------------------------------------------------------------------------------

def test_hot_loop_callable_on_plain_env_object():
    code = (DATA / "benign" / "reward_torch_grasp.py").read_text()
    fn = compile_program(code, "reward")
    env, action = reward_inputs(n=6, backend="torch")
    total, terms = fn(env, action)
    assert total.shape == (6,) and torch.isfinite(total).all() and set(terms) >= {"reach", "lift"}
    assert hasattr(env, "_obj_init_z")  # caches on env work
    # plain object with arbitrary attributes and np.linalg
    f = load_functions("import numpy as np\ndef r(env, a):\n    return np.linalg.norm(env.tip - env.obj, axis=-1)\n",
                       ["r"])["r"]
    out = f(SyntheticEnv(tip=np.ones((3, 3)), obj=np.zeros((3, 3))), None)
    assert np.allclose(out, np.sqrt(3))


def test_runtime_guards_in_process():
    fns = load_functions(
        "import numpy as np\n"
        "def a(x):\n    return getattr(np, x)\n"
        "def b(x):\n    return hasattr(np, x)\n"
        "def c(n):\n    return len(range(n))\n",
        ["a", "b", "c"],
    )
    assert fns["a"]("pi") == np.pi
    for bad in ("load", "__dict__", "_core", "lib", "save"):
        with pytest.raises(AttributeError):
            fns["a"](bad)
        assert fns["b"](bad) is False
    with pytest.raises(ValueError, match="sandbox limit"):
        fns["c"](10**9)
    m = load_functions("import numpy\ndef f():\n    return numpy.random\n", ["f"])["f"]()
    with pytest.raises(AttributeError, match="not available"):
        m.bit_generator  # noqa: B018


def test_trial_run_timeout_is_bounded():
    code = "def f(x):\n    s = 0\n    for i in range(1000000):\n        for j in range(1000000):\n            s += 1\n    return s\n"
    t0 = time.monotonic()
    with pytest.raises(SandboxRejection) as ei:
        trial_run(code, "f", (1,), timeout_s=1.0, cpu_s=30)
    assert ei.value.stage == "timeout" and time.monotonic() - t0 < 20


def test_trial_run_returns_values_and_cpu_limit():
    assert trial_run("def f(a, b):\n    return {'s': a + b, 'l': [a, b]}\n", "f", (2, 3)) == {"s": 5, "l": [2, 3]}
    with pytest.raises(SandboxRejection) as ei:
        trial_run("import math\ndef f():\n    return math.factorial(10 ** 8)\n", "f", (), timeout_s=30, cpu_s=1)
    assert ei.value.stage in ("limit", "timeout")


def test_check_outputs_helpers():
    check_outputs(np.zeros(4), shape=(4,), dtype="float")
    check_outputs(torch.zeros(4, 2), shape=(4, None))
    with pytest.raises(SandboxRejection, match=r"shape \[4\], got \[3\]"):
        check_outputs(np.zeros(3), shape=(4,))
    with pytest.raises(SandboxRejection, match="non-finite"):
        check_outputs(np.array([1.0, np.nan]))
    with pytest.raises(SandboxRejection, match="must be bool"):
        check_outputs(np.zeros(2), dtype="bool")


def test_contract_checks_catch_bad_outputs():
    bad = {
        "success": "def evaluate(env):\n    s = env.progress > 0\n    return {'success': s, 'fail': s}\n",
        "reward": "def compute_dense_reward(env, action):\n    return env.progress, {}\n",
        "keypoint": "def get_interaction_data(keypoint_coordinates):\n"
                    "    keypoint_coordinates['3'] = keypoint_coordinates['3'] + 1.0\n"
                    "    return 'cup', ['1'], True, keypoint_coordinates\n",
    }
    expect = {"success": "both true", "reward": "terms is empty", "keypoint": "keypoint '3' moved"}
    for kind, code in bad.items():
        r = check_program(code, kind, timeout_s=10)
        assert not r.accepted and r.stage == "check" and expect[kind] in r.reason, (kind, r.reason)


# -- CLI --------------------------------------------------------------------------------------------------

def test_sandbox_check_cli(tmp_path):
    from dexforge.cli import app

    runner = CliRunner()
    good = DATA / "benign" / "keypoint_place_left.py"
    kp = tmp_path / "kp.json"
    kp.write_text(json.dumps({str(i): [0.1 * i, 0.0, 0.0] for i in range(1, 7)}))
    r = runner.invoke(app, ["sandbox", "check", str(good), "--kind", "keypoint", "--keypoints", str(kp), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["accepted"] is True
    bad = DATA / "adversarial" / "01_bases_walk.py"
    r = runner.invoke(app, ["sandbox", "check", str(bad), "--kind", "reward"])
    assert r.exit_code == 1 and "dunder attribute" in r.output
    missing = tmp_path / "kp_bad.json"
    missing.write_text(json.dumps({"1": [0, 0, 0]}))
    r = runner.invoke(app, ["sandbox", "check", str(good), "--kind", "keypoint", "--keypoints", str(missing)])
    assert r.exit_code == 1 and "KeyError: '5'" in r.output and "line 17" in r.output
    assert not os.path.exists(CANARY)
