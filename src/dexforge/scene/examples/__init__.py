"""Packaged example scenes."""

from pathlib import Path

EXAMPLES_DIR = Path(__file__).parent


def demo_scene_path() -> Path:
    """The demo scene: franka_leap and five everyday objects on the table."""
    return EXAMPLES_DIR / "demo.yaml"
