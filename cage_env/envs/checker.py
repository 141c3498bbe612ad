"""Gymnasium's passive environment checker, made to survive a refused reset.

`gymnasium.wrappers.PassiveEnvChecker` marks its first reset as checked before that reset
returns, so when the first ``reset(options=...)`` raises (an out-of-range load, refused as
documented) it keeps ``None`` as the last reset, and its first ``step()`` then fails with a
``TypeError`` on every later episode. `CheckedEnv` runs the same checks but forgets a reset
that raised, so the next reset is checked instead. The scalar ids are made through
`make_window` and `make_crown`: the environment class wrapped in `CheckedEnv`, innermost, where
``gym.make`` would put the stock checker (their specs therefore set ``disable_env_checker``,
so that the stock one is not added on top).
"""
from __future__ import annotations

from gymnasium.wrappers import PassiveEnvChecker


class CheckedEnv(PassiveEnvChecker):
    """`PassiveEnvChecker` whose first-reset check is kept only when that reset returned."""

    def reset(self, *, seed=None, options=None):
        first = not self.checked_reset
        try:
            return super().reset(seed=seed, options=options)
        except BaseException:
            if first:
                self.checked_reset = False
                self._previous_data = None
            raise


def make_window(**kwargs):
    """Entry point of the window id: `CageDesignEnv` in `CheckedEnv`."""
    from .cage_design import CageDesignEnv
    return CheckedEnv(CageDesignEnv(**kwargs))


def make_crown(**kwargs):
    """Entry point of the crown id: `CrownCageEnv` in `CheckedEnv`."""
    from .crown_cage import CrownCageEnv
    return CheckedEnv(CrownCageEnv(**kwargs))


def _metadata():
    from .cage_design import CageDesignEnv
    from .crown_cage import CrownCageEnv
    make_window.metadata = CageDesignEnv.metadata
    make_crown.metadata = CrownCageEnv.metadata


_metadata()
