"""The fidelity ladder: named fidelities resolve to rungs, simulate records them, and the fidelity
study's statistics read known synthetic cases right.

The synthetic cases stand for a study's records: a reference whose objectives are a design
effect plus seed noise, a rung equal to it (ρ_rel ≈ 1, no bias, the same front), a rung shifted
by a constant (a bias, ranks intact) and a rung of pure noise (no rank agreement). The bounds
are wide enough for 32 designs' sampling scatter and narrow enough that each wrong case fails.
"""
import math

import numpy as np
import pytest

from cage_env.errors import InputError
from cage_env.fidelity import LADDER, SCREEN, resolve, rungs_for
from studies.validation import fidelity as F


def test_fidelity_names_resolve_and_bad_names_name_the_field():
    assert resolve(None, "window")[1] is LADDER["reference"]
    name, rung = resolve("screen", "crown")
    assert name == "screen" and rung.name == SCREEN["crown"]
    assert "main0.3s" in rungs_for("window") and "main0.3s" not in rungs_for("crown")
    with pytest.raises(InputError) as e:
        resolve("main0.3s", "crown")
    assert e.value.field == "fidelity"


def test_simulate_records_the_fidelity_and_what_overrode_it():
    from cage_env.simulate import simulate
    res = simulate("7005C", "circle", fa=50, fr=100, rpm=3000, duration=0.004, fidelity="rtol1e-4_s5w5")
    assert res.meta["fidelity"] == "rtol1e-4_s5w5"
    assert res.meta["inputs"]["rtol"] == 1e-4            # the rung's tolerance, not the default
    assert res.meta["rung"]["overridden"] == ["duration"]
    res = simulate("7005C", "circle", fa=50, fr=100, rpm=3000, duration=0.004, rtol=2e-5)
    assert res.meta["fidelity"] == "reference" and res.meta["inputs"]["rtol"] == 2e-5


def _records(kind_of_rung, n=32, seed_sd=0.1, rng=None):
    """Records of a choose stage: reference and one rung, seeds 0 and 1, objective values
    whirl, stress, accel and wear built from a design effect (sd 1) plus seed noise."""
    from cage_env.objectives import OBJECTIVES
    rng = rng or np.random.default_rng(3)
    effect = rng.normal(size=(n, 4)) * np.array([0.02, 5.0, 5.0, 0.5])
    base = np.array([0.1, 20.0, 10.0, -3.0])
    recs = []
    for d in range(n):
        for s in (0, 1):
            ref = base + effect[d] + seed_sd * rng.normal(size=4) * np.array([0.02, 5.0, 5.0, 0.5])
            rung = {"same": ref, "shifted": ref + np.array([0.0, 0.0, 3.0, 0.0]),
                    "noise": base + rng.normal(size=4) * np.array([0.02, 5.0, 5.0, 0.5])}[kind_of_rung]
            for name, v in (("reference", ref), ("candidate", rung)):
                m = {OBJECTIVES[o].key: float(x) for o, x in zip(F.OBJECTIVES, v)}
                m["wear_rate_mm3_per_h"] = 10.0 ** m["wear_rate_mm3_per_h"]
                recs.append({"status": "ok", "case_id": f"window_fid_choose_ref_d{d:02d}_s{s}_{name}",
                             "inputs": {"family": "window", "tag": ["choose", "ref", d, name]},
                             "metrics": m, "settings": {"seed": s}, "meta": {"process_cpu_s": 40.0 if name == "reference" else 8.0,
                                                    "cpu_s": 1.0}})
    return recs


def test_an_identical_rung_ranks_as_the_reference_and_recovers_its_front():
    a = F.analyse_fidelity(_records("same"))["stages"]["choose/ref"]["candidate"]
    assert a["speedup"]["median"] == pytest.approx(5.0)
    for o in a["objectives"].values():
        assert o["signal"] and o["rho_rel"] == pytest.approx(1.0)
        assert o["bias"] == 0.0 and o["bias_ok"]
    assert a["hv_ratio"] == pytest.approx(1.0) and a["front_precision"] == 1.0 == a["front_recall"]
    assert a["meets"]


def test_a_shifted_rung_keeps_its_ranks_but_fails_on_bias():
    a = F.analyse_fidelity(_records("shifted"))["stages"]["choose/ref"]["candidate"]
    acc = a["objectives"]["accel"]
    assert acc["rho_rel"] == pytest.approx(1.0)
    # a 3-dB shift against a design std of about 5 dB and a seed std of about 0.5 dB
    assert acc["bias"] == pytest.approx(3.0) and not acc["bias_ok"]
    assert acc["bias_design_std"] == pytest.approx(3.0 / acc["design_std"])
    assert not a["meets"]


def test_a_rung_of_noise_has_no_rank_agreement():
    a = F.analyse_fidelity(_records("noise"))["stages"]["choose/ref"]["candidate"]
    for o in a["objectives"].values():
        # 32 independent designs: |Spearman| above 0.45 has a chance of about 1 %
        assert abs(o["rho_rel"]) < 0.45
        lo, hi = o["rho_rel_ci90"]
        assert lo < o["rho_rel"] < hi and lo < 0.85
    assert not a["meets"]


def test_summary_names_the_cheapest_rung_that_meets_on_the_confirm_set():
    recs = _records("same")
    for r in recs:
        r["case_id"] = r["case_id"].replace("choose", "confirm")
        r["inputs"]["tag"][0] = "confirm"
    s = F.summary(F.analyse_fidelity(recs))
    assert s["screen"] == "candidate" and s["rungs"]["candidate"]["confirm"]["meets"]
    assert s["rungs"]["candidate"]["confirm"]["objectives"]["wear"]["rho_rel"] == pytest.approx(1.0)
    assert math.isclose(s["rungs"]["candidate"]["speedup"]["median"], 5.0)


def test_the_study_plans_its_stages_on_shared_designs():
    pilot = F.plan_fidelity("/tmp/x", "window", "pilot")
    assert len(pilot) == 8 * len(rungs_for("window"))
    choose = F.plan_fidelity("/tmp/x", "crown", "choose", rungs=["s5w10"])
    assert len(choose) == 32 * 2 * 2 and {s["fidelity"] for s in choose} == {"reference", "s5w10"}
    # a rung's case and the reference's share design, seed and condition, and differ in length
    a, b = choose[0], choose[1]
    assert a["design"] == b["design"] and a["seed"] == b["seed"] and a["duration"] > b["duration"]
    with pytest.raises(InputError):
        F.plan_fidelity("/tmp/x", "crown", "choose", rungs=["main0.3s"])
