"""Cage–land kernel (outer-ring guided cage): rub contact, asperities and the short-bearing
film of the land clearance, with the film's Couette drag and boundary friction at the rub point.

One contract (`land_contact`): the cage pose and velocity; out come the force and moment on
the cage about its centre of mass and the power dissipated. Every land station sits on the
cage's geometric axis (off the centre of mass by the imbalance); the outer ring does not move.
"""
from __future__ import annotations

import math

import numba as nb

from . import FASTMATH
from . import layout as L
from .ehl import asperity_share
from .vec import cross


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def land_contact(P, I, cth, sth, t00, t01, t02, t10, t11, t12, t20, t21, t22,
                 ccx, ccy, cvx, cvy, om, wcx, wcy, wcz):
    """Force (3) and moment (3) of the lands on the cage, and the power dissipated there."""
    fcx = fcy = fcz = 0.0
    mcx = mcy = mcz = 0.0
    loss = 0.0
    nl = I[L.I_NLANDS]
    if nl == 0:
        return fcx, fcy, fcz, mcx, mcy, mcz, loss
    g0x = P[L.GC_X] * cth - P[L.GC_Y] * sth
    g0y = P[L.GC_X] * sth + P[L.GC_Y] * cth
    ogx = t00 * g0x + t01 * g0y
    ogy = t10 * g0x + t11 * g0y
    ogz = t20 * g0x + t21 * g0y
    for l in range(nl):
        zl = 0.0 if nl == 1 else (P[L.Z_LAND] if l == 0 else -P[L.Z_LAND])
        # station on the cage axis at axial offset zl
        ox = t02 * zl + ogx
        oy = t12 * zl + ogy
        oz = t22 * zl + ogz
        ex = ccx + ox
        ey = ccy + oy
        vx_, vy_, vz_ = cross(wcx, wcy, wcz, ox, oy, oz)
        evx = cvx + vx_
        evy = cvy + vy_
        e = math.sqrt(ex * ex + ey * ey)
        if e < 1e-15:
            continue
        ux = ex / e
        uy = ey / e
        edot = evx * ux + evy * uy
        clr = P[L.C_LAND]
        fx = 0.0             # forces at the station
        fy = 0.0
        n_asp = 0.0          # normal load of solid contact (rub and asperities), carries friction
        if e > clr:
            nf = P[L.K_LAND] * (e - clr)
            if P[L.DAMPING_ON] > 0.0:
                nf += P[L.CD_LAND] * edot
            if nf < 0.0:
                nf = 0.0
            fx -= nf * ux
            fy -= nf * uy
            n_asp += nf
            # the spring part is elastic energy, the rest is dissipated
            loss += (nf - P[L.K_LAND] * (e - clr)) * edot if nf > 0.0 else 0.0
        if P[L.HYDRO_ON] > 0.0:
            eps = e / clr
            eps_true = eps
            if eps > 0.95:
                eps = 0.95
            phidot = (ex * evy - ey * evx) / (e * e)
            epsdot = edot / clr
            wr = om - 2.0 * phidot
            coef = P[L.LAND_FILL] * P[L.ETA_LAND] * P[L.R_CAGE_OUT] * P[L.L_LAND] ** 3 / (clr * clr)
            d1 = 1.0 - eps * eps
            fr_ = -coef * (eps * eps * abs(wr) / (d1 * d1) + math.pi * (1.0 + 2.0 * eps * eps) * epsdot / (2.0 * d1 ** 2.5))
            ft_ = coef * (math.pi * eps * wr / (4.0 * d1 ** 1.5))
            fx += fr_ * ux - ft_ * uy
            fy += fr_ * uy + ft_ * ux
            # the film's power on the cage is dissipated (the outer ring does not move)
            loss -= (fr_ * ux - ft_ * uy) * evx + (fr_ * uy + ft_ * ux) * evy
            if P[L.MIXED_ON] > 0.0:
                # asperities of the land take the share (1 − fs)/fs of the film's radial load
                # (never a pull: a film in suction carries nothing for the asperities to share)
                fa_l = asperity_share(clr * (1.0 - eps_true) / P[L.SIGMA_LAND])
                fs = 1.0 - fa_l
                if fs < 0.05:
                    fs = 0.05
                fa_ = max(-fr_, 0.0) * fa_l / fs
                fx -= fa_ * ux
                fy -= fa_ * uy
                n_asp += fa_
                loss += fa_ * edot
            # Couette drag of the film on the spinning cage (Petroff, eccentric journal)
            rc = P[L.R_CAGE_OUT]
            m_drag = 2.0 * math.pi * P[L.LAND_FILL] * P[L.ETA_LAND] * om * rc ** 3 * P[L.L_LAND] / (clr * math.sqrt(d1))
            mcz -= m_drag
            loss += m_drag * om
        if P[L.FRICTION_ON] > 0.0 and n_asp > 0.0:
            # boundary friction at the rub point, circumferential direction (−uy, ux)
            rr = P[L.R_CAGE_OUT]
            s1, s2, s3 = cross(wcx, wcy, wcz, ox + rr * ux, oy + rr * uy, oz)
            vs = (cvx + s1) * (-uy) + (cvy + s2) * ux
            fr = -P[L.MU_LAND] * n_asp * math.tanh(vs / P[L.V_SLIP_LAND])
            rfx = fr * (-uy)
            rfy = fr * ux
            fcx += rfx
            fcy += rfy
            m1, m2, m3 = cross(ox + rr * ux, oy + rr * uy, oz, rfx, rfy, 0.0)
            mcx += m1
            mcy += m2
            mcz += m3
            loss -= fr * vs
        fcx += fx
        fcy += fy
        m1, m2, m3 = cross(ox, oy, oz, fx, fy, 0.0)
        mcx += m1
        mcy += m2
        mcz += m3
    return fcx, fcy, fcz, mcx, mcy, mcz, loss
