"""Offscreen cameras over a compiled model.

Headless: ``MUJOCO_GL=egl`` (Mesa on CPU) is the default set by ``import dexforge``; ``MUJOCO_GL=osmesa``
works where Debian's libosmesa6 is installed. Batch renders use the fast settings (no shadows, no
reflections, no MSAA), which cost ~6x less on CPU.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from dexforge.errors import RenderError
from dexforge.utils.io import atomic_write_bytes


@dataclass(frozen=True)
class RenderSettings:
    """Image size and quality switches."""

    width: int = 320
    """Image width (px)."""
    height: int = 240
    """Image height (px)."""
    shadows: bool = False
    """Shadow maps (slow on CPU)."""
    reflections: bool = False
    """Mirror reflections (slow on CPU)."""
    msaa: bool = False
    """Multi-sample anti-aliasing (slow on CPU)."""

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise RenderError(f"width and height must be > 0, got {self.width}x{self.height}")


def _gl_hint() -> str:
    backend = os.environ.get("MUJOCO_GL", "<unset>")
    return (
        f"offscreen OpenGL failed with MUJOCO_GL={backend}. On a headless machine use MUJOCO_GL=egl "
        "(Mesa's libEGL, Debian package libegl1 + libgl1-mesa-dri) or MUJOCO_GL=osmesa "
        "(apt-get install libosmesa6), set before starting Python."
    )


class SceneRenderer:
    """Renders any camera of a model. Reuse one instance across frames: the GL context is the slow part."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings | None = None):
        self.model = model
        self.settings = settings or RenderSettings()
        s = self.settings
        if s.width > model.vis.global_.offwidth or s.height > model.vis.global_.offheight:
            raise RenderError(
                f"{s.width}x{s.height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
            )
        if not s.msaa:
            model.vis.quality.offsamples = 0
        try:
            self._renderer = mujoco.Renderer(model, height=s.height, width=s.width)
        except Exception as exc:  # the GL backends raise several types
            raise RenderError(f"{_gl_hint()} ({type(exc).__name__}: {exc})") from None
        self._opt = mujoco.MjvOption()

    def _camera_id(self, camera: str | int) -> int:
        if isinstance(camera, int):
            return camera
        cid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise RenderError(f"unknown camera '{camera}' (cameras: {', '.join(names) or 'none'})")
        return cid

    def _update(self, data: mujoco.MjData, camera: str | int) -> None:
        self._renderer.update_scene(data, camera=self._camera_id(camera), scene_option=self._opt)
        scn = self._renderer.scene
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.settings.shadows)
        scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.settings.reflections)

    def rgb(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """[H, W, 3] uint8."""
        self._renderer.disable_depth_rendering()
        self._renderer.disable_segmentation_rendering()
        self._update(data, camera)
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """[H, W] float32 metres from the camera plane."""
        self._renderer.enable_depth_rendering()
        try:
            self._update(data, camera)
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def segmentation(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """[H, W] int32 geom id per pixel, -1 for background."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update(data, camera)
            seg = self._renderer.render()  # [H, W, 2]: (object id, object type)
        finally:
            self._renderer.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        return np.where(is_geom & (ids >= 0), ids, -1)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def render_views(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    cameras: list[str],
    settings: RenderSettings | None = None,
    renderer: SceneRenderer | None = None,
) -> dict[str, np.ndarray]:
    """RGB images of several cameras: name -> [H, W, 3] uint8."""
    own = renderer is None
    r = renderer or SceneRenderer(model, settings)
    try:
        return {cam: r.rgb(data, cam) for cam in cameras}
    finally:
        if own:
            r.close()


def save_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Atomic PNG write."""
    import imageio.v3 as iio

    data = iio.imwrite("<bytes>", np.ascontiguousarray(image), extension=".png")
    return atomic_write_bytes(path, data)


def write_video(path: str | os.PathLike, frames: list[np.ndarray] | np.ndarray, fps: int = 20) -> Path:
    """Write frames [T, H, W, 3] as MP4 (ffmpeg from imageio-ffmpeg) or GIF, chosen by the suffix."""
    import imageio.v2 as iio2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [np.ascontiguousarray(f) for f in frames]
    if not frames:
        raise RenderError("no frames to write")
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    if path.suffix.lower() == ".gif":
        iio2.mimsave(tmp, frames, duration=1000 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        # even dimensions for yuv420p
        h, w = frames[0].shape[:2]
        frames = [f[: h - h % 2, : w - w % 2] for f in frames]
        with iio2.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=1) as w_:
            for f in frames:
                w_.append_data(f)
    else:
        raise RenderError(f"unsupported video format '{path.suffix}' (use .mp4 or .gif)")
    os.replace(tmp, path)
    return path
