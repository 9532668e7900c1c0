"""One time step in the order of the paper's Algorithm 2, and the step-size rule.

neighbours -> density and alpha_i (Eq. 6, 21) -> divergence solve (DFSPH) ->
v* = v + dt a_ext (Eq. 11) -> pressure projection (Algorithm 1) -> viscosity (Sec. 5) ->
x(t+dt) = x + dt v(t+dt) (symplectic Euler) -> checks and statistics; ``Stepper.step``
is that list of calls, each phase timed.
"""

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .diagnostics import StepStats, check_particles, kinetic_energy
from .errors import SimulationError
from .linalg import add_uniform, combine
from .neighbors import NeighborList
from .sph import Discretisation, density_alpha_walls, within_support

#: the fluid pairs' kernel gradients are stored for the pressure solve's sweeps (3 float32 a
#: pair, ``within_support``) while they take at most 64 MiB, about 230,000 fluid particles at
#: 24 pairs each; the sweeps then read them instead of gathering the neighbours' positions
#: (the paper's column: D v 0.25-0.40 against 0.50-0.64 ms, the pressure acceleration
#: 0.12-0.20 against 0.29-0.48 ms, docs/performance.md). Above, the 12 bytes a pair (about
#: 290 a particle) would break the budget of 1 KB a particle at 1M particles, and the sweeps
#: use the factors dW/r and the positions
GRADIENT_PAIRS = (64 << 20) // 12
#: the same budget when each pair also stores its geometric Morris weight (16 bytes a pair,
#: about 175,000 fluid particles; a viscosity solver with ``pair_weights`` asks for them)
WEIGHTED_PAIRS = (64 << 20) // 16


def cfl_time_step(v: np.ndarray, spacing: float, cfl: float, dt_min: float, dt_max: float,
                  p_max: float = 0.0, rho0: float = 1.0, pressure_cfl: float = 0.0) -> float:
    """The adaptive step [s]: the smaller of ``cfl * spacing / max|v|`` and, when
    ``pressure_cfl`` > 0 and ``p_max`` [Pa] > 0, ``pressure_cfl * spacing / sqrt(p_max / rho0)``,
    clamped to [dt_min, dt_max].

    The second limit is the step of a wave of speed sqrt(p_max / rho0): a column of fluid
    under a hydrostatic pressure p_max has lattice modes that grow at about that speed over
    the spacing, and the step must resolve them (docs/method.md, "Water at rest"). Pass
    the hydrostatic estimate (:func:`hydrostatic_pressure_estimate`), not the solver's
    pressure: that carries the velocity corrections of the step, which grow as dt shrinks
    (measured: the limit then fed on itself down to 2e-5 s)."""
    vmax = math.sqrt(float(np.max(np.einsum("ij,ij->i", v, v)))) if v.shape[0] else 0.0
    dt = cfl * spacing / vmax if vmax > 0.0 else dt_max
    dt = min(dt, pressure_time_step(spacing, p_max, rho0, pressure_cfl))
    return min(max(dt, dt_min), dt_max)


def pressure_time_step(spacing: float, p_max: float, rho0: float, pressure_cfl: float) -> float:
    """``pressure_cfl * spacing / sqrt(p_max / rho0)`` [s]; inf when ``pressure_cfl`` or
    ``p_max`` [Pa] is not positive (the limit off, or no pressure)."""
    if pressure_cfl > 0.0 and p_max > 0.0:
        return pressure_cfl * spacing / math.sqrt(p_max / rho0)
    return math.inf


def hydrostatic_pressure_estimate(x: np.ndarray, accel, rho0: float) -> float:
    """rho0 |a| times the depth of the fluid along ``accel`` (3,) [m/s^2]: the largest
    pressure [Pa] of the fluid at rest. The depth is between the 0.1 and 99.9 percentiles
    of the particles' coordinate along ``accel``, so a few splashed particles do not cut
    the step."""
    a = np.asarray(accel, dtype=np.float64)
    g = float(np.linalg.norm(a))
    if g == 0.0 or x.shape[0] == 0:
        return 0.0
    lo, hi = np.percentile(x @ (a / g), [0.1, 99.9])
    return rho0 * g * float(hi - lo)


class StepControl:
    """The step-size rule of a ``[time]`` table ``cfg`` (``rheosph.scene.schema.TimeConfig``):
    ``cfg.dt`` every step (``mode = "fixed"``), or adaptive: ``cfl_time_step`` with the
    pressure limit of the hydrostatic estimate, clamped to [dt_min, dt_max].

    Parameters
    ----------
    cfg : TimeConfig
    spacing : float, particle spacing [m]
    rho0 : float, rest density [kg/m^3]
    accel : (3,) external acceleration [m/s^2]; its components along the ``periodic`` axes
        are left out of the hydrostatic estimate (a body force along a periodic axis, a
        channel's drive, builds no hydrostatic pressure)
    periodic : three bools
    dt_limit : float, a further bound on the adaptive step [s] (the explicit viscous limit,
        ``time_step_limit`` of the viscosity solver; inf: none)
    """

    def __init__(self, cfg, spacing, rho0, accel, periodic, dt_limit=math.inf):
        self.cfg = cfg
        self.fixed = cfg.mode == "fixed"
        self.spacing = float(spacing)
        self.rho0 = float(rho0)
        self.accel = np.where(np.asarray(periodic, bool), 0.0, np.asarray(accel, float))
        self.dt_max = min(float(cfg.dt_max), dt_limit)  #: the largest adaptive step [s]

    def _pressure(self, x) -> float:
        """The hydrostatic estimate [Pa] for the pressure limit (0 when that limit is off)."""
        return hydrostatic_pressure_estimate(x, self.accel, self.rho0) if self.cfg.pressure_cfl > 0.0 else 0.0

    def first(self, x) -> float:
        """The first step [s] for the positions ``x`` (N,3) [m]: ``cfg.dt``; in adaptive mode
        cut to the pressure limit, then clamped to [dt_min, dt_max] as every later step."""
        tc = self.cfg
        dt = float(tc.dt)
        if not self.fixed:
            if tc.pressure_cfl > 0.0:
                dt = min(dt, pressure_time_step(self.spacing, self._pressure(x), self.rho0, tc.pressure_cfl))
            dt = min(max(dt, float(tc.dt_min)), self.dt_max)
        return dt

    def next(self, x, v, dt: float) -> float:
        """The step [s] after one of ``dt`` [s] that ended at positions ``x`` [m] and velocities
        ``v`` [m/s] (N,3): ``dt`` again in fixed mode, else ``cfl_time_step``."""
        if self.fixed:
            return dt
        tc = self.cfg
        return cfl_time_step(v, self.spacing, tc.cfl, tc.dt_min, self.dt_max, self._pressure(x), self.rho0,
                             tc.pressure_cfl)


class PhaseTimer:
    """Wall-clock seconds of the named phases of one step: ``with timer("pressure"): ...``;
    ``seconds`` maps each name to its time [s], ``total`` is the time since the timer was
    made."""

    def __init__(self):
        self.seconds = {}
        self._start = time.perf_counter()

    @contextmanager
    def __call__(self, name: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t

    @property
    def total(self) -> float:
        return time.perf_counter() - self._start


@dataclass(frozen=True)
class StepSettings:
    """The constants of a step (what ``Stepper`` needs besides its parts)."""

    h: float  #: kernel support radius [m]
    m: float  #: fluid particle mass [kg]
    rho0: float  #: rest density [kg/m^3]
    kernel: int  #: kernel id of W and dW (``rheosph.kernels.kernel_id``)
    accel: np.ndarray  #: (3,) external acceleration, gravity plus body acceleration [m/s^2]
    domain: tuple  #: (lo (3,) [m], hi (3,) [m], periodic (3,) bools): the failure checks and the wrap
    #: least number of steps between Z-order re-sorts (0 = never); a re-sort waits for a step
    #: that searches the cells anyway
    sort_every: int = 0
    max_density_error: float = math.inf  #: relative summation-density excess that fails the step


class Stepper:
    """Advances a ParticleState by one step with the given solvers.

    Parameters
    ----------
    search : NeighborSearch
    boundary : rheosph.state.BoundaryState
    pressure : pressure solver with ``prepare(d, rho, rho0)``, ``solve(d, rho, v, p, dt, rho0, shift)``,
        ``wall_pressure(out)``, ``attach(state)`` (its per-particle arrays follow a re-sort)
        and, when its ``divergence`` is set, ``solve_divergence(d, v, dt, rho0, first)``
    viscosity : viscosity solver with ``apply(d, v, rho, mu, gamma_dot, dt, shear_rate, grad_v, a_visc)``
        and ``attach(state)``; optionally ``begin_step(d, v, rho, gamma_dot, grad_v, divergence)``
        with ``gradient_at_start`` (the shear rate of the step's starting velocity, see
        ``divergence_free``)
    settings : StepSettings
    confine : callable ``confine(x, v) -> int`` applied after the position update, or None
    """

    def __init__(self, search, boundary, pressure, viscosity, settings: StepSettings, confine=None):
        self.search = search
        self.boundary = boundary
        self.pressure = pressure
        self.viscosity = viscosity
        self.confine = confine
        self.W = self.dW = int(settings.kernel)
        self.h = float(settings.h)
        self.m = float(settings.m)
        self.rho0 = float(settings.rho0)
        self.accel = np.asarray(settings.accel, dtype=np.float64)
        self.lo, self.hi, self.periodic = settings.domain
        # the kernels' periodic lengths: None without a periodic axis, so that they run their
        # specialisation without the minimum image (sph.pair_offset)
        self.period = search.grid.period if np.any(search.grid.period > 0.0) else None
        self.sort_every = int(settings.sort_every)
        self.max_density_error = float(settings.max_density_error)
        self._sorted_at = -(10**9)

    def attach(self, state) -> None:
        """Let the solvers attach what they keep per particle to ``state`` (one re-sort moves
        the fields and those arrays together)."""
        self.pressure.attach(state)
        self.viscosity.attach(state)

    # --- the phases of a step, in the order ``step`` calls them ---------------------------

    def resort(self, state, index: int) -> None:
        """Z-order re-sort of the particles (and of what the solvers attached) at most every
        ``sort_every`` steps, when the cells are searched anyway (a re-sort invalidates the
        Verlet lists)."""
        if self.sort_every and index - self._sorted_at >= self.sort_every and self.search.stale(state.x):
            state.permute(self.search.sort_order(state.x))
            self.search.invalidate()
            self._sorted_at = index

    def neighbourhoods(self, state):
        """Compact-hashing neighbour lists for the current positions. Returns ``(d, rho,
        gsum)``: the step's :class:`~rheosph.sph.Discretisation` and the fluid-fluid sums of
        the density and of alpha, made in the same pass as the pairs within h."""
        verlet, fb, bf, active = self.search.update(state.x)
        weights = bool(getattr(self.viscosity, "pair_weights", False))
        start, idx, ff_f, rho, gsum, ff_g = within_support(state.x, verlet.start, verlet.idx, self.m, self.h,
                                                           self.W, self.dW, self.period, exact=self.search.exact,
                                                           self_pair=False,
                                                           gradient_pairs=WEIGHTED_PAIRS if weights else GRADIENT_PAIRS,
                                                           morris_weights=weights)
        b = self.boundary
        d = Discretisation.build(state.x, b.x[active], NeighborList(start, idx), fb, bf, self.m, b.psi[active],
                                 b.volume[active], self.h, self.dW, self.period, active, ff_f, vb=b.v[active],
                                 wb=b.omega[active], ff_g=ff_g)
        return d, rho, gsum

    def density(self, d, rho, gsum, state) -> None:
        """The summation density ``state.rho`` (paper Eq. 6) and ``d.alpha`` (Eq. 21): the
        wall terms added to the fluid-fluid sums."""
        density_alpha_walls(d.x, d.xb, d.fb_start, d.fb_idx, d.psi_b, d.h, self.W, self.dW, d.period, d.m, gsum,
                            rho, d.alpha)
        state.rho[:] = rho

    def check_density(self, state, index: int, t: float) -> None:
        """Fail the step when the summation density exceeds rho0 by ``max_density_error``."""
        excess = (float(state.rho.max()) - self.rho0) / self.rho0 if state.n else 0.0
        if not excess <= self.max_density_error:  # also catches NaN
            raise SimulationError(index, t, f"density {100 * excess:.3g} % above rest density (bound "
                                  f"{100 * self.max_density_error:.3g} %, pressure.max_density_error): "
                                  "the solver is unstable at this time step")

    def divergence_free(self, d, state, dt: float) -> int:
        """DFSPH's divergence solve (a rheosph addition, see ``rheosph.pressure.projection``):
        the compressive divergence of v(t) removed; its iteration count (0 when off). A
        viscosity solve that takes its shear rate from v(t) (``begin_step``) gets it here,
        from the divergence solve's first sweep over the same pairs and velocities."""
        begin = getattr(self.viscosity, "begin_step", None)
        if begin is not None and not self.viscosity.gradient_at_start:
            begin = None
        if not self.pressure.divergence:
            if begin is not None:
                begin(d, state.v, state.rho, state.gamma_dot, state.grad_v)
            return 0

        def first(fluid_rows, wall_rows):
            begin(d, state.v, state.rho, state.gamma_dot, state.grad_v, (fluid_rows, wall_rows))

        return self.pressure.solve_divergence(d, state.v, dt, self.rho0,
                                              first=first if begin is not None else None).iterations

    def project(self, d, state, dt: float):
        """Algorithm 1, v* -> v**, and the wall particles' pressure; its ProjectionResult.
        ``shift`` tells the solve that v changed by the uniform dt a_ext since the divergence
        solve (its first density prediction then needs the wall pairs only)."""
        res = self.pressure.solve(d, state.rho, state.v, state.p, dt, self.rho0, shift=dt * self.accel)
        self.pressure.wall_pressure(self.boundary.p)
        return res

    def advect(self, state, dt: float, index: int, t: float) -> int:
        """x(t + dt) = x + dt v(t + dt) (symplectic Euler), kept inside box containers and
        wrapped on periodic axes, then checked; the number of confined particles."""
        combine(state.x, state.x, dt, state.v)
        confined = self.confine(state.x, state.v) if self.confine is not None else 0
        for a in range(3):
            if self.periodic[a]:
                state.x[:, a] = self.lo[a] + np.mod(state.x[:, a] - self.lo[a], self.hi[a] - self.lo[a])
        problem = check_particles(state.x, state.v, self.lo, self.hi, self.periodic)
        if problem is not None:
            raise SimulationError(index, t, problem)
        return confined

    def discretise(self, state):
        """The discretisation of the current positions, with ``state.rho`` and ``d.alpha``
        written (``neighbourhoods`` then ``density``, no re-sort): for diagnostics and tests
        that apply an operator to a state."""
        d, rho, gsum = self.neighbourhoods(state)
        self.density(d, rho, gsum, state)
        return d

    def step(self, state, dt: float, index: int, t: float, shear_rate: bool = True) -> StepStats:
        """Advance ``state`` in place from time t to t + dt [s]; return the step's statistics.
        ``shear_rate=False``: ``state.gamma_dot`` need not be updated where the step does
        not use it (see ``ExplicitViscosity.apply``)."""
        timer = PhaseTimer()
        with timer("neighbors"):
            self.resort(state, index)
            d, rho, gsum = self.neighbourhoods(state)
        with timer("density"):
            self.density(d, rho, gsum, state)
            self.check_density(state, index, t)
            self.pressure.prepare(d, state.rho, self.rho0)
        with timer("pressure"):
            div_it = self.divergence_free(d, state, dt)
            add_uniform(state.v, dt * self.accel)  # v* = v + dt a_ext (Eq. 11)
            proj = self.project(d, state, dt)
        with timer("viscosity"):  # Sec. 5: v** -> v(t + dt)
            vis_it, vis_res = self.viscosity.apply(d, state.v, state.rho, state.mu, state.gamma_dot, dt,
                                                   shear_rate, state.grad_v, state.a_visc)
        with timer("rest"):
            confined = self.advect(state, dt, index, t)
            ke = kinetic_energy(self.m, state.v)
        return StepStats(
            step=index, t=t + dt, dt=dt, pressure_iterations=proj.iterations,
            pressure_converged=int(proj.converged), density_error_avg=proj.density_error_avg,
            density_error_max=proj.density_error_max, divergence_iterations=div_it,
            viscosity_iterations=vis_it, viscosity_residual=vis_res, kinetic_energy=ke, confined=confined,
            wall_time=timer.total, timings=timer.seconds)

    def checkpoint_state(self) -> dict:
        """Everything of the stepper's history the next step reads, flat (``"search/x_ref"``,
        ``"pressure/pi_wall"``, ...): the neighbour search, the solvers' kept arrays (a solver
        without ``checkpoint_state`` keeps none), the wall pressure and the re-sort counter.
        The per-step scratch (``alpha``, the solvers' work arrays) is overwritten before it is
        read and is not saved (tests/test_checkpoint.py checks the resumed steps bit for bit)."""
        out = {"stepper/sorted_at": np.array([self._sorted_at], dtype=np.int64),
               "boundary/p": self.boundary.p}
        for name, part in (("search", self.search), ("pressure", self.pressure), ("viscosity", self.viscosity)):
            keep = getattr(part, "checkpoint_state", None)
            for key, value in (keep() if keep is not None else {}).items():
                out[f"{name}/{key}"] = value
        return out

    def restore_state(self, state: dict) -> None:
        """Undo ``checkpoint_state`` (``state``: the same flat keys)."""
        self._sorted_at = int(state["stepper/sorted_at"][0])
        p = np.asarray(state["boundary/p"], dtype=np.float64)
        if p.shape != self.boundary.p.shape:
            raise ValueError(f"the checkpoint has {p.shape[0]} boundary particles, the scene {self.boundary.n}")
        self.boundary.p[:] = p
        for name, part in (("search", self.search), ("pressure", self.pressure), ("viscosity", self.viscosity)):
            sub = {k.split("/", 1)[1]: v for k, v in state.items() if k.startswith(name + "/")}
            if sub and hasattr(part, "restore_state"):
                part.restore_state(sub)
