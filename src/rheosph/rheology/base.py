"""Common machinery of the viscosity models: parameter checking, the numpy front-end, the
Numba signature that every model's device twin shares.

A model is a frozen dataclass whose fields are its parameters, in the order of its
``params`` array. Each field carries a :class:`Param` (unit, meaning, allowed range) in its
metadata, so checking, ``to_dict``, the error messages and the docs read from one place.

Every model has two module-level device functions with the signature

    mu(gamma_dot: float64, params: float64[::1]) -> float64
    dmu(gamma_dot: float64, params: float64[::1]) -> float64

(:data:`MU_SIGNATURE`). A kernel receives ``(mu_fn, params)`` as ordinary arguments, so
one viscous loop serves every model. Two ways to type ``mu_fn`` in a kernel:

* leave the kernel's signature lazy: Numba types ``mu_fn`` as that dispatcher, compiles
  and inlines one specialisation per model. Numba 0.68 does not reload such
  specialisations from the disk cache (the dispatcher type is keyed on the object;
  numba issue 9237): every new process compiles them again;
* declare ``mu_fn`` as :data:`MU_FUNCTION_TYPE` in an explicit signature: one compiled
  kernel serves every model through an indirect call, and it is cached. The call is not
  inlined (about 30 % slower in a loop that does nothing but evaluate ``mu``; negligible
  when ``mu`` is evaluated once per particle). A lazy kernel that receives the twin as a
  compile result behind Numba's wrapper-address protocol (``_compiled``) gets the same
  type, the same single cached kernel, and compiles at its first call instead of at
  import. The numpy front-end here uses that form: ``import rheosph`` then compiles
  nothing, and on a fresh install the kernel is compiled with the others by the processes
  of ``rheosph.warmup``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import njit, prange, types
from numba.core.types import CompileResultWAP  # Numba's wrapper-address protocol for a compile result

from rheosph._numba import DEVICE, PARALLEL

__all__ = [
    "MU_SIGNATURE",
    "MU_FUNCTION_TYPE",
    "Param",
    "Rheology",
    "RheologyConfigError",
    "param",
    "power",
]

#: signature shared by every ``mu``/``dmu`` device twin: (gamma_dot [1/s], params) -> value
MU_SIGNATURE = types.float64(types.float64, types.Array(types.float64, 1, "C"))
#: first-class function type of a twin, for explicit kernel signatures (cached, one compile)
MU_FUNCTION_TYPE = types.FunctionType(MU_SIGNATURE)

#: exponents up to this size that are whole or half numbers are evaluated without ``pow``
POWER_EXACT_MAX = 4.0


@njit(**DEVICE)
def power(x, e):
    """x ** e for x >= 0 (or NaN), the power of the models' device twins.

    Exponents that are whole or half numbers no larger than POWER_EXACT_MAX in size (the
    Table 3 fluid's alpha = 0.5 and (n - 1) / alpha = -3, a Carreau alpha = 2, a power law
    with n = 0.5) are products of x and of sqrt(x), within a few ulps of ``pow`` and a
    fraction of its cost (``pow`` does not vectorise and took most of the time of the
    per-particle viscosity on the paper's column); any other exponent goes to ``pow``.
    0 ** e is 0 for e > 0, 1 for e = 0 and inf for e < 0, as with ``pow``."""
    a = abs(e)
    whole = math.floor(a)
    half = a - whole
    if a > POWER_EXACT_MAX or (half != 0.0 and half != 0.5):
        return x ** e
    if e < 0.0:
        if x == 0.0:
            return math.inf
        x = 1.0 / x  # (1/x)^|e|: no overflow of x^|e| where x^e is still finite
    y = 1.0
    for _ in range(int(whole)):
        y *= x
    if half != 0.0:
        y *= math.sqrt(x)
    return y


@njit(**PARALLEL)
def _evaluate(fn, gamma_dot, params, out):
    """Apply a device twin element-wise: ``out[i] = fn(gamma_dot[i], params)``.

    Parameters
    ----------
    fn : MU_FUNCTION_TYPE
        A model's ``mu`` or ``dmu`` device function as ``_compiled`` gives it (the dispatcher
        itself would be typed as that dispatcher: a kernel per model, not cached).
    gamma_dot : float64[::1]
        Shear rates [1/s], >= 0.
    params : float64[::1]
        The model's parameter array.
    out : float64[::1]
        Output, same length as ``gamma_dot``.
    """
    for i in prange(gamma_dot.size):
        out[i] = fn(gamma_dot[i], params)


#: device twin -> its compiled form for ``_evaluate`` (``_compiled``)
_COMPILED: dict = {}


def _compiled(fn):
    """Device twin ``fn`` as a first-class function whose address is looked up once: a
    compile result behind Numba's wrapper-address protocol. Passed as the dispatcher itself,
    Numba looks its compiled wrapper up again at every call of ``_evaluate``: 29 us a call on
    empty arrays against 12 us (the paper's column: 98 against 74 us for 13,671 particles)."""
    wap = _COMPILED.get(fn)
    if wap is None:
        wap = _COMPILED[fn] = CompileResultWAP(fn.get_compile_result(MU_SIGNATURE))
    return wap


class RheologyConfigError(ValueError):
    """A rheology model name or parameter is invalid.

    The message names the model, the parameter and what is allowed; the scene layer wraps
    it into a :class:`rheosph.errors.SceneError`.

    Attributes
    ----------
    param : str
        The offending key (``"model"`` when the model name itself is wrong).
    allowed : str
        Human-readable allowed values (a range, or a list of names).
    """

    def __init__(self, message: str, param: str, allowed: str):
        super().__init__(message)
        self.param = param
        self.allowed = allowed


@dataclass(frozen=True)
class Param:
    """Description and allowed range of one model parameter.

    Parameters
    ----------
    unit : str
        Unit, with ``[mu]`` standing for the unit of viscosity the model returns
        (kinematic m^2/s or dynamic Pa s, as the material defines it).
    doc : str
        One-line meaning.
    lo, hi : float
        Bounds of the allowed interval; ``-inf``/``inf`` for none.
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    """

    unit: str
    doc: str
    lo: float = 0.0
    lo_open: bool = False
    hi: float = math.inf
    hi_open: bool = True

    def allowed(self) -> str:
        """The allowed interval as text, e.g. ``"[0, inf)"``."""
        left = "(" if self.lo_open or self.lo == -math.inf else "["
        right = ")" if self.hi_open or self.hi == math.inf else "]"
        return f"a finite number in {left}{self.lo:g}, {self.hi:g}{right}"

    def contains(self, value: float) -> bool:
        """Whether ``value`` (finite) lies in the allowed interval."""
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below


def param(unit: str, doc: str, *, default: float | None = None, **bounds: Any):
    """A dataclass field for a model parameter: ``mu0: float = param("[mu]", "...")``.

    Parameters
    ----------
    unit, doc, **bounds
        Passed to :class:`Param`.
    default : float, optional
        Default value; without one the parameter is required.
    """
    meta = {"param": Param(unit, doc, **bounds)}
    if default is None:
        return field(metadata=meta)
    return field(default=float(default), metadata=meta)


def _as_float(model: str, name: str, value: Any, spec: Param) -> float:
    """Coerce a parameter to a finite float and check its range (raises RheologyConfigError)."""
    allowed = spec.allowed()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise RheologyConfigError(
            f"{model}: parameter '{name}' must be {allowed} [{spec.unit}], got {value!r}",
            name,
            allowed,
        )
    x = float(value)
    if not math.isfinite(x) or not spec.contains(x):
        raise RheologyConfigError(
            f"{model}: parameter '{name}' = {x!r} is out of range; "
            f"allowed: {allowed} [{spec.unit}]",
            name,
            allowed,
        )
    return x


@dataclass(frozen=True)
class Rheology:
    """Base class of the viscosity models mu(gamma_dot).

    Subclasses are frozen dataclasses whose fields (declared with :func:`param`) are the
    parameters, in the order of :attr:`params`, and which set the class variables
    ``name`` (registry key) and ``_twins`` (the ``(mu, dmu)`` device functions).

    The shear rate is the paper's: gamma_dot = sqrt(gamma : gamma) with
    gamma = grad v + grad v^T (see :mod:`rheosph.rheology.shear`). Models are
    unit-agnostic: they return the unit their viscosity parameters carry.
    """

    name: ClassVar[str] = ""
    _twins: ClassVar[tuple] = ()

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = _as_float(self.name, f.name, getattr(self, f.name), f.metadata["param"])
            object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Checks that involve several parameters; override where needed."""

    @classmethod
    def parameters(cls) -> dict[str, Param]:
        """Name -> :class:`Param` of every parameter, in ``params`` order."""
        return {f.name: f.metadata["param"] for f in dataclasses.fields(cls)}

    @classmethod
    def required(cls) -> tuple[str, ...]:
        """Names of the parameters without a default."""
        return tuple(
            f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING
        )

    @property
    def params(self) -> np.ndarray:
        """Parameters as a fresh C-contiguous float64 array, the device twins' ``params``."""
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)], np.float64)

    @property
    def numba_mu(self):
        """Device function ``mu(gamma_dot, params) -> float`` of this model."""
        return self._twins[0]

    @property
    def numba_dmu(self):
        """Device function ``dmu(gamma_dot, params) -> float`` (d mu / d gamma_dot)."""
        return self._twins[1]

    def _apply(self, fn, gamma_dot) -> np.ndarray:
        gd = np.asarray(gamma_dot, dtype=np.float64)
        flat = np.ascontiguousarray(gd).reshape(-1)
        if np.any(flat < 0.0):
            raise ValueError("gamma_dot must be >= 0 (it is a norm)")
        out = np.empty_like(flat)
        _evaluate(_compiled(fn), flat, self.params, out)
        return out.reshape(gd.shape)

    def viscosity(self, gamma_dot) -> np.ndarray:
        """mu(gamma_dot), element-wise.

        Parameters
        ----------
        gamma_dot : array_like
            Shear rate [1/s], >= 0 (NaN propagates).

        Returns
        -------
        numpy.ndarray
            Viscosity [mu], same shape as ``gamma_dot`` (0-d for a scalar).
        """
        return self._apply(self.numba_mu, gamma_dot)

    def dviscosity(self, gamma_dot) -> np.ndarray:
        """d mu / d gamma_dot, element-wise (analytic).

        Parameters
        ----------
        gamma_dot : array_like
            Shear rate [1/s], >= 0.

        Returns
        -------
        numpy.ndarray
            Derivative [mu s], same shape as ``gamma_dot``.
        """
        return self._apply(self.numba_dmu, gamma_dot)

    def to_dict(self) -> dict[str, Any]:
        """``{"model": name, param: value, ...}``; ``from_config`` inverts it."""
        d: dict[str, Any] = {"model": self.name}
        d.update({f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        return d
