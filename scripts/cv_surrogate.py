"""K-fold cross-validation of ensemble hyperparameters on the non-test part of a dataset.

The held-out test split (content hash, `surrogate.models.transforms.SPLIT`) is never
touched: the folds are drawn from the train + validation rows only, so the test figures in
models/README.md stay an honest estimate after a choice made here. Score: R² in the
modelled (log) scale of the four objectives, each fold's model early-stopped on the fold
itself (as `surrogate train` stops on its validation split).

    .venv/bin/python scripts/cv_surrogate.py --data data/window --configs 64,64:8 128,128:32
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--configs", nargs="+", default=["64,64:8"], help="HIDDEN:BATCH, e.g. 128,128:32")
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--members", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    import torch
    torch.set_num_threads(1)
    from surrogate.dataset import load
    from surrogate.dataset.store import read_manifest
    from surrogate.families import feature_matrix
    from surrogate.models import transforms as T
    from surrogate.models.ensemble import _mixture, _ok_rows, standardise, train_arrays
    from surrogate.models.evaluate import OBJECTIVES
    fam = read_manifest(a.data)["family"]
    ok = _ok_rows(load(a.data))
    ok = ok[T.split_rows(ok["run_id"], ok["source"]) != "test"].reset_index(drop=True)
    X = feature_matrix(fam, ok)
    fold = (T.split_u(ok["run_id"], 1) * a.folds).astype(int)
    out = {"data": a.data, "rows": len(ok), "folds": a.folds, "configs": {}}
    for cfg in a.configs:
        h, b = cfg.split(":")
        hidden, batch = tuple(int(x) for x in h.split(",")), int(b)
        scores, t0 = {k: [] for k in OBJECTIVES}, time.perf_counter()
        for f in range(a.folds):
            tr, va = fold != f, fold == f
            _, specs, Z, Xs, _, _ = standardise(ok, X, tr)
            net, _ = train_arrays(Xs[tr], Z[tr], Xs[va], Z[va], members=a.members, hidden=hidden,
                                  batch=batch, seed=a.seed)
            m, _, _ = _mixture(net, Xs[va])
            names = [s["name"] for s in specs]
            for k in OBJECTIVES:
                j = names.index(k)
                scores[k].append(T.r2(Z[va, j], m[:, j]))
        out["configs"][cfg] = {"r2_log_scale": {k: float(np.mean(v)) for k, v in scores.items()},
                               "mean_r2": float(np.mean([np.mean(v) for v in scores.values()])),
                               "wall_s": round(time.perf_counter() - t0, 1)}
        print(json.dumps({cfg: out["configs"][cfg]}), flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
