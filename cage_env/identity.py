"""What makes the numbers of two artefacts comparable: their identity.

Every artefact that can be resumed or combined (a search study, a dataset and its Parquet
parts, a replicate set, a surrogate model, an RL policy) records `identity(...)`:

- ``family``, ``backend`` and ``model`` (the evaluator; ``model`` is the surrogate model's
  folder name and the digest of its model.json, None for the simulator);
- ``bearing_hash``: a hash of the bearing's parsed values (`bearing_hash`), so that a comment
  or a ``source`` edit in its file changes nothing and an edited count or dimension does;
- ``physics_version`` and ``physics`` (the switches that differ from the defaults,
  `cage_env.inputs.PhysicsOptions.changes`);
- ``duration`` and ``settle``: the run length in resolved seconds;
- ``fidelity``: the evaluation fidelity (``meta["fidelity"]`` of a simulation result,
  `cage_env.fidelity.resolve`).

A read that would combine two artefacts compares them with `check` and refuses a mismatch,
an InputError (exit 2) naming both values. Artefacts written before a key existed: a missing
``fidelity`` is ``reference`` (the only fidelity there was), a missing ``physics`` is ``{}``
(the default switches), a missing ``backend`` is ``sim`` and a missing ``model`` None for the
artefacts that only the simulator writes (datasets, replicate sets); any other key an older
artefact lacks (``bearing_hash``; ``backend`` and ``model`` of an older study or policy) is
not compared, since nothing says what it was, and the artefact is read as before.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path

from .errors import InputError

KEYS = ("family", "backend", "model", "bearing_hash", "physics_version", "physics", "duration", "settle",
        "fidelity")

#: The value of a key that an artefact written before it existed lacks (others: not compared).
LEGACY = {"fidelity": "reference", "physics": {}}
#: Further legacy values for the artefacts that only the simulator writes.
LEGACY_SIM = {"backend": "sim", "model": None}


def _canon(v):
    if is_dataclass(v):
        v = asdict(v)
    if isinstance(v, dict):
        return {str(k): _canon(x) for k, x in sorted(v.items())}
    if isinstance(v, (list, tuple)):
        return [_canon(x) for x in v]
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f"{f:.12g}" if math.isfinite(f) else str(f)


def bearing_hash(bearing) -> str:
    """16 hex digits of the bearing's parsed values (SI records; the ``source`` notes, comments
    and the file's layout do not count)."""
    from .catalogue import Bearing, load_bearing
    b = bearing if isinstance(bearing, Bearing) else load_bearing(bearing)
    d = asdict(b)
    d.pop("sources", None)
    return hashlib.sha256(json.dumps(_canon(d), sort_keys=True).encode()).hexdigest()[:16]


def model_ref(path) -> str | None:
    """``NAME@DIGEST``: a surrogate model's folder name and the digest of its model.json (None:
    none), the same wherever the folder is (a moved checkout resumes its studies)."""
    if path is None:
        return None
    p = Path(path).resolve()
    try:
        digest = hashlib.sha256((p / "model.json").read_bytes()).hexdigest()[:12]
    except OSError:
        digest = "?"
    return f"{p.name}@{digest}"


def physics_of(physics) -> tuple[str, dict]:
    """(physics_version, switches) of a `PhysicsOptions`, its `parse` text, or None (the defaults)."""
    from .inputs import PhysicsOptions
    if physics is None or isinstance(physics, str):
        physics = PhysicsOptions.parse(physics)
    return physics.version(), physics.changes()


def identity(family, backend="sim", model=None, bearing=None, physics=None, duration=None, settle=None,
             fidelity="reference", physics_version=None) -> dict:
    """The identity record of an artefact (see the module docstring). `physics`: options, text
    or None; `physics_version` overrides the one of `physics` (a surrogate's, say)."""
    version, changes = physics_of(physics)
    return {"family": family, "backend": backend, "model": model,
            "bearing_hash": None if bearing is None else bearing_hash(bearing),
            "physics_version": str(physics_version if physics_version is not None else version),
            "physics": changes,
            "duration": None if duration is None else float(duration),
            "settle": None if settle is None else float(settle),
            "fidelity": fidelity or "reference"}


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return _canon(a) == _canon(b)


def first_mismatch(old: dict, new: dict, keys=KEYS, sim_only: bool = False):
    """(key, old value, new value) of the first key on which `old` (the artefact read back)
    and `new` differ, under the legacy rule; None when they agree."""
    legacy = dict(LEGACY, **(LEGACY_SIM if sim_only else {}))
    for k in keys:
        if k not in new:
            continue
        if k in old:
            was = old[k]
        elif k in legacy:
            was = legacy[k]
        else:
            continue
        if k == "physics_version":
            was, now = (None if was is None else str(was)), (None if new[k] is None else str(new[k]))
        else:
            now = new[k]
        if not _same(was, now):
            return k, was, now
    return None


def check(old: dict, new: dict, old_what: str, new_what: str, field: str, keys=KEYS,
          sim_only: bool = False, hint: str = "") -> None:
    """InputError naming `field` and both values when `old` and `new` differ (`first_mismatch`)."""
    bad = first_mismatch(old, new, keys, sim_only)
    if bad is not None:
        k, was, now = bad
        raise InputError(field, f"{old_what} has {k} = {_show(was)}, {new_what} has {k} = {_show(now)}; "
                                f"they cannot be combined{'; ' + hint if hint else ''}")


def _show(v) -> str:
    return json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else repr(v)


def model_identity(path) -> dict:
    """The identity of the numbers a surrogate model at `path` predicts: those of the dataset it
    was trained on (its model.json ``identity``; for a model written before that key, its
    family, physics_version and the dataset's duration and settle), with backend ``surrogate``
    and ``model`` its `model_ref`."""
    p = Path(path)
    try:
        meta = json.loads((p / "model.json").read_text())
    except (OSError, ValueError):
        meta = {}
    ds = meta.get("dataset") or {}
    rec = {"family": meta.get("family"), "physics_version": None if meta.get("physics_version") is None
           else str(meta["physics_version"]), "physics": {}, "duration": ds.get("duration"),
           "settle": ds.get("settle"), "fidelity": "reference"}
    rec.update({k: v for k, v in (meta.get("identity") or {}).items() if k not in ("backend", "model")})
    rec.update(backend="surrogate", model=model_ref(p))
    return rec
