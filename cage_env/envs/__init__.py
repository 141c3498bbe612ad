"""Gymnasium environments for cage design, registered on import.

- ``cage_env/CageDesign-v1``: window cage of the 7005C (pocket shape per pocket, pocket and
  guide clearance); `cage_env.envs.cage_design.CageDesignEnv`.
- ``cage_env/CrownCage-v1``: crown cage of the 6207 (R, H, L, Rz, pocket clearance);
  `cage_env.envs.crown_cage.CrownCageEnv`.
- ``cage_env/mo-CageDesign-v1``, ``cage_env/mo-CrownCage-v1``: the same environments with
  MO-Gymnasium's reward convention, `step()` returning the vector reward (`cage_env.envs.mo`;
  mo-gymnasium itself is not needed to register or make them).

The ids are those of the family records (`cage_env.families`); their Version History is in
the class docstrings.

Both take ``mode="oneshot" | "refine"``, ``backend="sim" | "surrogate" | <evaluator> | <object with
predict>`` (`cage_env.evaluation`)
and return a vector reward (``env.unwrapped.reward_space``, ``info["vector_reward"]``) besides the
weighted scalar reward; see the class docstrings. The scalar ids return the weighted scalar as
the reward, the mo- ids the vector.
"""
from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .cage_design import CageDesignEnv
from ..evaluation import Evaluation
from .common import CONDITION_RANGES, REFERENCE_CONDITIONS
from .crown_cage import CrownCageEnv
from .mo import MOCageDesignEnv, MOCrownCageEnv, mo_id

from ..families import CROWN, WINDOW

ENV_IDS = (WINDOW.env_id, CROWN.env_id)
# The classes in Gymnasium's passive checker, one that survives a refused reset (`checker`); the
# specs disable the stock checker, which `CheckedEnv` replaces at the same place
_ENTRY_POINTS = {
    WINDOW.env_id: "cage_env.envs.checker:make_window",
    CROWN.env_id: "cage_env.envs.checker:make_crown",
}

#: The MO-Gymnasium ids (vector reward), at the version of the scalar ids.
MO_ENV_IDS = (mo_id(WINDOW.env_id), mo_id(CROWN.env_id))
_MO_ENTRY_POINTS = {
    mo_id(WINDOW.env_id): "cage_env.envs.mo:MOCageDesignEnv",
    mo_id(CROWN.env_id): "cage_env.envs.mo:MOCrownCageEnv",
}

for _id, _entry in _ENTRY_POINTS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, disable_env_checker=True)
# Gymnasium's passive env checker expects a scalar reward (mo_gymnasium.make disables it too)
for _id, _entry in _MO_ENTRY_POINTS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, disable_env_checker=True)


__all__ = ["ENV_IDS", "MO_ENV_IDS", "CageDesignEnv", "CrownCageEnv", "MOCageDesignEnv", "MOCrownCageEnv",
           "Evaluation", "CONDITION_RANGES", "REFERENCE_CONDITIONS"]
