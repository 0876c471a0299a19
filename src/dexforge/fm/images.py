"""Image inputs for vision models: normalise arrays/paths to PNG bytes, hash them, save them."""

from __future__ import annotations

import base64
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexforge.fm.errors import FMConfigError

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class EncodedImage:
    """One image ready to send: PNG bytes plus a content hash."""

    png: bytes
    """PNG-encoded image."""
    sha256: str
    """Hex digest of the source pixels (arrays) or file bytes (paths); stable across PNG encoders."""

    def data_url(self) -> str:
        return "data:image/png;base64," + self.b64()

    def b64(self) -> str:
        return base64.b64encode(self.png).decode("ascii")


def _to_uint8_rgb(arr: Any):
    import numpy as np

    a = np.asarray(arr)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise FMConfigError(f"an image must be [H, W, 3] (or [H, W, 4] / [H, W]); got shape {tuple(a.shape)}")
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating) and a.size and float(np.nanmax(a)) <= 1.0:
            a = a * 255.0
        a = np.clip(np.nan_to_num(a), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(a)


def encode_png(arr: Any) -> bytes:
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", _to_uint8_rgb(arr), extension=".png")


def encode_image(img: Any) -> EncodedImage:
    """Array [H, W, 3] uint8 or a path to an image file -> :class:`EncodedImage`."""
    if isinstance(img, (str, os.PathLike)):
        path = Path(img)
        if not path.is_file():
            raise FMConfigError(f"image file not found: {path}")
        data = path.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        if data.startswith(_PNG_MAGIC):
            return EncodedImage(data, digest)
        import imageio.v3 as iio

        return EncodedImage(encode_png(iio.imread(data)), digest)
    if isinstance(img, (bytes, bytearray)):
        data = bytes(img)
        digest = hashlib.sha256(data).hexdigest()
        if not data.startswith(_PNG_MAGIC):
            import imageio.v3 as iio

            data = encode_png(iio.imread(data))
        return EncodedImage(data, digest)
    a = _to_uint8_rgb(img)
    h = hashlib.sha256(repr(a.shape).encode() + a.tobytes()).hexdigest()
    return EncodedImage(encode_png(a), h)


def encode_images(images: Any) -> list[EncodedImage]:
    return [encode_image(i) for i in (images or ())]
