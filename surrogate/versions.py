"""The physics version a dataset or model was made with, against the simulator's (a leaf: it
imports nothing of this package, so the datasets, the models and the facade can all use it)."""
from __future__ import annotations

import warnings


class PhysicsVersionWarning(UserWarning):
    """A dataset or model was made with another physics_version than the simulator's."""


def check_physics_version(version, what: str) -> bool:
    """Warn (PhysicsVersionWarning) when `version` is not the simulator's; True when equal."""
    from cage_env.simulate import PHYSICS_VERSION
    if str(version) != str(PHYSICS_VERSION):
        warnings.warn(f"{what} was made with physics_version {version}, the simulator is physics_version "
                      f"{PHYSICS_VERSION}; its numbers may not match the simulator. Rebuild on this physics: "
                      f"cage-env dataset build --family FAMILY --out DATA && "
                      f"cage-env surrogate train --data DATA --out MODEL", PhysicsVersionWarning,
                      stacklevel=3)
        return False
    return True
