"""Family bench (issue 11 item 3): ``dexforge run`` on one held-out instruction per task family x robot.

    python bench/bench_families.py [--families lift,open] [--robots ur10e_shadow,franka_leap]
                                   [--out runs/families] [--timeout 1500] [--json bench/families.json]
                                   [--docs docs/actions.md] [--marker families-bench]
                                   [--run-arg=--timesteps=8000 ...] [--redo]

Every (family, robot) runs ``dexforge run "<instruction>" --robot R --out OUT/<family>__<robot> --json`` in a
subprocess at ``nice -n 5`` with a wall-clock ``--timeout`` and ``--resume`` (a timed-out row re-run with
``--redo`` continues where it stopped), one at a time, on the run's default budget unless ``--run-arg`` says
otherwise (the row's ``budget`` column says which). The instructions are held out: none is one of the three reference tasks (open
the cabinet door, pick up the bottle, apple in the bowl). Each row records the success rate on the run's
held-out randomized evaluation worlds, the env steps (training + evaluation), the wall time, the load
average before and after, whether the generated ``task.yaml`` names the instruction's object, and the error
when the run stopped. Rows already in ``--json`` are kept (the bench resumes; ``--redo`` re-runs them). The
markdown table goes between the ``families-bench`` markers of ``--docs``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

FAMILIES: dict[str, tuple[str, str]] = {
    # family: (held-out instruction, the object word task.yaml must name)
    "lift": ("pick up the lemon", "lemon"),
    "put_in_on": ("put the lemon into the bowl", "lemon"),  # the orange is not grasped: docs/actions.md
    "stack": ("stack the block on the book", "block"),
    "open": ("open the drawer", "drawer"),
    "close": ("close the drawer", "drawer"),  # the laptop lid closes toward the robot: see docs/actions.md
    "store": ("store the rubik cube in the drawer", "rubik_cube"),
    "press": ("press the button on the air duster", "air_duster"),
    "rotate": ("rotate the block in hand", "block"),
    "pour": ("pour the water bottle into the cup", "water_bottle"),
    "push": ("push the block to the plate", "block"),  # the toy car: see docs/actions.md
}
ROBOTS = ("ur10e_shadow", "franka_leap")


def _load() -> str:
    return " ".join(f"{v}" for v in os.getloadavg())


def _names_object(run_dir: Path, word: str) -> bool | None:
    tasks = sorted((run_dir / "tasks").glob("*/task.yaml"))
    if not tasks:
        return None
    import yaml

    cfg = yaml.safe_load(tasks[0].read_text(encoding="utf-8"))
    return any(word in str(o.get("name", "")) or word in str(o.get("asset", "")) for o in cfg.get("objects", []))


def rl_share(run_dir: Path) -> list[dict]:
    """Per RL stage of the run: the pool success of the prior alone and after PPO, on the same start worlds
    (``stage.json``, what ``metrics.json`` ``train.stages`` holds)."""
    rows = []
    for sj in sorted(run_dir.glob("tasks/*/policy/*/*/stage.json")):
        st = json.loads(sj.read_text())
        if st.get("method") == "RL":
            rows.append({"stage": st["stage"], "prior": st.get("prior_success_rate"),
                         "ppo": st.get("pool_success_rate"), "worlds": st.get("pool_episodes")})
    return rows


def _share_text(rows: list[dict] | None) -> str:
    if not rows:
        return "-"
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    return "; ".join(f"{r['stage']} {fmt(r['prior'])} → {fmt(r['ppo'])}" for r in rows)


def run_one(family: str, robot: str, out: Path, timeout: float, run_args: list[str]) -> dict:
    instruction, word = FAMILIES[family]
    run_dir = out / f"{family}__{robot}"
    cmd = ["nice", "-n", "5", sys.executable, "-m", "dexforge.cli", "run", instruction, "--robot", robot,
           "--out", str(run_dir), "--json", "--resume", *run_args]  # a timed-out row continues on --redo
    row = {"family": family, "robot": robot, "instruction": instruction, "budget": " ".join(run_args) or "default",
           "load_before": _load()}
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, "MUJOCO_GL": "egl"})
        rc, stdout, stderr = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        rc, stdout, stderr = None, exc.stdout or "", (exc.stderr or b"")
        stdout = stdout.decode() if isinstance(stdout, bytes) else stdout
        stderr = stderr.decode() if isinstance(stderr, bytes) else stderr
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    row["load_after"] = _load()
    row["task_names_object"] = _names_object(run_dir, word)
    row["rl_share"] = rl_share(run_dir)
    res = None
    if rc == 0:
        try:
            res = json.loads(stdout[stdout.index("{"):])
        except ValueError:
            res = None
    if res is not None:
        ev = res.get("eval", {})
        row["success_rate"] = ev.get("success_rate")
        row["episodes"] = ev.get("episodes")
        row["env_steps"] = int(res.get("train", {}).get("train_env_steps", 0)) + int(ev.get("env_steps", 0))
        row["error"] = None
    else:
        row["success_rate"] = None
        row["env_steps"] = None
        tail = [ln for ln in stderr.strip().splitlines() if ln.strip()][-3:]
        row["error"] = f"timeout after {timeout:.0f} s" if rc is None else (" | ".join(tail)[-400:] or f"rc {rc}")
    return row


def table(rows: list[dict]) -> str:
    head = ("| family | instruction | robot | budget | success | env steps | wall | load before (1/5/15 min) | "
            "task.yaml names the object | RL stages: prior alone → after PPO (same worlds) | stopped |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        sr = "-" if r.get("success_rate") is None else f"{r['success_rate']:.2f} ({r.get('episodes', '?')} worlds)"
        steps = "-" if r.get("env_steps") is None else f"{r['env_steps']:,}"
        wall = f"{r['wall_s'] / 60:.1f} min"
        err = (r.get("error") or "").replace("|", "/")[:160]
        load = " / ".join(f"{float(v):.1f}" for v in str(r["load_before"]).split())
        lines.append(f"| {r['family']} | {r['instruction']} | {r['robot']} | {r.get('budget', 'default')} | {sr} | "
                     f"{steps} | {wall} | {load} | {r.get('task_names_object')} | {_share_text(r.get('rl_share'))} | "
                     f"{err} |")
    return head + "\n".join(lines) + "\n"


def write_docs(path: Path, rows: list[dict], marker: str) -> None:
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    text = path.read_text(encoding="utf-8")
    if begin not in text or end not in text:
        return
    i, j = text.index(begin) + len(begin), text.index(end)
    new = text[:i] + "\n" + table(rows) + text[j:]
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(new, encoding="utf-8")
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--out", type=Path, default=Path("runs/families"))
    ap.add_argument("--timeout", type=float, default=1500.0, help="Wall-clock seconds per run.")
    ap.add_argument("--json", type=Path, default=Path("bench/families.json"))
    ap.add_argument("--docs", type=Path, default=Path("docs/actions.md"))
    ap.add_argument("--marker", default="families-bench", help="The table goes between <!-- MARKER:begin/end -->.")
    ap.add_argument("--redo", action="store_true", help="Re-run rows already in --json.")
    ap.add_argument("--run-arg", action="append", default=[], help="Extra argument for `dexforge run` (repeat).")
    a = ap.parse_args(argv)
    fams = [f for f in a.families.split(",") if f]
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        ap.error(f"unknown families {bad}; known: {', '.join(FAMILIES)}")
    prev = json.loads(a.json.read_text()) if a.json.is_file() else {"rows": []}
    rows = {(r["family"], r["robot"]): r for r in prev.get("rows", [])}
    for (fam, robot), r in rows.items():  # rows written before the column existed
        if "rl_share" not in r and (a.out / f"{fam}__{robot}").is_dir():
            r["rl_share"] = rl_share(a.out / f"{fam}__{robot}")
    for fam in fams:
        for robot in [r for r in a.robots.split(",") if r]:
            if (fam, robot) in rows and not a.redo:
                continue
            print(f"[bench_families] {fam} x {robot}: {FAMILIES[fam][0]!r} (load {_load()})", file=sys.stderr, flush=True)
            row = run_one(fam, robot, a.out, a.timeout, a.run_arg)
            rows[(fam, robot)] = row
            print(f"[bench_families] -> success {row['success_rate']} in {row['wall_s']} s; {row['error'] or ''}",
                  file=sys.stderr, flush=True)
            ordered = [rows[k] for k in sorted(rows, key=lambda k: (list(FAMILIES).index(k[0]), k[1]))]
            doc = {"machine": f"{os.uname().machine}, {os.cpu_count()} CPUs", "run_args": a.run_arg, "rows": ordered}
            a.json.parent.mkdir(parents=True, exist_ok=True)
            tmp = a.json.with_name(f".{a.json.name}.tmp")
            tmp.write_text(json.dumps(doc, indent=2) + "\n")
            os.replace(tmp, a.json)
            write_docs(a.docs, ordered, a.marker)
    ordered = [rows[k] for k in sorted(rows, key=lambda k: (list(FAMILIES).index(k[0]), k[1]))]
    print(json.dumps({"rows": ordered}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
