"""The image the model sees: an RGB render with keypoint indices 1..K and a coordinate-axes marker.

Each keypoint is drawn as a filled dot with its index in a white box beside it; the axes marker at the
bottom right has a vertical arrow labelled ``+x`` (forward, drawn upward) and a horizontal arrow to the left
labelled ``+y``, as IKER's prompt describes. Drawing uses Pillow (a core dependency).
"""

from __future__ import annotations

import numpy as np

from dexforge.keypoints.camera import project

PALETTE = [(230, 57, 70), (29, 53, 87), (42, 157, 143), (244, 162, 97), (131, 56, 236), (255, 190, 11),
           (58, 134, 255), (0, 0, 0)]
"""Dot colours, one per object (cycled)."""


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # pragma: no cover - Pillow < 10.1
        return ImageFont.load_default()


def draw_axes(draw, width: int, height: int, length: int = 34, margin: int = 14) -> None:
    """Coordinate marker at the bottom right: +x up, +y left."""
    ox, oy = width - margin - 8, height - margin - 6
    col = (255, 255, 255)
    draw.line([(ox, oy), (ox, oy - length)], fill=col, width=3)
    draw.polygon([(ox - 5, oy - length + 6), (ox + 5, oy - length + 6), (ox, oy - length - 3)], fill=col)
    draw.line([(ox, oy), (ox - length, oy)], fill=col, width=3)
    draw.polygon([(ox - length + 6, oy - 5), (ox - length + 6, oy + 5), (ox - length - 3, oy)], fill=col)
    f = _font(12)
    draw.text((ox - 10, oy - length - 18), "+x", fill=col, font=f)
    draw.text((ox - length - 22, oy - 8), "+y", fill=col, font=f)


def overlay_keypoints(rgb: np.ndarray, uv: np.ndarray, ids, owners=None, labels=None) -> np.ndarray:
    """``rgb`` [H, W, 3] uint8 with dots at pixel positions ``uv`` [K, 2] labelled by ``ids`` (or
    ``labels``); one colour per distinct owner. Returns a new [H, W, 3] uint8 image."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.ascontiguousarray(rgb))
    d = ImageDraw.Draw(img)
    h, w = rgb.shape[:2]
    f = _font(max(10, h // 40))
    colours = {o: PALETTE[i % len(PALETTE)] for i, o in enumerate(dict.fromkeys(owners or ids))}
    for n, (u, v) in enumerate(np.asarray(uv, dtype=float)):
        col = colours[(owners or ids)[n]]
        d.ellipse([u - 4, v - 4, u + 4, v + 4], fill=col, outline=(255, 255, 255))
        text = str((labels or ids)[n])
        x0, y0 = u + 5, v - 7
        box = d.textbbox((x0, y0), text, font=f)
        d.rectangle([box[0] - 1, box[1] - 1, box[2] + 1, box[3] + 1], fill=(255, 255, 255))
        d.text((x0, y0), text, fill=col, font=f)
    draw_axes(d, w, h)
    return np.asarray(img)


def ghost_robot(built, alpha: float = 0.12):
    """A copy of ``built.model`` whose robot geoms are drawn translucent (so the arm does not hide the
    keypoints from the overlay camera); physics is not affected (render-only copy)."""
    import copy

    m = copy.copy(built.model)
    g = np.asarray(built.robot.geom_ids, dtype=np.int64)
    m.geom_matid[g] = -1
    m.geom_rgba[g] = np.array([0.85, 0.85, 0.9, alpha])
    return m


def render_overlay(renderer, built, data, camera: str, points: np.ndarray, ids, owners=None,
                   labels=None) -> np.ndarray:
    """Render ``camera`` of ``data`` with ``renderer`` (a :class:`~dexforge.render.offscreen.SceneRenderer`)
    and overlay the world ``points`` [K, 3]. Returns [H, W, 3] uint8."""
    s = renderer.settings
    rgb = renderer.rgb(data, camera)
    uv, _ = project(built.model, data, camera, points, s.width, s.height)
    return overlay_keypoints(rgb, uv, list(ids), owners, labels)
