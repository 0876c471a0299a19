"""The README's first main job (`dexforge demo`) writes the run-directory contract."""

import json

import imageio.v3 as iio

from dexforge.cli.demo import run_demo


def test_demo_writes_views_video_report(tmp_path):
    res = run_demo(tmp_path / "run", width=160, height=120, seconds=0.5)
    run = tmp_path / "run"
    for name in ("config.yaml", "transcript.jsonl", "metrics.json", "report.html", "task.yaml"):
        assert (run / name).is_file(), name
    views = sorted(p.name for p in (run / "renders").glob("*.png"))
    assert views == ["left_overhead.png", "right_overhead.png", "top_down.png"]
    assert iio.imread(run / "renders" / "top_down.png").std() > 5
    assert (run / "renders" / "demo.mp4").stat().st_size > 1000
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["finite_state"] is True and metrics["objects"] == 5
    html = (run / "report.html").read_text()
    assert "renders/top_down.png" in html and "renders/demo.mp4" in html
    assert res["nq"] > 0
