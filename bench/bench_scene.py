"""Scene build and multi-view render timings (issue: foundation bars).

Bars: ``franka_leap`` + 5 objects builds in < 2 s and renders 3 views at 320x240 in < 0.5 s.
Prints one JSON object. Run: ``python bench/bench_scene.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scene", default=None, help="scene YAML (default: the packaged demo scene)")
    args = ap.parse_args()

    from dexforge.render import RenderSettings, SceneRenderer
    from dexforge.scene import load_scene
    from dexforge.scene.builder import build_scene
    from dexforge.scene.examples import demo_scene_path

    cfg = load_scene(args.scene or demo_scene_path())
    build_s = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        built = build_scene(cfg)
        build_s.append(time.perf_counter() - t0)
    data = built.make_data()
    t0 = time.perf_counter()
    renderer = SceneRenderer(built.model, RenderSettings(320, 240))
    context_s = time.perf_counter() - t0
    render_s = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for cam in built.cameras:
            renderer.rgb(data, cam)
        render_s.append(time.perf_counter() - t0)
    renderer.close()
    out = {
        "bench": "scene",
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "robot": cfg.robot.name,
        "num_objects": len(cfg.objects),
        "build_s_median": round(statistics.median(build_s), 4),
        "build_bar_s": 2.0,
        "render_3views_320x240_s_median": round(statistics.median(render_s), 4),
        "render_bar_s": 0.5,
        "gl_context_s": round(context_s, 4),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
    }
    out["pass"] = out["build_s_median"] < 2.0 and out["render_3views_320x240_s_median"] < 0.5
    print(json.dumps(out))


if __name__ == "__main__":
    main()
