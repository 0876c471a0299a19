"""Real-world reference sizes the critic compares scaled objects against.

Values are typical bounding-box extents (x, y, z) in metres. GenDexHand's scene-analysis prompt gives
the microwave (~0.6 x 0.5 x 0.3 m), apple (~0.08 m) and bowl (~0.15 x 0.06 m) references; the others
are everyday dimensions. Objects without an entry fall back to their library size at scale 1 (the
library stores real-world sizes), so every library object has a reference.
"""

from __future__ import annotations

REFERENCE_SIZES: dict[str, tuple[float, float, float]] = {
    "apple": (0.08, 0.08, 0.08),
    "orange": (0.075, 0.075, 0.075),
    "lemon": (0.085, 0.06, 0.06),
    "banana": (0.19, 0.04, 0.035),
    "egg": (0.06, 0.045, 0.045),
    "bowl": (0.15, 0.15, 0.06),
    "plate": (0.25, 0.25, 0.02),
    "cup": (0.08, 0.08, 0.1),
    "mug": (0.12, 0.085, 0.095),
    "bottle": (0.07, 0.07, 0.25),
    "water_bottle": (0.065, 0.065, 0.21),
    "can": (0.066, 0.066, 0.122),
    "jar": (0.09, 0.09, 0.1),
    "milk_carton": (0.07, 0.07, 0.2),
    "tennis_ball": (0.067, 0.067, 0.067),
    "rubik_cube": (0.057, 0.057, 0.057),
    "marker": (0.13, 0.02, 0.02),
    "pen": (0.14, 0.01, 0.01),
    "spoon": (0.17, 0.035, 0.01),
    "hammer": (0.3, 0.11, 0.03),
    "book": (0.23, 0.155, 0.03),
    "sponge": (0.11, 0.07, 0.035),
    "remote_control": (0.17, 0.05, 0.02),
    "microwave": (0.6, 0.5, 0.3),
    "laptop": (0.33, 0.23, 0.02),
}

SIZE_RATIO_RANGE = (0.6, 1.6)
"""Accepted (scaled size / reference size) ratio; outside it the critic asks for a rescale."""

SCALE_RANGE = (0.3, 2.0)
"""Scale factors the refinement prompt accepts (GenDexHand: 'within 0.3-2.0x')."""


def reference_size(asset_id: str, library_size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Reference extents for an asset id: the table above by basename, else the library size."""
    base = asset_id.rsplit("/", 1)[-1]
    return REFERENCE_SIZES.get(base, tuple(float(s) for s in library_size))  # type: ignore[return-value]


def size_ratio(extents, reference) -> float:
    """Scaled largest extent over the reference's largest extent (orientation-independent)."""
    return float(max(extents)) / max(float(max(reference)), 1e-9)
