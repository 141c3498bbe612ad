#!/usr/bin/env python
"""Precompute the crown-cage strength coefficients on a grid over the crown design box
(`cage_env.inputs.CROWN_RANGES`).

Writes ``cage_env/catalogue/crown_strength_table.npz``, which
`cage_env.strength.crown.crown_strength_interpolated` interpolates (multilinear) so that
simulations do not wait for a finite-element solve. Each grid node is one FE analysis of a
pocket segment (`crown_strength`, `cage_env.strength.crown.FE_SECONDS` at the default mesh on one
core; the 81 nodes took about 2 CPU h), cached on disk, so an interrupted run resumes where it
stopped. The metadata records the bearing's `geometry_hash` (the table serves only that geometry)
and the hash of the arrays, checked on every load.

    .venv/bin/python scripts/build_strength_table.py              # 3 values per axis = 81 solves
    .venv/bin/python scripts/build_strength_table.py --n 2        # the 16 corners
    .venv/bin/python scripts/build_strength_table.py --jobs 2     # two processes
"""
from __future__ import annotations

import argparse
import datetime
import json
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cage_env.catalogue import load_bearing  # noqa: E402
from cage_env.strength import crown as S  # noqa: E402
from cage_env.inputs import CROWN_RANGES, CrownDesign  # noqa: E402

EXTRA = ("contact_compliance_total", "halfspace_compliance", "patch_radius", "global_stress_per_N",
         "global_stress_per_omega2", "bottom_region_stress_per_N", "bottom_region_stress_per_omega2",
         "n_tets", "n_dofs", "seconds")


def _one(args):
    bearing_name, vals, edge = args
    b = load_bearing(bearing_name)
    res = S.crown_strength(b, CrownDesign(**vals), edge=edge)
    return vals, res.to_json()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bearing", default="6207")
    ap.add_argument("--n", type=int, default=3, help="values per axis (>= 2)")
    ap.add_argument("--edge", type=float, default=S.DEFAULT_EDGE, help="FE surface edge length, mm")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=S.TABLE_FILE)
    a = ap.parse_args(argv)
    if a.n < 2:
        ap.error("--n must be at least 2")
    axes = ("R", "H", "L", "Rz")
    grid = {k: np.linspace(*CROWN_RANGES[k], a.n) for k in axes}
    nodes = [dict(zip(axes, (float(v) for v in p)))
             for p in np.stack(np.meshgrid(*(grid[k] for k in axes), indexing="ij"), -1).reshape(-1, 4)]
    b = load_bearing(a.bearing)
    t0 = time.time()
    jobs = [(a.bearing, v, a.edge) for v in nodes]
    results = {}
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            for i, (vals, res) in enumerate(ex.map(_one, jobs)):
                results[tuple(vals.values())] = res
                print(f"[{i + 1}/{len(jobs)}] {vals} k={res['claw_stiffness']:.4g} N/m "
                      f"sF={res['stress_per_N']:.4g} Pa/N ({res['source']}, {res['seconds']:.1f} s)", flush=True)
    else:
        for i, job in enumerate(jobs):
            vals, res = _one(job)
            results[tuple(vals.values())] = res
            print(f"[{i + 1}/{len(jobs)}] {vals} k={res['claw_stiffness']:.4g} N/m "
                  f"sF={res['stress_per_N']:.4g} Pa/N ({res['source']}, {res['seconds']:.1f} s)", flush=True)
    shape = tuple(a.n for _ in axes)
    arrays = {}
    for key in S.COEFFS + EXTRA:
        arr = np.empty(shape)
        for idx in np.ndindex(*shape):
            arr[idx] = results[tuple(float(grid[k][i]) for k, i in zip(axes, idx))][key]
        arrays[key] = arr
    cmd = ".venv/bin/python scripts/build_strength_table.py" + (" " + shlex.join(argv if argv is not None else sys.argv[1:])
                                                                 if (argv if argv is not None else sys.argv[1:]) else "")
    meta = {
        "readme": ("crown-cage strength coefficients (cage_env/strength/crown.py): FE of one pocket "
                   "segment per grid node, multilinear interpolation by crown_strength_interpolated"),
        "command": cmd,
        "date": datetime.date.today().isoformat(),
        "bearing": a.bearing,
        "geometry_hash": S.geometry_hash(b),
        "arrays_sha256": S.table_arrays_hash({"axes": np.array(axes), **{f"axis_{k}": grid[k] for k in axes}, **arrays}),
        "pocket_clearance_mm": round(b.cage.pocket_clearance * 1e3, 6),
        "edge_mm": a.edge,
        "patch_force_N": S.PATCH_FORCE,
        "model_version": S.MODEL_VERSION,
        "nodes": len(nodes),
        "wall_seconds": round(time.time() - t0, 1),
        "fe_seconds_total": round(float(arrays["seconds"].sum()), 1),
        "units": {"claw_stiffness": "N/m", "stress_per_N": "Pa/N", "stress_per_omega2": "Pa s^2",
                  "deformation_per_N": "m/N", "deformation_per_omega2": "m s^2"},
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, axes=np.array(axes), meta=np.array(json.dumps(meta)),
                        **{f"axis_{k}": grid[k] for k in axes}, **arrays)
    print(f"wrote {a.out} ({len(nodes)} nodes, {meta['wall_seconds']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
