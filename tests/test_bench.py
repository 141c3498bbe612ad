"""`cage-env bench` prints every key, finite where it can be measured (no speed thresholds here:
the targets are checked by running the benchmark, not by timed tests).

One `--smoke` run (a tiny version of every measurement, about 10-30 s) feeds all the checks.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from studies.bench import format_table
from studies.bench.suite import RESULT_KEYS

ROOT = Path(__file__).resolve().parents[1]

# every layer is present (crown simulator, environments, surrogate): every value is measured
ALWAYS = ("rhs_us_window", "rhs_evals_per_rev", "window_wall_s_per_sim_s", "rhs_speedup_vs_numpy",
          "solve_ivp_speedup", "worker_scaling_2", "dataset_scaling_2", "jit_cached_s",
          "rhs_us_crown", "crown_wall_s_per_sim_s", "env_steps_per_s", "surrogate_predictions_per_s",
          "fidelity_speedup_window", "fidelity_speedup_crown")


@pytest.fixture(scope="module")
def smoke():
    p = subprocess.run([sys.executable, "-m", "cage_env", "bench", "--smoke", "--json"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def _finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def test_every_key_present(smoke):
    for k in RESULT_KEYS + ("notes", "machine", "details", "mode"):
        assert k in smoke, k
    assert smoke["mode"] == "smoke"
    for k in ("cpu_model", "logical_cores", "numpy", "numba", "date"):
        assert smoke["machine"][k], k


def test_measured_values_finite(smoke):
    failed = [n for n in smoke["notes"] if "failed" in n]
    assert not failed, failed
    for k in ALWAYS:
        assert _finite(smoke[k]) and smoke[k] > 0, (k, smoke[k])
    assert smoke["jit_cold_s"] is None          # full run only
    assert any(n.startswith("jit_cold_s") for n in smoke["notes"])


def test_scaling_blocks(smoke):
    z = smoke["z_scaling"]
    assert len(z["Z"]) == len(z["us_per_rhs"]) == len(z["us_per_rhs_initial"]) >= 2
    for v in z["us_per_rhs"] + z["us_per_rhs_initial"] + [z["slope_us_per_ball"], z["r2"]]:
        assert _finite(v), z
    g = smoke["grid_scaling"]
    for block in ("n_strips", "n_patch"):
        assert len(g[block]) >= 2
        assert all(_finite(v) and v > 0 for v in g[block].values()), g
    bd = smoke["details"]["breakdown_us_per_rhs"]
    assert all(_finite(v) for st in ("initial", "engaged") for v in bd[st].values())


def test_table_and_results_file(smoke, tmp_path):
    text = format_table(smoke)
    for k in ("rhs_us_window", "window_wall_s_per_sim_s", "z_scaling", "grid_scaling"):
        assert k in text
    src = tmp_path / "r.json"
    src.write_text(json.dumps(smoke))
    out = tmp_path / "RESULTS.md"
    for label in ("before", "after"):
        p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run_bench.py"), "--from-json", str(src),
                            "--out", str(out), "--label", label], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr[-2000:]
    md = out.read_text()
    assert md.startswith("# Benchmark results")
    assert md.count("## ") == 2 and "· before" in md and "· after" in md
    assert smoke["machine"]["cpu_model"] in md


def test_fidelity_costs_are_per_cage_revolution_of_each_fidelity(smoke):
    """Each fidelity's CPU per evaluation is its CPU per simulated second times its own run
    length, and the speedup is the reference's over the screen's."""
    for family in ("window", "crown"):
        row = smoke["details"]["fidelity"][family]
        for fid in ("reference", "screen"):
            r = row[fid]
            assert r["cpu_s"] == pytest.approx(r["cpu_s_per_sim_s"] * r["evaluation_s"])
            assert r["cpu_s_per_cage_rev"] > 0
        assert smoke[f"fidelity_speedup_{family}"] == pytest.approx(row["reference"]["cpu_s"] / row["screen"]["cpu_s"])
