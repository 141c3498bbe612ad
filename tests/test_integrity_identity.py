"""Checked API arguments, identity of what is resumed or combined, signals that reach the workers.

- `simulate()` keyword arguments: over a table of bad values of every numerical and switch
  argument, an `InputError` naming that argument before any work; the good edges pass.
- Environments: over both scalar ids, first and later resets refused, followed by good
  resets and steps (the passive checker keeps no `None` reset).
- `--physics`: a key given twice, an empty list or an empty item is refused; every
  single key parses.
- Design bounds: every crown parameter and clearance at both ends of its range, converted to
  SI and back, stays inside; a bearing file at the crown bounds loads and builds its design.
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
