"""A screen-fidelity search's front, checked at the reference fidelity.

The K front designs that contribute most to the front's hypervolume (normalised objectives) are
simulated again at ``reference`` (same condition and simulator seed). Each row holds both
values; a design whose reference values are dominated by another checked design's reference
values leaves the front. What the main job prints after its search.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp

import numpy as np

from .objectives import hypervolume, non_dominated

DEFAULT_K = 6


def hypervolume_contributions(points, reference) -> np.ndarray:
    """Each point's exclusive hypervolume: HV(all) − HV(all but it)."""
    P = np.asarray(points, dtype=float)
    total = hypervolume(P, reference)
    return np.array([total - hypervolume(np.delete(P, i, axis=0), reference) for i in range(len(P))])


def top_contributors(summary: dict, normaliser, k: int = DEFAULT_K) -> list[dict]:
    """The front rows of a search summary with the k largest hypervolume contributions."""
    front = summary["pareto"]
    if not front:
        return []
    norm = np.array([[r["normalised"][n] for n in normaliser.names] for r in front])
    contrib = hypervolume_contributions(norm, normaliser.reference_point)
    order = np.argsort(-contrib, kind="stable")[:k]
    return [dict(front[i], hv_contribution=float(contrib[i])) for i in order]


def _evaluate(args):
    from cage_env.evaluation import SimEvaluator
    from cage_env.workers import pin_threads
    pin_threads()
    bearing, design, condition, seed, wall_limit_s = args
    ev = SimEvaluator(bearing, seed=seed, wall_limit_s=wall_limit_s, fidelity="reference").evaluate(design, condition)
    return ev.status, ev.reason, ev.metrics


def recheck(cfg, search, summary: dict, k: int = DEFAULT_K, workers: int = 2) -> dict:
    """Simulate the top-k front designs of `summary` at the reference fidelity; returns
    {"k", "fidelity": {"search", "check"}, "rows": [...]} with, per row, the trial, its design,
    both objective vectors and whether it stays on the front at reference."""
    from cage_env.inputs import Condition
    rows = top_contributors(summary, search.normaliser, k)
    cond = Condition(fa=cfg.fa, fr=cfg.fr, rpm=cfg.rpm)
    jobs = [(search.bearing, search.space.design(r["params"]), cond, cfg.sim_seed, cfg.wall_limit_s) for r in rows]
    if workers > 1 and len(jobs) > 1:
        with cf.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
            results = list(ex.map(_evaluate, jobs))
    else:
        results = [_evaluate(j) for j in jobs]
    keys = search.normaliser.keys
    ref_vals = []
    for r, (status, reason, metrics) in zip(rows, results):
        r["reference_status"] = status
        if status == "ok":
            r["reference"] = {key: float(metrics[key]) for key in keys}
            ref_vals.append([metrics[key] for key in keys])
        else:
            r["reference"] = None
            r["reference_reason"] = reason
    ok = [r for r in rows if r["reference"] is not None]
    mask = non_dominated(np.array(ref_vals, dtype=float)) if ok else np.zeros(0, dtype=bool)
    for r, m in zip(ok, mask):
        r["on_reference_front"] = bool(m)
    return {"k": len(rows), "fidelity": {"search": cfg.fidelity, "check": "reference"}, "rows": rows}


def table(check: dict, keys) -> str:
    """Both values of each checked design; '*' marks one that leaves the front at reference."""
    lines = [f"front checked at the reference fidelity ({check['k']} designs with the largest hypervolume "
             f"contribution; search fidelity {check['fidelity']['search']}); * = leaves the front at reference"]
    head = "  trial  " + "  ".join(f"{k:>26s}" for k in keys)
    lines.append(head)
    for r in check["rows"]:
        ref = r.get("reference")
        cells = []
        for k in keys:
            a = r["objectives"][k]
            b = "failed" if ref is None else f"{ref[k]:.4g}"
            cells.append(f"{a:>11.4g} -> {b:>11s}")
        mark = "" if ref is None or r.get("on_reference_front") else " *"
        lines.append(f"  {r['trial']:5d}  " + "  ".join(f"{c:>26s}" for c in cells) + mark)
    return "\n".join(lines)
