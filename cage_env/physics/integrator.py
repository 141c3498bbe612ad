"""Adaptive Dormand–Prince 5(4) integration of the bearing equations (numba).

Explicit: the stiffest modes are the ball–raceway contacts (≈1e5 rad/s), which
the error control resolves in a few microseconds per step. The step loop also
keeps the on-line metric accumulators that need every accepted step (impact
peaks, acceleration RMS, wear map), because sampled series would miss
impacts shorter than the sampling interval.

Status codes: 0 ok, 1 non-finite state, 2 step-size collapse, 3 step limit,
4 unphysical penetration.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import layout as L
from .rhs import rhs

STATUS_TEXT = {
    0: "ok",
    1: "non-finite state (NaN or inf) during integration",
    2: "step size collapsed below the minimum step",
    3: "step limit reached before the end time",
    4: "unphysical penetration of a contact (more than the allowed deflection)",
}
#: set by the caller between chunks (`simulate.run_model`), never by the kernel
STATUS_WALL_CLOCK = 5
#: `errors.SimulationError` kind of each failure status
STATUS_KIND = {1: "diverged", 2: "step_collapse", 3: "step_limit", 4: "penetration", STATUS_WALL_CLOCK: "wall_clock"}

# accumulator slots (acc array): contact intervals (ACC_NIMP, peaks), impacts (contact intervals
# that closed faster than the impact threshold), evaluation-window bookkeeping
ACC_NIMP, ACC_SUMPEAK, ACC_MAXPEAK, ACC_A_AT_MAX, ACC_B_AT_MAX, ACC_NIMPACT, ACC_TEVAL, ACC_WEAR0, ACC_T0 = range(9)
ACC_WEAR_ALT = 9     # wear volume of the other pressure reading over the window (m³)
N_ACC = 10
N_PHI_BINS = 36
N_H_BINS = 12

A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0


# scalar integrator state (st array), so that a run can be integrated in chunks
ST_T, ST_H, ST_TNEXT, ST_SETTLED, ST_NS, ST_STEPS, ST_REJ, ST_NEV, ST_NA = range(9)
N_ST = 9


class Work:
    """Arrays that carry an integration from one chunk to the next."""

    def __init__(self, y0, Z, n_samples, n_acc_samples=1):
        n = y0.shape[0]
        ncont = 2 * Z + L.NWALL * Z
        self.y = y0.copy()
        self.k1 = np.zeros(n)
        self.vimp = np.zeros(ncont)
        self.open_imp = np.zeros(Z, dtype=np.bool_)
        self.cur = np.zeros((Z, 3))     # current impact peak and its semi-axes per pocket
        self.st = np.zeros(N_ST)
        self.acc = np.zeros(N_ACC)
        self.peak_pocket = np.zeros(Z)
        self.wear_map = np.zeros((Z, N_PHI_BINS, N_H_BINS))
        self.ts = np.zeros(n_samples)
        self.ys = np.zeros((n_samples, n))
        self.auxs = np.zeros((n_samples, Z, L.NAUX))
        # cage centre-of-mass acceleration (x, y) at the fixed rate of `acc_dt`, from t = 0
        self.accs = np.zeros((n_acc_samples, 2))


@nb.njit(cache=True)
def integrate_chunk(t_stop, t_end, settle, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, atol,
                    h0, h_min, h_max, max_steps, sample_dt, delta_max, h_bin_half, acc_dt, v_impact,
                    y, k1, vimp, open_imp, cur, st, acc, peak_pocket, wear_map, ts, ys, auxs, accs):
    """Advance the run from st[ST_T] to t_stop (≤ t_end). Returns the status code.

    On the first call (st[ST_NEV] == 0) it evaluates the initial derivative and
    stores the first sample. The cage acceleration is sampled every `acc_dt`
    (linear between accepted steps, which are far shorter); a pocket contact
    that closes with an approach speed above `v_impact` counts as an impact.
    """
    n = y.shape[0]
    Z = I[L.I_Z]
    C = 6 + 9 * Z
    W = C + 12
    ncont = 2 * Z + L.NWALL * Z
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    yn = np.empty(n)
    aux = np.zeros((Z, L.NAUX))
    cst = np.zeros((ncont, 2))
    v_floor = P[L.V_FLOOR]
    nmax = ts.shape[0]
    if st[ST_NEV] == 0.0:
        rhs(0.0, y, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k1, aux, cst)
        for c in range(ncont):
            if cst[c, 0] > 0.0:
                vimp[c] = max(cst[c, 1], v_floor)
        st[ST_T] = 0.0
        st[ST_H] = h0
        st[ST_TNEXT] = sample_dt
        st[ST_NEV] = 1.0
        ts[0] = 0.0
        ys[0, :] = y
        auxs[0, :, :] = aux
        st[ST_NS] = 1.0
        accs[0, 0] = k1[C + 3]
        accs[0, 1] = k1[C + 4]
        st[ST_NA] = 1.0
        if settle <= 0.0:
            st[ST_SETTLED] = 1.0
    t = st[ST_T]
    h = st[ST_H]
    t_next = st[ST_TNEXT]
    settled = st[ST_SETTLED] > 0.0
    ns = int(st[ST_NS])
    na = int(st[ST_NA])
    nacc = accs.shape[0]
    steps = int(st[ST_STEPS])
    rejected = int(st[ST_REJ])
    nev = int(st[ST_NEV])
    status = 0
    while t < t_stop:
        if steps + rejected >= max_steps:
            status = 3
            break
        if t + h > t_stop:
            h = t_stop - t
        for i in range(n):
            yt[i] = y[i] + h * A21 * k1[i]
        rhs(t + 0.2 * h, yt, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k2, aux, cst)
        for i in range(n):
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
        rhs(t + 0.3 * h, yt, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k3, aux, cst)
        for i in range(n):
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        rhs(t + 0.8 * h, yt, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k4, aux, cst)
        for i in range(n):
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        rhs(t + 8.0 / 9.0 * h, yt, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k5, aux, cst)
        for i in range(n):
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
        rhs(t + h, yt, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k6, aux, cst)
        for i in range(n):
            yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i])
        rhs(t + h, yn, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, k7, aux, cst)
        nev += 6
        err = 0.0
        finite = True
        for i in range(n):
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
            r = e / atol[i]
            err += r * r
            if not math.isfinite(yn[i]):
                finite = False
        err = math.sqrt(err / n)
        if not finite or not math.isfinite(err):
            rejected += 1
            h *= 0.25
            if h < h_min:
                status = 1
                break
            continue
        if err > 1.0:
            rejected += 1
            h *= max(0.2, 0.9 * err ** -0.2)
            if h < h_min:
                status = 2
                break
            continue
        # accepted
        t_old = t
        t = t + h
        steps += 1
        # cage acceleration at the fixed sample times passed in this step (linear in between)
        while na < nacc and na * acc_dt <= t:
            w_ = (na * acc_dt - t_old) / h
            accs[na, 0] = k1[C + 3] + w_ * (k7[C + 3] - k1[C + 3])
            accs[na, 1] = k1[C + 4] + w_ * (k7[C + 4] - k1[C + 4])
            na += 1
        for i in range(n):
            y[i] = yn[i]
            k1[i] = k7[i]
        if P[L.BALL_QS] > 0.0:
            _project_quasistatic_balls(y, aux, Z)
        # contact memory for Hunt–Crossley (impact speed of newly closed contacts)
        bad = False
        for c in range(ncont):
            if cst[c, 0] > 0.0:
                if vimp[c] == 0.0:
                    vimp[c] = max(cst[c, 1], v_floor)
                    if settled and c >= 2 * Z and cst[c, 1] > v_impact:
                        acc[ACC_NIMPACT] += 1.0
                if c < 2 * Z and cst[c, 0] > delta_max:
                    bad = True
            else:
                vimp[c] = 0.0
        if bad:
            status = 4
            break
        # on-line metrics over the evaluation window
        if not settled and t >= settle:
            settled = True
            wsum = 0.0
            for j in range(Z):
                wsum += y[W + j]
            acc[ACC_WEAR0] = wsum
            acc[ACC_T0] = t
        if settled:
            dt = t - t_old
            acc[ACC_TEVAL] += dt
            for j in range(Z):
                acc[ACC_WEAR_ALT] += aux[j, L.AUX_WEAR_ALT] * dt
            for j in range(Z):
                f = aux[j, L.AUX_F]
                if f > 0.0:
                    if not open_imp[j]:
                        open_imp[j] = True
                        cur[j, 0] = 0.0
                    if f > cur[j, 0]:
                        cur[j, 0] = f
                        cur[j, 1] = aux[j, L.AUX_A]
                        cur[j, 2] = aux[j, L.AUX_B]
                    if f > peak_pocket[j]:
                        peak_pocket[j] = f
                    wr = aux[j, L.AUX_WEAR]
                    if wr > 0.0:
                        phi = aux[j, L.AUX_PHI]
                        ip = int((phi + math.pi) / (2.0 * math.pi) * N_PHI_BINS)
                        ip = min(max(ip, 0), N_PHI_BINS - 1)
                        ih = int((aux[j, L.AUX_H] + h_bin_half) / (2.0 * h_bin_half) * N_H_BINS)
                        ih = min(max(ih, 0), N_H_BINS - 1)
                        wear_map[j, ip, ih] += wr * dt
                elif open_imp[j]:
                    open_imp[j] = False
                    _close_impact(acc, cur[j, 0], cur[j, 1], cur[j, 2])
        if (t >= t_next or t >= t_end) and ns < nmax:
            ts[ns] = t
            ys[ns, :] = y
            auxs[ns, :, :] = aux
            ns += 1
            while t_next <= t:
                t_next += sample_dt
        # next step size (elementary controller, factor limits 0.2..5)
        fac = 5.0 if err < 1e-10 else 0.9 * err ** -0.2
        if fac > 5.0:
            fac = 5.0
        h = h * fac
        if h > h_max:
            h = h_max
    if t >= t_end and settled:
        # impacts still open at the end count with the peak reached so far
        for j in range(Z):
            if open_imp[j]:
                open_imp[j] = False
                _close_impact(acc, cur[j, 0], cur[j, 1], cur[j, 2])
    st[ST_T] = t
    st[ST_H] = h
    st[ST_TNEXT] = t_next
    st[ST_SETTLED] = 1.0 if settled else 0.0
    st[ST_NS] = ns
    st[ST_NA] = na
    st[ST_STEPS] = steps
    st[ST_REJ] = rejected
    st[ST_NEV] = nev
    return status


@nb.njit(cache=True, inline="always")
def _close_impact(acc, peak, a, b):
    acc[ACC_NIMP] += 1.0
    acc[ACC_SUMPEAK] += peak
    if peak > acc[ACC_MAXPEAK]:
        acc[ACC_MAXPEAK] = peak
        acc[ACC_A_AT_MAX] = a
        acc[ACC_B_AT_MAX] = b


@nb.njit(cache=True, inline="always")
def _project_quasistatic_balls(y, aux, Z):
    """Put each quasi-static ball of the accepted state at the equilibrium its last evaluation
    solved, moving along its orbit (the next evaluation's warm start; the right-hand side reads
    only the ball's azimuth and orbital speed from the state)."""
    for j in range(Z):
        if aux[j, L.AUX_QS] <= 0.0:
            continue
        base = L.BALL0 + L.BALL_STRIDE * j
        rho = math.sqrt(y[base] * y[base] + y[base + 1] * y[base + 1])
        erx = y[base] / rho
        ery = y[base + 1] / rho
        v_th = -y[base + 3] * ery + y[base + 4] * erx
        r_eq = aux[j, L.AUX_QS_RHO]
        y[base] = r_eq * erx
        y[base + 1] = r_eq * ery
        y[base + 2] = aux[j, L.AUX_QS_Z]
        y[base + 3] = -v_th * ery
        y[base + 4] = v_th * erx
        y[base + 5] = 0.0
