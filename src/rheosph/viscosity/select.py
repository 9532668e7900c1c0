"""Which viscosity solver a scene gets: ``viscosity.method`` with its "auto" rule, and the
viscosity the fluid starts with."""

import numpy as np

from .explicit import ExplicitViscosity, viscous_dt_limit
from .implicit import ImplicitViscosity


def zero_shear_viscosity(material) -> float:
    """Dynamic viscosity [Pa s] of the ``[material]`` table ``material`` at rest (shear rate 0):
    its model's mu(0) times the unit factor (rho0 for a kinematic model). The particles
    start with it, and the "auto" rule and the explicit step limit are taken at it. A
    Newtonian fluid (no rheology model) takes its viscosity as it is, not from the model's
    kernel: the "auto" rule runs before ``rheosph.warmup``'s processes compile the kernels
    on a fresh install, so a kernel called here would compile serially ahead of them."""
    if material.rheology is None:
        return material.dynamic_factor() * float(material.viscosity)
    return material.dynamic_factor() * float(material.viscosity_model().viscosity(np.zeros(1))[0])


def from_config(cfg, material, spacing, h, kernel, dt, implicit=True):
    """The viscosity solver of a ``[viscosity]`` table ``cfg`` (``rheosph.scene.schema.
    ViscosityConfig``) for the ``[material]`` table ``material``, on a lattice of ``spacing``
    [m] with support ``h`` [m] and kernel id ``kernel``: an ``ImplicitViscosity`` or an
    ``ExplicitViscosity`` (``.from_config`` of each).

    ``cfg.method = "auto"`` gives the implicit solve for a rheology model, and for a
    Newtonian fluid whose explicit step limit (``viscous_dt_limit`` at the
    ``zero_shear_viscosity``) is below ``dt`` [s], the step the scene wants (a viscous
    Newtonian fluid); the explicit step otherwise (water). ``implicit=False`` (the explicit
    baseline, ``solver = "explicit"``): the explicit step whatever the method.
    """
    solve = solves_implicitly(cfg, material, h, dt, implicit)
    return (ImplicitViscosity if solve else ExplicitViscosity).from_config(cfg, material, spacing, h, kernel)


def solves_implicitly(cfg, material, h, dt, implicit=True) -> bool:
    """Whether ``from_config`` gives the implicit solve (the same arguments)."""
    if not implicit or cfg.method != "auto":
        return implicit and cfg.method == "implicit"
    # a rheology model goes implicit whatever its mu(0), which is then not evaluated (that
    # compiles the model's kernel: see ``zero_shear_viscosity``)
    return material.rheology is not None or \
        viscous_dt_limit(h, float(material.density), zero_shear_viscosity(material)) < dt
