"""Tables of the reproduction studies: one CSV and one JSON per study, plus a seed summary."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from cage_env.jsonio import dumps

from . import runner


def flatten(record: dict) -> dict:
    """One table row from a case record (inputs, settings, status, metrics, extra, geometry, wall)."""
    row = {"case_id": record["case_id"]}
    row.update(record.get("inputs", {}))
    st = record.get("settings", {})
    row.update(seed=st.get("seed"), duration_s=st.get("duration"), settle_s=st.get("settle"))
    row.update(status=record.get("status"), reason=record.get("reason", ""))
    for key in ("geometry", "metrics", "extra"):
        row.update(record.get(key, {}) or {})
    row["wall_s"] = record.get("wall_s")
    return row


def collect(out, specs: list[dict]) -> list[dict]:
    """Records of every finished case in DIR/cases that matches a planned base case and the
    planned duration and settle (any seed), in plan order then by seed."""
    d = runner.cases_dir(out)
    if not d.exists() or not specs:
        return []
    want = {s["base_id"]: i for i, s in enumerate(specs)}
    ref = runner.settings_of(specs[0])
    recs = []
    for p in sorted(d.glob("*.json")):
        rec = runner.read_record(out, p.stem)
        if rec is None or rec.get("status") not in runner.FINISHED:
            continue
        st = rec.get("settings", {})
        base = rec.get("inputs", {}).get("base_id")
        if base not in want or any(st.get(k) != ref[k] for k in ("duration", "settle", "physics_version")):
            continue
        recs.append(rec)
    recs.sort(key=lambda r: (want[r["inputs"]["base_id"]], r["settings"]["seed"]))
    return recs


def _cell(v):
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return " ".join(str(x) for x in v)
    return "" if v is None else v


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in columns])
    tmp.replace(path)
    return path


def seed_summary(rows: list[dict], keys: list[str], group: str = "base_id") -> list[dict]:
    """Per base case: n seeds, mean and standard deviation (ddof 1; 0 with one seed) of `keys`
    over the ok rows."""
    out = {}
    for r in rows:
        if r.get("status") != "ok":
            continue
        out.setdefault(r[group], []).append(r)
    summ = []
    for gid, rs in out.items():
        s = {group: gid, "n_seeds": len(rs)}
        for k in keys:
            v = np.array([float(r.get(k, math.nan)) for r in rs], dtype=float)
            v = v[np.isfinite(v)]
            s[f"{k}_mean"] = float(v.mean()) if v.size else math.nan
            s[f"{k}_std"] = float(v.std(ddof=1)) if v.size > 1 else 0.0
        summ.append(s)
    return summ


def write_tables(out, name: str, rows: list[dict], columns: list[str], summary_keys: list[str],
                 settings: dict) -> dict:
    out = Path(out)
    write_csv(out / f"{name}.csv", rows, columns)
    summ = seed_summary(rows, summary_keys)
    scols = ["base_id", "n_seeds"] + [f"{k}_{s}" for k in summary_keys for s in ("mean", "std")]
    write_csv(out / f"{name}_seed_summary.csv", summ, scols)
    doc = {"study": name, "settings": settings, "columns": columns, "rows": [{c: r.get(c) for c in columns} for r in rows],
           "seed_summary": summ}
    (out / f"{name}.json").write_text(dumps(doc))
    return doc
