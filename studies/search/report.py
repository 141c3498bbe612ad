"""Results of a search: Pareto front, hypervolume, table, JSON and PNG plots.

`summarise(study, normaliser)` gives the ``--json`` object::

    {"pareto": [{"trial", "params", "objectives", "normalised", "design"}],
     "hypervolume", "reference_point", "n_trials", "n_failed", ...}

``objectives`` are raw metric values keyed by metric key (mm, MPa, dB,
mm³/h); ``hypervolume`` is on the normalised objectives against
``reference_point`` (`cage_env.objectives`: each in [0, 1], so it is at most 1). The Pareto front
holds the feasible, successfully evaluated trials that no other such trial
dominates. `write_outputs(dir, ...)` writes ``search.json`` and, next to it,
``pareto_scatter.png``, ``hypervolume_history.png`` and
``param_importances.png`` (skipped with a note when importances cannot be
computed, e.g. with too few trials).
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .objectives import OBJECTIVES, hypervolume, non_dominated
from cage_env.jsonio import finite_json

MIN_TRIALS_FOR_IMPORTANCE = 4


def classify(study):
    """(ok, infeasible, failed, other) lists of frozen trials, in trial-number order."""
    from optuna.trial import TrialState
    ok, infeasible, failed, other = [], [], [], []
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        if t.state == TrialState.COMPLETE:
            (ok if t.user_attrs.get("feasible", True) and float(t.user_attrs.get("constraint", 0.0)) <= 0.0
             else infeasible).append(t)
        elif t.state == TrialState.FAIL:
            failed.append(t)
        else:
            other.append(t)
    return ok, infeasible, failed, other


def hypervolume_history(ok_trials, normaliser) -> list[list[float]]:
    """[[trial number, hypervolume of the feasible trials up to it], ...] (normalised objectives)."""
    ref = normaliser.reference_point
    front = np.zeros((0, len(ref)))
    hv, out = 0.0, []
    for t in ok_trials:
        p = normaliser.normalise(t.values)
        if not (len(front) and np.any(np.all(front <= p, axis=1))):   # not weakly dominated: the front moves
            front = np.vstack([front, p])
            front = front[non_dominated(front)]
            hv = hypervolume(front, ref)
        out.append([t.number, hv])
    return out


def summarise(study, normaliser, config=None) -> dict:
    ok, infeasible, failed, other = classify(study)
    keys = normaliser.keys
    vals = np.array([t.values for t in ok], dtype=float).reshape(-1, len(keys))
    mask = non_dominated(vals) if len(ok) else np.zeros(0, dtype=bool)
    front = [t for t, m in zip(ok, mask) if m]
    front.sort(key=lambda t: (t.values[0], t.number))
    pareto = [{
        "trial": t.number,
        "params": dict(t.params),
        "objectives": dict(zip(keys, map(float, t.values))),
        "normalised": dict(zip(normaliser.names, normaliser.normalise(t.values).tolist())),
        "design": t.user_attrs.get("design", {}),
    } for t in front]
    hv = hypervolume(normaliser.normalise(vals), normaliser.reference_point) if len(ok) else 0.0
    out = {
        "pareto": pareto,
        "hypervolume": hv,
        "reference_point": normaliser.reference_point,
        "n_trials": len(ok) + len(infeasible) + len(failed) + len(other),
        "n_failed": len(failed),
        # failed because their process died (heartbeat): their parameters were enqueued again
        "n_interrupted": sum(str(t.user_attrs.get("fail_reason", "")).startswith("interrupted") for t in failed),
        "n_complete": len(ok),
        "n_infeasible": len(infeasible),
        "n_pending": len(other),     # running (another process, or interrupted hard) or waiting
        "objectives": normaliser.describe(),
        "normalisation": ("each objective mapped onto [0, 1] by fixed bounds (cage_env.objectives); hypervolume "
                          "on normalised objectives, reference point 1.0 each, at most 1"),
        "study": study.study_name,
        "failures": [{"trial": t.number, "reason": t.user_attrs.get("fail_reason", "")} for t in failed][:20],
    }
    if config is not None:
        c = config
        out["condition"] = {"bearing": c.bearing, "family": c.family, "fa_N": c.fa, "fr_N": c.fr, "rpm": c.rpm}
        out["run"] = {"backend": c.backend, "duration_s": c.duration, "settle_s": c.settle, "sim_seed": c.sim_seed,
                      "sampler": c.sampler, "layout_space": c.layout_space}
        if c.backend == "surrogate":      # no run is made: the length is that of the model's training runs
            out["run"]["run_length_of"] = "the surrogate model's training runs (its model.json)"
        from .study import _safe_url
        out["storage"] = _safe_url(c.storage)
    return out


def table(summary: dict) -> str:
    """The Pareto front as a terminal table, sorted by the first objective."""
    s = summary
    lines = []
    cond = s.get("condition")
    run = s.get("run")
    head = f"study {s['study']}"
    if cond:
        head += (f": {cond['bearing']} {cond['family']} cage, Fa/Fr = {cond['fa_N']:g}/{cond['fr_N']:g} N, "
                 f"{cond['rpm']:g} r/min")
    if run:
        settle = "default" if run["settle_s"] is None else f"{run['settle_s']:g} s"
        if run["backend"] == "surrogate":
            head += f"; surrogate of {run['duration_s']:g} s runs (settle {settle}), sampler {run['sampler']}"
        else:
            head += f"; {run['backend']} {run['duration_s']:g} s (settle {settle}), sampler {run['sampler']}"
        if run.get("layout_space"):
            head += f", layout space {run['layout_space']}"
    lines.append(head)
    lines.append(f"{s['n_trials']} trials: {s['n_complete']} evaluated, {s['n_infeasible']} infeasible, "
                 f"{s['n_failed']} failed" + (f", {s['n_pending']} running or waiting" if s.get("n_pending") else ""))
    lines.append(f"hypervolume {s['hypervolume']:.6g} (objectives mapped onto [0, 1], reference point "
                 f"{', '.join(f'{r:g}' for r in s['reference_point'])}; bounds "
                 + ", ".join(f"{o['name']} {o['bounds'][0]:.4g}..{o['bounds'][1]:.4g} {o['unit']}"
                             + (" (log)" if o["map"] == "log" else "") for o in s["objectives"]) + ")")
    if not s["pareto"]:
        lines.append("Pareto front: empty (no feasible trial evaluated yet)")
        return "\n".join(lines)
    dkeys = list(s["pareto"][0]["design"].keys()) or list(s["pareto"][0]["params"].keys())
    okeys = [o["key"] for o in s["objectives"]]
    rows = []
    for p in s["pareto"]:
        d = p["design"] or p["params"]
        rows.append([str(p["trial"])] + [_fmt(d.get(k)) for k in dkeys] + [_fmt(p["objectives"][k]) for k in okeys])
    header = ["trial"] + dkeys + okeys
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines.append(f"Pareto front ({len(rows)} designs):")
    lines.append("  ".join(h.rjust(w[i]) if i else h.ljust(w[i]) for i, h in enumerate(header)))
    for r in rows:
        lines.append("  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(r)))
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "nan"
    return "" if v is None else str(v)


# --------------------------------------------------------------------------- files
def write_outputs(out_dir, study, normaliser, summary: dict) -> dict:
    """search.json and the PNG plots in `out_dir`; returns {"files": [...], "notes": [...]}."""
    import matplotlib
    matplotlib.use("Agg")
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    ok, infeasible, failed, _ = classify(study)
    notes, files = [], []
    hist = hypervolume_history(ok, normaliser)
    for name, fn in (("pareto_scatter.png", lambda p: _plot_pareto(p, ok, summary, normaliser)),
                     ("hypervolume_history.png", lambda p: _plot_hv(p, hist, summary)),
                     ("param_importances.png", lambda p: _plot_importances(p, study, ok, normaliser, summary))):
        try:
            note = fn(d / name)
        except Exception as exc:  # noqa: BLE001 - one plot must not cost the others
            note = f"{name} skipped: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        if note:
            notes.append(note)
        else:
            files.append(str(d / name))
    doc = dict(summary, hypervolume_history=hist, plots=[Path(f).name for f in files], notes=notes)
    tmp = d / ".search.json.tmp"
    tmp.write_text(json.dumps(finite_json(doc), indent=1, default=float))
    os.replace(tmp, d / "search.json")
    files.insert(0, str(d / "search.json"))
    return {"files": files, "notes": notes}


def _case(summary: dict) -> str:
    """'7005C window cage, Fa 50 N, Fr 100 N, 3000 r/min' of a search (its study name without a condition)."""
    from cage_env.plots import condition_text
    c = summary.get("condition")
    if not c:
        return summary["study"]
    return f"{c['bearing']} {c['family']} cage, {condition_text(c['fa_N'], c['fr_N'], c['rpm'])}"


def _plot_pareto(path, ok, summary, normaliser):
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    from cage_env.plots import axis_label
    keys = normaliser.keys
    k = len(keys)
    front = {p["trial"] for p in summary["pareto"]}
    V = np.array([t.values for t in ok], dtype=float).reshape(-1, k)
    is_front = np.array([t.number in front for t in ok], dtype=bool)
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)] or [(0, None)]
    ncol = min(3, len(pairs))
    nrow = math.ceil(len(pairs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False, layout="constrained")
    for ax, (i, j) in zip(axes.flat, pairs):
        if j is None:
            x = np.array([t.number for t in ok])
            ax.scatter(x[~is_front], V[~is_front, 0], s=14, c="0.6", label="evaluated")
            ax.scatter(x[is_front], V[is_front, 0], s=26, c="tab:red", label="best")
            ax.set_xlabel("trial number (-)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_ylabel(axis_label(keys[0]))
        else:
            ax.scatter(V[~is_front, i], V[~is_front, j], s=14, c="0.6", label="evaluated")
            ax.scatter(V[is_front, i], V[is_front, j], s=26, c="tab:red", label="Pareto front")
            ax.set_xlabel(axis_label(keys[i]))
            ax.set_ylabel(axis_label(keys[j]))
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(pairs):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{_case(summary)}: {summary['n_complete']} evaluated designs, "
                 f"{len(front)} on the front (all objectives)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_hv(path, hist, summary):
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    fig, ax = plt.subplots(figsize=(6, 3.8), layout="constrained")
    if hist:
        h = np.array(hist)
        ax.step(h[:, 0], h[:, 1], where="post", color="tab:blue")
        ax.plot(h[:, 0], h[:, 1], ".", color="tab:blue", ms=4)
    ax.set_xlabel("trial number (-)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("hypervolume (normalised, at most 1)")
    ax.set_title(f"{_case(summary)}\nhypervolume of the feasible designs, reference point {summary['reference_point']}",
                 fontsize=9)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_importances(path, study, ok, normaliser, summary):
    """fANOVA importances of the parameters for each objective, on the feasible evaluated trials."""
    import optuna
    import matplotlib.pyplot as plt
    if len(ok) < MIN_TRIALS_FOR_IMPORTANCE:
        return (f"param_importances.png skipped: {len(ok)} feasible evaluated trials, "
                f"parameter importances need at least {MIN_TRIALS_FOR_IMPORTANCE}")
    sub = optuna.create_study(directions=["minimize"] * len(normaliser.keys))
    sub.add_trials(ok)
    imps = {}
    for i, key in enumerate(normaliser.keys):
        try:
            imps[key] = optuna.importance.get_param_importances(
                sub, target=lambda t, i=i: t.values[i],
                evaluator=optuna.importance.FanovaImportanceEvaluator(seed=0))
        except Exception as exc:  # noqa: BLE001 - e.g. a parameter that never varied
            return f"param_importances.png skipped: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    params = sorted({p for v in imps.values() for p in v})
    if not params:
        return "param_importances.png skipped: no parameter varied"
    from cage_env.plots import axis_label
    fig, ax = plt.subplots(figsize=(6.5, 0.6 + 0.45 * len(params) * max(1, len(imps)) ** 0.5 + 1),
                           layout="constrained")
    h = 0.8 / len(imps)
    y = np.arange(len(params))
    for k, (key, v) in enumerate(imps.items()):
        ax.barh(y + k * h - 0.4 + h / 2, [v.get(p, 0.0) for p in params], height=h, label=axis_label(key))
    ax.set_yticks(y, params)
    ax.set_xlabel("importance (fANOVA, normalised per objective)")
    ax.set_title(f"{_case(summary)}\nparameter importances, {len(ok)} feasible evaluated trials", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="x")
    fig.savefig(path, dpi=110)
    plt.close(fig)
