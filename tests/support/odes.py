"""Right-hand sides with closed-form solutions, shared by the tests of the
compiled integrators (engine/test_integrator.py: DOPRI5 and the shared semantics;
engine/test_dop853.py: DOP853). A helper module, not a test module."""

import numba as nb
import numpy as np

INF = np.array([np.inf])  # riccati without NaN cutoff


@nb.njit
def riccati(t, y, shared, run, dydt):
    """y' = -t y^2: y = 1 / (t^2/2 + 1/y0) from t = 0; NaN from t = run[0] on
    (one right-hand side for the smooth, the blow-up and the NaN tests)."""
    dydt[0] = -t * y[0] * y[0] if t < run[0] else np.nan


def riccati_exact(t, t0, y0):
    return 1.0 / ((t * t - t0 * t0) / 2.0 + 1.0 / y0)


@nb.njit
def lotka(t, y, shared, run, dydt):
    """Lotka–Volterra; shared = (coefficients,), run unused."""
    a, b, c, d = shared[0]
    dydt[0] = a * y[0] - b * y[0] * y[1]
    dydt[1] = -c * y[1] + d * y[0] * y[1]


def log_slope(x, y):
    """Slope of log(y) against log(x): the order of a convergence sequence."""
    return np.polyfit(np.log(x), np.log(y), 1)[0]
