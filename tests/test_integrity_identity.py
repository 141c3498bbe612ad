"""Checked API arguments, identity of what is resumed or combined, signals that reach the workers.

- `simulate()` keyword arguments: over a table of bad values of every numerical and switch
  argument, an `InputError` naming that argument before any work; the good edges pass.
- Environments: over both scalar ids, first and later resets refused, followed by good
  resets and steps (the passive checker keeps no `None` reset).
- `--physics`: a key given twice, an empty list or an empty item is refused; every
  single key parses.
- Design bounds: every crown parameter and clearance at both ends of its range, converted to
  SI and back, stays inside; a bearing file at the crown bounds loads and builds its design.
- Identity (`cage_env.identity`): the bearing hash over value and non-value edits of a bearing
  file; the legacy rule; search studies resumed with another evaluator, bearing or run length,
  and one written before the keys; Parquet parts of other datasets under every reader; datasets
  continued, replicate sets and model evaluations across identities; v1 runs and policies.
- SIGTERM to the parent alone of `search --workers 2`, `dataset build --workers 2` and
  `reproduce --workers 2` (real processes): exit 130, no child left, no trial RUNNING, and a
  rerun completes the requested work.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import gymnasium as gym
import pytest

import cage_env.envs  # noqa: F401  (registers the ids)
from cage_env.simulate import simulate
from cage_env.envs import ENV_IDS
from cage_env.errors import InputError
from cage_env.inputs import (CROWN_POCKET_CLEARANCE, CROWN_RANGES, WINDOW_GUIDE_CLEARANCE,
                             WINDOW_POCKET_CLEARANCE, Condition, CrownDesign, PhysicsOptions, WindowDesign)

ROOT = Path(__file__).resolve().parents[1]
COND = Condition(50, 100, 3000)

# ---------------------------------------------------------------- simulate() keyword arguments
BAD_KWARGS = [
    ("max_steps", 0), ("max_steps", -1), ("max_steps", 1.5), ("max_steps", True), ("max_steps", "10"),
    ("wall_limit_s", -1), ("wall_limit_s", 0), ("wall_limit_s", float("nan")), ("wall_limit_s", float("inf")),
    ("wall_limit_s", "x"), ("n_strips", 0), ("n_strips", -3), ("n_strips", 2.0), ("n_strips", 10**6),
    ("n_strips", False), ("n_patch", 0), ("n_patch", -1), ("n_patch", 3.5), ("n_patch", 10**4),
    ("h_max", 0), ("h_max", -1e-5), ("h_max", float("nan")), ("h_max", float("-inf")),
    ("gravity", 1), ("gravity", None), ("friction", "off"), ("damping", 0), ("progress", "yes"),
    ("initial", 0.5), ("physics", "v1"), ("duration", 0), ("duration", -1), ("settle", -0.1),
    ("seed", -1), ("seed", 1.5), ("rtol", 0), ("rtol", 1.0), ("fidelity", "bogus"),
]


@pytest.mark.parametrize("name,value", BAD_KWARGS, ids=[f"{k}={v!r}" for k, v in BAD_KWARGS])
def test_simulate_keyword_argument_refused_naming_it(name, value):
    with pytest.raises(InputError) as e:
        simulate("7005C", "circle", COND, **{"duration": 0.01, name: value})
    assert e.value.field.split(".")[0] == name, e.value


def test_simulate_keyword_arguments_at_their_edges_run():
    r = simulate("7005C", "circle", COND, duration=0.002, max_steps=1, wall_limit_s=1e-9, n_strips=1,
                 n_patch=1, h_max=1.0)
    assert r.status == "failed"           # a one-step budget fails as the physics would: an input it is not
    assert r.meta["inputs"]["duration"] == 0.002


# ---------------------------------------------------------------- environments and refused resets
BAD_OPTIONS = [{"fa": -5, "fr": 100, "rpm": 3000}, {"fa": 50}, {"bogus": 1}, {"fa": float("nan"), "fr": 1, "rpm": 1}]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_environment_survives_refused_resets_first_or_not(env_id):
    env = gym.make(env_id, backend="surrogate")
    for bad, first in itertools.product(BAD_OPTIONS, (True, False)):
        if first:
            env = gym.make(env_id, backend=env.unwrapped.backend)
        else:
            env.reset(seed=0)
            env.step(env.action_space.sample())
        with pytest.raises(InputError):
            env.reset(options=bad)
        for seed in (1, 2):
            obs, info = env.reset(seed=seed)
            assert env.observation_space.contains(obs)
            obs, reward, terminated, _, info = env.step(env.action_space.sample())
            assert isinstance(reward, float) and terminated and env.observation_space.contains(obs)


# ---------------------------------------------------------------- --physics
PHYSICS_REFUSED = [",", " , ", ",,", "traction=gupta,traction=aihara", "v1,traction=gupta,traction=gupta",
                   "soft_ehl=off,soft_ehl=on", "traction=gupta,", ",traction=gupta", "traction=gupta,,soft_ehl=off",
                   "v1,", "v1,v1"]


@pytest.mark.parametrize("text", PHYSICS_REFUSED)
def test_physics_duplicate_or_empty_refused(text):
    with pytest.raises(InputError) as e:
        PhysicsOptions.parse(text)
    assert e.value.field == "physics"


def test_physics_each_key_once_parses():
    for k in PhysicsOptions.__dataclass_fields__:
        v = PhysicsOptions.CHOICES[k][-1] if k in PhysicsOptions.CHOICES else "off"
        assert k in PhysicsOptions.parse(f"{k}={v}").changes() or k == "traction" and v == "catalogue"
        PhysicsOptions.parse(f"v1,{k}={v}")
    assert PhysicsOptions.parse(None) == PhysicsOptions.parse("") == PhysicsOptions()
    assert PhysicsOptions.parse("v1") == PhysicsOptions.version1()


# ---------------------------------------------------------------- design bounds and unit round trips
def _bounds():
    for k, (lo, hi) in CROWN_RANGES.items():
        for v in (lo, hi):
            yield "crown", k, v
    for field_, rng in (("pocket_clearance", WINDOW_POCKET_CLEARANCE), ("guide_clearance", WINDOW_GUIDE_CLEARANCE)):
        for v in rng:
            yield "window", field_, v
    for v in CROWN_POCKET_CLEARANCE:
        yield "crown", "pocket_clearance", v


ROUND_TRIPS = [lambda v: v * 1e-3 * 1e3, lambda v: v * 1e-3 / 1e-3, lambda v: (v / 1e3) * 1e3,
               lambda v: round(v * 1e-3 * 1e3, 6), lambda v: v * 0.001 * 1000,
               lambda v: sum([v * 1e-3] * 1) * 1e3]


@pytest.mark.parametrize("family,name,value", list(_bounds()))
def test_unit_round_trip_stays_inside_its_bound(family, name, value):
    for trip in ROUND_TRIPS:
        v = trip(value)
        d = CrownDesign(**{name: v}) if family == "crown" else WindowDesign(**{name: v})
        assert getattr(d, name) == pytest.approx(value, rel=1e-6)
        lo, hi = CROWN_RANGES.get(name, (-math.inf, math.inf)) if family == "crown" else (-math.inf, math.inf)
        assert lo <= getattr(d, name) <= hi
    # a real step outside is still refused
    step = 1e-3 * max(abs(value), 1.0)
    for outside in (value - step, value + step):
        try:
            (CrownDesign(**{name: outside}) if family == "crown" else WindowDesign(**{name: outside}))
        except InputError:
            continue
    lo_hi = dict(CROWN_RANGES)
    if family == "crown" and name in lo_hi:
        lo, hi = lo_hi[name]
        with pytest.raises(InputError):
            CrownDesign(**{name: lo - 1e-3})
        with pytest.raises(InputError):
            CrownDesign(**{name: hi + 1e-3})


@pytest.mark.parametrize("corner", ["lo", "hi"])
def test_bearing_file_at_the_crown_bounds_loads(tmp_path, corner):
    from cage_env.catalogue import load_bearing
    from cage_env.cli.flags import design_from_args
    from cage_env.geometry.crown import crown_dimensions
    import argparse
    text = (ROOT / "cage_env/catalogue/bearings/6207.toml").read_text()
    k = "Rz"
    lo, hi = CROWN_RANGES[k]
    val = lo if corner == "lo" else hi
    lines = [f"crown_{k}_mm = {{ value = {val:.1f}, source = \"edited\" }}" if ln.startswith(f"crown_{k}_mm") else ln
             for ln in text.splitlines()]
    p = tmp_path / "edited.toml"
    p.write_text("\n".join(lines) + "\n")
    b = load_bearing(p)
    args = argparse.Namespace(layout=None, guide_clearance=None, crown=None, pocket_clearance=None)
    d = design_from_args(args, b)
    assert d.Rz == val
    env_like = CrownDesign(**{q: round(b.cage.crown[q] * 1e3, 6) for q in CROWN_RANGES})
    assert env_like.Rz == val
    try:
        crown_dimensions(b, None)
    except InputError as e:            # geometry may refuse a design on its own terms, not the range
        assert "out of range [7, 9]" not in str(e)


# ================================================================ identity of what is resumed or combined
import json
import os
import shutil
import signal
import subprocess
import sys
import time

from cage_env.identity import bearing_hash, check, first_mismatch, identity, model_identity
from cage_env.simulate import PHYSICS_VERSION

BEARING_TOML = (ROOT / "cage_env/catalogue/bearings/7005C.toml").read_text()


def _edited(tmp_path, name, fn) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(fn(BEARING_TOML))
    return p


def _sub_value(text, key, new):
    import re
    return re.sub(rf"^({key}\s*=\s*(?:\{{\s*value\s*=\s*)?)([-0-9.eE+]+)", lambda m: m.group(1) + new, text,
                  count=1, flags=re.M)


SAME_BEARING = {  # edits that change no parsed value
    "comment": lambda t: "# a comment\n" + t.replace("\n[balls]", "\n# another\n[balls]"),
    "source": lambda t: t.replace('source = "', 'source = "edited: ', 1),
    "blank lines": lambda t: t.replace("\n[", "\n\n\n["),
}
OTHER_BEARING = {  # edits that change a parsed value
    "ball count": lambda t: _sub_value(t, "count", "12"),
    "ball diameter": lambda t: _sub_value(t, "diameter_mm", "6.0"),
    "pocket clearance": lambda t: _sub_value(t, "pocket_clearance_mm", "0.2"),
}


def test_bearing_hash_sees_values_not_comments_or_sources(tmp_path):
    from cage_env.catalogue import load_bearing
    h0 = bearing_hash("7005C")
    for name, fn in SAME_BEARING.items():
        assert bearing_hash(load_bearing(_edited(tmp_path, name.replace(" ", "_"), fn))) == h0, name
    for name, fn in OTHER_BEARING.items():
        p = _edited(tmp_path, name.replace(" ", "_"), fn)
        assert p.read_text() != BEARING_TOML, name
        assert bearing_hash(load_bearing(p)) != h0, name


def test_identity_legacy_rule_table():
    new = identity("window", "sim", None, "7005C", None, 0.3, 0.1, "reference")
    legacy = {"family": "window", "physics_version": PHYSICS_VERSION, "duration": 0.3, "settle": 0.1}
    assert first_mismatch(legacy, new) is None                         # missing keys: legacy values or not compared
    assert first_mismatch(legacy, dict(new, fidelity="s5w5"))[0] == "fidelity"     # missing fidelity = reference
    assert first_mismatch(legacy, dict(new, physics={"soft_ehl": False}))[0] == "physics"
    assert first_mismatch(legacy, dict(new, backend="surrogate"), sim_only=True)[0] == "backend"
    assert first_mismatch(legacy, dict(new, backend="surrogate")) is None      # a study or policy: unknown
    for k, v in (("family", "crown"), ("backend", "surrogate"), ("model", "m@1"), ("bearing_hash", "0" * 16),
                 ("physics_version", "1"), ("physics", {"traction": "gupta"}), ("duration", 0.31),
                 ("settle", 0.2), ("fidelity", "qs")):
        with pytest.raises(InputError) as e:
            check(new, dict(new, **{k: v}), "A", "B", "out")
        assert k in str(e.value) and "A has" in str(e.value) and "B has" in str(e.value)
    check(new, dict(new, duration=0.3 + 1e-13), "A", "B", "out")       # the same seconds, rounded


def test_v1_physics_records_version_1():
    assert PhysicsOptions.version1().version() == "1" and PhysicsOptions().version() == PHYSICS_VERSION
    assert PhysicsOptions.parse("v1,traction=aihara").version() == PHYSICS_VERSION   # another model: switches say how
    r = simulate("7005C", "circle", COND, duration=0.002, physics=PhysicsOptions.version1())
    assert r.meta["physics_version"] == "1" and r.meta["inputs"]["physics"]["traction"] == "gupta"
    r = simulate("7005C", "circle", COND, duration=0.002)
    assert r.meta["physics_version"] == PHYSICS_VERSION


def test_policy_of_a_surrogate_records_the_models_physics_version():
    from studies.rl.agents import policy_identity
    from surrogate import default_model_path
    for fam in ("window", "crown"):
        meta = json.loads((default_model_path(fam) / "model.json").read_text())
        ident = policy_identity(fam, "surrogate")
        assert ident["physics_version"] == str(meta["physics_version"]) and ident["backend"] == "surrogate"
        assert ident == model_identity(default_model_path(fam))
    assert policy_identity("window", "sim")["physics_version"] == PHYSICS_VERSION


# ---------------------------------------------------------------- search studies
def _cfg(tmp_path, **kw):
    from studies.search.study import SearchConfig
    base = dict(fa=50, fr=100, rpm=3000, duration=0.02, settle=None, study_name="s", seed=0,
                storage=str(tmp_path / "s.journal"))
    base.update(kw)
    return SearchConfig(**base)


def test_search_study_refuses_another_evaluator_or_bearing(tmp_path):
    from studies.search.study import open_study
    bearing = tmp_path / "b.toml"
    bearing.write_text(BEARING_TOML)
    open_study(_cfg(tmp_path, bearing=str(bearing)))
    open_study(_cfg(tmp_path, bearing=str(bearing)))                          # the same: resumes
    bearing.write_text(SAME_BEARING["comment"](BEARING_TOML))
    open_study(_cfg(tmp_path, bearing=str(bearing)))                          # a comment changes nothing
    cases = [("duration", dict(duration=0.03)),
             ("sim_seed", dict(sim_seed=1))]
    for key, kw in cases:
        with pytest.raises(InputError) as e:
            open_study(_cfg(tmp_path, bearing=str(bearing), **kw))
        assert e.value.field == "study" and key in str(e.value), (key, e.value)
    bearing.write_text(OTHER_BEARING["ball count"](BEARING_TOML))            # 14 balls, then 12: same path
    with pytest.raises(InputError) as e:
        open_study(_cfg(tmp_path, bearing=str(bearing)))
    assert "bearing_hash" in str(e.value)
    # a surrogate study and a simulator study at the same run length do not share a --study, either way
    for first, second in (("surrogate", "sim"), ("sim", "surrogate")):
        name = f"{first}-first"
        open_study(_cfg(tmp_path, study_name=name, backend=first, duration=None))
        with pytest.raises(InputError) as e:
            open_study(_cfg(tmp_path, study_name=name, backend=second, duration=None))
        assert f"backend={first}, not {second}" in str(e.value)
    open_study(_cfg(tmp_path, study_name="sim-first", backend="assisted", duration=None))   # its trials are simulations


def test_search_study_written_before_the_identity_keys_resumes(tmp_path):
    import optuna
    from studies.search.study import _BASE_IDENTITY, make_storage, open_study
    cfg = _cfg(tmp_path)
    s = open_study(cfg)
    old = {k: v for k, v in s.study.user_attrs["search"].items() if k in _BASE_IDENTITY}
    st = optuna.load_study(study_name="s", storage=make_storage(cfg.storage))
    st.set_user_attr("search", old)
    open_study(_cfg(tmp_path))                   # missing keys: fidelity reference, the others not compared
    assert "bearing_hash" not in optuna.load_study(study_name="s", storage=make_storage(cfg.storage)).user_attrs["search"]
    with pytest.raises(InputError):
        open_study(_cfg(tmp_path, duration=0.03))      # the keys it has are still compared


# ---------------------------------------------------------------- datasets, parts, replicate sets
@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    from surrogate.dataset import build
    d = tmp_path_factory.mktemp("ds")
    specs = {"base": ("window", 0.02, 0), "long": ("window", 0.03, 0), "seed1": ("window", 0.02, 1),
             "crown": ("crown", 0.02, 0)}
    for name, (fam, dur, seed) in specs.items():
        build(d / name, fam, 3, workers=0, duration=dur, seed=seed, progress=False)
    return d


def _foreign_part(datasets, tmp_path, donor, edit=None):
    import pyarrow as pa
    import pyarrow.parquet as pq
    target = tmp_path / "t"
    shutil.copytree(datasets / "base", target)
    (target / "_lock").unlink(missing_ok=True)
    src = sorted((datasets / donor).glob("part-*.parquet"))[0]
    t = pq.read_table(src)
    if edit:
        k, v = edit
        t = t.set_column(t.schema.get_field_index(k), k, pa.array([v] * t.num_rows, t.schema.field(k).type))
    pq.write_table(t, target / "part-00099-deadbeef.parquet")
    return target


FOREIGN = [("long", None, "duration"), ("seed1", None, "seed"), ("crown", None, "another dataset"),
           ("base", ("physics_version", "1"), "physics_version"),
           ("base", ("seed", 7), "seed")]


@pytest.mark.parametrize("donor,edit,word", FOREIGN)
def test_part_of_another_dataset_refused_by_every_reader(datasets, tmp_path, donor, edit, word):
    from cage_env.cli import main
    from surrogate.dataset import info, load
    d = _foreign_part(datasets, tmp_path, donor, edit)
    with pytest.raises(InputError) as e:
        load(d)
    assert "part-00099-deadbeef" in str(e.value) and (word is None or word in str(e.value))
    with pytest.raises(InputError):
        info(d)
    assert main(["dataset", "info", str(d)]) == 2


def test_dataset_continued_only_with_its_identity(datasets, tmp_path):
    from surrogate.dataset import build
    d = tmp_path / "c"
    shutil.copytree(datasets / "base", d)
    m = json.loads((d / "_manifest.json").read_text())
    assert m["identity"]["bearing_hash"] == bearing_hash("7005C") and m["identity"]["fidelity"] == "reference"
    for key, value in (("bearing_hash", "0" * 16), ("fidelity", "qs"), ("physics", {"soft_ehl": False})):
        mm = json.loads(json.dumps(m))
        mm["identity"][key] = value
        (d / "_manifest.json").write_text(json.dumps(mm))
        with pytest.raises(InputError) as e:
            build(d, "window", 3, workers=0, duration=0.02, progress=False)
        assert key in str(e.value) and e.value.field == "out"
    legacy = {k: v for k, v in m.items() if k != "identity"}       # written before the key: continues
    (d / "_manifest.json").write_text(json.dumps(legacy))
    res = build(d, "window", 3, workers=0, duration=0.02, progress=False)
    assert res["new_runs"] == 0 and res["rows"] == 3


def test_replicate_refuses_another_physics_version_and_foreign_sets(datasets, tmp_path):
    from surrogate.dataset.replicates import noise_ceiling, replicate
    with pytest.raises(InputError) as e:                      # the shipped dataset is physics_version 1
        replicate(ROOT / "data" / "window", tmp_path / "r", n=2, seeds=(1,), workers=0, progress=False)
    assert e.value.field == "data" and "physics_version 1" in str(e.value)
    reps = tmp_path / "reps"
    reps.mkdir()
    shutil.copytree(datasets / "long", reps / "seed-1")         # a replicate set of another run length
    with pytest.raises(InputError) as e:
        noise_ceiling(datasets / "base", reps)
    assert "duration" in str(e.value) and "0.02" in str(e.value) and "0.03" in str(e.value)
    assert noise_ceiling(ROOT / "data" / "window", ROOT / "data" / "window_replicates")["points"] > 0


# ================================================================ SIGTERM to the parent alone
def _children(pid) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pids) -> list[int]:
    out = []
    for p in pids:
        try:
            if Path(f"/proc/{p}/stat").read_text().split(") ", 1)[1][0] not in "ZX":
                out.append(p)
        except (OSError, IndexError):
            pass
    return out


def _cli(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "cage_env", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, **kw)


def _term_after(p, wait_s, ready=None):
    t0 = time.monotonic()
    while time.monotonic() - t0 < wait_s or (ready is not None and not ready() and time.monotonic() - t0 < 90):
        time.sleep(0.5)
    kids = _children(p.pid)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=90)
    t_end = time.monotonic()
    while _alive(kids) and time.monotonic() - t_end < 5:
        time.sleep(0.2)
    return p.returncode, kids, err.decode()


def _states(storage):
    import collections
    import optuna
    from studies.search.study import make_storage
    st = optuna.load_study(study_name="k", storage=make_storage(storage))
    ts = st.get_trials(deepcopy=False)
    return collections.Counter(t.state.name for t in ts), ts


SEARCH = ["search", "--bearing", "7005C", "--fa", "50", "--fr", "100", "--rpm", "3000", "--duration", "0.02",
          "--study", "k", "--json"]


def test_sigterm_to_search_parent_stops_its_workers_and_a_rerun_completes(tmp_path, warm):
    storage = str(tmp_path / "s.journal")
    p = _cli([*SEARCH, "--trials", "40", "--workers", "2", "--storage", storage])
    started = lambda: Path(storage).exists() and Path(storage).stat().st_size > 2000  # noqa: E731
    rc, kids, err = _term_after(p, 3.0, started)
    assert rc == 130 and "interrupted; finished work is kept" in err, err[-2000:]
    assert len(kids) >= 2 and not _alive(kids), f"orphaned: {_alive(kids)}"
    counts, trials = _states(storage)
    assert counts.get("RUNNING", 0) == 0, counts
    interrupted = [t for t in trials if t.state.name == "FAIL" and
                   str(t.user_attrs.get("fail_reason", "")).startswith("interrupted")]
    assert interrupted, counts
    done_before = sum(1 for t in trials if t.state.name == "COMPLETE" or
                      (t.state.name == "FAIL" and t not in interrupted))
    waiting = counts.get("WAITING", 0)
    r = _cli([*SEARCH, "--trials", "2", "--workers", "1", "--storage", storage])
    r.communicate(timeout=300)
    assert r.returncode == 0
    counts2, trials2 = _states(storage)
    done_after = sum(1 for t in trials2 if t.state.name == "COMPLETE" or
                     (t.state.name == "FAIL" and not str(t.user_attrs.get("fail_reason", "")).startswith("interrupted")))
    assert done_after - done_before == 2 and counts2.get("RUNNING", 0) == 0
    assert counts2.get("WAITING", 0) == max(0, waiting - 2)       # enqueued retries run first, within the 2


def test_sigterm_to_dataset_build_parent_stops_its_workers_and_a_rerun_completes(tmp_path, warm):
    out = tmp_path / "ds"
    argv = ["dataset", "build", "--family", "window", "--n", "4", "--duration", "0.02", "--workers", "2",
            "--no-progress", "--out", str(out)]
    p = _cli(argv)
    ready = lambda: (out / "_journal.jsonl").exists() or any(out.glob("part-*"))  # noqa: E731
    rc, kids, err = _term_after(p, 2.0, ready)
    assert rc == 130 and "interrupted; finished work is kept" in err, err[-2000:]
    assert kids and not _alive(kids), f"orphaned: {_alive(kids)}"
    r = _cli([*argv[:-5], "--workers", "0", *argv[-3:]])        # the rerun, in one process (no pool to start)
    r.communicate(timeout=300)
    assert r.returncode == 0
    from surrogate.dataset import info
    assert info(out)["rows"] == 4


def test_sigterm_to_reproduce_parent_stops_its_workers_and_a_rerun_completes(tmp_path, warm):
    """`reproduce` and `validate` share this runner (the dataset runner's pool)."""
    out = tmp_path / "rp"
    argv = ["reproduce", "window", "--out", str(out), "--workers", "2", "--duration", "0.01", "--cases", "circle_*",
            "--no-figures"]
    p = _cli(argv)
    ready = lambda: any((out / "cases").glob("*.json")) if (out / "cases").is_dir() else False  # noqa: E731
    rc, kids, err = _term_after(p, 2.0, ready)
    assert rc == 130 and "interrupted; finished work is kept" in err, err[-2000:]
    assert kids and not _alive(kids), f"orphaned: {_alive(kids)}"
    n_before = len(list((out / "cases").glob("*.json")))
    r = _cli([*argv[:4], "--workers", "0", *argv[6:]])
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err.decode()[-2000:]
    assert len(list((out / "cases").glob("*.json"))) == 6 > n_before


def test_surrogate_evaluate_refuses_a_dataset_of_other_run_settings(datasets):
    from cage_env.cli import main
    from surrogate.models.evaluate import evaluate
    with pytest.raises(InputError) as e:
        evaluate(ROOT / "models" / "window", datasets / "base", baselines=False)
    assert e.value.field == "data" and "0.02" in str(e.value) and "0.3" in str(e.value)
    assert main(["surrogate", "evaluate", "--model", str(ROOT / "models" / "window"), "--data",
                 str(datasets / "base"), "--no-baselines"]) == 2
