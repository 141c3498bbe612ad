"""Hertz point contact with the Hamrock–Brewe (1983) approximations.

Radii of curvature in metres; a concave surface has a negative radius. The
relative radii are ordered so that Ry ≥ Rx (Rx along the minor axis b, Ry
along the major axis a). Hamrock & Brewe, "Simplified solution for stresses
and deformations", J. Lubr. Technol. 105 (1983) 171–177, eqs for κ, Ɛ, F:
errors within about 3 % of the exact elliptic-integral solution.
"""
from __future__ import annotations

import math

import numba as nb

from . import FASTMATH

PI = math.pi


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def effective_modulus(E1, nu1, E2, nu2):
    """E' = 2 / ((1 − ν1²)/E1 + (1 − ν2²)/E2)."""
    return 2.0 / ((1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2)


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def relative_radii(inv_rx_sum, inv_ry_sum):
    """(Rx, Ry, R) from the curvature sums in the two principal planes, ordered Ry ≥ Rx.

    R is the curvature sum radius 1/R = 1/Rx + 1/Ry.
    """
    rx = 1.0 / inv_rx_sum
    ry = 1.0 / inv_ry_sum
    if ry < rx:
        rx, ry = ry, rx
    return rx, ry, rx * ry / (rx + ry)


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def hb_parameters(rx, ry):
    """Hamrock–Brewe ellipticity κ = a/b, elliptic integrals Ɛ (2nd kind) and F (1st kind)."""
    ratio = ry / rx
    kappa = 1.0339 * ratio ** 0.6360
    e2 = 1.0003 + 0.5968 * rx / ry
    f1 = 1.5277 + 0.6023 * math.log(ratio)
    return kappa, e2, f1


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def stiffness(rx, ry, e_prime):
    """Load–deflection constant K in Q = K δ^1.5 (N/m^1.5).

    From δ = F [9/(2ƐR) (Q/(πκE'))²]^(1/3): K = πκE' √(2ƐR / (9F³)).
    """
    kappa, e2, f1 = hb_parameters(rx, ry)
    r = rx * ry / (rx + ry)
    return PI * kappa * e_prime * math.sqrt(2.0 * e2 * r / (9.0 * f1 * f1 * f1))


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def semi_axes(q, rx, ry, e_prime):
    """Semi-axes (a major, b minor) of the contact ellipse under load q (m)."""
    if q <= 0.0:
        return 0.0, 0.0
    kappa, e2, f1 = hb_parameters(rx, ry)
    r = rx * ry / (rx + ry)
    a = (6.0 * kappa * kappa * e2 * q * r / (PI * e_prime)) ** (1.0 / 3.0)
    b = (6.0 * e2 * q * r / (PI * kappa * e_prime)) ** (1.0 / 3.0)
    return a, b


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def deflection(q, rx, ry, e_prime):
    """Mutual approach δ (m) under load q (N)."""
    if q <= 0.0:
        return 0.0
    return (q / stiffness(rx, ry, e_prime)) ** (2.0 / 3.0)


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def peak_pressure(q, a, b):
    """Maximum Hertz pressure p0 = 3Q / (2π a b)."""
    if q <= 0.0 or a <= 0.0 or b <= 0.0:
        return 0.0
    return 1.5 * q / (PI * a * b)


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def hunt_crossley_force(k, delta, delta_dot, alpha_hc):
    """Normal force K δ^1.5 + (3/2) α K δ^1.5 δ̇, never pulling (≥ 0).

    α = (1 − e)/ΔV of the window-cage study, with ΔV the approach speed; callers pass
    α already divided, so a contact that starts from rest keeps a finite damping.
    """
    if delta <= 0.0:
        return 0.0
    elastic = k * delta * math.sqrt(delta)
    f = elastic * (1.0 + 1.5 * alpha_hc * delta_dot)
    return f if f > 0.0 else 0.0


def hunt_crossley_coefficient(e: float) -> float:
    """c(e) such that α = c/ΔV makes `hunt_crossley_force` rebound with restitution e.

    For F = K δ^1.5 (1 + 1.5 α δ̇) the restitution obeys, independently of mass,
    stiffness and exponent, (1 − e x)/(1 + x) = exp(−(1 + e) x) with x = 1.5 α ΔV.
    The study's α = (1 − e)/ΔV is its small-damping limit: it gives 0.909 for
    e = 0.9 and 0.768 for e = 0.7, so the exact root is used.
    """
    from scipy.optimize import brentq
    if not 0.0 < e <= 1.0:
        raise ValueError("restitution must be in (0, 1]")
    if e == 1.0:
        return 0.0
    g = lambda x: math.log1p(-e * x) - math.log1p(x) + (1.0 + e) * x  # noqa: E731
    return brentq(g, 0.1 * (1.0 - e), (1.0 - 1e-12) / e, xtol=1e-15) / 1.5


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def contact_state(delta, rx, ry, e_prime):
    """Elastic load, semi-axes and ellipticity at approach δ, sharing one logarithm.

    The same Hamrock–Brewe fits as `stiffness` and `semi_axes`, evaluated once
    per contact in the hot loop: with ln(Ry/Rx) = ℓ, κ = 1.0339 e^(0.636 ℓ),
    F = 1.5277 + 0.6023 ℓ. Eliminating Q between their a- and δ-formulas gives
    a = κ √(2ƐRδ/F) and b = a/κ, so no cube root is needed. Returns
    (Q, a, b, κ, Ɛ); zeros when δ ≤ 0.
    """
    if delta <= 0.0:
        return 0.0, 0.0, 0.0, 1.0, 1.0
    ell = math.log(ry / rx)
    kappa = 1.0339 * math.exp(0.6360 * ell)
    e2 = 1.0003 + 0.5968 * rx / ry
    f1 = 1.5277 + 0.6023 * ell
    r = rx * ry / (rx + ry)
    k = PI * kappa * e_prime * math.sqrt(2.0 * e2 * r / (9.0 * f1 * f1 * f1))
    sd = math.sqrt(delta)
    q = k * delta * sd
    b = math.sqrt(2.0 * e2 * r / f1) * sd
    return q, kappa * b, b, kappa, e2


def semi_axis_per_root_deflection(rx: float, ry: float) -> tuple[float, float]:
    """(a, b) / √δ for fixed curvatures: a = κ √(2ƐR/F) √δ, b = a/κ (see `contact_state`)."""
    kappa, e2, f1 = hb_parameters(rx, ry)
    r = rx * ry / (rx + ry)
    b = math.sqrt(2.0 * e2 * r / f1)
    return kappa * b, b


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def hunt_crossley_alpha(c_e, vimp_c, ddot, v_floor, fel, delta, m_eff):
    """Hunt–Crossley α = c(e)/ΔV (`hunt_crossley_coefficient`).

    ΔV is the approach speed at impact; it is never taken below the speed an
    impact would need to reach the present deflection, √(0.8 F δ / m) (kinetic
    energy = Hertz energy 2/5 F δ). During an impact that bound stays below the
    impact speed, so impacts are unchanged; a contact that never had an impact
    (a race contact loaded from the quasi-static start) gets the damping of an
    impact to its deflection instead of an arbitrary floor: a damping ratio of
    a few per cent, as the restitution implies, rather than an overdamped,
    stiff contact.
    """
    v = vimp_c
    if v <= 0.0:
        v = ddot
    if v < v_floor:
        v = v_floor
    v_eq = math.sqrt(0.8 * fel * delta / m_eff)
    if v < v_eq:
        v = v_eq
    return c_e / v


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def series_hertz(delta, k, k_claw):
    """Hertz contact in series with a linear claw spring: returns (F, Hertz approach).

    Solves x + (K/k_claw) x^1.5 = δ by Newton from x0 = min(δ, (δ k_claw/K)^(2/3)),
    which bounds the root from above, so the convex residual converges
    monotonically; eight steps reach machine precision over the loads of a cage.
    k_claw ≤ 0 means a rigid claw.
    """
    if k_claw <= 0.0:
        return k * delta * math.sqrt(delta), delta
    c = k / k_claw
    x = (delta / c) ** (2.0 / 3.0)
    if x > delta:
        x = delta
    for _ in range(8):
        sx = math.sqrt(x)
        x -= (x + c * x * sx - delta) / (1.0 + 1.5 * c * sx)
        if x < 0.0:
            x = 0.0
    return k * x * math.sqrt(x), x
