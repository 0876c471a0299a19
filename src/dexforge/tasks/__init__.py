"""Generative simulation (GenDexHand stages 1-2): proposal, scene configuration, render-and-refine,
decomposition into stages, diversity. See docs/generation.md."""

from dexforge.tasks.checks import Check, SceneReport, run_checks
from dexforge.tasks.directives import Directive, apply_directives, parse_directive, parse_directives
from dexforge.tasks.errors import DirectiveError, TaskGenError

__all__ = [
    "Check", "Directive", "DirectiveError", "SceneReport", "TaskGenError", "apply_directives", "parse_directive",
    "parse_directives", "run_checks",
]
