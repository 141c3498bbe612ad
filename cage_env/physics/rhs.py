"""Right-hand side of the bearing equations of motion (numba): the bodies and their
equations of motion, assembled from one contact kernel per contact type.

Bodies: inner ring (3 translations, imposed spin), Z balls (3 translations, 3 angular
velocities), cage (3 translations, spin, 2 tilts). Contact kernels, each around one contract:
`race.race_contact` (ball–raceway: Hertz + Hunt–Crossley, EHL traction over strips of the
contact ellipse, EHL rolling resistance), `pocket.pocket_contact` (ball–pocket per shape: Hertz
+ Hunt–Crossley, mixed-film shear over a patch grid, Archard wear) and `land.land_contact`
(cage–land: rub and short-bearing film). Layout of y and of the parameters: `layout.py`.

Hunt–Crossley damping needs the approach speed at impact; `vimp` holds it per contact (0 = the
contact was open at the last accepted step, in which case the current approach speed is the
impact speed). The integrator updates it after each accepted step from `cst` (penetration,
penetration rate per contact).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import FASTMATH
from . import layout as L
from .land import land_contact
from .pocket import pocket_contact, pocket_contact_call, pocket_frame
from .race import ball_equilibrium, race_contact


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def groove_waviness(P, t, bx, by, vbx, vby):
    """Groove-centre radii under a ball at (bx, by) on the wavy rings, the inner one turning with
    its ring: (r_gi, r_go, their radial speeds under the moving ball, and the inner one's part
    driven by the ring's rotation, which is work of the drive)."""
    r_gi = P[L.RGI]
    r_go = P[L.RGO]
    if P[L.WAV_AO] == 0.0 and P[L.WAV_AI] == 0.0:
        return r_gi, r_go, 0.0, 0.0, 0.0
    wi = P[L.WI]
    th_b = math.atan2(by, bx)
    thdot = (bx * vby - by * vbx) / (bx * bx + by * by)
    a_o = P[L.WAV_NO] * th_b + P[L.WAV_PO]
    a_i = P[L.WAV_NI] * (th_b - wi * t) + P[L.WAV_PI]
    r_go += P[L.WAV_AO] * math.cos(a_o)
    r_gi += P[L.WAV_AI] * math.cos(a_i)
    vr_go = -P[L.WAV_AO] * P[L.WAV_NO] * math.sin(a_o) * thdot
    vr_gi = -P[L.WAV_AI] * P[L.WAV_NI] * math.sin(a_i) * (thdot - wi)
    vr_gi_ring = P[L.WAV_AI] * P[L.WAV_NI] * math.sin(a_i) * wi
    return r_gi, r_go, vr_gi, vr_go, vr_gi_ring


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def cage_pose(tx_, ty_, om, rtx, rty):
    """T = Ry(θy) Rx(θx), the tilts of the cage body (row-major, 9), and the angular velocity of
    R = T Rz(θ): tilt rates plus the spin Ω about the body axis (3)."""
    cxs = math.cos(tx_)
    sxs = math.sin(tx_)
    cys = math.cos(ty_)
    sys_ = math.sin(ty_)
    t00 = cys
    t01 = sys_ * sxs
    t02 = sys_ * cxs
    t10 = 0.0
    t11 = cxs
    t12 = -sxs
    t20 = -sys_
    t21 = cys * sxs
    t22 = cys * cxs
    wcx = rtx * cys + om * t02
    wcy = rty + om * t12
    wcz = -rtx * sys_ + om * t22
    return t00, t01, t02, t10, t11, t12, t20, t21, t22, wcx, wcy, wcz


@nb.njit(cache=True, fastmath=FASTMATH)
def rhs(t, y, P, I, shapes, pk, rball, sxi, swt, pxg, pyg, pwg, vimp, dydt, aux, cst):
    """dy/dt of the bearing at state y. Fills aux (per-pocket outputs) and cst (δ, δ̇ per contact).

    rball: the radius of each ball (manufacturing scatter); pk: the pocket centres in the cage's
    body frame relative to its centre of mass (pitch errors and the imbalance included)."""
    Z = I[L.I_Z]
    C = L.BALL0 + L.BALL_STRIDE * Z
    W = C + L.CAGE_STRIDE
    J = W + Z
    E = J + 2
    dydt[J] = 0.0
    dydt[J + 1] = 0.0
    p_drive = 0.0
    p_loss = 0.0
    gx = P[L.GX]
    gy = P[L.GY]
    gz = P[L.GZ]
    mb = P[L.MB]
    jb = P[L.JB]
    wi = P[L.WI]
    # inner ring
    irx = y[0]
    iry = y[1]
    irz = y[2]
    ivx = y[3]
    ivy = y[4]
    ivz = y[5]
    fir_x = P[L.FRX] + P[L.MIR] * gx
    fir_y = P[L.FRY] + P[L.MIR] * gy
    fir_z = P[L.FA] + P[L.MIR] * gz
    # cage
    ccx = y[C]
    ccy = y[C + 1]
    ccz = y[C + 2]
    cvx = y[C + 3]
    cvy = y[C + 4]
    cvz = y[C + 5]
    th = y[C + 6]
    om = y[C + 7]
    rtx = y[C + 10]
    rty = y[C + 11]
    t00, t01, t02, t10, t11, t12, t20, t21, t22, wcx, wcy, wcz = cage_pose(y[C + 8], y[C + 9], om, rtx, rty)
    fc_x = P[L.MC] * gx
    fc_y = P[L.MC] * gy
    fc_z = P[L.MC] * gz
    mc_x = 0.0
    mc_y = 0.0
    mc_z = 0.0
    cth = math.cos(th)
    sth = math.sin(th)
    for j in range(Z):
        rb = rball[j]
        base = L.BALL0 + L.BALL_STRIDE * j
        bx = y[base]
        by = y[base + 1]
        bz = y[base + 2]
        vbx = y[base + 3]
        vby = y[base + 4]
        vbz = y[base + 5]
        wbx = y[base + 6]
        wby = y[base + 7]
        wbz = y[base + 8]
        fbx = mb * gx
        fby = mb * gy
        fbz = mb * gz
        mbx = 0.0
        mby = 0.0
        mbz = 0.0
        r_gi, r_go, vr_gi, vr_go, vr_gi_ring = groove_waviness(P, t, bx, by, vbx, vby)
        # pocket j, first: a quasi-static ball's balance needs its force. A quasi-static ball moves
        # on its orbit only (its pocket sees the orbital velocity); its radial and axial position
        # follows from the balance (the state's position, the last accepted equilibrium, starts it)
        qs_mode = P[L.BALL_QS] > 0.0
        frame = pocket_frame(pk, j, cth, sth, t00, t01, t02, t10, t11, t12, t20, t21, t22, ccx, ccy, ccz,
                             P[L.GC_X], P[L.GC_Y])
        cage = (ccx, ccy, ccz, cvx, cvy, cvz, wcx, wcy, wcz)
        ball = (bx, by, bz, vbx, vby, vbz, wbx, wby, wbz)
        if qs_mode:
            rho = math.sqrt(bx * bx + by * by)
            erx = bx / rho
            ery = by / rho
            v_th = -vbx * ery + vby * erx
            ball = (bx, by, bz, -v_th * ery, v_th * erx, 0.0, wbx, wby, wbz)
        p = pocket_contact(P, I, pxg, pyg, pwg, j, shapes[j], rb, vimp, aux, cst, frame, ball, cage)
        qs = False
        if qs_mode:
            cf = mb * v_th * v_th / rho
            qs, ex_, ey_, ez_, _ = ball_equilibrium(P, rb, bx, by, bz, fbx + p[0] + cf * erx, fby + p[1] + cf * ery,
                                                    fbz + p[2], irx, iry, irz, r_gi, r_go)
            if qs:
                bx, by, bz = ex_, ey_, ez_
                vbx, vby, vbz = -v_th * ery, v_th * erx, 0.0
            else:       # no equilibrium: a dynamic ball, in its pocket too
                p = pocket_contact_call(P, I, pxg, pyg, pwg, j, shapes[j], rb, vimp, aux, cst, frame,
                                        (bx, by, bz, vbx, vby, vbz, wbx, wby, wbz), cage)
        if qs_mode:
            aux[j, L.AUX_QS] = 1.0 if qs else 0.0
            aux[j, L.AUX_QS_RHO] = math.sqrt(bx * bx + by * by) if qs else 0.0
            aux[j, L.AUX_QS_Z] = bz if qs else 0.0
        # inner race (turns at wi about its own axis, translates with the ring)
        r = race_contact(P, I, sxi, swt, rb, bx, by, bz, vbx, vby, vbz, wbx, wby, wbz,
                         irx, iry, irz, ivx, ivy, ivz, wi, r_gi, vr_gi, P[L.FI], P[L.RD_I], True, vimp[j])
        fbx += r[0]
        fby += r[1]
        fbz += r[2]
        mbx += r[3]
        mby += r[4]
        mbz += r[5]
        fir_x -= r[0]
        fir_y -= r[1]
        fir_z -= r[2]
        cst[j, 0] = r[7]
        cst[j, 1] = r[8]
        aux[j, L.AUX_QI] = r[6]
        aux[j, L.AUX_AI] = math.atan2(-r[10], r[9]) if r[6] > 0.0 else 0.0
        # drive power: the ring's torque on the ball, and the normal force on its turning wavy
        # surface (−Q n at the ball, the groove centre moving along e_r; n·e_r = −cos α inside)
        pd_j = wi * r[11] + r[6] * r[9] * vr_gi_ring
        pl_j = r[12]
        # outer race (fixed)
        r = race_contact(P, I, sxi, swt, rb, bx, by, bz, vbx, vby, vbz, wbx, wby, wbz,
                         0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, r_go, vr_go, P[L.FO], P[L.RD_O], False, vimp[Z + j])
        fbx += r[0]
        fby += r[1]
        fbz += r[2]
        mbx += r[3]
        mby += r[4]
        mbz += r[5]
        cst[Z + j, 0] = r[7]
        cst[Z + j, 1] = r[8]
        aux[j, L.AUX_QO] = r[6]
        aux[j, L.AUX_AO] = math.atan2(r[10], r[9]) if r[6] > 0.0 else 0.0
        pl_j += r[12]
        fbx += p[0]
        fby += p[1]
        fbz += p[2]
        mbx += p[3]
        mby += p[4]
        mbz += p[5]
        fc_x += p[6]
        fc_y += p[7]
        fc_z += p[8]
        mc_x += p[9]
        mc_y += p[10]
        mc_z += p[11]
        pl_j += p[12]
        aux[j, L.AUX_PDRIVE] = pd_j
        aux[j, L.AUX_PLOSS] = pl_j
        p_drive += pd_j
        p_loss += pl_j
        dydt[W + j] = aux[j, L.AUX_WEAR]
        dydt[J] += aux[j, L.AUX_F]
        dydt[J + 1] += aux[j, L.AUX_FDRIVE]
        # ball equations of motion (inertial frame: a sphere needs no gyroscopic term)
        dydt[base] = vbx
        dydt[base + 1] = vby
        dydt[base + 2] = vbz
        if qs:
            # along its orbit only: the tangential force, and the centripetal turn of its velocity
            rho = math.sqrt(bx * bx + by * by)
            erx = bx / rho
            ery = by / rho
            v_th = -vbx * ery + vby * erx
            a_th = (-fbx * ery + fby * erx) / mb
            a_r = -v_th * v_th / rho
            dydt[base + 3] = a_r * erx - a_th * ery
            dydt[base + 4] = a_r * ery + a_th * erx
            dydt[base + 5] = 0.0
        else:
            dydt[base + 3] = fbx / mb
            dydt[base + 4] = fby / mb
            dydt[base + 5] = fbz / mb
        dydt[base + 6] = mbx / jb
        dydt[base + 7] = mby / jb
        dydt[base + 8] = mbz / jb

    f = land_contact(P, I, cth, sth, t00, t01, t02, t10, t11, t12, t20, t21, t22,
                     ccx, ccy, cvx, cvy, om, wcx, wcy, wcz)
    fc_x += f[0]
    fc_y += f[1]
    fc_z += f[2]
    mc_x += f[3]
    mc_y += f[4]
    mc_z += f[5]
    p_loss += f[6]
    dydt[E] = p_drive
    dydt[E + 1] = p_loss

    # inner ring translation
    dydt[0] = ivx
    dydt[1] = ivy
    dydt[2] = ivz
    dydt[3] = fir_x / P[L.MIR]
    dydt[4] = fir_y / P[L.MIR]
    dydt[5] = fir_z / P[L.MIR]
    # cage: translation, spin, gyroscopically coupled tilts (symmetric rotor, small-tilt inertia);
    # generalised moments Q = Jᵀ M of the coordinates (θx, θy, θ), so that Q·q̇ = M·ω
    cys = t00
    sys_ = -t20
    dydt[C] = cvx
    dydt[C + 1] = cvy
    dydt[C + 2] = cvz
    dydt[C + 3] = fc_x / P[L.MC]
    dydt[C + 4] = fc_y / P[L.MC]
    dydt[C + 5] = fc_z / P[L.MC]
    q_x = mc_x * cys - mc_z * sys_
    q_y = mc_y
    q_t = mc_x * t02 + mc_y * t12 + mc_z * t22
    dydt[C + 6] = om
    dydt[C + 7] = q_t / P[L.IZ]
    dydt[C + 8] = rtx
    dydt[C + 9] = rty
    dydt[C + 10] = (q_x - P[L.IZ] * om * rty) / P[L.IT]
    dydt[C + 11] = (q_y + P[L.IZ] * om * rtx) / P[L.IT]


def strip_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Strip centres across the major axis (units of a) and their share of the load.

    The line load of a Hertz ellipse is ∝ 1 − (ξ/a)²; shares are normalised so
    the strips carry exactly Q.
    """
    xi = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    w = 1.0 - xi ** 2
    return xi, w / w.sum()


def patch_grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes of an n × n grid inside the unit ellipse and their share of the load.

    Hertz pressure ∝ √(1 − x² − y²) (the pressure without the root does
    not integrate to the load); cells whose centre lies outside are dropped and
    the shares renormalised so the nodes carry exactly F.
    """
    g = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    x, yy = np.meshgrid(g, g, indexing="ij")
    r2 = x ** 2 + yy ** 2
    keep = r2 < 1.0
    w = np.sqrt(1.0 - r2[keep])
    return x[keep].copy(), yy[keep].copy(), w / w.sum()
