"""EHL traction curve μ(s) = (A + B s) e^(−C s) + D (Gupta's form), capped by limiting shear.

s is the slide-to-roll ratio |Δu| / ū. The four coefficients follow from
three facts about the curve: μ(0) = 0, a peak μmax at s = s_max, and the
large-slip value μ∞ = μ(∞).
"""
from __future__ import annotations

import math

import numba as nb

from . import FASTMATH


def traction_coefficients(mu_max: float, s_max: float, mu_inf: float) -> tuple[float, float, float, float]:
    """(A, B, C, D) with μ(0) = 0, dμ/ds(s_max) = 0, μ(s_max) = μmax, μ(∞) = μ∞.

    μ(∞) = D = μ∞ and μ(0) = A + D = 0 give A = −μ∞. The peak condition
    B = C (A + B s_max) and its value give, with x = C s_max,
    μ∞ e^(−x) / (x − 1) = μmax − μ∞, solved for x > 1 by bisection.
    """
    if not (0.0 <= mu_inf < mu_max and s_max > 0.0):
        raise ValueError("need 0 <= mu_inf < mu_max and s_max > 0")
    if mu_inf == 0.0:
        c = 1.0 / s_max
        return 0.0, mu_max * math.e / s_max, c, 0.0
    target = mu_max - mu_inf
    lo, hi = 1.0 + 1e-12, 60.0
    for _ in range(200):   # g(x) = μ∞ e^-x/(x-1) falls monotonically from +∞ on (1, ∞)
        mid = 0.5 * (lo + hi)
        if mu_inf * math.exp(-mid) / (mid - 1.0) > target:
            lo = mid
        else:
            hi = mid
    x = 0.5 * (lo + hi)
    a = -mu_inf
    c = x / s_max
    b = c * a / (1.0 - x)
    return a, b, c, mu_inf


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def traction_mu(s, a, b, c, d, mu_cap):
    """Traction coefficient at slide-to-roll ratio s ≥ 0, capped at τ_L/p = mu_cap."""
    mu = (a + b * s) * math.exp(-c * s) + d
    if mu > mu_cap:
        mu = mu_cap
    return mu if mu > 0.0 else 0.0
