"""Fluid-fluid and fluid-boundary neighbour lists of a simulation, step after step: cell
searches on a fixed grid, Verlet lists when they pay, and the active wall particles."""

import numpy as np

from .grid import Grid, NeighborList, active_transpose, any_point_near, bin_points, max_relative_displacements, query
from .zsort import morton_order

__all__ = ["NeighborSearch"]


class NeighborSearch:
    """Fluid-fluid and fluid-boundary neighbour lists on a fixed grid.

    Static boundary particles are binned once. The fluid-fluid pairs come from Verlet lists
    when they pay: a cell search for pairs within ``h + skin``, kept while no two particles
    can have moved ``skin`` closer to each other (twice ``max_relative_displacement`` below
    ``skin``); each step then only keeps the pairs within ``h`` and computes their gradient
    factors (``sph.within_support``). When the last step's relative displacement says lists
    would last fewer than ``min_lifetime`` steps (a violent flow), the cells are searched
    for pairs within ``h`` instead, on a grid of cells of ``h``: a search with a skin costs
    more than one without, and it would be repeated every step anyway. Only the boundary
    particles within reach of the fluid ("active") take part in a step: their fluid
    neighbours come from transposing the fluid-boundary lists (searched every step, unless no
    boundary particle lies in the cells around the fluid's bounding box), so walls far from
    the fluid (most of a large container) cost nothing per step.

    Parameters
    ----------
    grid : Grid with cells of at least ``h + skin`` (Verlet searches)
    xb : (Nb,3) boundary positions [m]
    h : support radius [m]
    kernel : kernel id (``rheosph.kernels.kernel_id``), for the gradient factors
    skin : Verlet skin [m] (0: a search at h every step)
    grid_exact : Grid with cells of at least ``h`` (searches without skin); default ``grid``
    min_lifetime : steps the Verlet lists must be expected to last to be used
    """

    def __init__(self, grid: Grid, xb: np.ndarray, h: float, kernel: int = 0, skin: float = 0.0,
                 grid_exact: Grid = None, min_lifetime: float = 3.0):
        self.grid = grid
        self.grid_exact = grid if grid_exact is None else grid_exact
        self.h = float(h)
        self.kernel = int(kernel)
        self.skin = float(skin)
        self.min_lifetime = float(min_lifetime)
        self.xb = np.ascontiguousarray(xb, dtype=np.float64).reshape(-1, 3)
        self.boundary_cells = bin_points(self.xb, self.grid_exact)
        self._transpose_work = np.full(self.xb.shape[0], -1, dtype=np.int64)  # see active_transpose
        self._pairs = {"ff": 0, "fb": 0}  # last pair counts: the next query's capacity
        self._verlet = None  # (lists, skin they were searched with)
        self._x_ref = None
        self._x_prev = None
        self._plan = None
        self.searches = 0  #: cell searches of the fluid-fluid pairs so far

    @classmethod
    def for_domain(cls, lo, hi, periodic, xb: np.ndarray, h: float, kernel: int = 0, skin: float = 0.0):
        """The search over the domain [``lo``, ``hi``] [m] (``periodic``: three bools) for the
        support ``h`` [m]: the Verlet searches on cells of h + ``skin`` [m], the others on cells
        of h. Where a periodic axis is too short for cells of h + skin the skin is dropped (a
        search at h every step)."""
        grid = Grid.build(lo, hi, h, periodic)
        try:
            grid_skin = Grid.build(lo, hi, h + skin, periodic) if skin > 0.0 else grid
        except ValueError:  # a periodic axis too short for cells of h + skin: no Verlet lists
            skin, grid_skin = 0.0, grid
        return cls(grid_skin, xb, h, kernel, skin, grid_exact=grid)

    def boundary_self(self):
        """Boundary-boundary lists (self included), for the boundary volumes."""
        return query(self.xb, self.xb, self.boundary_cells, self.grid_exact, self.h)

    def invalidate(self):
        """Forget the Verlet lists (the particles were re-sorted)."""
        self._verlet = None
        self._x_prev = None
        self._plan = None

    def stale(self, x) -> bool:
        """Whether the next ``update`` will search the cells."""
        if self._plan is None:
            self._plan = self._decide(x)
        return self._plan[0]

    def _decide(self, x):
        """(search?, skin to search with) for positions ``x``."""
        use_skin = self.skin
        last = self.skin > 0.0 and self._x_prev is not None and self._x_prev.shape == x.shape
        kept = not (self._verlet is None or self._verlet[1] <= 0.0 or self._x_ref.shape != x.shape)
        step = moved = 0.0
        if last or kept:  # the displacements since the last step and since the lists were made: one pass
            a = self._x_prev if last else self._x_ref
            da, db = max_relative_displacements(x, a, self._x_ref if kept else a)
            step, moved = (da if last else 0.0), (db if kept else 0.0)
        if last and step > 0.0 and self.skin / (2.0 * step) < self.min_lifetime:
            use_skin = 0.0
        if not kept:
            return True, use_skin
        return 2.0 * moved >= self._verlet[1], use_skin

    def update(self, x: np.ndarray):
        """Neighbour lists for fluid positions ``x`` [m].

        Returns ``(ff, fb, bf, active)``: fluid-fluid lists of the pairs within h, or Verlet
        lists of the pairs within h + skin (``sph.within_support`` keeps those within h),
        without the self pair (``self_pair=False`` for ``within_support``);
        fluid-boundary lists (pairs within h) whose indices count within ``active``, the
        boundary particles with a fluid neighbour; and the fluid neighbours of each active
        boundary particle.
        """
        search, skin = self._plan if self._plan is not None else self._decide(x)
        self._plan = None
        if search:
            self._verlet = None  # drop the old lists before the new ones are made (peak memory)
            grid = (self.grid if skin > 0.0 else self.grid_exact).covering(x)  # the fluid's block of cells
            lists = query(x, x, bin_points(x, grid), grid, self.h + skin, exclude_self=True,
                          capacity=self._capacity("ff"))
            self._pairs["ff"] = lists.idx.shape[0]
            self._verlet = (lists, skin)
            self._x_ref = x.astype(np.float32)  # the displacement test needs no more
            self.searches += 1
        if self.skin > 0.0:
            if self._x_prev is None or self._x_prev.shape != x.shape:
                self._x_prev = np.empty(x.shape, dtype=np.float32)
            self._x_prev[:] = x
        if any_point_near(self.boundary_cells, self.grid_exact, x):
            fb = query(x, self.xb, self.boundary_cells, self.grid_exact, self.h, capacity=self._capacity("fb"))
        else:  # no wall within a cell of the fluid (a body falling free): nothing to search
            fb = NeighborList(np.zeros(x.shape[0] + 1, dtype=np.int64), np.empty(0, dtype=np.int32))
        self._pairs["fb"] = fb.idx.shape[0]
        active, fb, bf = active_transpose(fb, self.xb.shape[0], self._transpose_work)
        return self._verlet[0], fb, bf, active

    @property
    def exact(self) -> bool:
        """Whether the fluid-fluid lists of the last ``update`` hold only pairs within h
        (a search without skin: ``sph.within_support`` need not filter them)."""
        return self._verlet is not None and self._verlet[1] <= 0.0

    def _capacity(self, kind: str) -> int:
        last = self._pairs[kind]
        return last + last // 16 + 1024 if last else 0

    def sort_order(self, x: np.ndarray) -> np.ndarray:
        """Z-order permutation of the fluid particles."""
        return morton_order(x, self.grid)

    def checkpoint_state(self) -> dict:
        """What the next ``update`` depends on, as arrays: the Verlet lists and the skin they
        were searched with, their reference positions, the last step's positions (the choice
        of the skin) and the pair counts (the next queries' capacity). ``restore_state`` of the
        same dictionary makes the next step search or filter exactly as this one would."""
        out = {"pairs": np.array([self._pairs["ff"], self._pairs["fb"], self.searches], dtype=np.int64)}
        if self._verlet is not None:
            lists, skin = self._verlet
            out.update(verlet_start=lists.start, verlet_idx=lists.idx, verlet_skin=np.float64(skin),
                       x_ref=self._x_ref)
        if self._x_prev is not None:
            out["x_prev"] = self._x_prev
        return out

    def restore_state(self, state: dict) -> None:
        """Undo ``checkpoint_state``: set the lists and positions it saved (copies)."""
        ff, fb, searches = (int(a) for a in state["pairs"])
        self._pairs = {"ff": ff, "fb": fb}
        self.searches = searches
        self._plan = None
        self._verlet = None
        self._x_ref = None
        if "verlet_start" in state:
            lists = NeighborList(np.array(state["verlet_start"], dtype=np.int64),
                                 np.array(state["verlet_idx"], dtype=np.int32))
            self._verlet = (lists, float(state["verlet_skin"]))
            self._x_ref = np.array(state["x_ref"], dtype=np.float32)
        self._x_prev = np.array(state["x_prev"], dtype=np.float32) if "x_prev" in state else None
