"""Headless pictures of a run's frames: PNG images and an MP4 (layer 4; imports matplotlib
and imageio only when called)."""

from .frames import render_run

__all__ = ["render_run"]
