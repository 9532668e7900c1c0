"""Deterministic runs: the same scene, on the same machine and thread count, gives
bit-identical particle arrays (the parallel loops gather and write their own row; the
reductions of the solvers are split over the threads in a fixed way)."""

import numpy as np

from rheosph import Simulation, load_scene


def _run(tested_axes=False):
    sim = Simulation(load_scene({
        "particles": {"spacing": 0.025},
        "material": {"rheology": {"model": "carreau_yasuda", "mu0": 2.0, "mu_inf": 0.2, "K": 1.0, "alpha": 0.5,
                                  "n": -0.5}},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [0.15, 0.15, 0.3]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [0.45, 0.15, 0.45]}],
        "time": {"end": 0.05},
    }))
    if tested_axes:  # the kernels' specialisation with the minimum image, each axis tested and open
        sim._stepper.period = np.zeros(3)
    sim.run()
    return sim


def test_rerun_is_bit_identical():
    a, b = _run(), _run()
    assert a.step_count == b.step_count > 10
    for name in ("x", "v", "rho", "p", "mu", "gamma_dot", "grad_v", "a_visc"):
        assert getattr(a.particles, name).tobytes() == getattr(b.particles, name).tobytes(), name
    assert a.boundary.p.tobytes() == b.boundary.p.tobytes()
    assert [st.viscosity_iterations for st in a.stats] == [st.viscosity_iterations for st in b.stats]
    assert any(st.viscosity_iterations > 0 for st in a.stats)


def test_kernels_without_periodic_axes_match_the_minimum_image_version():
    """A domain without periodic axes runs the kernels compiled for ``period = None``
    (``sph.pair_offset``); the version that tests each axis gives the same run, up to the
    rounding of the differently compiled arithmetic."""
    a, b = _run(), _run(tested_axes=True)
    assert a._stepper.period is None
    assert a.step_count == b.step_count > 10
    for name in ("x", "v", "rho", "p", "mu", "a_visc"):
        got, ref = getattr(a.particles, name), getattr(b.particles, name)
        scale = np.abs(ref).max()
        assert np.abs(got - ref).max() <= 1e-9 * scale, name
    assert np.abs(a.boundary.p - b.boundary.p).max() <= 1e-9 * np.abs(b.boundary.p).max()
