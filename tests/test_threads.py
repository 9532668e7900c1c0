"""The thread count of the steps: results do not depend on it, and ``threads = "auto"``
picks the faster count from the step times it is given."""

import numpy as np
import pytest

from rheosph import Simulation, load_scene
from rheosph.threads import ThreadTuner, available_threads, parse_threads

MANY = available_threads()
needs_threads = pytest.mark.skipif(MANY < 2, reason="Numba has one thread here (NUMBA_NUM_THREADS)")

#: a Carreau-Yasuda column with the implicit solve (the stored matrix, CG) and a water dam
#: break (pressure solve, explicit Morris viscosity), both with walls
SCENES = [
    ("paper/water-column-implicit", ["particles.spacing=0.1", "time.mode=fixed", "time.dt=1e-3"]),
    ("default", ["particles.spacing=0.04"]),
]


@needs_threads
@pytest.mark.parametrize("name,overrides", SCENES, ids=[s[0] for s in SCENES])
def test_switching_threads_every_step_gives_the_one_thread_run_bit_for_bit(name, overrides):
    runs = []
    for switching in (False, True):
        sim = Simulation(load_scene(name, overrides=overrides), threads=1)
        for k in range(12):
            sim.threads.current = (MANY if k % 2 else 1) if switching else 1
            sim.step()
        runs.append(np.concatenate([sim.particles.x, sim.particles.v, sim.particles.p[:, None]], axis=1))
    assert np.array_equal(runs[0], runs[1])


class _Clock:
    """Step wall times [s] as a function of the thread count the tuner set."""

    def __init__(self, tuner, seconds):
        self.tuner, self.seconds = tuner, seconds

    def steps(self, n):
        for _ in range(n):
            count = self.tuner.before_step()
            self.tuner.after_step(self.seconds(count))


@needs_threads
def test_auto_picks_the_faster_count_and_tries_again_when_steps_slow_down():
    tuner = ThreadTuner("auto", trial_steps=3, interval=1e9, slower=1.5, skip=2)
    load = {"busy": False}
    clock = _Clock(tuner, lambda n: (0.02 if n == 1 else 0.05) if load["busy"] else (0.02 if n == 1 else 0.01))
    clock.steps(2 + 3 + 4)  # the skipped steps, 3 timed on all threads, then 1 + 3 on one
    assert len(tuner.choices) == 1 and tuner.choices[0][1] == MANY
    assert tuner.choices[0][2] == {MANY: 0.01, 1: 0.02}
    clock.steps(20)
    assert len(tuner.choices) == 1 and tuner.current == MANY  # no trial while nothing changes
    load["busy"] = True  # another process takes a core: the steps on all threads get 5x slower
    clock.steps(3 + 4)
    assert len(tuner.choices) == 2 and tuner.choices[1][1] == 1
    assert tuner.current == 1


def test_a_fixed_count_is_kept_and_bad_counts_are_refused():
    tuner = ThreadTuner(1)
    assert not tuner.tuning
    for _ in range(5):
        assert tuner.before_step() == 1
        tuner.after_step(0.01)
    assert tuner.choices == []
    assert parse_threads("auto") == "auto" and parse_threads(str(MANY)) == MANY
    for bad in ("0", str(MANY + 1), "two", "1.5", None):
        with pytest.raises(ValueError, match=f"from 1 to {MANY}"):
            parse_threads(bad)
