"""Simulation: the conductor. It builds the particles and solvers from a scene,
owns the state and the clock, and calls the step; it does no physics itself.

Writers and progress bars reach it only as callbacks handed to ``run``.
"""

import hashlib

import numpy as np

from . import viscosity, warmup
from .boundary import wall_particles, wall_rest_density
from .boundary.confine import BoxConfinement
from .errors import SimulationError
from .kernels import get_kernel, kernel_id
from .neighbors import NeighborSearch
from .pressure import EquationOfState, PressureProjection
from .scene import build_particles
from .sph import lattice_gradient_scale, lattice_mass
from .state import ParticleState
from .threads import ThreadTuner
from .timestep import StepControl, Stepper, StepSettings


#: a solve counts as unconverged (for ``max_unconverged_steps``) when it ends above this
#: many times its tolerance
UNCONVERGED_FACTOR = 10.0


class Simulation:
    """A fluid simulation built from a scene.

    Parameters
    ----------
    scene : rheosph.scene.Scene
        Validated scene (``rheosph.load_scene``).
    threads : "auto" or int
        Numba threads of the steps: ``"auto"`` (default) times steps on all of Numba's
        threads and on one and runs on the faster, again every 30 s of wall time
        (``rheosph.threads.ThreadTuner``); a number fixes it (1 to ``NUMBA_NUM_THREADS``).
        The results do not depend on it.

    Attributes
    ----------
    particles : ParticleState
        Fluid particle fields (numpy arrays; ``x``, ``v``, ``rho``, ``p``, ``mu``, ``gamma_dot``).
    boundary : BoundaryState
        Static boundary particles (``x``, ``volume``, ``psi``).
    time : float
        Simulated time [s].
    step_count : int
        Steps taken.
    stats : list of StepStats
        One record per step.
    """

    def __init__(self, scene, threads="auto"):
        self.scene = scene
        self.threads = ThreadTuner(threads)
        pc, mat, tc = scene.particles, scene.material, scene.time
        projection = scene.solver == "implicit"
        warmup.compile_elsewhere(warmup.profile_for(scene))  # a fresh install: compiled by other processes
        init = build_particles(scene)
        self.spacing = float(pc.spacing)
        self.h = float(pc.h)
        self.rho0 = float(mat.density)
        self.mass = lattice_mass(self.rho0, self.spacing, self.h, get_kernel(pc.kernel)[0])
        kid = kernel_id(pc.kernel)

        periodic = tuple(bool(p) for p in getattr(scene.domain, "periodic", (False, False, False))) \
            if scene.domain is not None else (False, False, False)
        self.domain = (np.asarray(init.domain_min, float), np.asarray(init.domain_max, float), periodic)
        search = NeighborSearch.for_domain(*self.domain, init.boundary_x, self.h, kid,
                                           float(scene.neighbors.skin) * self.h)
        self.particles = ParticleState(init.fluid_x, init.fluid_v, self.rho0)
        mu0 = viscosity.zero_shear_viscosity(mat)
        self.particles.mu[:] = mu0
        self._assemble(scene, init, search, kid, periodic, projection)
        if any(getattr(f, "packing", "lattice") == "rings" for f in scene.fluid):
            # rings hold a little more or less than one particle per spacing^3 (the
            # rheometer's Couette cell: 0.11 % more), which a full, closed container
            # cannot shed: the density solve then stopped at its iteration cap every step
            # (measured: 100 iterations, mean compression 1.8 eta). The mass is refitted so
            # that the median particle starts at rho0, as the lattice mass does on the lattice
            self._stepper.discretise(self.particles)
            self.mass *= self.rho0 / float(np.median(self.particles.rho))
            self.particles = ParticleState(init.fluid_x, init.fluid_v, self.rho0)
            self.particles.mu[:] = mu0
            self._assemble(scene, init, search, kid, periodic, projection)

        self._control = StepControl(tc, self.spacing, self.rho0, self._accel, periodic,
                                    self._stepper.viscosity.time_step_limit(self.h, self.rho0, mu0))
        self._dt = self._control.first(self.particles.x)
        self.time = 0.0
        self.step_count = 0
        self.stats = []
        self._unconverged = [0, 0]  # steps in a row whose density / viscosity solve stopped unconverged
        # the walls are rebuilt from the scene on a resume; this digest tells if they came out different
        self._boundary_digest = hashlib.sha256(np.ascontiguousarray(self.boundary.x).tobytes()).digest()

    def _assemble(self, scene, init, search, kid, periodic, projection):
        """The wall particles, the solvers and the stepper for the particle mass ``self.mass``
        [kg] (the lattice walls' volume is m / rho0), attached to ``self.particles``."""
        pc, mat, tc = scene.particles, scene.material, scene.time
        bb, period = search.boundary_self(), search.grid_exact.period
        # box and cylinder walls continue the fluid's lattice or rings: the lattice volume m / rho0
        lattice_walls = [k for k, b in enumerate(scene.boundary) if b.type in ("box", "cylinder")]
        self.boundary = wall_particles(search.xb, bb, self.h, kid, period, self.rho0,
                                       np.isin(init.boundary_object, lattice_walls), self.mass / self.rho0)
        for k, obj in enumerate(scene.boundary):  # moving walls (sliding in place)
            mine = init.boundary_object == k
            if np.any(mine):
                self.boundary.v[mine] = obj.surface_velocity(search.xb[mine])
                self.boundary.omega[mine] = obj.angular_velocity_vector()
        rho_wall = wall_rest_density(search.xb, bb, self.h, kid, period, self.boundary.psi)

        if projection:
            pressure = PressureProjection.from_config(
                scene.pressure, rho_wall, lattice_gradient_scale(self.spacing, self.h, *get_kernel(pc.kernel)))
        else:
            pressure = EquationOfState.from_config(scene.pressure, rho_wall)
        visc = viscosity.from_config(scene.viscosity, mat, self.spacing, self.h, kid, tc.largest_step,
                                     implicit=projection)
        self.implicit_viscosity = visc.implicit
        confine = BoxConfinement(
            [(b.min, b.max, b.n_layers(pc.smoothing_ratio) * self.spacing, b.face_flags())
             for b in scene.boundary if b.type == "box"],
            margin=0.25 * self.spacing, periodic=periodic)
        self._accel = np.asarray(scene.forces.gravity, float) + np.asarray(scene.forces.body_acceleration, float)
        settings = StepSettings(self.h, self.mass, self.rho0, kid, self._accel, self.domain,
                                scene.neighbors.sort_every, scene.pressure.max_density_error)
        self._stepper = Stepper(search, self.boundary, pressure, visc, settings, confine)
        self._stepper.attach(self.particles)

    @property
    def dt(self) -> float:
        """Size of the next step [s]."""
        return self._dt

    def step(self, shear_rate: bool = True):
        """Advance one step; return its StepStats. Raises SimulationError on failure.

        ``shear_rate=False`` lets a step whose physics does not need the shear rate (a
        Newtonian fluid with explicit viscosity) leave ``particles.gamma_dot`` as it was."""
        t0 = self.time
        self.threads.before_step()
        st = self._stepper.step(self.particles, self._dt, self.step_count, self.time, shear_rate)
        self.threads.after_step(st.wall_time)
        self.time = st.t
        self.step_count += 1
        self.stats.append(st)
        self._dt = self._control.next(self.particles.x, self.particles.v, self._dt)
        self._check_convergence(st, t0)
        return st

    def _check_convergence(self, st, t0: float) -> None:
        """Fail the run when a solver stopped far from converged for ``max_unconverged_steps``
        steps in a row (``pressure.*``: the density solve at ``max_iterations`` with its average
        error above ``UNCONVERGED_FACTOR`` eta; ``viscosity.*``: the implicit solve with its
        residual above that factor times its ``tolerance``); 0 never fails. A solve that
        stagnates just above its tolerance is no instability (the Carreau-Yasuda channel of
        tests/test_viscosity.py ends 22 steps in a row at 1.14 eta and matches its reference)."""
        pc, vc = self.scene.pressure, self.scene.viscosity
        f = UNCONVERGED_FACTOR
        bad = (not st.pressure_converged and not st.density_error_avg <= f * pc.eta,
               self.implicit_viscosity and not st.viscosity_residual <= f * vc.tolerance)
        self._unconverged = [n + 1 if b else 0 for n, b in zip(self._unconverged, bad)]
        for k, (n, limit) in enumerate(zip(self._unconverged, (pc.max_unconverged_steps, vc.max_unconverged_steps))):
            if limit and n >= limit:  # the message is formatted only here (a step's cost otherwise)
                what = (f"the pressure projection stopped at pressure.max_iterations = {pc.max_iterations} with a "
                        f"density error of {st.density_error_avg:.3g}, above {f:g} pressure.eta = {f * pc.eta:g},"
                        if k == 0 else
                        f"the viscosity solve stopped with a residual of {st.viscosity_residual:.3g}, above {f:g} "
                        f"viscosity.tolerance = {f * vc.tolerance:g},")
                raise SimulationError(st.step, t0, f"{what} for {n} steps in a row (*.max_unconverged_steps = "
                                      f"{limit}): the solver does not converge at this time step")

    def checkpoint_state(self) -> dict:
        """The whole state the next step depends on, as a flat dict of numpy arrays
        (``"particles/x"``, ``"search/verlet_idx"``, ``"sim/clock"``, ...): the particle fields,
        the stepper's history (``Stepper.checkpoint_state``), time, dt, step count and the
        solver-failure counters. The arrays are the live ones, not copies: write them out
        before the next step. ``restore_state`` on a Simulation built from the same scene
        continues bit for bit (same machine, same thread count)."""
        state = {f"particles/{f.name}": getattr(self.particles, f.name) for f in self.particles.fields}
        state.update(self._stepper.checkpoint_state())
        state["sim/clock"] = np.array([self.time, self._dt], dtype=np.float64)  # [s]
        state["sim/counters"] = np.array([self.step_count, *self._unconverged], dtype=np.int64)
        state["sim/boundary_sha256"] = np.frombuffer(self._boundary_digest, dtype=np.uint8)
        return state

    def restore_state(self, state: dict, dt_factor: float = 1.0) -> None:
        """Continue from ``checkpoint_state`` (a dict with the same keys, e.g. read back from a
        file). ``dt_factor`` scales the next step (a retry with a smaller step). Raises
        ValueError when the state does not fit this simulation (other particle counts, other
        walls: a changed scene or mesh file)."""
        n = self.particles.n
        got = int(np.shape(state["particles/x"])[0])
        if got != n:
            raise ValueError(f"the checkpoint has {got} fluid particles, the scene builds {n}")
        if bytes(np.asarray(state["sim/boundary_sha256"], dtype=np.uint8)) != self._boundary_digest:
            raise ValueError("the scene's wall particles differ from the checkpoint's (a changed scene or mesh file)")
        for f in self.particles.fields:
            setattr(self.particles, f.name, np.array(state[f"particles/{f.name}"], dtype=np.float64, order="C"))
        self._stepper.restore_state(state)
        self.time, dt = (float(a) for a in state["sim/clock"])
        self._dt = dt * float(dt_factor)
        self.step_count, *self._unconverged = (int(a) for a in state["sim/counters"])

    def run(self, until=None, callbacks=(), max_steps=None):
        """Step until simulated time ``until`` [s] (default: the scene's time.end), or until
        ``max_steps`` steps more were made.

        Each ``callback(sim, stats)`` is called after every step. In adaptive mode the
        run lands on ``until``: when less than two steps are left, it takes two equal ones.

        A callback may have a method ``wants_fields(t) -> bool``: whether it reads the
        particle fields after a step that ends at simulated time t [s]. A field that costs
        a sweep of its own and feeds nothing in the step (the shear rate of a Newtonian
        fluid under explicit viscosity) is then computed only on the steps some callback
        wants, and on the last step of the run; a callback without the method is taken to
        read the fields after every step.
        """
        end = float(self.scene.time.end if until is None else until)
        tol = 1e-9 * max(self._dt, 1e-12)
        last = None if max_steps is None else self.step_count + int(max_steps)
        while self.time < end - tol and (last is None or self.step_count < last):
            left = end - self.time
            if not self._control.fixed and left < 2.0 * self._dt:
                # two even steps to the end rather than a full one and a sliver: the density
                # solve removes the compression it finds within the step it is given, so a
                # sliver of a step turns an error of eta into a velocity kick of order
                # eta spacing / dt (measured: a tank at rest with the Table 3 fluid whose
                # kinetic energy jumped 1.97 times in the last step)
                self._dt = left if left < self._dt + tol else 0.5 * left
            t_next = self.time + self._dt
            shear = t_next >= end - tol or any(
                cb.wants_fields(t_next) if hasattr(cb, "wants_fields") else True for cb in callbacks)
            st = self.step(shear_rate=shear)
            for cb in callbacks:
                cb(self, st)
        return self
