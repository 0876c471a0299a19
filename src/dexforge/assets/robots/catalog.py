"""Imports every module that registers robots. Add new modules here."""
