"""The quasi-static ball model keeps the checks of the full model it reduces.

Each ball's radial and axial position comes from its force balance instead of its equations of
motion (`cage_env.physics.race.ball_equilibrium`). What must not change: the kinematics rung
(cage speed within 1 % of the pure-rolling speed under a heavy axial load), the quasi-static
cross-check of the ball loads (3 % of the largest load), and the mean ball loads and contact
angles of the full dynamic model at the same condition (3 %); and a run must stay
bit-identical (the warm start is the accepted state). Its energy bookkeeping is tested beside
the full model's (tests/test_tribology.py).
"""
import numpy as np
import pytest

from cage_env import Condition, load_bearing
from cage_env.inputs import PhysicsOptions
from cage_env.physics.race import ball_equilibrium
from cage_env.simulate import simulate

pytestmark = pytest.mark.physics

B = load_bearing("7005C")
QS = PhysicsOptions(ball_model="quasistatic")


def test_the_equilibrium_balances_the_grooves_against_the_load():
    """Solved from a start 2 µm off, the two grooves' elastic loads balance the imposed force in
    the ball's azimuthal plane (to the solver's tolerance times the contact stiffness), and the
    ball has not left that plane's azimuth."""
    from cage_env.inputs import WindowDesign
    from cage_env.model import build_model
    from cage_env.physics import layout as L
    from cage_env.physics.race import _groove_load
    m = build_model(B, WindowDesign("circle"), Condition(50, 100, 3000), physics=QS)
    P = m.P
    b0 = m.y0[L.BALL0:L.BALL0 + 3]
    start = b0 + np.array([2e-6, 0.0, -1e-6])
    f = np.array([0.3, 0.1, 0.05]) * np.array([b0[0], b0[1], 1.0]) / np.hypot(b0[0], b0[1])
    ok, bx, by, bz, it = ball_equilibrium(P, m.rball[0], *start, *f, *m.y0[0:3], P[L.RGI], P[L.RGO])
    assert ok and it <= 10
    assert np.arctan2(by, bx) == pytest.approx(np.arctan2(start[1], start[0]), abs=1e-12)
    total = f.copy()
    for c, rg, fr, inner in ((m.y0[0:3], P[L.RGI], P[L.FI], True), (np.zeros(3), P[L.RGO], P[L.FO], False)):
        q, dq, nx, ny, nz, _ = _groove_load(P, m.rball[0], bx, by, bz, *c, rg, fr, inner)
        total -= q * np.array([nx, ny, nz])
    er = np.array([bx, by, 0.0]) / np.hypot(bx, by)
    # residual in the plane: the last Newton step (below the tolerance) times a stiffness of ~1e7 N/m
    assert abs(total @ er) < 1e7 * P[L.QS_TOL] and abs(total[2]) < 1e7 * P[L.QS_TOL]


@pytest.mark.slow
def test_kinematics_heavily_loaded_cage_speed():
    """Fa = 1000 N: every ball rolls, the cage turns at ω_th within 1 %."""
    r = simulate(B, "circle", Condition(1000, 0, 3000), duration=0.06, settle=0.03, physics=QS)
    assert r.ok, r.reason
    s = r.series
    w = float(np.mean(s["cage_speed"][s["t"] >= 0.03]))
    assert abs(w - float(s["omega_th"])) / float(s["omega_th"]) < 0.01


@pytest.mark.slow
def test_ball_loads_match_quasistatic_and_the_full_model():
    """At 300 r/min (Fa/Fr = 50/100 N, nominal balls) the inner-ring loads equal the
    Jones–Harris ones within 3 % of the largest load, as the full model's do; and at 3000 r/min
    the mean loads and contact angles over the last 0.02 s lie within 3 % of the full model's."""
    from cage_env.quasistatic import solve
    nominal = PhysicsOptions(ball_model="quasistatic", ball_scatter=False)
    r = simulate(B, "circle", Condition(50, 100, 300), duration=0.04, settle=0.02, physics=nominal)
    assert r.ok, r.reason
    b = r.series["ball_xyz"][-1]
    psi = np.arctan2(b[:, 1], b[:, 0])
    turned = float(np.angle(np.exp(1j * (psi - 2 * np.pi * np.arange(B.Z) / B.Z))).mean())
    q = solve(B, Condition(50, 100, 300), ball_phase_rad=turned)
    assert np.max(np.abs(r.series["inner_load"][-1] - q.Q_i)) < 0.03 * q.Q_i.max()

    cond = Condition(50, 100, 3000)
    full = simulate(B, "circle", cond, duration=0.05, settle=0.03)
    red = simulate(B, "circle", cond, duration=0.05, settle=0.03, physics=QS)
    assert full.ok and red.ok
    means = []
    for res in (full, red):
        s = res.series
        ev = s["t"] >= 0.03
        means.append([float(np.mean(s[k][ev])) for k in ("inner_load", "outer_load", "alpha_inner", "alpha_outer")])
    for name, a, b_ in zip(("inner load", "outer load", "inner angle", "outer angle"), *means):
        assert abs(a - b_) <= 0.03 * abs(a), (name, a, b_)


def test_a_quasistatic_run_is_bit_identical():
    a = simulate(B, "circle", Condition(50, 100, 3000), duration=0.01, physics=QS)
    b = simulate(B, "circle", Condition(50, 100, 3000), duration=0.01, physics=QS)
    assert a.ok and b.ok
    assert a.metrics == b.metrics
    assert np.array_equal(a.series["y_final"], b.series["y_final"])


@pytest.mark.slow
def test_symmetry_axial_load_centres_the_orbit():
    """Pure axial load, gravity off: the orbit's mean centre within 10 % of the whirl radius of
    the axis, as for the full model."""
    r = simulate(B, "circle", Condition(50, 0, 3000), duration=0.3, settle=0.15, gravity=False, physics=QS)
    assert r.ok, r.reason
    s = r.series
    centre = s["cage_centre_xy"][s["t"] >= 0.15].mean(axis=0) * 1e3
    assert np.hypot(*centre) < 0.1 * r.metrics["whirl_radius_mm"]
