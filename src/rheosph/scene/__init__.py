"""Scenes: the TOML schema (``schema``), loading with overrides (``load``) and the
construction of the initial particles (``build``). Built-in scenes live in ``builtin/``.

Format reference: ``docs/scene-format.md``.
"""

from .build import InitialParticles, build_particles
from .load import load_scene, resolve_scene_path
from .schema import Scene

__all__ = ["Scene", "load_scene", "build_particles", "InitialParticles", "resolve_scene_path"]
