"""Sub-models of the tribology against their closed forms and reference values.

- Aihara's traction law against the values of NSK's bearing code BALTAC (two contacts, a heavy
  and a light one), and its pressure and speed dependence: the initial slope at light load is
  far softer than a fixed curve's.
- The Biboulet–Houpert rolling-resistance moment against the reference value of a published
  test case (a 4.365 mm ball on a 40.6 mm inner race at 136 N and 10 000 r/min).
- The mixed-film load share and the soft-EHL film.
- The land film of the kernel against the Ocvirk short-bearing closed form (load and attitude).
- Boundary (Coulomb) friction on one ball sliding on a pocket wall with no film: μ_b N.
- Energy bookkeeping: the work of the inner-ring drive minus the dissipated energy equals the
  change of mechanical energy of the run.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cage_env import Condition, CrownDesign, WindowDesign, load_bearing
from cage_env.model import build_model, land_film_steady_force
from cage_env.physics import layout as L
from cage_env.physics.ehl import central_film_soft, film_share, soft_film_constant
from cage_env.physics.rhs import patch_grid, rhs, strip_grid
from cage_env.physics.traction import aihara_mu, aihara_parameters, rolling_moment, traction_coefficients

B7 = load_bearing("7005C")


@pytest.mark.physics
@pytest.mark.parametrize("eta_cp, p_kgf, v_mm, u_mm, mu_ref", [
    (72.9029224284153, 149.980489558372, 48.8863222878130, 896.117562552404, 6.017253174237477e-2),
    (72.9029224284153, 70.8668300974355, 18.7016744160132, 904.002621182389, 9.483619302366691e-3),
])
def test_aihara_law_reproduces_baltac(eta_cp, p_kgf, v_mm, u_mm, mu_ref):
    """Both branches of the fit (above and below 94.4 kgf/mm²) to BALTAC's own values; 1e-9
    relative leaves room only for the float arithmetic."""
    mu = aihara_mu(v_mm / u_mm, p_kgf * 9.80665e6, u_mm * 1e-3, eta_cp * 1e-3)
    assert mu == pytest.approx(mu_ref, rel=1e-9)


@pytest.mark.physics
def test_aihara_law_is_continuous_and_soft_at_light_load():
    eta = B7.lubricant.eta0
    below = aihara_parameters(94.404 * 9.80665e6 * (1 - 1e-9), 3.0, eta)
    above = aihara_parameters(94.404 * 9.80665e6 * (1 + 1e-9), 3.0, eta)
    assert below[0] == pytest.approx(above[0], rel=1e-3)          # the two branches meet
    slope = {p: 2.6 * np.divide(*aihara_parameters(p * 1e9, 2.8, eta)) for p in (0.3, 1.0, 1.5)}
    a, b, c, d = traction_coefficients(0.07, 0.03, 0.04)
    fixed = b - c * a                                               # μ'(0) of the first model's curve
    assert fixed == pytest.approx(7.0, rel=0.1)
    # the initial slope grows with pressure, and stays below the fixed curve's at every pressure
    assert slope[0.3] < slope[1.0] < slope[1.5] < fixed
    assert slope[0.3] < fixed / 100


@pytest.mark.physics
def test_rolling_moment_reference_case():
    """4.365 mm ball, inner race radius 40.635 mm, 136 N, 10 000 r/min, 43.691 mPa s: the value
    0.77808e-3 N m computed from the published formula for this case (as tabulated by the
    NSK-derived open code D-BRAIN); 1e-4 covers the reference's rounding of E'."""
    D, R, E, nu, W = 4.365e-3, 40.635e-3, 207e9, 0.3, 136.0
    a, b, eta = 429.50e-6, 76.762e-6, 43.691e-3
    rx = 1.0 / (2.0 / D + 1.0 / R)
    ep = 2.0 / (2.0 * (1.0 - nu * nu) / E)
    dpcd = 2.0 * R + D
    w_ir = 10000 * math.pi / 30
    u = D / 2 * (dpcd / D - D / dpcd) * 0.5 * w_ir
    assert rolling_moment(W, a, b, rx, u, ep, eta) == pytest.approx(0.7780845243544707e-3, rel=1e-4)


@pytest.mark.physics
def test_film_share_and_soft_film():
    assert film_share(0.0) == 0.0
    assert film_share(1.0) == pytest.approx(1.0 - math.exp(-1.8), rel=1e-12)
    assert film_share(3.0) == pytest.approx(1.0 - math.exp(-1.8 * 3.0 ** 1.2), rel=1e-12) and film_share(3.0) > 0.998
    # soft EHL: h ∝ U^0.64 W^-0.22 (Hamrock & Dowson 1978)
    c = soft_film_constant(2.778e-3, 5.0)
    h1 = central_film_soft(1.0, 0.05, 2.778e-3, c, 7e9, 0.03)
    assert central_film_soft(2.0, 0.05, 2.778e-3, c, 7e9, 0.03) / h1 == pytest.approx(2 ** 0.64, rel=1e-12)
    assert central_film_soft(1.0, 0.10, 2.778e-3, c, 7e9, 0.03) / h1 == pytest.approx(2 ** -0.22, rel=1e-12)


def _cage_force(model, y, hydro: bool):
    Z = model.Z
    P = model.P.copy()
    P[L.HYDRO_ON] = 1.0 if hydro else 0.0
    d = np.zeros_like(y)
    aux = np.zeros((Z, L.NAUX))
    cst = np.zeros((2 * Z + L.NWALL * Z, 2))
    rhs(0.0, y, P, model.I, model.shapes, model.pk, model.rball, model.sxi, model.swt, model.pxg, model.pyg,
        model.pwg, np.zeros(2 * Z + L.NWALL * Z), d, aux, cst)
    C = L.cage_base(Z)
    return d[C + 3:C + 5] * P[L.MC]


@pytest.mark.physics
@pytest.mark.parametrize("eps", [0.2, 0.5, 0.8])
def test_land_film_is_ocvirk(eps):
    """A cage held at eccentricity ε, spinning without whirl: the kernel's land-film force equals
    the Ocvirk short-bearing load W = η U L³ ε √(16ε² + π²(1 − ε²)) / (4 c² (1 − ε²)²) per land
    (U = R ω, times the filling fraction) at the attitude angle tan φ = π √(1 − ε²) / (4 ε)."""
    from cage_env.inputs import PhysicsOptions
    m = build_model(B7, WindowDesign("circle"), Condition(50, 100, 3000),
                    physics=PhysicsOptions(imbalance=False))
    C = L.cage_base(m.Z)
    y = m.y0.copy()
    c = m.P[L.C_LAND]
    y[C:C + 2] = (0.0, eps * c)           # offset along +y
    y[C + 3:C + 6] = 0.0
    y[C + 8:C + 12] = 0.0
    f = _cage_force(m, y, True) - _cage_force(m, y, False)
    om = y[C + 7]
    eta, R, Lw = m.P[L.ETA_LAND], m.P[L.R_CAGE_OUT], m.P[L.L_LAND]
    w = (m.P[L.LAND_FILL] * eta * R * om * Lw ** 3 * eps * math.sqrt(16 * eps ** 2 + math.pi ** 2 * (1 - eps ** 2))
         / (4 * c * c * (1 - eps * eps) ** 2)) * m.I[L.I_NLANDS]
    assert math.hypot(*f) == pytest.approx(w, rel=1e-9)
    # attitude: the angle between the load line (−f) and the offset, measured against rotation
    phi = math.atan2(-f[0], -f[1])    # offset along +y; rotation is +z, so a lagging load has −x
    assert abs(phi) == pytest.approx(math.atan(math.pi * math.sqrt(1 - eps * eps) / (4 * eps)), abs=1e-9)
    fr, ft = land_film_steady_force(m.P, m.I, om, eps)
    assert math.hypot(fr, ft) == pytest.approx(w, rel=1e-12)


@pytest.mark.physics
def test_coulomb_friction_of_one_ball_without_film():
    """One ball pressed on a flat pocket wall and sliding along it, no spin, film parameter ≈ 0:
    the tangential force on the ball is μ_b N against the sliding (the asperities carry all)."""
    m = build_model(B7, WindowDesign("rectangle"), Condition(0.0, 0.0, 3000), seed=0)
    Z = m.Z
    C = L.cage_base(Z)
    P = m.P.copy()
    P[L.SIGMA_BC] = 1.0            # a roughness far above any film: Λ → 0
    P[L.DAMPING_ON] = 0.0
    y = m.y0.copy()
    y[C:C + 12] = 0.0
    y[C + 6] = 0.0
    # ball 0 moved into the pocket's front wall (+tangential direction at θ = 0 is +y) by 2 µm,
    # sliding radially at 1 m/s, not spinning, away from the raceways
    pk = m.pk[0]
    cp = 0.5 * P[L.DP] - m.rball[0]
    base = L.BALL0
    y[base:base + 3] = (pk[0], pk[1] + cp + 2e-6, pk[2])
    y[base + 3:base + 6] = (1.0, 0.0, 0.0)
    y[base + 6:base + 9] = 0.0
    for j in range(1, Z):         # the others in the middle of their pockets
        bj = L.BALL0 + 9 * j
        y[bj:bj + 3] = m.pk[j]
        y[bj + 3:bj + 9] = 0.0
    # no raceway contact: both groove-centre circles 10 µm from the ball centres, well inside
    # the groove clearance f·Dw − Dw/2
    P[L.RGI] = P[L.RGO] = 0.5 * B7.Dm + 1e-5
    P[L.GX] = P[L.GY] = 0.0
    d = np.zeros_like(y)
    aux = np.zeros((Z, L.NAUX))
    cst = np.zeros((2 * Z + L.NWALL * Z, 2))
    rhs(0.0, y, P, m.I, m.shapes, m.pk, m.rball, m.sxi, m.swt, m.pxg, m.pyg, m.pwg,
        np.zeros(2 * Z + L.NWALL * Z), d, aux, cst)
    fb = d[base + 3:base + 6] * P[L.MB]
    n_force = aux[0, L.AUX_F]
    assert n_force > 0.1
    assert fb[1] == pytest.approx(-n_force, rel=1e-9)                       # the wall pushes back
    assert fb[0] == pytest.approx(-P[L.MU_B_POCKET] * n_force, rel=1e-6)    # friction against sliding
    assert abs(fb[2]) < 1e-9 * n_force


@pytest.mark.physics
@pytest.mark.parametrize("ball_model", ["dynamic", "quasistatic"])
def test_energy_bookkeeping_window(ball_model):
    """Over a run, drive work − dissipated energy = change of mechanical energy. The residual is
    the integration error of two integrated powers (rtol 1e-5): 1e-3 of the drive work. The
    quasi-static balls too: moving each solved ball onto its equilibrium between steps neither
    makes nor loses energy."""
    from cage_env.inputs import PhysicsOptions
    from cage_env.physics.energy import total_energy
    from cage_env.simulate import simulate
    ph = PhysicsOptions(ball_model=ball_model)
    r = simulate(B7, WindowDesign("circle"), Condition(50, 100, 3000), duration=0.02, settle=0.01, seed=0, physics=ph)
    assert r.ok, r.reason
    m = build_model(B7, WindowDesign("circle"), Condition(50, 100, 3000), seed=0, physics=ph)
    y0, y1 = r.series["y0"], r.series["y_final"]
    E = L.energy_base(m.Z)
    de = total_energy(y1, m.P, m.I, m.shapes, m.pk, m.rball) - total_energy(y0, m.P, m.I, m.shapes, m.pk, m.rball)
    w_drive, w_loss = y1[E] - y0[E], y1[E + 1] - y0[E + 1]
    assert w_drive > 0 and w_loss > 0
    assert abs(w_drive - w_loss - de) < 1e-3 * w_drive
