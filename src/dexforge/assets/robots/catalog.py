"""Imports every module that registers robots. Add new modules here."""

from dexforge.assets.robots import adroit, franka, leap, shadow, ur10e  # noqa: F401
