"""dexforge: offline-first foundation-model-guided dexterous manipulation in MuJoCo."""

import os as _os

# Offscreen rendering must pick its GL backend before mujoco is imported anywhere.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
