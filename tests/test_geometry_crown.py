"""Crown cage solid: the two published points, directions, convergence, checks, export.

Points: "Impact of Crown-Type Cage Eccentricity in New Energy Vehicle Motor Ball Bearings on
Their Dynamic Performance", Machines 2025, 13(11), 991, https://doi.org/10.3390/machines13110991.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cage_env.catalogue import load_bearing
from cage_env.errors import InputError
from cage_env.geometry import crown
from cage_env.inputs import CROWN_RANGES, CrownDesign

CAL = dict(R=5.8, H=2.3, L=2.2, Rz=7.5)
THIN = dict(R=5.8, H=1.5, L=2.2, Rz=7.5)        # the study's second point: the thinnest side beam
JSON_KEYS = {"mass_g", "geometric_center_mm", "mass_center_mm", "eccentricity_mm", "inertia_kg_m2",
             "width_mm", "pocket_center_mm", "pocket_diameter_mm", "R_mm", "H_mm", "L_mm", "Rz_mm"}


@pytest.fixture(scope="module")
def b6207():
    return load_bearing("6207")


@pytest.fixture(scope="module")
def cal(b6207):
    return crown.crown_geometry(b6207, CrownDesign(**CAL))


def test_calibration_point(cal):
    assert cal.mass == pytest.approx(3.369e-3, rel=0.01)
    assert abs(cal.Xs - 5.185e-3) < 0.01e-3
    assert abs(cal.Xq - 4.4388e-3) < 0.02e-3
    assert abs(cal.e - 0.7462e-3) < 0.03e-3
    assert cal.width == pytest.approx(2 * cal.Xs)


def test_second_published_point(b6207):
    """H = 1.5 mm (the same study): 3.285 g, Xs 5.185, Xq 4.3911, e 0.7939 mm."""
    g = crown.crown_geometry(b6207, CrownDesign(**THIN))
    assert g.mass == pytest.approx(3.285e-3, rel=0.01)
    assert abs(g.Xs - 5.185e-3) < 0.01e-3
    assert abs(g.Xq - 4.3911e-3) < 0.02e-3
    assert abs(g.e - 0.7939e-3) < 0.03e-3


def test_side_beam_sensitivity_is_the_studys(cal, b6207):
    """Between the two points the study's cage gains 0.105 g per mm of H, centred 6.30 mm above
    the face (the layer x_O1 - 2.3 .. x_O1 - 1.5 mm); the solid must gain the same, there."""
    g = crown.crown_geometry(b6207, CrownDesign(**THIN))
    dm = cal.mass - g.mass
    assert dm / 0.8e-3 == pytest.approx((3.369e-3 - 3.285e-3) / 0.8e-3, rel=0.05)
    centroid = (cal.mass * cal.Xq - g.mass * g.Xq) / dm
    assert centroid == pytest.approx(6.30e-3, abs=0.3e-3)
    assert cal.x_O1 - 2.3e-3 < centroid < cal.x_O1 - 1.5e-3


def test_calibration_file_has_provenance(cal):
    base = crown.load_crown_base("6207")
    rec = crown.calibration_record("6207")
    fitted = {"pocket_wall_sphere_radius_mm", "pocket_wall_sphere_offset_mm", "claw_radial_inset_mm"}
    for key in fitted:
        assert base.sources[key].startswith("calibrated"), key
    assert base.sources["claw_sphere_offset_mm"].startswith("held")
    assert "geometric fact" in base.sources["pocket_center_height_mm"]
    assert set(rec["fitted"]) == fitted and rec["held"] == ["claw_sphere_offset_mm"]
    assert len(rec["fitted"]) <= 4                           # no more unknowns than targets
    assert "10.3390/machines13110991" in rec["source"]
    assert "calibrate_crown.py" in rec["command"] and len(rec["date"]) == 10
    points = rec["points"]
    assert [p["design"] for p in points] == [{"R_mm": 5.8, "H_mm": 2.3, "L_mm": 2.2, "Rz_mm": 7.5},
                                             {"R_mm": 5.8, "H_mm": 1.5, "L_mm": 2.2, "Rz_mm": 7.5}]
    assert [(p["target"]["mass_g"], p["target"]["mass_center_mm"]) for p in points] == [(3.369, 4.4388),
                                                                                           (3.285, 4.3911)]
    # the recorded achieved values are those the shipped geometry gives at the recorded resolution
    for p in points:
        d = p["design"]
        g = crown.crown_geometry(load_bearing("6207"), CrownDesign(R=d["R_mm"], H=d["H_mm"], L=d["L_mm"],
                                                                   Rz=d["Rz_mm"]), segments=rec["segments"])
        assert p["achieved"]["mass_g"] == pytest.approx(g.mass * 1e3, abs=1e-5)
        assert p["achieved"]["mass_center_mm"] == pytest.approx(g.Xq * 1e3, abs=1e-5)
    assert base.pocket_center_height == pytest.approx(2 * 5.185 - 2.2)


@pytest.mark.parametrize("name, falls", [("R", True), ("H", True), ("Rz", True), ("L", False)])
def test_eccentricity_direction(b6207, name, falls):
    """One at a time over the design range: e falls as R, H or Rz grows, rises as L grows."""
    lo, hi = CROWN_RANGES[name]
    es, xs = [], []
    for v in np.linspace(lo, hi, 3):
        g = crown.crown_geometry(b6207, CrownDesign(**{**CAL, name: float(v)}))
        es.append(g.e)
        xs.append(g.Xs)
    steps = np.diff(es)
    assert np.all(steps < 0) if falls else np.all(steps > 0), (name, es)
    if name == "L":
        assert np.all(np.diff(xs) > 0)                      # L moves the claw tips, hence Xs
    else:
        assert np.allclose(xs, xs[0], rtol=0, atol=1e-12)    # R, H, Rz change Xq only


def test_refinement_convergence(b6207):
    d = CrownDesign(**CAL)
    g48, g96, g192 = (crown.crown_geometry(b6207, d, segments=n) for n in (48, 96, 192))
    assert abs(g192.mass - g96.mass) / g192.mass < 0.002
    assert abs(g192.Xq - g96.Xq) < 0.005e-3
    assert abs(g192.mass - g96.mass) < abs(g96.mass - g48.mass)   # converging
    assert abs(g192.Xq - g96.Xq) < abs(g96.Xq - g48.Xq)
    assert g48.Xs == pytest.approx(g192.Xs, abs=1e-12)


def test_inertia_tensor(cal, b6207):
    I = np.asarray(cal.inertia)
    assert I.shape == (3, 3)
    assert np.allclose(I, I.T, rtol=0, atol=1e-12 * np.abs(I).max())
    assert np.all(np.linalg.eigvalsh(I) > 0)
    ri, ro = b6207.cage.bore / 2, b6207.cage.outer_diameter / 2
    assert cal.mass * ri ** 2 < I[0, 0] < cal.mass * ro ** 2          # about the bearing axis
    assert I[1, 1] == pytest.approx(I[2, 2], rel=1e-4)               # 9-fold symmetry: transverse isotropy
    assert I[0, 0] > I[1, 1]                                          # a short ring spins hardest about its axis
    # the divergence-theorem integration agrees with trimesh's mass properties
    m = cal.mesh()
    mp = m.mass_properties
    vol = mp["volume"] * 1e-9
    assert vol == pytest.approx(cal.volume, rel=1e-9)
    I_tm = np.asarray(mp["inertia"]) / mp["volume"] * cal.mass * 1e-6   # unit density, mm -> kg m^2
    assert np.allclose(I_tm, I, rtol=1e-6, atol=1e-9 * I[0, 0])


def test_contact_geometry_fields(cal):
    Dp = 11.112e-3 + 2 * 0.224e-3
    assert cal.Dp == pytest.approx(Dp)
    assert cal.pocket_clearance == pytest.approx(0.224e-3)
    assert cal.x_O1 == pytest.approx(8.17e-3)
    assert cal.pocket_bottom_z == pytest.approx(-Dp / 2)
    assert cal.claw_tip_z == pytest.approx(2.2e-3)
    assert cal.claw_tip_angle == pytest.approx(math.asin(2.2e-3 / (Dp / 2)))
    assert cal.claw_opening < 11.112e-3                                # claws wrap past the equator
    assert 0 < cal.claw_tip_thickness < cal.claw_root_thickness        # claws taper
    g = cal.dims                                                        # the pocket wall thins toward the back
    assert g.wall_thickness(-g.H) > g.wall_thickness(g.x_o3 - g.x_o1) > 0
    assert cal.x_O1 + cal.claw_tip_z == pytest.approx(cal.width)


def test_all_corners_of_the_design_box_are_valid(b6207):
    for corner in itertools.product(*CROWN_RANGES.values()):
        d = CrownDesign(**dict(zip(CROWN_RANGES, corner)))
        dims = crown.check_crown_design(b6207, d)
        assert dims.claw_thickness(dims.L) > 0 and dims.claw_opening < dims.Dw
        g = crown.crown_geometry(b6207, d, segments=32)
        assert g.solid.genus() == 1                                   # one connected ring
        assert len(g.solid.decompose()) == 1                          # in one piece
        assert g.Xs == pytest.approx((8.17e-3 + d.L * 1e-3) / 2, abs=1e-9)
        assert 0 < g.e < g.Xs
    # at every (R, L, Rz) corner the side beam still matters: thicker beam, smaller e
    for R, L, Rz in itertools.product(*(CROWN_RANGES[k] for k in ("R", "L", "Rz"))):
        e = [crown.crown_geometry(b6207, CrownDesign(R=R, H=H, L=L, Rz=Rz), segments=32).e for H in CROWN_RANGES["H"]]
        assert e[1] < e[0], (R, L, Rz, e)


def _raises(b, design, *names, base=None):
    with pytest.raises(InputError) as exc:
        crown.crown_dimensions(b, design, base)
    msg = str(exc.value)
    for n in names:
        assert n in msg, (n, msg)
    return msg


def test_impossible_combinations_name_the_parameters(b6207):
    # claws too short for the largest pocket: the opening between the tips exceeds the ball
    msg = _raises(b6207, CrownDesign(R=5.8, H=2.3, L=2.0, Rz=7.5, pocket_clearance=0.4), "crown.L", "pocket_clearance")
    assert "do not hold the ball" in msg
    base = crown.load_crown_base("6207")
    # a claw sphere whose centre sits so low that the claws vanish before the tips
    _raises(b6207, CrownDesign(**CAL), "crown.Rz", "crown.L", base=dataclasses.replace(base, claw_sphere_offset=6.0))
    # a profiling sphere centred below the face: it would not reach the side beam
    _raises(b6207, CrownDesign(**CAL), "crown.R", "crown.H", base=dataclasses.replace(base, profile_center_height=-3.0))
    # a pocket wall too thin where the profiling sphere reaches the pocket: the groove would open it
    msg = _raises(b6207, CrownDesign(**CAL), "crown.R", "opens the pocket",
                  base=dataclasses.replace(base, wall_sphere_radius=base.wall_sphere_radius - 2.0))
    # a pocket that breaks through the bottom
    _raises(b6207, CrownDesign(**CAL), "pocket_clearance", base=dataclasses.replace(base, pocket_center_height=5.0))
    # out-of-range parameters are refused by CrownDesign, naming the field
    with pytest.raises(InputError, match="crown.Rz"):
        CrownDesign(R=5.8, H=2.3, L=2.2, Rz=9.5)
    with pytest.raises(InputError, match="crown.H"):
        CrownDesign.parse("R=5.8,H=0,L=2.2,Rz=7.5")
    # a window-cage bearing has no crown cage
    with pytest.raises(InputError, match="bearing"):
        crown.crown_geometry(load_bearing("7005C"), CrownDesign(**CAL))
    with pytest.raises(InputError, match="segments"):
        crown.crown_geometry(b6207, CrownDesign(**CAL), segments=4)


def test_stl_export_is_watertight(cal, tmp_path):
    import trimesh
    path = cal.save_stl(tmp_path / "new" / "dir")
    assert path == tmp_path / "new" / "dir" / "crown_cage.stl" and path.exists()
    m = trimesh.load(path, force="mesh")
    assert m.is_watertight
    assert m.volume * 1e-9 == pytest.approx(cal.volume, rel=1e-3)      # STL in mm
    assert m.bounds[0][0] == pytest.approx(0.0, abs=1e-4) and m.bounds[1][0] == pytest.approx(10.37, abs=1e-4)


def test_geometry_is_cached_per_design(b6207):
    # speed is the benchmark suite's business (`cage-env bench`), not a unit test's; the cache is not
    d = CrownDesign(R=5.55, H=1.95, L=2.45, Rz=8.15)       # a design no other test builds
    g = crown.crown_geometry(b6207, d)
    assert crown.crown_geometry(b6207, CrownDesign(R=5.55 + 1e-12, H=1.95, L=2.45, Rz=8.15)) is g
    assert crown.crown_geometry(b6207, CrownDesign(R=5.56, H=1.95, L=2.45, Rz=8.15)) is not g


def test_to_json_and_table(cal):
    js = cal.to_json()
    assert set(js) == JSON_KEYS
    json.dumps(js)
    assert js["geometric_center_mm"] == pytest.approx(5.185, abs=0.01)
    assert js["R_mm"] == 5.8 and js["Rz_mm"] == 7.5
    assert "eccentricity" in cal.table() and f"{cal.mass * 1e3:.4f} g" in cal.table()


def test_cli_geometry_json(tmp_path):
    exe = Path(sys.executable).with_name("cage-env")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cage_env"]
    out = subprocess.run(cmd + ["geometry", "--bearing", "6207", "--crown", "R=5.8,H=2.3,L=2.2,Rz=7.5",
                                "--json", "--save", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    js = json.loads(out.stdout)
    assert JSON_KEYS <= set(js)
    assert js["mass_g"] == pytest.approx(3.369, rel=0.01)
    assert (tmp_path / "crown_cage.stl").exists()
    bad = subprocess.run(cmd + ["geometry", "--bearing", "6207", "--crown", "R=5.8,H=2.3,L=2.0,Rz=7.5",
                                "--pocket-clearance", "0.4"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "crown.L" in bad.stderr and "Traceback" not in bad.stderr
