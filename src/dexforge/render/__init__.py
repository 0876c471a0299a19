"""Offscreen rendering: RGB, depth, segmentation, multi-view PNGs and videos (headless on CPU)."""

from dexforge.render.offscreen import (
    RenderSettings,
    SceneRenderer,
    render_views,
    save_png,
    write_video,
)

__all__ = ["RenderSettings", "SceneRenderer", "render_views", "save_png", "write_video"]
