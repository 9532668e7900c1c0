"""Scene schema, loading, overrides, error messages and initial particle construction.

Fast: no simulation, a few thousand particles at most.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from rheosph.boundary.sampling import (
    box_walls,
    lattice_count,
    load_mesh,
    sample_mesh_surface,
)
from rheosph.errors import SceneError
from rheosph.scene import (
    InitialParticles,
    Scene,
    build_particles,
    load_scene,
    resolve_scene_path,
)
from rheosph.scene.build import fluid_box_lattice, fluid_sphere_lattice
from rheosph.scene.load import builtin_scene_names

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scene-format.md"


def minimal(**extra):
    """A valid scene dict: one 1 m fluid cube at 0.1 m spacing, no boundary."""
    data = {
        "particles": {"spacing": 0.1},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [1, 1, 1]}],
    }
    data.update(extra)
    return data


def scene_error(source, overrides=None) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(source, overrides)
    return str(info.value)


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name, n_fluid, end", [("default", 4096, 1.0), ("dam-break", 8000, 1.0)])
def test_builtin_scenes_load_and_build(name, n_fluid, end):
    scene = load_scene(name)
    assert isinstance(scene, Scene)
    assert scene.time.end == end and scene.time.mode == "adaptive"
    assert scene.material.kinematic_viscosity() == pytest.approx(1e-6)
    parts = build_particles(scene)
    assert isinstance(parts, InitialParticles)
    assert parts.n_fluid == n_fluid
    assert parts.fluid_x.dtype == np.float64 and parts.fluid_x.shape == (n_fluid, 3)
    assert np.all(parts.fluid_v == 0.0)
    assert parts.n_boundary > 0
    for x in (parts.fluid_x, parts.boundary_x):
        assert np.all(x >= parts.domain_min) and np.all(x <= parts.domain_max)


def test_builtin_names_and_resolution():
    assert {"default", "dam-break"} <= set(builtin_scene_names())
    path = resolve_scene_path("default")
    assert path.is_file() and path.name == "default.toml"
    assert resolve_scene_path("dam-break.toml") == resolve_scene_path("dam-break")
    assert "built-in: " in scene_error("no-such-scene")
    assert "no-such/scene" in scene_error("no-such/scene")
    assert load_scene(path).name == "default (dam break)"
    assert load_scene(str(path)).name == "default (dam break)"


def test_dict_source_gets_defaults_and_is_not_modified():
    data = minimal()
    scene = load_scene(data, ["time.end=2"])
    assert data == minimal()  # the caller's dict is copied
    assert scene.name == "unnamed"
    assert scene.time.end == 2.0 and scene.time.dt_max == 5e-3
    assert scene.particles.kernel == "cubic_spline"
    assert scene.particles.h == pytest.approx(0.2)
    assert scene.boundary == [] and scene.domain is None
    assert scene.output.fields == ["velocity", "density", "pressure", "viscosity", "shear_rate"]
    assert scene.forces.gravity == (0.0, 0.0, -9.81)


def test_material_viscosity_kinds():
    m = load_scene(minimal(material={"density": 1200.0, "viscosity": 2.4,
                                     "viscosity_kind": "dynamic"})).material
    assert m.dynamic_viscosity() == 2.4 and m.kinematic_viscosity() == pytest.approx(2e-3)
    m = load_scene(minimal(material={"viscosity": 1e-3})).material
    assert m.kinematic_viscosity() == 1e-3 and m.dynamic_viscosity() == pytest.approx(1.0)


# --------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------


def test_override_value_types_and_list_index():
    scene = load_scene("default", [
        "time.end=2",                      # int -> float
        "pressure.eta=1e-4",
        "pressure.max_iterations=50",
        "pressure.warm_start=true",        # bool
        "particles.kernel=wendland_c2",    # bare word -> string
        "name='my run'",                   # TOML string
        "fluid.0.max=[0.2, 0.4, 0.4]",     # list value, list index
        "fluid.0.velocity.0=1.5",          # index into a vector
        "output.fields=['velocity', 'shear_rate']",
    ])
    assert scene.time.end == 2.0 and isinstance(scene.time.end, float)
    assert scene.pressure.eta == 1e-4 and scene.pressure.max_iterations == 50
    assert scene.pressure.warm_start is True
    assert scene.particles.kernel == "wendland_c2"
    assert scene.name == "my run"
    assert scene.fluid[0].max == (0.2, 0.4, 0.4)
    assert scene.fluid[0].velocity == (1.5, 0.0, 0.0)
    assert scene.output.fields == ["velocity", "shear_rate"]


def test_override_mapping_append_and_new_table():
    scene = load_scene("default", {
        "fluid.1": {"shape": "sphere", "center": [0.8, 0.2, 0.2], "radius": 0.1},
        "domain.min": [-1, -1, -1],
        "domain.max": [2, 2, 2],
    })
    assert scene.fluid[1].shape == "sphere" and scene.fluid[1].radius == 0.1
    assert scene.domain.min == (-1.0, -1.0, -1.0)
    # appending field by field
    scene = load_scene("default", ["fluid.1.shape=sphere", "fluid.1.center=[0.8,0.2,0.2]",
                                   "fluid.1.radius=0.05"])
    assert scene.fluid[1].radius == 0.05


def test_override_reaches_into_the_rheology_table():
    # a sweep varies one parameter of the model (rheosph sweep --vary material.rheology.n=...)
    scene = load_scene("paper/water-column-implicit", ["material.rheology.n=0.3", "material.rheology.K=0.5"])
    assert scene.material.rheology == {"model": "carreau_yasuda", "mu0": 2.0, "mu_inf": 0.2, "K": 0.5,
                                       "alpha": 0.5, "n": 0.3}
    scene = load_scene("default", ["material.rheology.model=power_law", "material.rheology.K=0.5",
                                   "material.rheology.n=0.5", "material.rheology.mu_min=0",
                                   "material.rheology.mu_max=10"])
    assert scene.material.rheology == {"model": "power_law", "K": 0.5, "n": 0.5, "mu_min": 0, "mu_max": 10}
    # the model, not the override, knows its parameters: the message names the table and the key
    msg = scene_error("paper/water-column-implicit", ["material.rheology.nn=0.3"])
    assert "material.rheology: carreau_yasuda: unknown parameter 'nn'" in msg
    assert "material.rheology: rheology config lacks 'model'" in scene_error("default", ["material.rheology.n=1"])
    assert "material.density: is a value, not a table" in scene_error("default", ["material.density.x=1"])


def test_override_errors():
    msg = scene_error("default", ["time.ned=2"])
    assert "time.ned: unknown field (allowed: end, mode, dt, cfl, pressure_cfl, dt_min, dt_max)" in msg
    assert "fluid.0.radius: unknown field" in scene_error("default", ["fluid.0.radius=1"])
    assert "not a list index" in scene_error("default", ["fluid.x.min=[0,0,0]"])
    assert "index 5 out of range" in scene_error("default", ["fluid.5.radius=1"])
    assert "expected dotted.key=value" in scene_error("default", ["time.end"])
    assert "time.end: is a value, not a table" in scene_error("default", ["time.end.x=1"])
    assert "partcles: unknown field" in scene_error("default", ["partcles.spacing=1"])


# --------------------------------------------------------------------------------------
# error messages: field path + what is allowed
# --------------------------------------------------------------------------------------


def test_error_bad_cfl_names_field_and_range():
    msg = scene_error("default", ["time.cfl=1.5"])
    assert "time.cfl: must be > 0 and <= 1 (got 1.5)" in msg


def test_error_dt_min_above_dt_max_names_both():
    msg = scene_error("default", ["time.dt_min=0.01", "time.dt_max=0.001"])
    assert "time.dt_max" in msg and "time.dt_min" in msg
    assert "(got 0.001)" in msg


def test_error_unknown_key_in_toml_file(tmp_path):
    text = (Path(resolve_scene_path("default")).read_text()
            .replace("interval = 0.04", "intervall = 0.04"))
    path = tmp_path / "typo.toml"
    path.write_text(text)
    msg = scene_error(path)
    assert "output.intervall: unknown field (allowed: interval, fields, formats, surface, checkpoint_interval, keep_checkpoints); did you mean interval?" in msg
    assert str(path) in msg


def test_error_wrong_vector_length_and_non_finite():
    msg = scene_error(minimal(), ["fluid.0.max=[1, 1]"])
    assert "fluid.0.max: must be a list of 3 finite numbers [m] (got [1, 1])" in msg
    msg = scene_error(minimal(), ["forces.gravity=[0, 0, nan]"])
    assert "forces.gravity: must be a list of 3 finite numbers [m/s^2]" in msg
    assert "fluid.0.max: must be > min on every axis" in scene_error(
        minimal(), ["fluid.0.max=[1, -1, 1]"])


def test_error_negative_radius_and_other_ranges():
    data = minimal(fluid=[{"shape": "sphere", "center": [0, 0, 0], "radius": -0.5}])
    assert "fluid.0.radius: must be > 0 m (got -0.5)" in scene_error(data)
    assert "particles.smoothing_ratio: must be >= 1.5 and <= 4 (got 5)" in scene_error(
        minimal(), ["particles.smoothing_ratio=5"])
    assert "boundary.0.layers: must be >= 1 and <= 6 (got 7)" in scene_error(
        "default", ["boundary.0.layers=7"])
    assert "particles.kernel: must be one of cubic_spline, wendland_c2" in scene_error(
        minimal(), ["particles.kernel=gauss"])
    assert "fluid.0.shape: must be one of box, sphere" in scene_error(
        minimal(), ["fluid.0.shape=cube"])
    assert "fluid: must have at least 1 entry" in scene_error(minimal(fluid=[]))
    assert "pressure.max_iterations: must be >= pressure.min_iterations" in scene_error(
        minimal(), ["pressure.min_iterations=10", "pressure.max_iterations=5"])
    assert "pressure.divergence_min_iterations: must be <= pressure.max_iterations (= 5)" in scene_error(
        minimal(), ["pressure.max_iterations=5", "pressure.divergence_min_iterations=6"])
    assert "pressure.divergence_min_iterations: must be >= 1" in scene_error(
        minimal(), ["pressure.divergence_min_iterations=0"])
    assert "pressure.divergence_eta: must be > 0 and <= 0.1 (got 0.5)" in scene_error(
        minimal(), ["pressure.divergence_eta=0.5"])
    # several problems: one line each
    msg = scene_error(minimal(), ["time.cfl=0", "output.interval=-1"])
    assert len(msg.splitlines()) == 3


def test_error_missing_mesh_file_resolved_against_scene_folder(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(
        '[[fluid]]\nshape = "box"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n'
        '[[boundary]]\ntype = "mesh"\npath = "meshes/missing.obj"\n'
    )
    msg = scene_error(path)
    assert "boundary.0.path: file not found" in msg
    assert str(tmp_path / "meshes" / "missing.obj") in msg


def test_error_toml_syntax_and_missing_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[time]\nend = 1.0\ncfl = = 2\n")
    msg = scene_error(path)
    assert "TOML syntax error" in msg and "line 3" in msg
    assert "scene file not found" in scene_error(tmp_path / "nope.toml")


# --------------------------------------------------------------------------------------
# fluid lattices
# --------------------------------------------------------------------------------------


def test_box_fluid_count_exact():
    assert lattice_count(1.0, 0.1) == 10
    assert lattice_count(0.4, 0.025) == 16
    x = build_particles(load_scene(minimal())).fluid_x
    assert x.shape == (1000, 3)
    assert np.allclose(x.min(axis=0), 0.05) and np.allclose(x.max(axis=0), 0.95)
    assert fluid_box_lattice([0, 0, 0], [1.0, 0.5, 0.25], 0.1).shape == (10 * 5 * 2, 3)


def test_sphere_count_close_to_volume():
    s, r = 0.01, 0.1
    x = fluid_sphere_lattice([0.3, 0.2, 0.1], r, s)
    expected = 4.0 / 3.0 * math.pi * r**3 / s**3
    assert abs(x.shape[0] - expected) / expected < 0.05
    assert np.linalg.norm(x - [0.3, 0.2, 0.1], axis=1).max() <= r * (1 + 1e-9)
    assert np.any(np.all(np.isclose(x, [0.3, 0.2, 0.1]), axis=1))  # centre is a point


def test_overlapping_blocks_keep_first_and_velocities():
    data = minimal(fluid=[
        {"shape": "box", "min": [0, 0, 0], "max": [1, 1, 1], "velocity": [1, 0, 0]},
        {"shape": "box", "min": [0, 0, 0], "max": [1, 1, 1], "velocity": [2, 0, 0]},
        {"shape": "sphere", "center": [1.5, 0.5, 0.5], "radius": 0.3},
    ])
    p = build_particles(load_scene(data))
    assert np.count_nonzero(p.fluid_block == 0) == 1000
    assert np.count_nonzero(p.fluid_block == 1) == 0
    assert np.all(p.fluid_v[p.fluid_block == 0] == [1.0, 0.0, 0.0])
    sphere = p.fluid_x[p.fluid_block == 2]
    assert sphere.shape[0] > 0 and np.all(sphere[:, 0] > 1.0)
    d, _ = cKDTree(p.fluid_x).query(p.fluid_x, k=2)
    assert d[:, 1].min() >= 0.5 * 0.1 - 1e-12


def test_automatic_and_explicit_domain():
    scene = load_scene("default")
    p = build_particles(scene)
    h = scene.particles.h
    allx = np.concatenate([p.fluid_x, p.boundary_x])
    lo, hi = allx.min(axis=0), allx.max(axis=0)
    assert np.allclose(p.domain_min, lo - 4 * h)
    assert np.allclose(p.domain_max[:2], hi[:2] + 4 * h)
    assert p.domain_max[2] == pytest.approx(hi[2] + 4 * h + 0.5 * (hi[2] - lo[2]))
    p = build_particles(load_scene("default", ["domain.min=[-1,-1,-1]", "domain.max=[2,2,2]"]))
    assert np.all(p.domain_min == -1.0) and np.all(p.domain_max == 2.0)
    with pytest.raises(SceneError, match="domain: must contain every"):
        build_particles(load_scene("default", ["domain.min=[0,0,0]", "domain.max=[2,2,2]"]))


# --------------------------------------------------------------------------------------
# box walls
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("open_top", [True, False])
def test_box_walls_count_and_geometry(open_top):
    s, layers = 0.25, 2
    lo, hi = np.zeros(3), np.array([1.0, 0.5, 0.75])
    w = box_walls(lo, hi, s, layers, open_top=open_top)
    n = np.array([4, 2, 3])  # inside lattice counts
    # by hand: (4+4)(2+4)(3+4 or 3+2) minus the 4*2*3 = 24 inside points
    expected = 8 * 6 * (5 if open_top else 7) - 24
    assert w.shape == (expected, 3)
    assert expected == np.prod(n + 2 * layers) - np.prod(n) - (
        np.prod(n[:2] + 2 * layers) * layers if open_top else 0)
    # no point inside the inner box, none duplicated, nearest neighbours at `spacing`
    inside = np.all((w > lo) & (w < hi), axis=1)
    assert not inside.any()
    assert np.unique(np.round(w / s, 6), axis=0).shape[0] == w.shape[0]
    d, _ = cKDTree(w).query(w, k=2)
    assert d[:, 1].min() == pytest.approx(s) and d[:, 1].max() == pytest.approx(s)
    # layer k at (k + 0.5) s outside the faces; nothing above the top when open
    assert w[:, 2].min() == pytest.approx(-(layers - 0.5) * s)
    assert w[:, 0].max() == pytest.approx(hi[0] + (layers - 0.5) * s)
    if open_top:
        assert w[:, 2].max() < hi[2]
    else:
        assert w[:, 2].max() == pytest.approx(hi[2] + (layers - 0.5) * s)


def test_box_walls_mirror_every_fluid_point_next_to_a_wall():
    s = 0.1
    lo, hi = np.zeros(3), np.array([0.6, 0.4, 0.5])
    w = box_walls(lo, hi, s, 2, open_top=True)
    tree = cKDTree(w)
    fluid = fluid_box_lattice(lo, hi, s)
    checked = 0
    for axis in range(3):
        for side, face in ((-1, lo[axis]), (1, hi[axis])):
            if axis == 2 and side == 1:
                continue  # open top: no ceiling
            near = np.abs(fluid[:, axis] - face) < 0.5 * s + 1e-12
            assert near.any()
            mirror = fluid[near].copy()
            mirror[:, axis] = face + side * 0.5 * s  # first layer, 0.5 s beyond the face
            d, _ = tree.query(mirror)
            assert np.all(d < 1e-12)
            checked += near.sum()
            # and the fluid point's nearest wall particle is exactly one spacing away
            d, _ = tree.query(fluid[near])
            assert np.allclose(d, s)
    assert checked > 0


def test_scene_box_boundary_removes_nothing_when_fluid_fits():
    p = build_particles(load_scene("default"))
    d, _ = cKDTree(p.boundary_x).query(p.fluid_x)
    assert d.min() == pytest.approx(0.025)
    assert np.all(p.boundary_object == 0)


# --------------------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------------------


def _on_some_triangle(points, vertices, faces, tol=1e-9):
    """True for each point lying in the plane of, and within, some triangle."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    ok = np.zeros(points.shape[0], dtype=bool)
    for i in range(faces.shape[0]):
        d = (points - a[i]) @ n[i]
        q = points - np.outer(d, n[i])
        # barycentric coordinates of the projection
        v0, v1, v2 = b[i] - a[i], c[i] - a[i], q - a[i]
        d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
        d20, d21 = v2 @ v0, v2 @ v1
        den = d00 * d11 - d01 * d01
        beta = (d11 * d20 - d01 * d21) / den
        gamma = (d00 * d21 - d01 * d20) / den
        inside = (beta >= -1e-9) & (gamma >= -1e-9) & (beta + gamma <= 1 + 1e-9)
        ok |= inside & (np.abs(d) < tol)
    return ok


def test_mesh_sampling_box_on_surface_and_spacing(tmp_path):
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    v, f = load_mesh(path, scale=0.5, translate=(1.0, 2.0, 3.0))
    assert np.allclose(v.min(axis=0), [0.75, 1.75, 2.75])
    s = 0.05
    x = sample_mesh_surface(v, f, s)
    # analytic: on the surface of the cube of half-size 0.25 centred at (1, 2, 3)
    dev = np.abs(x - [1.0, 2.0, 3.0])
    assert np.all(np.abs(dev.max(axis=1) - 0.25) < 1e-9)
    d, _ = cKDTree(x).query(x, k=2)
    assert 0.5 * s <= d[:, 1].min() and d[:, 1].max() <= 1.5 * s
    # corners are sampled; about one point per spacing^2
    assert cKDTree(x).query([0.75, 1.75, 2.75])[0] < 1e-12
    assert 0.7 < x.shape[0] * s**2 / 1.5 < 1.1
    # deterministic
    assert np.array_equal(x, sample_mesh_surface(v, f, s))


def test_mesh_sampling_icosphere_on_surface_and_spacing(tmp_path):
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=2, radius=0.3).export(path)
    v, f = load_mesh(path)
    s = 0.04
    x = sample_mesh_surface(v, f, s)
    assert _on_some_triangle(x, v, f).all()
    d, _ = cKDTree(x).query(x, k=2)
    assert 0.5 * s <= d[:, 1].min() and d[:, 1].max() <= 1.5 * s
    with pytest.raises(ValueError):
        sample_mesh_surface(v, f[:0], s)


def test_fluid_removed_near_mesh_obstacle(tmp_path):
    mesh_dir = tmp_path / "meshes"
    mesh_dir.mkdir()
    trimesh.creation.box(extents=(0.3, 0.3, 0.3)).export(mesh_dir / "obstacle.obj")
    path = tmp_path / "scene.toml"
    path.write_text(
        '[particles]\nspacing = 0.1\n'
        '[[fluid]]\nshape = "box"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n'
        '[[boundary]]\ntype = "box"\nmin = [0, 0, 0]\nmax = [1, 1, 1.5]\n'
        '[[boundary]]\ntype = "mesh"\npath = "meshes/obstacle.obj"\n'
        'translate = [0.5, 0.5, 0.5]\n'
    )
    scene = load_scene(path)
    assert scene.boundary[1].path == (mesh_dir / "obstacle.obj").resolve()
    assert scene.boundary[1].path.is_absolute()
    p = build_particles(scene)
    assert 0 < p.n_fluid < 1000
    mesh_pts = p.boundary_x[p.boundary_object == 1]
    assert mesh_pts.shape[0] > 0
    d, _ = cKDTree(p.boundary_x).query(p.fluid_x)
    assert d.min() >= 0.05 - 1e-12
    # without the obstacle nothing is removed
    assert build_particles(load_scene(path, {"boundary": [
        scene.boundary[0].model_dump()]})).n_fluid == 1000


def test_unreadable_mesh_is_a_scene_error(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not a mesh\n")
    scene = load_scene(minimal(boundary=[{"type": "mesh", "path": str(bad)}]))
    with pytest.raises(SceneError, match=r"boundary\.0\.path"):
        build_particles(scene)


# --------------------------------------------------------------------------------------
# the format reference stays in step with the schema
# --------------------------------------------------------------------------------------


def _schema_paths(model, prefix=""):
    import typing

    from pydantic import BaseModel

    for name, field in model.model_fields.items():
        yield prefix + name
        tp = field.annotation
        for arg in (tp, *typing.get_args(tp)):
            for sub in (arg, *typing.get_args(arg)):
                for leaf in (sub, *typing.get_args(sub)):
                    if isinstance(leaf, type) and issubclass(leaf, BaseModel):
                        yield from _schema_paths(leaf, prefix + name + ".")


def test_docs_mention_every_field_and_example_loads():
    text = DOCS.read_text()
    for path in set(_schema_paths(Scene)):
        leaf = path.split(".")[-1]
        spelled = (f"`{leaf}`", f"`[{leaf}]`", f"`[[{leaf}]]`")
        assert any(x in text for x in spelled), f"docs/scene-format.md lacks {path}"
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    full = [b for b in blocks if "# full example" in b]
    assert full, "docs/scene-format.md needs a ```toml block marked '# full example'"
    build_particles(load_scene(tomllib.loads(full[0])))
