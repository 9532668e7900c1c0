"""Writers for a run's output folder (layer 4: may import anything; nothing imports it).

- :mod:`rheosph.io.vtp`: VTK XML PolyData (``.vtp``) and ParaView ``.pvd`` collections
- :mod:`rheosph.io.writer`: :class:`FrameWriter` (frames + ``series.pvd`` + ``boundary.vtp``),
  :func:`write_config` (``config.json``)
- :mod:`rheosph.io.stats`: :class:`StatsWriter` (``stats.csv``)
- :mod:`rheosph.io.probes`: :class:`ProbeWriter` (``probes.csv``, the scene's ``[[probe]]``)

The writers are callbacks ``f(sim, stats)`` handed to ``Simulation.run`` by the CLI.
"""

from rheosph.io.probes import ProbeWriter, probes_from_scene
from rheosph.io.stats import StatsWriter
from rheosph.io.vtp import read_polydata, read_pvd, write_polydata, write_pvd
from rheosph.io.writer import FrameWriter, rheosph_version, write_config

__all__ = [
    "FrameWriter",
    "ProbeWriter",
    "StatsWriter",
    "read_polydata",
    "probes_from_scene",
    "read_pvd",
    "rheosph_version",
    "write_config",
    "write_polydata",
    "write_pvd",
]
