"""Adaptive Dormand–Prince 8(5,3) integrator (DOP853) with dense output and events (numba).

Drop-in alternative to :mod:`rubbersheet.engine.dopri` (dopri5): the same
callables, arguments, result tuple (``RESULT_FIELDS``), ``STATUS`` codes,
event, sample, batch and non-finite semantics (see that module's docstring),
so callers switch by module. Only the method differs. It follows Hairer,
Norsett & Wanner, *Solving ODEs I*, code DOP853:

* explicit Runge–Kutta 8(5,3) of Dormand & Prince, 12 stages, FSAL (the
  13th evaluation, f(t + h, y_new), is the first stage of the next step);
  coefficients as published in DOP853 (identical to SciPy's
  ``dop853_coefficients``);
* error norm: Hairer's combined estimate from the 5th- and 3rd-order embedded
  solutions, err = |h| E5 / sqrt(n (E5 + 0.01 E3)), E_p the sums of squares
  of the scaled differences, scale atol + rtol max(|y|, |y_new|);
* step control as in Hairer's DOP853 defaults (not SciPy's): safety 0.9,
  exponent 1/8, step ratio h_new/h in [0.333, 6], beta = 0 (no PI
  stabilisation, DOP853's default), after a rejection no growth in the next
  step; HINIT with order 8. (SciPy's DOP853 has the same method, error norm
  and exponent, but step ratios in [0.2, 10].)
* dense output: Hairer's CONTD8, 7th order, which needs 3 more rhs
  evaluations (stages 14-16) per step. They are made only for the accepted
  steps whose dense output is used (a sign change of an event function, or a
  sample time inside the step), so ``n_rhs_evals`` = 2 (f(t0, y0) and HINIT)
  + 12 per accepted step + 11 per rejected one + 3 per step with dense output
  (+1 for a trial whose f(t + h, y_new) is non-finite).

A trial step is accepted only if y_new and f(t + h, y_new) are finite; a
non-finite trial is rejected and h shrunk by the smallest factor, 0.333.

Reused from :mod:`rubbersheet.engine.dopri` unchanged: ``no_events``,
``STATUS``, ``RESULT_FIELDS``, ``Solution``, the vector and event-log
helpers, HINIT (``_hinit`` with order 8), the event / sample bookkeeping of
an accepted step with its root finder (``_accept_step``, given this module's
dense output and interpolant), and :func:`integrate_batch` / :func:`solve`,
built around this module's integrator (``make_batch``, ``make_solve``).

Compile time, per (rhs, events, argument types) combination as for dopri5:
``integrate`` 8-10 s, ``integrate_batch`` about 10 s more (2026-12-22).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import dopri as _dopri
from .dopri import (_INLINE, RESULT_FIELDS, STATUS, Solution, _copy, before_trial, called, make_accept_step,
                    make_after_trial, make_batch, make_integrate, make_solve, next_step, no_events)

__all__ = ["RESULT_FIELDS", "STATUS", "Solution", "integrate", "integrate_batch",
           "integrate_fixed", "no_events", "solve"]

_CACHE = False  # see dopri: no cache for functions taking dispatcher arguments

N_STAGES = 12  # stages of a step; row N_STAGES of A holds the weights B (the FSAL stage)
N_STAGES_EXTENDED = 16  # with the 3 stages of the dense output

# DOP853 tableau (Hairer's dop853.f, dp86co; SciPy's dop853_coefficients).
C = np.array([0.0,
              0.526001519587677318785587544488e-01,
              0.789002279381515978178381316732e-01,
              0.118350341907227396726757197510,
              0.281649658092772603273242802490,
              0.333333333333333333333333333333,
              0.25,
              0.307692307692307692307692307692,
              0.651282051282051282051282051282,
              0.6,
              0.857142857142857142857142857142,
              1.0,
              1.0,
              0.1,
              0.2,
              0.777777777777777777777777777778])

A = np.zeros((N_STAGES_EXTENDED, N_STAGES_EXTENDED))
A[1, 0] = 5.26001519587677318785587544488e-2

A[2, 0] = 1.97250569845378994544595329183e-2
A[2, 1] = 5.91751709536136983633785987549e-2

A[3, 0] = 2.95875854768068491816892993775e-2
A[3, 2] = 8.87627564304205475450678981324e-2

A[4, 0] = 2.41365134159266685502369798665e-1
A[4, 2] = -8.84549479328286085344864962717e-1
A[4, 3] = 9.24834003261792003115737966543e-1

A[5, 0] = 3.7037037037037037037037037037e-2
A[5, 3] = 1.70828608729473871279604482173e-1
A[5, 4] = 1.25467687566822425016691814123e-1

A[6, 0] = 3.7109375e-2
A[6, 3] = 1.70252211019544039314978060272e-1
A[6, 4] = 6.02165389804559606850219397283e-2
A[6, 5] = -1.7578125e-2

A[7, 0] = 3.70920001185047927108779319836e-2
A[7, 3] = 1.70383925712239993810214054705e-1
A[7, 4] = 1.07262030446373284651809199168e-1
A[7, 5] = -1.53194377486244017527936158236e-2
A[7, 6] = 8.27378916381402288758473766002e-3

A[8, 0] = 6.24110958716075717114429577812e-1
A[8, 3] = -3.36089262944694129406857109825
A[8, 4] = -8.68219346841726006818189891453e-1
A[8, 5] = 2.75920996994467083049415600797e1
A[8, 6] = 2.01540675504778934086186788979e1
A[8, 7] = -4.34898841810699588477366255144e1

A[9, 0] = 4.77662536438264365890433908527e-1
A[9, 3] = -2.48811461997166764192642586468
A[9, 4] = -5.90290826836842996371446475743e-1
A[9, 5] = 2.12300514481811942347288949897e1
A[9, 6] = 1.52792336328824235832596922938e1
A[9, 7] = -3.32882109689848629194453265587e1
A[9, 8] = -2.03312017085086261358222928593e-2

A[10, 0] = -9.3714243008598732571704021658e-1
A[10, 3] = 5.18637242884406370830023853209
A[10, 4] = 1.09143734899672957818500254654
A[10, 5] = -8.14978701074692612513997267357
A[10, 6] = -1.85200656599969598641566180701e1
A[10, 7] = 2.27394870993505042818970056734e1
A[10, 8] = 2.49360555267965238987089396762
A[10, 9] = -3.0467644718982195003823669022

A[11, 0] = 2.27331014751653820792359768449
A[11, 3] = -1.05344954667372501984066689879e1
A[11, 4] = -2.00087205822486249909675718444
A[11, 5] = -1.79589318631187989172765950534e1
A[11, 6] = 2.79488845294199600508499808837e1
A[11, 7] = -2.85899827713502369474065508674
A[11, 8] = -8.87285693353062954433549289258
A[11, 9] = 1.23605671757943030647266201528e1
A[11, 10] = 6.43392746015763530355970484046e-1

A[12, 0] = 5.42937341165687622380535766363e-2
A[12, 5] = 4.45031289275240888144113950566
A[12, 6] = 1.89151789931450038304281599044
A[12, 7] = -5.8012039600105847814672114227
A[12, 8] = 3.1116436695781989440891606237e-1
A[12, 9] = -1.52160949662516078556178806805e-1
A[12, 10] = 2.01365400804030348374776537501e-1
A[12, 11] = 4.47106157277725905176885569043e-2

A[13, 0] = 5.61675022830479523392909219681e-2
A[13, 6] = 2.53500210216624811088794765333e-1
A[13, 7] = -2.46239037470802489917441475441e-1
A[13, 8] = -1.24191423263816360469010140626e-1
A[13, 9] = 1.5329179827876569731206322685e-1
A[13, 10] = 8.20105229563468988491666602057e-3
A[13, 11] = 7.56789766054569976138603589584e-3
A[13, 12] = -8.298e-3

A[14, 0] = 3.18346481635021405060768473261e-2
A[14, 5] = 2.83009096723667755288322961402e-2
A[14, 6] = 5.35419883074385676223797384372e-2
A[14, 7] = -5.49237485713909884646569340306e-2
A[14, 10] = -1.08347328697249322858509316994e-4
A[14, 11] = 3.82571090835658412954920192323e-4
A[14, 12] = -3.40465008687404560802977114492e-4
A[14, 13] = 1.41312443674632500278074618366e-1

A[15, 0] = -4.28896301583791923408573538692e-1
A[15, 5] = -4.69762141536116384314449447206
A[15, 6] = 7.68342119606259904184240953878
A[15, 7] = 4.06898981839711007970213554331
A[15, 8] = 3.56727187455281109270669543021e-1
A[15, 12] = -1.39902416515901462129418009734e-3
A[15, 13] = 2.9475147891527723389556272149
A[15, 14] = -9.15095847217987001081870187138

E5 = np.zeros(N_STAGES)  # 8th- minus 5th-order weights
E5[0] = 0.1312004499419488073250102996e-1
E5[5] = -0.1225156446376204440720569753e+1
E5[6] = -0.4957589496572501915214079952
E5[7] = 0.1664377182454986536961530415e+1
E5[8] = -0.3503288487499736816886487290
E5[9] = 0.3341791187130174790297318841
E5[10] = 0.8192320648511571246570742613e-1
E5[11] = -0.2235530786388629525884427845e-1

BHH = np.zeros(N_STAGES)  # 3rd-order weights (Hairer's BHH1..3)
BHH[0] = 0.244094488188976377952755905512
BHH[8] = 0.733846688281611857341361741547
BHH[11] = 0.220588235294117647058823529412e-1

D = np.zeros((4, N_STAGES_EXTENDED))  # dense output rows 5..8 (Hairer's D4j..D7j)
D[0, 0] = -0.84289382761090128651353491142e+1
D[0, 5] = 0.56671495351937776962531783590
D[0, 6] = -0.30689499459498916912797304727e+1
D[0, 7] = 0.23846676565120698287728149680e+1
D[0, 8] = 0.21170345824450282767155149946e+1
D[0, 9] = -0.87139158377797299206789907490
D[0, 10] = 0.22404374302607882758541771650e+1
D[0, 11] = 0.63157877876946881815570249290
D[0, 12] = -0.88990336451333310820698117400e-1
D[0, 13] = 0.18148505520854727256656404962e+2
D[0, 14] = -0.91946323924783554000451984436e+1
D[0, 15] = -0.44360363875948939664310572000e+1

D[1, 0] = 0.10427508642579134603413151009e+2
D[1, 5] = 0.24228349177525818288430175319e+3
D[1, 6] = 0.16520045171727028198505394887e+3
D[1, 7] = -0.37454675472269020279518312152e+3
D[1, 8] = -0.22113666853125306036270938578e+2
D[1, 9] = 0.77334326684722638389603898808e+1
D[1, 10] = -0.30674084731089398182061213626e+2
D[1, 11] = -0.93321305264302278729567221706e+1
D[1, 12] = 0.15697238121770843886131091075e+2
D[1, 13] = -0.31139403219565177677282850411e+2
D[1, 14] = -0.93529243588444783865713862664e+1
D[1, 15] = 0.35816841486394083752465898540e+2

D[2, 0] = 0.19985053242002433820987653617e+2
D[2, 5] = -0.38703730874935176555105901742e+3
D[2, 6] = -0.18917813819516756882830838328e+3
D[2, 7] = 0.52780815920542364900561016686e+3
D[2, 8] = -0.11573902539959630126141871134e+2
D[2, 9] = 0.68812326946963000169666922661e+1
D[2, 10] = -0.10006050966910838403183860980e+1
D[2, 11] = 0.77771377980534432092869265740
D[2, 12] = -0.27782057523535084065932004339e+1
D[2, 13] = -0.60196695231264120758267380846e+2
D[2, 14] = 0.84320405506677161018159903784e+2
D[2, 15] = 0.11992291136182789328035130030e+2

D[3, 0] = -0.25693933462703749003312586129e+2
D[3, 5] = -0.15418974869023643374053993627e+3
D[3, 6] = -0.23152937917604549567536039109e+3
D[3, 7] = 0.35763911791061412378285349910e+3
D[3, 8] = 0.93405324183624310003907691704e+2
D[3, 9] = -0.37458323136451633156875139351e+2
D[3, 10] = 0.10409964950896230045147246184e+3
D[3, 11] = 0.29840293426660503123344363579e+2
D[3, 12] = -0.43533456590011143754432175058e+2
D[3, 13] = 0.96324553959188282948394950600e+2
D[3, 14] = -0.39177261675615439165231486172e+2
D[3, 15] = -0.14972683625798562581422125276e+3

B = A[N_STAGES, :N_STAGES].copy()  # 8th-order weights
E3 = B - BHH  # 8th- minus 3rd-order weights
for _arr in (C, A, B, E5, BHH, E3, D):
    _arr.flags.writeable = False  # numba freezes global arrays at compile time

SAFE, FAC_MIN, FAC_MAX, BETA = 0.9, 0.333, 6.0, 0.0
EXPO1 = 1.0 / 8.0 - 0.2 * BETA


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _stage(rhs, s, t, y, h, k, shared, run, ytmp):
    """k[s] = f(t + c_s h, y + h sum_j a_sj k[j])."""
    for i in range(y.size):
        acc = 0.0
        for j in range(s):
            acc += A[s, j] * k[j, i]
        ytmp[i] = y[i] + h * acc
    rhs(t + C[s] * h, ytmp, shared, run, k[s])


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _stages(rhs, t, y, h, k, shared, run, ytmp, ynew):
    """One DOP853 step from (t, y), k[0] = f(t, y): fills k[1..11] and ynew."""
    for s in range(1, N_STAGES):
        _stage(rhs, s, t, y, h, k, shared, run, ytmp)
    for i in range(y.size):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * k[j, i]
        ynew[i] = y[i] + h * acc


@nb.njit(cache=True, error_model="numpy")
def _error_norm(y, ynew, k, h, atol, rtol):
    """Hairer's combined 5th/3rd-order error norm of the step (inf if y_new is not finite)."""
    n = y.size
    err5 = 0.0
    err3 = 0.0
    finite = True
    for i in range(n):
        sk = atol[i] + rtol[i] * max(abs(y[i]), abs(ynew[i]))
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES):
            e5 += E5[j] * k[j, i]
            e3 += E3[j] * k[j, i]
        if e5 != 0.0:  # (atol = 0 and a component identically 0: 0/0)
            err5 += (e5 / sk) ** 2
        if e3 != 0.0:
            err3 += (e3 / sk) ** 2
        finite = finite and math.isfinite(ynew[i])
    if not finite:
        return np.inf
    deno = err5 + 0.01 * err3
    if deno <= 0.0:
        return 0.0
    return abs(h) * err5 / math.sqrt(n * deno)


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _dense(rhs, t, y, ynew, h, k, shared, run, ytmp, rc):
    """Coefficients of the 7th-order continuous extension of the step just taken.

    Needs k[0..12] (k[12] = f(t + h, ynew)); evaluates stages 14-16 into k[13..15]
    and returns their number (the extra rhs evaluations).
    """
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        _stage(rhs, s, t, y, h, k, shared, run, ytmp)
    for i in range(y.size):
        dy = ynew[i] - y[i]
        bspl = h * k[0, i] - dy
        rc[0, i] = y[i]
        rc[1, i] = dy
        rc[2, i] = bspl
        rc[3, i] = dy - h * k[N_STAGES, i] - bspl
        for r in range(4):
            acc = 0.0
            for j in range(N_STAGES_EXTENDED):
                acc += D[r, j] * k[j, i]
            rc[4 + r, i] = h * acc
    return N_STAGES_EXTENDED - N_STAGES - 1


@nb.njit(cache=True, error_model="numpy")
def _interp(rc, theta, out):
    """Dense-output state at t + theta h (Hairer's CONTD8)."""
    th1 = 1.0 - theta
    for i in range(out.size):
        conpar = rc[4, i] + theta * (rc[5, i] + th1 * (rc[6, i] + theta * rc[7, i]))
        out[i] = rc[0, i] + theta * (rc[1, i] + th1 * (rc[2, i] + theta * (rc[3, i] + th1 * conpar)))


# Events, samples and advance after an accepted step: dopri's code, with this
# module's dense output (3 more rhs evaluations) and interpolant.
_accept_step = make_accept_step(_dense, _interp)


@nb.njit(cache=True, error_model="numpy", inline="always")
def scratch(n, ne):
    """One run's work arrays for n components and ne events: y_new, y_tmp (n,),
    the stages k (16, n), the dense output's coefficients (8, n), the event
    values g_old, g_new, g_tmp (ne,) and the fired events' index, sign and
    time (ne,)."""
    return (np.empty(n), np.empty(n), np.empty((N_STAGES_EXTENDED, n)), np.empty((8, n)), np.empty(ne),
            np.empty(ne), np.empty(ne), np.empty(ne, np.int64), np.empty(ne, np.int64), np.empty(ne))


after_trial = make_after_trial(SAFE, FAC_MIN, FAC_MAX, BETA, EXPO1)
"""DOP853's step control (dopri.make_after_trial): (accepted, h, h_new) after a trial."""


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _trial_error(rhs, t, y, ynew, k, h, atol_v, rtol_v, shared, run):
    """DOP853's error norm of a trial, and the FSAL stage f(t + h, ynew) where
    the trial passes (it must be finite too): (err, extra rhs evaluations)."""
    err = _error_norm(y, ynew, k, h, atol_v, rtol_v)
    if not err <= 1.0:  # (a NaN norm too, as a rejection)
        return err, 0
    rhs(t + h, ynew, shared, run, k[N_STAGES])
    for i in range(y.size):
        if not math.isfinite(k[N_STAGES, i]):
            err = np.inf
    return err, 1


integrate_inlined = make_integrate(scratch, _stages, _trial_error, after_trial, _accept_step, N_STAGES,
                                   N_STAGES - 1, 8.0)
"""Adaptive DOP853 from (t0, y0) to t_end (dopri.make_integrate; module
docstring), inlined into its caller: for a cached caller that names its rhs."""
integrate = called(integrate_inlined)
"""Adaptive DOP853 from (t0, y0) to t_end (dopri.make_integrate; module docstring)."""


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def integrate_fixed(rhs, y0, t0, h, n_steps, shared, run, theta):
    """n_steps fixed DOP853 steps of size h (for order tests).

    Returns (ys (n_steps + 1, n) at t0 + i h, ys_dense (n_steps, n) at
    t0 + (i + theta) h from the dense output of step i).
    """
    n = y0.size
    ys = np.empty((n_steps + 1, n))
    yd = np.empty((n_steps, n))
    k = np.empty((N_STAGES_EXTENDED, n))
    rc = np.empty((8, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    y = y0.copy()
    _copy(ys[0], y)
    rhs(t0, y, shared, run, k[0])
    for m in range(n_steps):
        t = t0 + m * h
        _stages(rhs, t, y, h, k, shared, run, ytmp, ynew)
        rhs(t + h, ynew, shared, run, k[N_STAGES])
        _dense(rhs, t, y, ynew, h, k, shared, run, ytmp, rc)
        _interp(rc, theta, yd[m])
        _copy(ys[m + 1], ynew)
        _copy(y, ynew)
        _copy(k[0], k[N_STAGES])
    return ys, yd


# integrate for each row of y0s/runs, in shares over threads, and the validated front end:
# dopri's code, calling this module's integrate.
integrate_batch = make_batch(integrate)
solve = make_solve(integrate)
