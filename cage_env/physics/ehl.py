"""Elastohydrodynamic film thickness (Hamrock & Dowson 1977) and pressure-dependent viscosity.

Dimensionless groups with Rx the radius along the entrainment direction:
U = η0 ū / (E' Rx), G = α E', W = Q / (E' Rx²), k = a/b.
Hamrock, B.J. & Dowson, D., "Isothermal elastohydrodynamic lubrication of
point contacts, Part III", J. Lubr. Technol. 99 (1977) 264–276.
"""
from __future__ import annotations

import math

import numba as nb

from . import FASTMATH

# Film floor (m): below about the composite roughness of ground steel and a
# machined polymer the film formula no longer describes the gap.
H_FLOOR = 5.0e-8


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def central_film(u_entrain, q, rx, kappa, e_prime, eta0, alpha_pv):
    """Central film thickness h_c (m); the floor H_FLOOR when load or speed vanish."""
    if q <= 0.0 or u_entrain <= 0.0:
        return H_FLOOR
    u = eta0 * u_entrain / (e_prime * rx)
    g = alpha_pv * e_prime
    w = q / (e_prime * rx * rx)
    h = 2.69 * u ** 0.67 * g ** 0.53 * w ** -0.067 * (1.0 - 0.61 * math.exp(-0.73 * kappa)) * rx
    return h if h > H_FLOOR else H_FLOOR


def film_constant(rx: float, kappa: float, e_prime: float, alpha_pv: float) -> float:
    """The load- and speed-independent factor of `central_film` for fixed curvatures:
    2.69 G^0.53 (1 − 0.61 e^(−0.73 k)) Rx, so that h_c = c U^0.67 W^−0.067."""
    return 2.69 * (alpha_pv * e_prime) ** 0.53 * (1.0 - 0.61 * math.exp(-0.73 * kappa)) * rx


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def central_film_fixed(u_entrain, q, rx, c_film, e_prime, eta0):
    """`central_film` with the constant factor precomputed (`film_constant`): two logarithms, one exponential."""
    if q <= 0.0 or u_entrain <= 0.0:
        return H_FLOOR
    u = eta0 * u_entrain / (e_prime * rx)
    w = q / (e_prime * rx * rx)
    h = c_film * math.exp(0.67 * math.log(u) - 0.067 * math.log(w))
    return h if h > H_FLOOR else H_FLOOR


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def minimum_film(u_entrain, q, rx, kappa, e_prime, eta0, alpha_pv):
    """Minimum film thickness h_min (m), same groups as `central_film`."""
    if q <= 0.0 or u_entrain <= 0.0:
        return H_FLOOR
    u = eta0 * u_entrain / (e_prime * rx)
    g = alpha_pv * e_prime
    w = q / (e_prime * rx * rx)
    h = 3.63 * u ** 0.68 * g ** 0.49 * w ** -0.073 * (1.0 - math.exp(-0.68 * kappa)) * rx
    return h if h > H_FLOOR else H_FLOOR


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def barus_viscosity(eta0, alpha_pv, p):
    """η(p) = η0 exp(α p) (Barus). Exponent capped at 30: beyond, the limiting shear governs anyway."""
    x = alpha_pv * p
    if x > 30.0:
        x = 30.0
    return eta0 * math.exp(x)
