"""Figures from benchmark JSONs: the sampling-steps vs success trade-off (``steps_curve``).

    python -m dexforge.diffusion.plots steps OUT.png BENCH.json [BENCH.json ...]

Each BENCH.json is a ``dexforge diffuse bench door`` record (``bench.json``) or a ``bench/bench_diffusion.py``
record; its denoising step count is the ``steps`` of its plan settings (``PlanConfig.steps`` when unset)."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _se(p: float, n: int) -> float | None:
    """Binomial standard error of a success rate over ``n`` episodes (None without episodes)."""
    return (p * (1 - p) / n) ** 0.5 if n > 0 else None


def steps_points(records: list[dict], method: str = "ours") -> list[dict]:
    """One point per record that evaluated ``method``, sorted by denoising steps: ``steps``, ``unseen_avg``,
    ``avg`` (six goals), their binomial standard errors ``unseen_se`` / ``avg_se`` over the record's
    episodes, ``episodes``, ``control_hz``, ``scheduler``. Raises ``ValueError`` when two records share a step
    count or disagree on the scheduler (the curve would mix samplers)."""
    from dexforge.diffusion.door_bench import TRAIN_TASK
    from dexforge.diffusion.planner import PlanConfig

    pts = []
    for r in records:
        if method not in r.get("unseen_avg", {}):
            continue
        cfg = r.get("config", {})
        plan = dict(r.get("plan") or cfg.get("plan") or {})
        if method == "ours":
            plan.update(r.get("ours_plan") or cfg.get("ours_plan") or {})
        n = {"unseen": 0, "all": 0}
        for c in r.get("cells", []):
            if c["method"] == method:
                n["all"] += int(c["episodes"])
                n["unseen"] += int(c["episodes"]) if c["task"] != TRAIN_TASK else 0
        pts.append({"steps": int(plan.get("steps", PlanConfig.steps)), "episodes": n["all"],
                    "unseen_se": _se(float(r["unseen_avg"][method]), n["unseen"]),
                    "avg_se": _se(float(r["avg"][method]), n["all"]),
                    "scheduler": plan.get("scheduler", PlanConfig.scheduler),
                    "unseen_avg": float(r["unseen_avg"][method]), "avg": float(r["avg"][method]),
                    "control_hz": float(r["control_hz"][method])})
    pts.sort(key=lambda p: p["steps"])
    ks = [p["steps"] for p in pts]
    if len(set(ks)) != len(ks):
        raise ValueError(f"two records with the same step count: {ks}")
    if len({p["scheduler"] for p in pts}) > 1:
        raise ValueError(f"records mix schedulers: {sorted({p['scheduler'] for p in pts})}")
    return pts


def steps_curve(records: list[dict], out: str | Path, method: str = "ours", title: str = "") -> list[dict]:
    """Write the success-vs-steps curve (unseen and six-goal average, %) with control Hz on a second axis
    to ``out`` (PNG); returns the plotted points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = steps_points(records, method)
    if not pts:
        raise ValueError(f"no record evaluates {method!r}")
    k = [p["steps"] for p in pts]
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    for key, sek, fmt, lab in (("unseen_avg", "unseen_se", "o-", "unseen avg (5 goals)"),
                               ("avg", "avg_se", "s--", "six-goal avg")):
        se = [100 * (p[sek] or 0.0) for p in pts]
        ax.errorbar(k, [100 * p[key] for p in pts], yerr=se, fmt=fmt, capsize=3, label=lab + " ± 1 s.e.")
    ax.set_xscale("log", base=2)
    ax.set_xticks(k, [str(x) for x in k])
    ax.set_xlabel(f"{pts[0]['scheduler']} denoising steps")
    ax.set_ylabel("success %")
    ax.set_ylim(0, 100)
    ax2 = ax.twinx()
    ax2.plot(k, [p["control_hz"] for p in pts], "^:", color="tab:red", label="control Hz")
    ax2.set_ylabel("control Hz", color="tab:red")
    ax2.set_ylim(0, 1.15 * max(p["control_hz"] for p in pts))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.set_title(title or f"{method}: sampling steps vs success (door)", fontsize=10)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return pts


def main(argv: list[str]) -> int:
    if len(argv) < 3 or argv[0] != "steps":
        print(__doc__)
        return 2
    recs = [json.loads(Path(p).read_text()) for p in argv[2:]]
    for p in steps_curve(recs, argv[1]):
        print(json.dumps(p))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
