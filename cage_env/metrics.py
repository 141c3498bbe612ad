"""Post-processing of a run into the metric keys of PHYSICS.md §8.

Impact peaks, acceleration RMS and wear come from the integrator's on-line
accumulators (they need every step); orbit, skid and vibration from the
sampled series over the evaluation window t ≥ settle.
"""
from __future__ import annotations

import math

import numpy as np

from .physics import integrator as integ
from .physics import layout as L

METRIC_KEYS = (
    "whirl_radius_mm", "whirl_range_mm", "skid_pct", "skid_std_pct",
    "collision_force_max_N", "collision_force_mean_N", "accel_level_dB",
    "vibration_amplitude_mm", "wear_rate_mm3_per_h", "eq_stress_MPa",
    "max_deformation_mm", "pocket_contact_a_mm", "pocket_contact_b_mm",
)
A0 = 9.81  # m/s², reference acceleration of the level


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares circle (Kåsa): centre (xc, yc) and radius.

    Solved from its 3 × 3 normal equations about the mean point with Cramer's
    rule rather than a LAPACK least-squares call, whose result depends on the
    BLAS thread count: metrics must not depend on a worker's thread settings.
    """
    mx, my = float(np.mean(x)), float(np.mean(y))
    u, v = x - mx, y - my
    suu, svv, suv = float(np.sum(u * u)), float(np.sum(v * v)), float(np.sum(u * v))
    w = u * u + v * v
    suw, svw = float(np.sum(u * w)), float(np.sum(v * w))
    # centred Kåsa fit: [suu suv; suv svv] [uc vc] = ½ [suw svw]
    det = suu * svv - suv * suv
    if det <= 0.0:
        return mx, my, 0.0
    uc = 0.5 * (suw * svv - svw * suv) / det
    vc = 0.5 * (svw * suu - suw * suv) / det
    r2 = uc * uc + vc * vc + float(np.mean(w))
    return mx + uc, my + vc, math.sqrt(max(r2, 0.0))


#: An orbit must sweep at least this angle about its fitted centre for the fit to be a whirl circle.
MIN_WHIRL_SWEEP_RAD = math.pi


def orbit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Centre and radius of the cage-centre orbit: the fitted circle (PHYSICS.md §8) when the
    orbit sweeps at least half a turn about its centre; otherwise (a window shorter than the
    whirl period, or a cage pressed to one side) the fit extrapolates a nearly straight arc to
    a radius larger than the clearance allows, so the centroid and the mean distance from it
    are used: the size of the motion that was observed."""
    xc, yc, r = fit_circle(x, y)
    if r > 0.0 and len(x) > 2:
        ang = np.unwrap(np.arctan2(y - yc, x - xc))
        if float(ang.max() - ang.min()) >= MIN_WHIRL_SWEEP_RAD:
            return xc, yc, r
    mx, my = float(np.mean(x)), float(np.mean(y))
    return mx, my, float(np.mean(np.hypot(x - mx, y - my)))


def skid_per_revolution(t: np.ndarray, theta: np.ndarray, omega_i: float, omega_th: float) -> np.ndarray:
    """Skid (%) of the mean cage speed over each whole inner-ring revolution in the window."""
    T = 2.0 * math.pi / omega_i
    n_rev = int((t[-1] - t[0]) / T + 1e-9)
    if n_rev < 1:
        # shorter than one revolution: one value over the whole window
        w = (theta[-1] - theta[0]) / (t[-1] - t[0])
        return np.array([(omega_th - w) / omega_th * 100.0])
    edges = t[0] + T * np.arange(n_rev + 1)
    th = np.interp(edges, t, theta)
    w = np.diff(th) / T
    return (omega_th - w) / omega_th * 100.0


def bar_stress(force: float, bar_width: float, span: float, depth: float, E: float,
               rho: float, omega: float, r_mean: float) -> tuple[float, float]:
    """Largest stress (Pa) and deflection (m) of a window-cage bar.

    The bar between two pockets is a beam on the side rims (span = axial pocket
    extent, circumferential width w, radial depth t), loaded at mid-span by the
    ball's pocket force. The rims (about 1 mm wide on the 7005C) let the bar ends
    turn: the FE of a bar segment (`geometry.strength.window_bar_fe`) gives
    2.0× the clamped-beam stress and 4.0× its deflection, i.e. simply supported
    ends, so M = F s/4, σ = M / (t w²/6), δ = F s³ / (48 E t w³/12). Its own
    centrifugal load q = ρ w t Ω² r bends it radially (M = q s²/8, section
    w t²/6), and the rim carries the hoop stress ρ Ω² r². The bending stresses
    add at the bar surface at mid-span, where the state is uniaxial, so the
    von Mises stress is their sum plus the hoop stress.
    """
    w, s, t = bar_width, span, depth
    sigma_b = 1.5 * force * s / (t * w * w)
    defl = force * s ** 3 / (48.0 * E * t * w ** 3 / 12.0)
    q = rho * w * t * omega * omega * r_mean
    sigma_c = (q * s * s / 8.0) / (w * t * t / 6.0)
    defl_c = 5.0 * q * s ** 4 / (384.0 * E * w * t ** 3 / 12.0)
    sigma_h = rho * omega * omega * r_mean * r_mean
    return sigma_b + sigma_c + sigma_h, math.hypot(defl, defl_c)


def compute_metrics(model, ts, ys, auxs, acc, peak_pocket, settle: float) -> dict:
    Z = model.Z
    C = L.cage_base(Z)
    W = L.wear_base(Z)
    sel = ts >= settle
    if sel.sum() < 3:
        sel = np.ones_like(ts, dtype=bool)
    t = ts[sel]
    y = ys[sel]
    x_mm = y[:, C] * 1e3
    y_mm = y[:, C + 1] * 1e3
    xc, yc, r = orbit_circle(x_mm, y_mm)
    dist = np.hypot(x_mm - xc, y_mm - yc)
    omega_i = model.P[L.WI]
    skid = skid_per_revolution(t, y[:, C + 6], omega_i, model.omega_th)
    mx, my = x_mm.mean(), y_mm.mean()
    vib = float(np.max(np.hypot(x_mm - mx, y_mm - my)))
    teval = acc[integ.ACC_TEVAL]
    a_rms = math.sqrt(acc[integ.ACC_A2DT] / teval) if teval > 0 else 0.0
    n_imp = acc[integ.ACC_NIMP]
    wear_end = float(ys[-1, W:W + Z].sum())
    t_span = ts[-1] - acc[integ.ACC_T0]
    wear_rate = (wear_end - acc[integ.ACC_WEAR0]) / t_span if t_span > 0 else 0.0
    stress, defl = _cage_strength(model, peak_pocket)
    extra = {"eccentricity_mm": model.geometry.e * 1e3} if model.shapes[0] == L.SPHERE else {}
    return extra | {
        "whirl_radius_mm": r,
        "whirl_range_mm": float(dist.max() - dist.min()),
        "skid_pct": float(np.mean(skid)),
        "skid_std_pct": float(np.std(skid)),
        "collision_force_max_N": float(acc[integ.ACC_MAXPEAK]),
        "collision_force_mean_N": float(acc[integ.ACC_SUMPEAK] / n_imp) if n_imp > 0 else 0.0,
        "accel_level_dB": 20.0 * math.log10(max(a_rms, 1e-12) / A0),
        "vibration_amplitude_mm": vib,
        "wear_rate_mm3_per_h": wear_rate * 1e9 * 3600.0,
        "eq_stress_MPa": stress * 1e-6,
        "max_deformation_mm": defl * 1e3,
        "pocket_contact_a_mm": float(acc[integ.ACC_A_AT_MAX]) * 1e3,
        "pocket_contact_b_mm": float(acc[integ.ACC_B_AT_MAX]) * 1e3,
    }


def _cage_strength(model, peak_pocket) -> tuple[float, float]:
    """Largest cage stress (Pa) and deformation (m) over the evaluation window."""
    if model.shapes[0] == L.SPHERE:
        return _crown_strength(model, peak_pocket)
    return _window_strength(model, peak_pocket)


def _crown_strength(model, peak_pocket) -> tuple[float, float]:
    """Reduced-order crown model: FE coefficients of one pocket segment, superposed
    for the largest pocket force and the cage's own centrifugal load."""
    c = model.extra["strength"]
    f = float(np.max(peak_pocket))
    return c.stress(f, model.omega_th), c.deformation(f, model.omega_th)


def _window_strength(model, peak_pocket) -> tuple[float, float]:
    """Largest bar stress and deflection over the bars, each loaded by its larger neighbour's peak force."""
    geo = model.geometry
    cage = model.bearing.cage
    Z = model.Z
    bars = np.asarray(geo.bar_widths, dtype=float)
    depth = 0.5 * (2.0 * model.P[L.R_CAGE_OUT] - cage.bore)
    omega = model.omega_th
    r_mean = 0.25 * (2.0 * model.P[L.R_CAGE_OUT] + cage.bore)
    dp = model.P[L.DP]
    worst_s, worst_d = 0.0, 0.0
    for k in range(Z):
        k2 = (k + 1) % Z
        f = max(peak_pocket[k], peak_pocket[k2])
        span = max(_axial_extent(model.shapes[k], dp), _axial_extent(model.shapes[k2], dp))
        s, d = bar_stress(f, bars[k], span, depth, cage.material.E, cage.material.rho, omega, r_mean)
        worst_s = max(worst_s, s)
        worst_d = max(worst_d, d)
    return worst_s, worst_d


def _axial_extent(shape: int, dp: float) -> float:
    return dp * math.sqrt(2.0) if shape == L.DIAMOND else dp
