"""Name -> model registry and construction from a configuration dictionary."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rheosph.rheology.base import Rheology, RheologyConfigError
from rheosph.rheology.carreau_yasuda import CarreauYasuda
from rheosph.rheology.cross import Cross
from rheosph.rheology.newtonian import Newtonian
from rheosph.rheology.power_law import PowerLaw
from rheosph.rheology.yield_stress import Bingham, Casson, HerschelBulkley

__all__ = ["MODELS", "from_config"]

#: registry key (``Rheology.name``) -> model class
MODELS: dict[str, type[Rheology]] = {
    cls.name: cls
    for cls in (Newtonian, CarreauYasuda, PowerLaw, Cross, Bingham, HerschelBulkley, Casson)
}


def from_config(config: Mapping[str, Any]) -> Rheology:
    """Build a model from ``{"model": name, param: value, ...}`` (the form of ``to_dict``).

    Parameters
    ----------
    config : Mapping
        ``"model"`` is a key of :data:`MODELS`; the other keys are that model's
        parameters. Parameters with a default (``gd_min``) may be left out.

    Returns
    -------
    Rheology
        The model.

    Raises
    ------
    RheologyConfigError
        (a ValueError) for an unknown model, an unknown or missing parameter, or a value
        out of range; the message names the key and what is allowed, and the ``param``
        and ``allowed`` attributes carry them.

    Examples
    --------
    >>> from_config({"model": "newtonian", "mu": 0.2})
    Newtonian(mu=0.2)
    """
    if not isinstance(config, Mapping):
        raise RheologyConfigError(
            f"rheology config must be a mapping, got {type(config).__name__}", "model", "a mapping"
        )
    names = ", ".join(MODELS)
    if "model" not in config:
        raise RheologyConfigError(
            f"rheology config lacks 'model'; allowed: {names}", "model", names
        )
    name = config["model"]
    cls = MODELS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise RheologyConfigError(
            f"unknown rheology model 'model' = {name!r}; allowed: {names}", "model", names
        )
    specs = cls.parameters()
    kwargs = {k: v for k, v in config.items() if k != "model"}
    for key in kwargs:
        if key not in specs:
            allowed = ", ".join(specs)
            raise RheologyConfigError(
                f"{name}: unknown parameter {key!r}; allowed parameters: {allowed}", key, allowed
            )
    for key in cls.required():
        if key not in kwargs:
            allowed = specs[key].allowed()
            raise RheologyConfigError(
                f"{name}: missing parameter '{key}' ({specs[key].doc}); "
                f"allowed: {allowed} [{specs[key].unit}]",
                key,
                allowed,
            )
    return cls(**kwargs)
