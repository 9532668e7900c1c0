"""rheosph: implicit SPH for non-Newtonian fluids (Zhang, Ban, Wang, Liu, Symmetry 2017).

The public API is ``Simulation``, ``load_scene`` and the error types. They are
imported lazily so that ``import rheosph.sph`` (or kernels, neighbors, ...) does
not pull in pydantic or the scene layer.
"""

__version__ = "0.1.0"

from .errors import RheosphError, SceneError, SimulationError

_LAZY = {"Simulation": ("simulation", "Simulation"), "load_scene": ("scene", "load_scene")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{mod}", __name__), attr)
    raise AttributeError(f"module 'rheosph' has no attribute {name!r}")


__all__ = ["Simulation", "load_scene", "RheosphError", "SceneError", "SimulationError", "__version__"]
