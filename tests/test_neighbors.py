"""Neighbour lists equal brute force: random sets, with walls (two point sets), periodic axes."""

import numpy as np
import pytest

from rheosph.neighbors import Grid, bin_points, brute_force, morton_order, query


def _as_sets(nl):
    return [np.sort(nl.idx[nl.start[i]:nl.start[i + 1]]) for i in range(len(nl.start) - 1)]


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, False), (True, True, True)])
def test_random_matches_brute_force(periodic):
    rng = np.random.default_rng(1)
    lo, hi = np.zeros(3), np.array([1.0, 0.8, 0.6])
    x = rng.uniform(lo, hi, size=(1500, 3))
    h = 0.1
    grid = Grid.build(lo, hi, h, periodic)
    nl = query(x, x, bin_points(x, grid), grid, h)
    ref = brute_force(x, x, h, period=grid.period)
    got = _as_sets(nl)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref))
    assert nl.idx.shape[0] == sum(len(r) for r in ref)


@pytest.mark.parametrize("periodic", [(False, False, False), (False, False, True)])
def test_crowded_rows_match_brute_force(periodic):
    """About 100 neighbours per point, more than a scratch row holds (64): those rows are
    rescanned straight into the lists; self excluded; with and without a periodic axis."""
    rng = np.random.default_rng(4)
    lo, hi = np.zeros(3), np.array([0.9, 0.9, 0.9])
    x = rng.uniform(lo, hi, size=(2500, 3))
    h = 0.2
    grid = Grid.build(lo, hi, h, periodic)
    nl = query(x, x, bin_points(x, grid), grid, h, exclude_self=True)
    ref = brute_force(x, x, h, period=grid.period)
    counts = np.diff(nl.start)
    assert counts.max() > 64 and counts.min() <= 64
    for i, (a, b) in enumerate(zip(_as_sets(nl), ref)):
        np.testing.assert_array_equal(a, b[b != i])


def test_self_left_out_by_index_with_coincident_and_nan_points():
    """exclude_self leaves out the query itself, not every point at distance 0: two points
    at one position list each other; a point with a NaN coordinate has no neighbours and
    is nobody's."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 1.0, size=(600, 3))
    x[10] = x[11] = x[12]
    x[20, 1] = np.nan
    grid = Grid.build(np.zeros(3), np.ones(3), 0.15)
    nl = query(x, x, bin_points(x, grid), grid, 0.15, exclude_self=True)
    got = _as_sets(nl)
    ref = brute_force(x, x, 0.15, exclude_self=True)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref))
    assert {11, 12} <= set(got[10]) and 10 not in got[10]
    assert got[20].size == 0 and not any(20 in row for row in got)


def test_non_finite_and_far_coordinates_are_binned_in_the_border_cells():
    """A coordinate that is NaN, -inf or below the grid goes to the first cell of its axis,
    +inf or one beyond the grid (however far) to the last. int() of NaN, of +-inf or of a
    float beyond int64 is undefined in compiled code (x86 gave the first cell for +inf and
    1e300) and raises in Python (NUMBA_DISABLE_JIT=1), so the cell is clamped first."""
    grid = Grid.build(np.zeros(3), np.ones(3), 0.25)
    x = np.full((7, 3), 0.6)
    x[:, 0] = [np.nan, -np.inf, -1e300, np.inf, 1e300, 0.6, 1.5]
    cells = bin_points(x, grid)
    slot = np.empty(len(x), dtype=np.int64)
    slot[cells.order] = np.arange(len(x))
    key = np.searchsorted(cells.start, slot, side="right") - 1
    cx = key // (grid.dims[1] * grid.dims[2])
    last = grid.dims[0] - 1
    assert cx.tolist() == [0, 0, 0, last, last, int(0.6 / grid.cell[0]), last]


def test_lattice_on_cell_faces_matches_brute_force():
    """A lattice that the cells cut through (a corner of the 1M dam break and its Verlet
    search: spacing 4 mm from 2 mm, cells of 8.8 mm on the fluid's block, 90,000 of the 1M
    particles on cell faces): the half search must place each query in the cell it was
    binned in. Recomputed from the position, the cell of a point on a face came out one
    lower for some points (the division compiled another way), and some pairs were
    listed twice."""
    g = 0.002 + 0.004 * np.arange(18)
    X, Y, Z = np.meshgrid(g, g[:9], g[:7], indexing="ij")
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    grid = Grid.build([-0.038] * 3, [1.238, 0.438, 1.244], 0.0088).covering(x)
    nl = query(x, x, bin_points(x, grid), grid, 0.0088, exclude_self=True)
    ref = brute_force(x, x, 0.0088, exclude_self=True)
    assert nl.idx.shape[0] == sum(len(r) for r in ref)
    assert all(np.array_equal(a, b) for a, b in zip(_as_sets(nl), ref))


def test_two_sets_with_walls_and_points_outside_domain():
    rng = np.random.default_rng(2)
    lo, hi = np.zeros(3), np.ones(3)
    fluid = rng.uniform(0.05, 0.95, size=(800, 3))
    fluid[:5] = [[-0.3, 0.5, 0.5], [1.4, 0.5, 0.5], [0.5, 0.5, 2.0], [0.5, -1, -1], [0.02, 0.02, 0.02]]
    g = (np.arange(20) + 0.5) / 20
    X, Y = np.meshgrid(g, g, indexing="ij")
    walls = np.concatenate([np.stack([X.ravel(), Y.ravel(), np.full(X.size, -0.025)], 1),
                            np.stack([np.full(X.size, -0.025), X.ravel(), Y.ravel()], 1)])
    h = 0.12
    grid = Grid.build(lo - 0.1, hi + 0.1, h)
    fb = query(fluid, walls, bin_points(walls, grid), grid, h)
    ff = query(fluid, fluid, bin_points(fluid, grid), grid, h, exclude_self=True)
    assert all(np.array_equal(a, b) for a, b in zip(_as_sets(fb), brute_force(fluid, walls, h)))
    assert all(np.array_equal(a, b) for a, b in zip(_as_sets(ff), brute_force(fluid, fluid, h, exclude_self=True)))


@pytest.mark.parametrize("periodic", [(False, False, False), (False, True, False)])
def test_search_on_the_block_of_cells_covering_the_points(periodic):
    """A cluster in a large domain (and two points outside it), searched on
    ``grid.covering(x)``: the same lists as brute force; the block holds only the cluster's
    cells on bounded axes and keeps periodic axes whole."""
    rng = np.random.default_rng(5)
    lo, hi = np.zeros(3), np.array([6.0, 3.0, 4.0])
    x = rng.uniform([2.0, 0.0, 0.3], [2.7, 3.0, 0.9], size=(1200, 3))
    h = 0.1
    grid = Grid.build(lo, hi, h, periodic)
    block = grid.covering(x)
    assert np.all(block.dims <= grid.dims) and np.all(block.cell == grid.cell)
    first, last = np.floor(x.min(0) / grid.cell), np.floor(x.max(0) / grid.cell)
    assert block.dims[0] == last[0] - first[0] + 1 and block.dims[2] == last[2] - first[2] + 1
    assert block.dims[0] <= 8 and block.dims[2] <= 7  # x in [2.0, 2.7], z in [0.3, 0.9]: 60 x 40 cells in all
    assert block.dims[1] == (grid.dims[1] if periodic[1] else last[1] - first[1] + 1)
    assert np.allclose(block.lo[[0, 2]], first[[0, 2]] * grid.cell[[0, 2]])
    nl = query(x, x, bin_points(x, block), block, h)
    assert all(np.array_equal(a, b) for a, b in zip(_as_sets(nl), brute_force(x, x, h, period=grid.period)))
    # points outside the domain widen the block to the border cells and are still searched right
    y = np.concatenate([x, [[-0.5, 1.0, 0.5], [2.3, 1.0, 9.0]]])
    block = grid.covering(y)
    assert block.dims[0] == last[0] + 1 and block.dims[2] == grid.dims[2] - first[2]
    nl = query(y, y, bin_points(y, block), block, h)
    assert all(np.array_equal(a, b) for a, b in zip(_as_sets(nl), brute_force(y, y, h, period=grid.period)))


def test_periodic_axis_needs_three_cells():
    with pytest.raises(ValueError, match="periodic axis x"):
        Grid.build(np.zeros(3), np.array([0.25, 1, 1]), 0.1, (True, False, False))


def test_morton_order_is_a_permutation_and_groups_cells():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, size=(5000, 3))
    grid = Grid.build(np.zeros(3), np.ones(3), 0.1)
    order = morton_order(x, grid)
    assert np.array_equal(np.sort(order), np.arange(5000))
    c = np.floor(x[order] / 0.1).astype(int)
    # consecutive particles mostly share a cell or touch a neighbour cell
    step = np.abs(np.diff(c, axis=0)).max(axis=1)
    assert np.mean(step <= 1) > 0.9


def test_active_transpose_matches_a_search_from_the_sources():
    """Restricting fluid-wall lists to the walls that occur and transposing them gives the
    wall-fluid lists a search from those walls gives."""
    from rheosph.neighbors import active_transpose

    rng = np.random.default_rng(5)
    lo, hi = np.zeros(3), np.ones(3)
    fluid = rng.uniform(0.3, 0.7, size=(600, 3))
    walls = rng.uniform(0.0, 1.0, size=(2000, 3))
    h = 0.08
    grid = Grid.build(lo, hi, h)
    fb = query(fluid, walls, bin_points(walls, grid), grid, h)
    active, local, bf = active_transpose(fb, walls.shape[0])
    counts = np.bincount(fb.idx, minlength=walls.shape[0])
    np.testing.assert_array_equal(active, np.flatnonzero(counts))
    np.testing.assert_array_equal(active[local.idx], fb.idx)  # same pairs, local numbering
    ref = brute_force(walls[active], fluid, h)
    got = _as_sets(bf)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref))
    # a kept work array gives the same, and is all -1 again after each call
    work = np.full(walls.shape[0], -1, dtype=np.int64)
    for lists in (fb, query(fluid[:300], walls, bin_points(walls, grid), grid, h), fb):
        again = active_transpose(lists, walls.shape[0], work)
        fresh = active_transpose(lists, walls.shape[0])
        for a, b in zip((again[0], again[1].idx, again[2].start, again[2].idx),
                        (fresh[0], fresh[1].idx, fresh[2].start, fresh[2].idx)):
            np.testing.assert_array_equal(a, b)
        assert np.all(work == -1)


def test_max_relative_displacement_ignores_common_motion():
    from rheosph.neighbors import max_relative_displacement

    rng = np.random.default_rng(6)
    x0 = rng.uniform(0, 1, (5000, 3))
    d = rng.normal(scale=1e-3, size=(5000, 3))
    x = x0 + d + [0.3, -2.0, 5.0]  # plus a common shift
    expected = np.sqrt(((d - d.mean(0)) ** 2).sum(1)).max()
    assert max_relative_displacement(x, x0) == pytest.approx(expected, rel=1e-9)
    # two references in one pass (the step's Verlet test and lifetime estimate), as float32
    from rheosph.neighbors.grid import max_relative_displacements
    x1 = (x0 + 0.5 * d).astype(np.float32)
    both = max_relative_displacements(x, x0.astype(np.float32), x1)
    assert both == (max_relative_displacement(x, x0.astype(np.float32)), max_relative_displacement(x, x1))
    assert both[1] == pytest.approx(np.sqrt(((0.5 * d - (0.5 * d).mean(0)) ** 2).sum(1)).max(), rel=1e-4)


@pytest.mark.parametrize("skin", [0.0, 0.1])
def test_step_lists_equal_a_fresh_search_through_a_dam_break(skin):
    """The fluid-fluid lists each step works with (Verlet lists filtered to h, or a search at h
    when they would not last) hold exactly the pairs a fresh search at h finds, step after
    step of a collapsing column, across re-sorts."""
    from rheosph import Simulation, load_scene

    sim = Simulation(load_scene("default", overrides=["particles.spacing=0.05", f"neighbors.skin={skin}",
                                                      "neighbors.sort_every=5", "time.end=1"]))
    stepper, search = sim._stepper, sim._stepper.search
    for _ in range(60):
        sim.step()
        d = stepper.discretise(sim.particles)
        x = sim.particles.x
        ref = query(x, x, bin_points(x, search.grid_exact), search.grid_exact, search.h, exclude_self=True)
        np.testing.assert_array_equal(d.ff_start, ref.start)
        got = [np.sort(d.ff_idx[d.ff_start[i]:d.ff_start[i + 1]]) for i in range(x.shape[0])]
        assert all(np.array_equal(a, b) for a, b in zip(got, _as_sets(ref)))
    if skin > 0.0:
        assert search.searches < sim.step_count + 60  # the lists were kept on some steps


def test_no_wall_search_where_no_wall_is_near():
    """``any_point_near``: False only when no boundary point lies within one cell edge (at
    least the support) of any query point, checked by brute force on random clouds near and
    far from a floor of points; the fluid-boundary lists of a free-falling column are then
    empty without a search."""
    from rheosph.neighbors.grid import Grid, any_point_near, bin_points

    rng = np.random.default_rng(7)
    h = 0.1
    grid = Grid.build(np.zeros(3), np.full(3, 2.0), h, (False, False, False))
    xb = np.column_stack([rng.uniform(0, 2, 500), rng.uniform(0, 2, 500), rng.uniform(0, 0.05, 500)])
    cells = bin_points(xb, grid)
    seen = set()
    for trial in range(60):
        gap = rng.uniform(0.0, 0.5)
        x = np.column_stack([rng.uniform(0.5, 1.5, 50), rng.uniform(0.5, 1.5, 50), 0.05 + gap + rng.uniform(0, 0.3, 50)])
        near = any_point_near(cells, grid, x)
        closest = np.sqrt(((x[:, None, :] - xb[None, :, :]) ** 2).sum(-1)).min()
        if not near:
            assert closest > np.min(grid.cell)
        if closest <= h:
            assert near
        seen.add(near)
    assert seen == {True, False}
    assert any_point_near(cells, grid, np.array([[1.0, 1.0, np.nan]]))
    # points far outside the grid are clamped into its border cells, not lost to an overflow
    assert any_point_near(cells, grid, np.array([[1.0, 1.0, -1e300]]))  # below the floor's cells
    assert not any_point_near(cells, grid, np.array([[1.0, 1.0, 1e300]]))
    periodic = Grid.build(np.zeros(3), np.full(3, 2.0), h, (True, False, False))
    assert any_point_near(bin_points(xb, periodic), periodic, np.array([[1.0, 1.0, 1.9]]))
