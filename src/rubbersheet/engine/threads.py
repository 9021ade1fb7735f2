"""A batch of independent runs, in shares over threads started from Python.

The generic ``integrate_batch`` (engine.dopri, engine.dop853) and the grid's
batch entry points (engine.builtin) are each a :class:`Batch`: its compiled
``share``, a ``nogil=True`` function with the arguments and results of the
whole batch, integrates a contiguous share of the runs one after another; the shares run on
as many threads as numba's thread count (``numba.get_num_threads()``, which
``numba.set_num_threads`` and the sweeps' ``threads`` set), each taking the
next share when it is done, and their results are stacked in run order.

Why not numba's ``parallel=True``: a ``prange`` that only hands out the runs
compiled for some 4 s more for a user's kernel (in every process: such a
batch is not cached) and 9 s more for each grid batch. Each run is computed
alone, so the results are bit-identical whatever the shares or the threads.
The membrane's batches (lanes) keep their ``prange``: the lanes ran 5-11 %
faster called from numba's parallel wrapper than from a share
(docs/performance.md), a price in every run for 6-7 s of compiling once.

No compiled function reads this module (physics/jitcache.py leaves it out
of the cache's fingerprint).
"""

from __future__ import annotations

import threading

import numba
import numpy as np

CHUNK_RUNS = 128  # runs in a share, without lanes: one call per share costs some 10 us
MIN_SHARES = 8  # shares of a smaller batch, for the threads
# the event logs' padding by position in dopri.RESULT_FIELDS (ev_index -1, ev_dir 0; NaN otherwise), as
# dopri._batch_result pads them (dopri imports this module)
_FILLS = {5: -1, 6: 0}


def n_shares(n_runs: int) -> int:
    """Shares of a batch of ``n_runs``: about ``CHUNK_RUNS`` runs each, at
    least ``MIN_SHARES`` (for the threads; the thread count is not read, so
    the shares do not depend on it), at most one a run, at least one."""
    return max(1, min(n_runs, max(MIN_SHARES, n_runs // CHUNK_RUNS)))


def stack_results(parts):
    """One batch's result tuple (dopri.RESULT_FIELDS, a leading run axis)
    from those of consecutive shares of it, the event logs padded to the
    largest count with the batch's fill values."""
    if len(parts) == 1:
        return parts[0]
    return tuple(_stack_padded([p[k] for p in parts], _FILLS.get(k, np.nan)) for k in range(len(parts[0])))


def _stack_padded(arrays, fill):
    arrays = [np.asarray(a) for a in arrays]
    if arrays[0].ndim < 2 or all(a.shape[1:] == arrays[0].shape[1:] for a in arrays):
        return np.concatenate(arrays)
    width = max(a.shape[1] for a in arrays)
    out = []
    for a in arrays:
        pad = np.full((a.shape[0], width - a.shape[1]) + a.shape[2:], fill, dtype=a.dtype)
        out.append(np.concatenate([a, pad], axis=1))
    return np.concatenate(out)


class Batch:
    """A batch entry point: ``share(*lead, y0s, t0, t_end, shared, runs,
    *rest)`` over shares of the runs, on threads (module docstring).

    ``share`` is the compiled function (numba's dispatcher, ``nogil=True``);
    ``shares(n_runs)`` the number of shares (engine.lanes.n_chunks for lanes,
    :func:`n_shares` otherwise); ``n_lead`` the arguments before ``y0s``
    (``rhs, events`` for the generic integrators).
    """

    def __init__(self, share, name: str, shares=n_shares, n_lead: int = 0):
        self.share = share
        self.shares = shares
        self.n_lead = n_lead
        self.__name__ = self.__qualname__ = name
        self.__doc__ = share.__doc__

    def __repr__(self):
        return f"<batch {self.__name__} of {self.share.__name__}>"

    def __call__(self, *args):
        lead, (y0s, t0, t_end, shared, runs, *rest) = args[:self.n_lead], args[self.n_lead:]
        n_runs = len(y0s)
        count = int(self.shares(n_runs))
        bounds = [(c * n_runs // count, (c + 1) * n_runs // count) for c in range(count)]

        def work(c):
            lo, hi = bounds[c]
            return self.share(*lead, y0s[lo:hi], t0, t_end, shared, runs[lo:hi], *rest)

        return stack_results(in_threads(work, count, numba.get_num_threads()))


def in_threads(work, count: int, threads: int) -> list:
    """``[work(c) for c in range(count)]``, on ``threads`` threads (this one
    among them), each taking the next ``c`` when done.

    The helpers are daemon threads: Ctrl-C stops this thread after its
    current share, the others take no new one, and the process may exit
    without waiting for them. An exception in any share is raised here."""
    threads = max(1, min(int(threads), count))
    if threads == 1:
        return [work(c) for c in range(count)]
    results, errors = [None] * count, []
    lock, state = threading.Lock(), {"next": 0, "stop": False}

    def loop():
        while True:
            with lock:
                c = state["next"]
                if c >= count or state["stop"] or errors:
                    return
                state["next"] = c + 1
            try:
                results[c] = work(c)
            except BaseException as error:  # noqa: BLE001 - raised again in the caller
                errors.append(error)
                return

    helpers = [threading.Thread(target=loop, daemon=True, name=f"rubbersheet-share-{k}") for k in range(threads - 1)]
    try:
        for helper in helpers:
            helper.start()
        loop()
        for helper in helpers:
            helper.join()
    except BaseException:
        state["stop"] = True
        raise
    if errors:
        raise errors[0]
    return results
