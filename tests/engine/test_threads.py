"""engine.threads: a batch's shares over Python threads, and their results stacked."""

import threading
import time

import numba
import numpy as np
import pytest

from rubbersheet.engine import builtin, dopri, threads
from rubbersheet.engine.simulate import initial_state
from rubbersheet.physics.vehicle import Vehicle


@pytest.mark.parametrize("n_threads", [1, 2, 5])
def test_every_share_once_in_order(n_threads):
    seen = []

    def work(c):
        seen.append(c)
        time.sleep(0.001 * (c % 3))
        return c * c

    assert threads.in_threads(work, 20, n_threads) == [c * c for c in range(20)]
    assert sorted(seen) == list(range(20))


def test_an_error_in_a_share_is_raised_in_the_caller():
    def work(c):
        if c == 3:
            raise ValueError("share 3")
        return c

    with pytest.raises(ValueError, match="share 3"):
        threads.in_threads(work, 10, 3)


def test_ctrl_c_in_the_calling_thread_stops_the_other_threads_taking_shares():
    started = []

    def work(c):
        started.append(c)
        if threading.current_thread() is threading.main_thread():
            raise KeyboardInterrupt
        time.sleep(0.02)
        return c

    with pytest.raises(KeyboardInterrupt):
        threads.in_threads(work, 200, 2)
    time.sleep(0.1)
    assert len(started) < 10
    assert not any(t.name.startswith("rubbersheet-share") for t in threading.enumerate())


def test_shares_stack_with_the_event_logs_padded_as_one_batch_pads_them():
    assert dopri.RESULT_FIELDS[5:7] == ("ev_index", "ev_dir")  # threads._FILLS names them by position

    def part(m, logged):
        return (np.zeros((m, 2, 3)), np.ones(m, np.int64), np.zeros(m, np.int64), np.ones(m), np.ones((m, 3)),
                np.full((m, logged), 7, np.int64), np.full((m, logged), 1, np.int64), np.ones((m, logged)),
                np.ones((m, logged, 3)), np.full(m, logged), np.ones(m, np.int64), np.zeros(m, np.int64),
                np.ones(m, np.int64))

    one = part(2, 1)
    assert threads.stack_results([one]) is one
    stacked = threads.stack_results([part(2, 1), part(3, 0), part(1, 2)])
    assert [a.shape[0] for a in stacked] == [6] * 13
    assert stacked[5].tolist() == [[7, -1]] * 2 + [[-1, -1]] * 3 + [[7, 7]]
    assert stacked[6][2:5].tolist() == [[0, 0]] * 3
    assert np.isnan(stacked[7][2:5]).all() and np.isnan(stacked[8][:2, 1]).all()
    assert stacked[5].dtype == np.int64 and stacked[9].tolist() == [1, 1, 0, 0, 0, 2]


def test_the_number_of_shares_depends_on_the_runs_alone():
    assert threads.n_shares(0) == 1 and threads.n_shares(5) == 5 and threads.n_shares(40) == 8
    assert threads.n_shares(1000) == 8 and threads.n_shares(100_000) == 100_000 // 128


def test_a_grid_batch_gives_the_same_results_bit_for_bit_on_one_thread_and_on_several():
    from rubbersheet.engine.fields import grid_field
    from rubbersheet.engine.simulate import simulate

    axis = np.linspace(-1.2, 1.2, 41)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    field, car = grid_field(axis, axis, 0.05 * (gx ** 2 + gy ** 2)), Vehicle.preset("paper-heavy")
    rng = np.random.default_rng(3)
    starts = [initial_state(r, 0.0, h) for r, h in zip(rng.uniform(0.3, 0.8, 20), rng.uniform(1.0, 2.0, 20))]
    previous = numba.get_num_threads()
    try:
        results = []
        for n in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(n)
            results.append(simulate(field, [car] * 20, starts, 6.0, sample_rate=1.0, coupled=False,
                                    integrator="dop853"))
    finally:
        numba.set_num_threads(previous)
    one, several = results
    for name in ("states", "observed", "final", "t_end", "n_steps"):
        np.testing.assert_array_equal(getattr(one, name), getattr(several, name))
    assert builtin.compiled(builtin.dop853_grid_batch) is builtin.dop853_grid_batch.share
