"""Pydantic models of a scene: the one commented source of every default.

A scene is a TOML file (or an already-parsed dict) with the tables documented in
``docs/scene-format.md``. Each field below carries its default, its SI unit and its
allowed range; the range is declared once, as pydantic constraints, and the text in the
field's description and in error messages is generated from those same constraints, so
the two cannot drift apart.

Every model forbids unknown keys (``extra="forbid"``): a typo such as
``output.intervall`` is an error, never a silently ignored setting.

Mesh paths are resolved against the folder given in the validation context
(``Scene.model_validate(data, context={"base_dir": folder})``, which
:func:`rheosph.scene.load_scene` passes as the scene file's folder); without a context
they are resolved against the current working directory.
"""

from __future__ import annotations

import math
import numbers
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

__all__ = [
    "Vec3",
    "ParticlesConfig",
    "MaterialConfig",
    "FluidBox",
    "FluidSphere",
    "FluidBlock",
    "BoundaryBox",
    "BoundaryCylinder",
    "BoundaryMesh",
    "BoundaryObject",
    "DomainConfig",
    "TimeConfig",
    "ForcesConfig",
    "PressureConfig",
    "NeighborConfig",
    "OutputConfig",
    "PointProbe",
    "LineProbe",
    "PlaneProbe",
    "FrontProbe",
    "FlowRateProbe",
    "ProbeConfig",
    "Scene",
    "MESH_SUFFIXES",
    "format_number",
    "range_text",
]

#: file name endings accepted for ``[[boundary]] type = "mesh"`` (read by trimesh)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off")


# --------------------------------------------------------------------------------------
# helpers: numbers, ranges and the field factory
# --------------------------------------------------------------------------------------


def format_number(value: Any) -> str:
    """Format a number compactly for messages and docs (``1000``, ``0.04``, ``1e-06``).

    Parameters
    ----------
    value : Any
        A number (anything else is returned through ``str``).

    Returns
    -------
    str
        Integers and integral floats below 1e6 without a decimal point, other floats in
        ``%g`` notation.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e6:
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    return f"{value:g}"


def range_text(
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    style: str = "words",
) -> str:
    """Describe a numeric range, either in words or in interval notation.

    Parameters
    ----------
    gt, ge, lt, le : float or None
        Pydantic-style bounds (greater than, greater or equal, less than, less or equal).
    style : {"words", "interval"}
        ``"words"`` gives ``"> 0 and <= 1"``; ``"interval"`` gives ``"(0, 1]"``.

    Returns
    -------
    str
        The description; an empty string when there is no bound.
    """
    if style == "interval":
        if gt is None and ge is None and lt is None and le is None:
            return ""
        left = f"({format_number(gt)}" if gt is not None else (
            f"[{format_number(ge)}" if ge is not None else "(-inf")
        right = f"{format_number(lt)})" if lt is not None else (
            f"{format_number(le)}]" if le is not None else "inf)")
        return f"{left}, {right}"
    parts = []
    if gt is not None:
        parts.append(f"> {format_number(gt)}")
    if ge is not None:
        parts.append(f">= {format_number(ge)}")
    if lt is not None:
        parts.append(f"< {format_number(lt)}")
    if le is not None:
        parts.append(f"<= {format_number(le)}")
    return " and ".join(parts)


def _field(
    default: Any = ...,
    description: str = "",
    *,
    unit: str = "1",
    default_factory: Any = None,
    **constraints: Any,
) -> Any:
    """Build a pydantic ``Field`` whose description states the unit and the range.

    Parameters
    ----------
    default : Any
        Default value (``...`` for a required field).
    description : str
        What the field means, without unit or range (they are appended).
    unit : str
        SI unit of the value; ``"1"`` for dimensionless numbers, ``"-"`` for non-numeric
        values (names, flags, paths).
    default_factory : callable, optional
        Used instead of ``default`` for mutable defaults.
    **constraints
        ``gt``, ``ge``, ``lt``, ``le``, ``min_length``, ... passed on to ``Field``.

    Returns
    -------
    pydantic.fields.FieldInfo
        The field, with ``json_schema_extra = {"unit": unit}``.
    """
    bounds = {k: constraints.get(k) for k in ("gt", "ge", "lt", "le")}
    text = description.rstrip(".")
    if unit not in ("-",):
        text += f". Unit: {unit}"
    rng = range_text(**bounds, style="interval")
    if rng:
        text += f". Range: {rng}"
    text += "."
    extra = {"unit": unit}
    if default_factory is not None:
        return Field(default_factory=default_factory, description=text,
                     json_schema_extra=extra, **constraints)
    return Field(default, description=text, json_schema_extra=extra, **constraints)


def _finite_numbers(value: Any, n: int, err: PydanticCustomError, positive: bool = False) -> tuple:
    """``value`` as a tuple of exactly ``n`` finite real numbers (> 0 when ``positive``), else raise ``err``.

    Parameters
    ----------
    value : Any
        The raw input (a TOML array arrives as a list).
    """
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise err
    try:
        items = list(value)
    except TypeError:
        raise err from None
    if len(items) != n:
        raise err
    out = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, numbers.Real):
            raise err
        f = float(item)
        if not math.isfinite(f) or (positive and not f > 0.0):
            raise err
        out.append(f)
    return tuple(out)


def _check_vec3(value: Any) -> Any:
    """Accept a sequence of exactly 3 finite real numbers (a 3-vector) ``(x, y, z)``, else raise
    a ``vec3`` error."""
    return _finite_numbers(value, 3, PydanticCustomError("vec3", "must be a list of 3 finite numbers"))


#: a 3-vector ``(x, y, z)`` of finite floats; TOML: ``[1.0, 2.0, 3.0]``
Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_check_vec3)]


def _check_max_above_min(value: tuple, info: ValidationInfo, what: str = "min") -> tuple:
    """Raise unless ``value[k] > info.data[what][k]`` on every axis (skip if min failed)."""
    lo = info.data.get(what)
    if lo is not None and not all(b > a for a, b in zip(lo, value)):
        raise PydanticCustomError(
            "max_above_min",
            "must be > {what} on every axis ({what} = {lo})",
            {"what": what, "lo": "[" + ", ".join(format_number(a) for a in lo) + "]"},
        )
    return value


class _Model(BaseModel):
    """Base of every scene model: unknown keys are errors, inf/nan are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)


# --------------------------------------------------------------------------------------
# [particles], [material]
# --------------------------------------------------------------------------------------


class ParticlesConfig(_Model):
    """``[particles]``: resolution and kernel."""

    spacing: float = _field(
        0.05, "Particle spacing s (lattice pitch of fluid and wall particles)",
        unit="m", ge=1e-6, le=10)
    kernel: Literal["cubic_spline", "wendland_c2"] = _field(
        "cubic_spline", "Smoothing kernel, by registry name: cubic_spline or wendland_c2",
        unit="-")
    smoothing_ratio: float = _field(
        2.0, "Kernel support radius h divided by the spacing s", unit="1", ge=1.5, le=4.0)

    @property
    def h(self) -> float:
        """Kernel support radius ``h = smoothing_ratio * spacing`` [m] (W = 0 for r >= h)."""
        return self.smoothing_ratio * self.spacing


class MaterialConfig(_Model):
    """``[material]``: rest density and (Newtonian) viscosity of the fluid.

    The viscosity is given either as kinematic (nu, m^2/s) or dynamic (mu, Pa s),
    chosen by ``viscosity_kind``; ``mu = rho0 * nu``.
    """

    density: float = _field(1000.0, "Rest density rho0", unit="kg/m^3", ge=1e-3, le=1e5)
    viscosity: float = _field(
        0.0, "Viscosity: kinematic nu [m^2/s] or dynamic mu [Pa s], see viscosity_kind",
        unit="m^2/s or Pa s", ge=0)
    viscosity_kind: Literal["kinematic", "dynamic"] = _field(
        "kinematic", "How viscosity is given: kinematic (m^2/s) or dynamic (Pa s)",
        unit="-")

    rheology: dict | str | None = _field(
        None, "Viscosity model {model = name, parameters...} (rheosph.rheology: newtonian, "
        "carreau_yasuda, power_law, cross, bingham, herschel_bulkley, casson), in the unit "
        "of viscosity_kind; or the name of a library material (water, honey, blood, "
        "milk_chocolate: docs/materials.md; its Pa s are divided by density for a kinematic "
        "viscosity_kind; the library's density is used where the scene gives none); unset: Newtonian with "
        "`viscosity`", unit="-")

    @model_validator(mode="before")
    @classmethod
    def _library_material(cls, data: Any) -> Any:
        """``rheology = "<name>"``: check the name; take the library's density unless the
        scene gives one."""
        if not isinstance(data, dict) or not isinstance(data.get("rheology"), str):
            return data
        from ..rheology.library import get_material

        try:
            mat = get_material(data["rheology"])
        except ValueError as exc:
            raise PydanticCustomError("rheology", "{msg}", {"msg": str(exc)}) from None
        if "density" not in data and mat.density is not None:
            data = {**data, "density": mat.density}
        return data

    @field_validator("rheology")
    @classmethod
    def _check_rheology(cls, value):
        if value is None or isinstance(value, str):  # names: checked by _library_material
            return value
        from ..rheology import from_config

        try:
            from_config(value)
        except ValueError as exc:
            raise PydanticCustomError("rheology", "{msg}", {"msg": str(exc)}) from None
        return value

    def viscosity_model(self):
        """The viscosity model (a ``rheosph.rheology`` model) in the unit of ``viscosity_kind``."""
        from ..rheology import Newtonian, from_config, get_material

        if self.rheology is None:
            return Newtonian(mu=float(self.viscosity))
        if isinstance(self.rheology, str):  # library: Pa s, divided by rho0 for kinematic
            kinematic = self.viscosity_kind == "kinematic"
            return get_material(self.rheology).model(density=self.density if kinematic else None)
        return from_config(self.rheology)

    def dynamic_factor(self) -> float:
        """Factor that turns the model's viscosity into a dynamic one [Pa s]: rho0 or 1."""
        return float(self.density) if self.viscosity_kind == "kinematic" else 1.0

    def kinematic_viscosity(self) -> float:
        """Kinematic viscosity ``nu`` [m^2/s] (``mu / rho0`` when given as dynamic)."""
        if self.viscosity_kind == "kinematic":
            return float(self.viscosity)
        return float(self.viscosity) / float(self.density)

    def dynamic_viscosity(self) -> float:
        """Dynamic viscosity ``mu`` [Pa s] (``rho0 * nu`` when given as kinematic)."""
        if self.viscosity_kind == "dynamic":
            return float(self.viscosity)
        return float(self.viscosity) * float(self.density)


# --------------------------------------------------------------------------------------
# [[fluid]]
# --------------------------------------------------------------------------------------


class FluidBox(_Model):
    """``[[fluid]] shape = "box"``: an axis-aligned block of fluid.

    Particles sit at ``min + (i + 0.5) * spacing`` on each axis while ``< max``.
    """

    shape: Literal["box"] = _field("box", "Block shape tag", unit="-")
    min: Vec3 = _field(..., "Lower corner of the block", unit="m")
    max: Vec3 = _field(..., "Upper corner of the block; > min on every axis", unit="m")
    velocity: Vec3 = _field((0.0, 0.0, 0.0), "Initial velocity of the block", unit="m/s")

    @field_validator("max")
    @classmethod
    def _max_above_min(cls, value: tuple, info: ValidationInfo) -> tuple:
        return _check_max_above_min(value, info)


class FluidSphere(_Model):
    """``[[fluid]] shape = "sphere"``: a ball of fluid.

    Particles sit at ``center + (i, j, k) * spacing`` with ``|p - center| <= radius``.
    """

    shape: Literal["sphere"] = _field("sphere", "Block shape tag", unit="-")
    center: Vec3 = _field(..., "Centre of the ball (also a lattice point)", unit="m")
    radius: float = _field(..., "Radius of the ball", unit="m", gt=0)
    velocity: Vec3 = _field((0.0, 0.0, 0.0), "Initial velocity of the ball", unit="m/s")


class FluidCylinder(_Model):
    """``[[fluid]] shape = "cylinder"``: an upright (z-axis) cylinder or annulus of fluid.

    With ``packing = "lattice"`` particles sit at ``center + ((i + 0.5) s, (j + 0.5) s,
    (k + 0.5) s)`` with ``inner_radius <= r <= radius`` (r the distance from the axis) and
    ``0 < z - center_z < height``. With ``packing = "rings"`` they sit on concentric rings at
    ``r = inner_radius + (k + 0.5) s``, ``round(2 pi r / s)`` equally spaced on each, in layers
    ``(k + 0.5) s`` apart in z: the gap is filled to its volume with no ragged edge along the
    curved faces, and a circular shear slides the rings past each other instead of
    scrambling a square lattice (a Couette rheometer's gap, with ``[[boundary]] type =
    "cylinder"`` walls on the same rings).
    """

    shape: Literal["cylinder"] = _field("cylinder", "Block shape tag", unit="-")
    center: Vec3 = _field(..., "Centre of the bottom face (the axis is vertical)", unit="m")
    radius: float = _field(..., "Outer radius", unit="m", gt=0)
    inner_radius: float = _field(0.0, "Inner radius (an annulus when > 0); < radius", unit="m", ge=0)
    height: float = _field(..., "Height along z", unit="m", gt=0)
    velocity: Vec3 = _field((0.0, 0.0, 0.0), "Initial velocity of the block", unit="m/s")
    packing: Literal["lattice", "rings"] = _field(
        "lattice", "Particle arrangement: the cubic lattice, or concentric rings (a gap between "
        "cylinders)", unit="-")

    @field_validator("inner_radius")
    @classmethod
    def _inner_below_outer(cls, value: float, info: ValidationInfo) -> float:
        outer = info.data.get("radius")
        if outer is not None and not value < outer:
            raise PydanticCustomError("inner_radius", "must be below radius ({outer})", {"outer": outer})
        return value


#: one ``[[fluid]]`` entry, chosen by its ``shape`` key
FluidBlock = Annotated[Union[FluidBox, FluidSphere, FluidCylinder], Field(discriminator="shape")]


# --------------------------------------------------------------------------------------
# [[boundary]]
# --------------------------------------------------------------------------------------


class _WallMotion(_Model):
    """Motion of a wall object: its particles keep their positions and carry the velocity of
    the wall's surface, v_b = velocity + angular_velocity axis x (x_b - center). That is
    exact for a wall sliding along itself (a plane in a periodic domain, a conveyor) and for
    a body of revolution turning about its own axis (a rheometer's cylinder, a stirrer's
    shaft); the viscous force and the shear rate see it (no-slip on the moving wall), the
    pressure does not (a wall moving into the fluid is not modelled)."""

    velocity: Vec3 = _field((0.0, 0.0, 0.0), "Translational velocity of the wall's surface", unit="m/s")
    angular_velocity: float = _field(0.0, "Rotation rate about `axis` (right-handed)", unit="rad/s")
    axis: Vec3 = _field((0.0, 0.0, 1.0), "Rotation axis direction (normalised; not zero)", unit="1")
    center: Vec3 = _field((0.0, 0.0, 0.0), "A point on the rotation axis", unit="m")

    @field_validator("axis")
    @classmethod
    def _axis_not_zero(cls, value: tuple) -> tuple:
        if not math.fsum(float(a) * float(a) for a in value) > 0.0:
            raise PydanticCustomError("axis_zero", "must not be the zero vector", {})
        return value

    def angular_velocity_vector(self):
        """Angular velocity vector [rad/s]: angular_velocity times the unit axis, (3,)."""
        import numpy as np

        a = np.asarray(self.axis, dtype=np.float64)
        return float(self.angular_velocity) * a / np.linalg.norm(a)

    def surface_velocity(self, xb):
        """Velocity [m/s] of the wall's surface at the points ``xb`` (Nb, 3) [m]."""
        import numpy as np

        xb = np.asarray(xb, dtype=np.float64).reshape(-1, 3)
        a = np.asarray(self.axis, dtype=np.float64)
        a = a / np.linalg.norm(a)
        v = np.broadcast_to(np.asarray(self.velocity, dtype=np.float64), xb.shape).copy()
        if self.angular_velocity != 0.0:
            v += float(self.angular_velocity) * np.cross(a, xb - np.asarray(self.center, dtype=np.float64))
        return v


#: the faces of a box, by the axis and side of their outward normal
BoxFace = Literal["-x", "+x", "-y", "+y", "-z", "+z"]


class _LayeredWall(_WallMotion):
    """A wall built as particle layers on the fluid's lattice behind its faces."""

    layers: int | None = _field(
        None, "Number of wall particle layers; unset means ceil(smoothing_ratio)",
        unit="1", ge=1, le=6)

    def n_layers(self, smoothing_ratio: float) -> int:
        """Number of wall layers to build: ``layers``, or ``ceil(smoothing_ratio)``.

        Parameters
        ----------
        smoothing_ratio : float
            Kernel support radius over spacing, h / s [1].

        Returns
        -------
        int
            Layer count, at least 1.
        """
        if self.layers is not None:
            return int(self.layers)
        # a small tolerance so that 2.0000000001 (round-off) still gives 2 layers
        return max(1, int(math.ceil(smoothing_ratio - 1e-9)))


class BoundaryBox(_LayeredWall):
    """``[[boundary]] type = "box"``: a rectangular container (tank).

    ``min`` and ``max`` are the inner faces of the walls; the walls are ``layers``
    particle layers thick, outside that box.
    """

    type: Literal["box"] = _field("box", "Boundary type tag", unit="-")
    min: Vec3 = _field(..., "Inner faces of the walls, lower corner", unit="m")
    max: Vec3 = _field(..., "Inner faces of the walls, upper corner; > min", unit="m")
    open_top: bool = _field(True, "Leave out the ceiling (the z-max wall)", unit="-")
    faces: list[BoxFace] | None = _field(
        None, "Walls to build, by outward normal (-x, +x, -y, +y, -z, +z); unset: all six, without "
        "+z when open_top. A single face makes a plane wall (a floor, a lid, a belt)", unit="-")
    @field_validator("max")
    @classmethod
    def _max_above_min(cls, value: tuple, info: ValidationInfo) -> tuple:
        return _check_max_above_min(value, info)

    def face_flags(self) -> tuple:
        """(-x, +x, -y, +y, -z, +z): whether each wall is built."""
        if self.faces is not None:
            return tuple(f in self.faces for f in ("-x", "+x", "-y", "+y", "-z", "+z"))
        return (True, True, True, True, True, not self.open_top)


class BoundaryCylinder(_LayeredWall):
    """``[[boundary]] type = "cylinder"``: the curved wall of an upright (z-axis) cylinder, as
    ``layers`` rings of particles behind its face.

    The rings sit at ``radius + (k + 0.5) s`` with the fluid inside (``fluid = "inside"``: a
    cup) or ``radius - (k + 0.5) s`` with the fluid outside (a bob or a shaft),
    ``round(2 pi r / s)`` particles equally spaced on each, in layers ``(k + 0.5) s`` above
    ``center`` up to ``height``: the same rings as a ``packing = "rings"`` fluid cylinder, so
    that the fluid next to the face sees a complete neighbourhood. The tube has no caps
    (use a periodic z axis, or box faces, to close it). ``center`` is also the point on the
    rotation axis; the axis is vertical.
    """

    type: Literal["cylinder"] = _field("cylinder", "Boundary type tag", unit="-")
    radius: float = _field(..., "Radius of the wall's face (where the fluid meets it)", unit="m", gt=0)
    height: float = _field(..., "Height along z from center", unit="m", gt=0)
    fluid: Literal["inside", "outside"] = _field(
        "inside", "Side of the face the fluid is on: inside (a cup) or outside (a bob)", unit="-")

    @field_validator("axis")
    @classmethod
    def _axis_vertical(cls, value: tuple) -> tuple:
        if not (float(value[0]) == 0.0 and float(value[1]) == 0.0 and float(value[2]) != 0.0):
            raise PydanticCustomError("axis_vertical", "must be along z (the cylinder is upright)", {})
        return value

    def ring_radii(self, spacing: float, smoothing_ratio: float) -> list[float]:
        """Radii [m] of the wall's particle rings, nearest the face first (only those > 0)."""
        sign = 1.0 if self.fluid == "inside" else -1.0
        r = [self.radius + sign * (k + 0.5) * spacing for k in range(self.n_layers(smoothing_ratio))]
        return [a for a in r if a > 0.0]


class BoundaryMesh(_WallMotion):
    """``[[boundary]] type = "mesh"``: a triangle mesh (OBJ/STL/PLY/OFF) sampled on its surface.

    ``path`` is resolved against the scene file's folder at load time and stored as an
    absolute path; the file must exist. Vertices are transformed as
    ``x = scale * x_file + translate``.
    """

    type: Literal["mesh"] = _field("mesh", "Boundary type tag", unit="-")
    path: Path = _field(
        ..., "Mesh file (.obj, .stl, .ply, .off); relative to the scene file's folder",
        unit="-")
    scale: float = _field(1.0, "Uniform scale applied to the file's vertices", unit="1", gt=0)
    translate: Vec3 = _field(
        (0.0, 0.0, 0.0), "Translation applied after scaling", unit="m")
    closed: bool = _field(
        True, "The mesh must be watertight (every edge shared by two triangles); false for an "
        "open surface such as a ramp", unit="-")

    @field_validator("path", mode="before")
    @classmethod
    def _resolve_path(cls, value: Any, info: ValidationInfo) -> Any:
        if not isinstance(value, (str, Path)):
            return value  # let pydantic report the type error
        p = Path(value).expanduser()
        if not p.is_absolute():
            base = (info.context or {}).get("base_dir")
            p = Path(base) / p if base is not None else Path.cwd() / p
        p = p.resolve()
        if p.suffix.lower() not in MESH_SUFFIXES:
            raise PydanticCustomError(
                "mesh_suffix", "must be a mesh file ending in {allowed}",
                {"allowed": ", ".join(MESH_SUFFIXES)})
        if not p.is_file():
            raise PydanticCustomError("mesh_missing", "file not found: {path}", {"path": str(p)})
        return p


#: one ``[[boundary]]`` entry, chosen by its ``type`` key
BoundaryObject = Annotated[Union[BoundaryBox, BoundaryMesh, BoundaryCylinder], Field(discriminator="type")]


# --------------------------------------------------------------------------------------
# [domain], [time], [forces], [pressure], [neighbors], [output]
# --------------------------------------------------------------------------------------


class DomainConfig(_Model):
    """``[domain]``: the simulation box; a particle that leaves it fails the run.

    Leave the table out for an automatic domain (see :func:`rheosph.scene.build_particles`).
    """

    min: Vec3 = _field(..., "Lower corner of the domain", unit="m")
    max: Vec3 = _field(..., "Upper corner of the domain; > min", unit="m")
    periodic: tuple[bool, bool, bool] = _field(
        (False, False, False), "Periodic axes (x, y, z): the domain length is the period; box "
        "containers get no walls across a periodic axis", unit="-")

    @field_validator("max")
    @classmethod
    def _max_above_min(cls, value: tuple, info: ValidationInfo) -> tuple:
        return _check_max_above_min(value, info)


class TimeConfig(_Model):
    """``[time]``: end time and step-size control."""

    end: float = _field(1.0, "Simulated end time", unit="s", gt=0)
    mode: Literal["adaptive", "fixed"] = _field(
        "adaptive", "Step control: adaptive (CFL) or fixed (dt every step)", unit="-")
    dt: float = _field(
        1e-3, "Step size in fixed mode; the first step in adaptive mode (kept within "
        "[dt_min, dt_max])", unit="s", ge=1e-9, le=1)
    cfl: float = _field(0.4, "CFL number of the adaptive step", unit="1", gt=0, le=1)
    pressure_cfl: float = _field(
        0.4, "Pressure CFL number of the adaptive step: dt <= pressure_cfl spacing / sqrt(|g| "
        "depth), depth the fluid's 0.1-99.9 percentile extent along gravity, recomputed each "
        "step; a deep column at rest blew up above about 1 (docs/method.md); 0 = off",
        unit="1", ge=0, le=2)
    dt_min: float = _field(1e-6, "Smallest adaptive step; <= dt_max", unit="s", ge=1e-9)
    dt_max: float = _field(5e-3, "Largest adaptive step; >= dt_min", unit="s", ge=1e-9, le=1)

    @property
    def largest_step(self) -> float:
        """The largest step the scene asks for [s]: ``dt`` in fixed mode, ``dt_max`` in adaptive."""
        return float(self.dt) if self.mode == "fixed" else float(self.dt_max)

    @field_validator("dt_max")
    @classmethod
    def _dt_max_above_dt_min(cls, value: float, info: ValidationInfo) -> float:
        lo = info.data.get("dt_min")
        if lo is not None and value < lo:
            raise PydanticCustomError(
                "dt_order", "must be >= time.dt_min (= {lo} s)",
                {"lo": format_number(lo)})
        return value


class ForcesConfig(_Model):
    """``[forces]``: external accelerations acting on every fluid particle."""

    gravity: Vec3 = _field((0.0, 0.0, -9.81), "Gravitational acceleration", unit="m/s^2")
    body_acceleration: Vec3 = _field(
        (0.0, 0.0, 0.0), "Constant extra acceleration (e.g. to drive a channel flow)",
        unit="m/s^2")


class PressureConfig(_Model):
    """``[pressure]``: the iterative pressure projection."""

    eta: float = _field(
        1e-3, "Tolerance on the average relative density error", unit="1", gt=0, le=0.1)
    min_iterations: int = _field(2, "Minimum number of iterations", unit="1", ge=1)
    max_iterations: int = _field(
        100, "Maximum number of iterations; >= min_iterations", unit="1", ge=1, le=10000)
    divergence_min_iterations: int | None = _field(
        None, "Minimum number of iterations of the divergence solve (unset: min_iterations; "
        "SPlisHSPlasH's DFSPH makes at least 1, which saves two sweeps a step but leaves more "
        "velocity noise in a tank at rest)", unit="1", ge=1, le=10000)
    divergence_eta: float | None = _field(
        None, "Tolerance of the divergence solve on the average relative compression that the "
        "velocity divergence would cause over one step (unset: eta). With eta = 1e-4, 1e-3 here "
        "keeps the density solve's tighter tolerance at nearly the cost of the defaults "
        "(docs/method.md, \"Viscous fluids at rest\")", unit="1", gt=0, le=0.1)
    stiffness: float = _field(
        1e4, "Explicit solver (solver = \"explicit\"): stiffness k of the equation of state "
        "p = k (rho - rho0) (paper Eq. 7); the speed of sound is sqrt(k)", unit="m^2/s^2", gt=0,
        le=1e12)
    max_density_error: float = _field(
        0.3, "A step whose summation density exceeds rho0 by more than this fraction anywhere "
        "fails the run (instability detection)", unit="1", gt=0, le=10)
    max_unconverged_steps: int = _field(
        20, "A run fails when this many steps in a row stop the density solve at max_iterations "
        "with the density error still above 10 eta (a solver that no longer converges); 0 = never",
        unit="1", ge=0)
    warm_start: bool = _field(
        False, "Start the density solve from warm_start_factor times the previous step's stiffness "
        "when the previous step needed more than min_iterations, so that the hydrostatic pressure "
        "is not rebuilt from zero each step (off by default: more velocity noise in a water tank "
        "at rest; with warm_start_factor = 0.9 and eta = 1e-4 a viscous fluid at rest stays at "
        "rest, docs/method.md, and divergence_eta = 1e-3 keeps the cost near the defaults); the "
        "divergence solve always starts cold", unit="-")
    warm_start_factor: float = _field(
        0.5, "Warm start: the fraction of the previous step's stiffness the density solve starts "
        "from (the solve only adds pressure, so below 1 an excess decays; at 1 it never does)",
        unit="1", gt=0, le=1)

    @field_validator("max_iterations")
    @classmethod
    def _max_above_min(cls, value: int, info: ValidationInfo) -> int:
        lo = info.data.get("min_iterations")
        if lo is not None and value < lo:
            raise PydanticCustomError(
                "iter_order", "must be >= pressure.min_iterations (= {lo})", {"lo": lo})
        return value

    @field_validator("divergence_min_iterations")
    @classmethod
    def _divergence_min_below_max(cls, value, info: ValidationInfo):
        hi = info.data.get("max_iterations")
        if value is not None and hi is not None and value > hi:
            raise PydanticCustomError(
                "iter_order", "must be <= pressure.max_iterations (= {hi})", {"hi": hi})
        return value


class ViscosityConfig(_Model):
    """``[viscosity]``: how the viscous term is integrated."""

    method: Literal["auto", "implicit", "explicit"] = _field(
        "auto", "implicit: the paper's Sec. 5 solve (CG on the pair form of the viscous term); "
        "explicit: one explicit step of the same viscous force, with the time step cut to its "
        "stability limit 0.025 rho0 h^2 / mu; auto: implicit when [material] has a rheology model "
        "or when that limit would cut the step (a viscous Newtonian fluid), else explicit (water)",
        unit="-")
    tolerance: float = _field(
        1e-4, "Implicit solve: CG stops when the residual is this fraction of the initial one "
        "|b - A v**| (the size of the step's viscous correction)", unit="1", gt=0, le=0.1)
    max_iterations: int = _field(
        300, "Implicit solve: maximum CG iterations per solve", unit="1", ge=1, le=100000)
    nonlinear_iterations: int = _field(
        1, "Implicit solve: Picard updates of mu(gamma_dot) per step (1: mu frozen at the "
        "strain rate of the velocity after the pressure projection)", unit="1", ge=1, le=50)
    wall_friction: float = _field(
        1.0, "Wall friction factor: 1 no-slip walls, 0 walls exert no viscous force", unit="1",
        ge=0, le=1)
    operator: Literal["stress", "morris"] = _field(
        "stress", "Implicit solve: the viscous operator. stress: the generalized-Newtonian stress "
        "div(mu (grad v + grad v^T)): the Morris pair Laplacian (implicit) plus the (grad v)^T part "
        "from the last step's corrected velocity gradient (deferred); morris: the pair Laplacian "
        "alone, div(mu grad v) (the earlier default)", unit="-")
    wall_velocity: Literal["extrapolated", "mirrored"] = _field(
        "extrapolated", "No-slip walls: the tangential velocity (relative to the wall) a wall particle "
        "takes in the viscous term and the shear rate. extrapolated: linearly by distance, with the "
        "no-slip point on the wall face half a spacing in front of the wall particles (Morris et al. "
        "1997); mirrored: minus the fluid particle's (the same on a lattice at a flat wall; the "
        "earlier default)", unit="-")
    warm_start: bool = _field(
        True, "Implicit solve: start CG from v** + dt times the last step's viscous acceleration",
        unit="-")
    normalisation: Literal["local", "lattice"] = _field(
        "local", "Scale of the pair Laplacian: local, on each particle's present arrangement (its "
        "neighbourhood's second moment; the lattice value at a free surface); lattice, the "
        "interior value of the initial cubic lattice everywhere (the earlier default)", unit="-")
    shear_rate: Literal["corrected", "sph"] = _field(
        "corrected", "Implicit solve: the shear rate that feeds mu(gamma_dot). corrected: the velocity "
        "gradient renormalised (exact for linear fields at walls and free surfaces, no-slip at the "
        "wall face), taken from the solved velocity and used for the next step's viscosity; sph: "
        "the plain SPH gradient of the velocity before the solve (the earlier default)", unit="-")
    max_unconverged_steps: int = _field(
        20, "Implicit solve: a run fails when this many steps in a row end above 10 tolerance; "
        "0 = never", unit="1", ge=0)


class NeighborConfig(_Model):
    """``[neighbors]``: neighbour search and memory order."""

    sort_every: int = _field(
        16, "Least number of steps between space-filling-curve re-sorts of the particles (a "
        "re-sort waits for a step that searches the cells anyway); 0 = never",
        unit="1", ge=0)
    skin: float = _field(
        0.1, "Verlet skin as a fraction of the support radius: the cell search runs for pairs "
        "within (1 + skin) h and is kept until the particles have moved half the skin relative "
        "to each other; each step only filters those pairs (0 = a cell search every step)",
        unit="1", ge=0, le=1)


OutputField = Literal["velocity", "density", "pressure", "viscosity", "shear_rate"]


class OutputConfig(_Model):
    """``[output]``: what is written, and how often."""

    interval: float = _field(0.04, "Simulated time between output frames", unit="s", gt=0)
    fields: list[OutputField] = _field(
        default_factory=lambda: ["velocity", "density", "pressure", "viscosity", "shear_rate"],
        description="Particle fields written in each frame (positions always are): "
        "velocity, density, pressure, viscosity, shear_rate",
        unit="-")
    formats: list[Literal["vtp", "ply", "bgeo", "npz"]] = _field(
        default_factory=lambda: ["vtp"],
        description="Formats of each frame, in frames/: vtp (VTK XML PolyData, always "
        "written: series.pvd, resume, render and export read it), ply (binary PLY point cloud, "
        "vectors as <name>_x/_y/_z), bgeo (Houdini BGEO v5), npz (compressed NumPy); "
        "`rheosph export` converts a finished run",
        unit="-")
    surface: bool = _field(
        False, "Reconstruct a fluid surface (pysplashsurf marching cubes, the defaults of "
        "`rheosph surface`) for each frame while running: frames/surface_<k>.ply", unit="-")
    checkpoint_interval: float = _field(
        0.0, "Simulated time between checkpoints (rheosph run; the CLI's --checkpoint-every adds "
        "checkpoints by wall time); 0 = none by simulated time", unit="s", ge=0)
    keep_checkpoints: int = _field(
        3, "Number of newest checkpoints kept in OUT/checkpoints (older ones are deleted)",
        unit="1", ge=1, le=1000)

    @field_validator("formats")
    @classmethod
    def _vtp_first(cls, value: list) -> list:
        if "vtp" not in value:
            raise PydanticCustomError(
                "vtp_needed", "must include \"vtp\" (series.pvd, a resume, render and export "
                "read the .vtp frames); add ply, bgeo or npz next to it")
        return value

    @field_validator("fields", "formats")
    @classmethod
    def _no_repeats(cls, value: list) -> list:
        seen = [f for i, f in enumerate(value) if f in value[:i]]
        if seen:
            raise PydanticCustomError(
                "repeated", "must not repeat a field (repeated: {names})",
                {"names": ", ".join(seen)})
        return value


# --------------------------------------------------------------------------------------
# [[probe]]
# --------------------------------------------------------------------------------------

#: fields a point, line or plane probe samples (``rheosph.probes.FIELDS``)
ProbeField = Literal["pressure", "density", "velocity", "speed", "viscosity", "shear_rate"]

#: the axis of a front probe; a leading minus: the front moves towards negative coordinates
ProbeAxis = Literal["x", "y", "z", "-x", "-y", "-z"]

#: what a probe name may be: a CSV column stem, so no separators, spaces, dots or brackets
_PROBE_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


def _check_size2(value: Any) -> Any:
    """Accept a sequence of exactly 2 finite numbers > 0 (side lengths ``(a, b)``), else raise a
    ``size2`` error."""
    return _finite_numbers(value, 2, PydanticCustomError("size2", "must be a list of 2 finite numbers > 0 m"),
                           positive=True)


#: side lengths ``(a, b)`` of a rectangle, finite and > 0; TOML: ``[0.4, 0.2]``
Size2 = Annotated[tuple[float, float], BeforeValidator(_check_size2)]


def _check_normal(value: tuple) -> tuple:
    """Raise if the 3-vector is zero (a plane needs a direction)."""
    if not any(value):
        raise PydanticCustomError("zero_normal", "must not be the zero vector")
    return value


#: a plane normal: a 3-vector that is not zero (any length)
Normal3 = Annotated[Vec3, AfterValidator(_check_normal)]


class _ProbeBase(_Model):
    """Keys that every ``[[probe]]`` entry has: its name and its sampling interval."""

    type: str = _field(..., "Probe type tag", unit="-")
    name: str = _field(
        ..., "Probe name, unique among the probes: the column (stem) in probes.csv; 1 to 64 "
        "letters, digits, _ or -", unit="-")
    interval: float | None = _field(
        None, "Simulated time between samples; 0 samples after every step; unset: "
        "output.interval", unit="s", ge=0)

    @field_validator("name")
    @classmethod
    def _check_name(cls, value: str) -> str:
        if not _PROBE_NAME.fullmatch(value) or value == "t":
            raise PydanticCustomError(
                "probe_name", "must be 1 to 64 letters, digits, _ or - (not t)")
        return value


class _FieldProbe(_ProbeBase):
    """A probe that samples one particle field (point, line, plane)."""

    field: ProbeField = _field(
        "pressure", "Sampled field: pressure, density, velocity, speed, viscosity, shear_rate",
        unit="-")


class PointProbe(_FieldProbe):
    """``[[probe]] type = "point"``: a field at one point (``rheosph.probes.point``)."""

    type: Literal["point"] = _field("point", "Probe type tag", unit="-")
    position: Vec3 = _field(..., "Where the field is sampled", unit="m")


class LineProbe(_FieldProbe):
    """``[[probe]] type = "line"``: a field at n equally spaced points from start to end."""

    type: Literal["line"] = _field("line", "Probe type tag", unit="-")
    start: Vec3 = _field(..., "First point of the line", unit="m")
    end: Vec3 = _field(..., "Last point of the line", unit="m")
    n: int = _field(10, "Number of points, both ends included (1: start only)", unit="1",
                    ge=1, le=10000)


class PlaneProbe(_FieldProbe):
    """``[[probe]] type = "plane"``: the average of a field over a rectangle of a plane."""

    type: Literal["plane"] = _field("plane", "Probe type tag", unit="-")
    origin: Vec3 = _field(..., "Centre of the rectangle", unit="m")
    normal: Normal3 = _field(..., "Normal of the plane (any length, not zero)", unit="1")
    size: Size2 = _field(..., "Side lengths of the rectangle along the plane axes u and v",
                         unit="m")
    n: int = _field(10, "Sample points per side (n x n cell centres)", unit="1", ge=1, le=1000)


class FrontProbe(_ProbeBase):
    """``[[probe]] type = "front"``: the fluid front along an axis (a coordinate percentile)."""

    type: Literal["front"] = _field("front", "Probe type tag", unit="-")
    axis: ProbeAxis = _field(
        ..., "Direction of the front: x, y, z, or -x, -y, -z for a front moving towards "
        "negative coordinates", unit="-")
    percentile: float = _field(
        99.0, "Percentile of the particle coordinates taken as the front (100: the foremost "
        "particle)", unit="%", ge=0, le=100)


class FlowRateProbe(_ProbeBase):
    """``[[probe]] type = "flow_rate"``: the volumetric flow rate through a plane."""

    type: Literal["flow_rate"] = _field("flow_rate", "Probe type tag", unit="-")
    origin: Vec3 = _field(..., "A point of the plane; the rectangle's centre with size", unit="m")
    normal: Normal3 = _field(
        ..., "Normal of the plane (any length, not zero); flow along it counts positive",
        unit="1")
    size: Size2 | None = _field(
        None, "Side lengths of the rectangle of the plane that is counted; unset: the whole "
        "plane", unit="m")
    width: float | None = _field(
        None, "Support radius of the slab weight across the plane; unset: the kernel support "
        "radius h", unit="m", gt=0)


#: one ``[[probe]]`` entry, chosen by its ``type`` key
ProbeConfig = Annotated[
    Union[PointProbe, LineProbe, PlaneProbe, FrontProbe, FlowRateProbe],
    Field(discriminator="type"),
]


# --------------------------------------------------------------------------------------
# the scene
# --------------------------------------------------------------------------------------


class Scene(_Model):
    """A complete scene: what to simulate and how.

    Build one with :func:`rheosph.scene.load_scene` (TOML file, built-in name or dict,
    plus overrides); turn it into particles with :func:`rheosph.scene.build_particles`.
    ``scene.model_dump(mode="json")`` gives the fully resolved configuration.
    """

    name: str = _field("unnamed", "Name of the scene, used in reports", unit="-")
    solver: Literal["implicit", "explicit"] = _field(
        "implicit", "implicit: the paper's method (pressure projection, Algorithm 1, and the "
        "[viscosity] solve); explicit: the baseline the paper compares with (Andrade et al. 2014: "
        "equation of state Eq. 7 with pressure.stiffness, explicit viscosity, no projection)",
        unit="-")
    particles: ParticlesConfig = _field(
        default_factory=ParticlesConfig, description="[particles] table", unit="-")
    material: MaterialConfig = _field(
        default_factory=MaterialConfig, description="[material] table", unit="-")
    fluid: list[FluidBlock] = _field(
        ..., "[[fluid]] blocks (at least one); overlapping points are kept once",
        unit="-", min_length=1)
    boundary: list[BoundaryObject] = _field(
        default_factory=list, description="[[boundary]] objects (may be empty)", unit="-")
    domain: DomainConfig | None = _field(
        None, "[domain] table; unset means automatic (particle bounds, padded)", unit="-")
    time: TimeConfig = _field(
        default_factory=TimeConfig, description="[time] table", unit="-")
    forces: ForcesConfig = _field(
        default_factory=ForcesConfig, description="[forces] table", unit="-")
    pressure: PressureConfig = _field(
        default_factory=PressureConfig, description="[pressure] table", unit="-")
    viscosity: ViscosityConfig = _field(
        default_factory=ViscosityConfig, description="[viscosity] table", unit="-")
    neighbors: NeighborConfig = _field(
        default_factory=NeighborConfig, description="[neighbors] table", unit="-")
    output: OutputConfig = _field(
        default_factory=OutputConfig, description="[output] table", unit="-")
    probe: list[ProbeConfig] = _field(
        default_factory=list, description="[[probe]] entries (may be empty): measurements "
        "written to probes.csv", unit="-")

    @field_validator("probe")
    @classmethod
    def _unique_probe_names(cls, value: list) -> list:
        first: dict[str, int] = {}
        for i, probe in enumerate(value):
            if probe.name in first:
                raise PydanticCustomError(
                    "name_repeated",
                    "probe.{i}.name {name} repeats probe.{j}.name; probe names must be unique",
                    {"i": i, "j": first[probe.name], "name": f'"{probe.name}"'})
            first[probe.name] = i
        return value
