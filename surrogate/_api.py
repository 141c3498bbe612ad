"""Public entry points of the surrogate package (kept light: torch is imported on use)."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
MODELS_ENV = "CAGE_ENV_MODELS"


class PhysicsVersionWarning(UserWarning):
    """A dataset or model was made with another physics_version than the simulator's."""


def check_physics_version(version, what: str) -> bool:
    """Warn (PhysicsVersionWarning) when `version` is not the simulator's; True when equal."""
    from cage_env.simulate import PHYSICS_VERSION
    if str(version) != str(PHYSICS_VERSION):
        warnings.warn(f"{what} was made with physics_version {version}, the simulator is physics_version "
                      f"{PHYSICS_VERSION}; its numbers may not match the simulator", PhysicsVersionWarning,
                      stacklevel=3)
        return False
    return True


def models_dir() -> Path:
    """Folder of the shipped models: $CAGE_ENV_MODELS, else models/ of the source tree."""
    env = os.environ.get(MODELS_ENV)
    return Path(env) if env else REPO_ROOT / "models"


def default_model_path(family: str = "window") -> Path:
    """Path of the shipped reference model of `family` (models/<family>/). Raises
    FileNotFoundError, with the command that builds it, when it is not there."""
    from .families import get_family
    get_family(family)
    p = models_dir() / family
    if not (p / "model.json").is_file():
        raise FileNotFoundError(
            f"no shipped {family} surrogate model at {p} (model.json missing); build it with: "
            f"cage-env dataset build --family {family} --n 1024 --out data/{family} && "
            f"cage-env surrogate train --data data/{family} --out models/{family}")
    return p


def load_model(path=None, family: str | None = None, warn: bool = True):
    """Load a trained ensemble (`surrogate.models.ensemble.EnsembleModel`).

    path None: the shipped model of `family` (default window). The result has
    ``predict(design, condition) -> {metric: mean}``, ``predict_with_std(design, condition)
    -> {"mean": {...}, "std": {...}}`` and ``predict_batch(frame)``. Warns
    (PhysicsVersionWarning) when the model's physics_version is not the simulator's.
    """
    from .models.ensemble import EnsembleModel
    if path is None:
        path = default_model_path(family or "window")
    p = Path(path)
    if not (p / "model.json").is_file():
        raise FileNotFoundError(f"{p} is not a surrogate model directory (no model.json); "
                                f"train one with: cage-env surrogate train --data DIR --out {p}")
    model = EnsembleModel.load(p)
    if family is not None and model.family != family:
        raise ValueError(f"{p} is a {model.family}-family model, not {family}")
    if warn:
        check_physics_version(model.physics_version, f"surrogate model {p}")
    return model


def load_reference_model(family: str = "window"):
    """The shipped model of `family` (zero-argument loader for `cage-env bench`)."""
    return load_model(None, family=family)


class SurrogateSearchBackend:
    """Backend of `studies.search` (``evaluate(design, condition) -> metrics``, ``describe()``)."""
    name = "surrogate"

    def __init__(self, model, bearing=None):
        self.model = model
        self.bearing = bearing

    def evaluate(self, design, condition) -> dict:
        return self.model.predict(design, condition)

    def describe(self) -> dict:
        return {"backend": "surrogate", "model": str(self.model.path), "family": self.model.family,
                "physics_version": self.model.physics_version, "members": self.model.n_members}


def search_backend(model_path, bearing=None):
    """The plug-in `studies.search.backends` looks for: a backend over a trained model."""
    cage = getattr(bearing, "cage", None)
    fam = getattr(cage, "type", None)       # window or crown: the family of the bearing's cage
    return SurrogateSearchBackend(load_model(model_path, family=fam), bearing)
