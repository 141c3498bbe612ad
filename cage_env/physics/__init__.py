"""Numba kernels: contact mechanics, right-hand side, integrator. Plain arrays and scalars only.

numba's on-disk cache does not notice when a function it inlined from another
file changes, so the cache lives in a folder named after a hash of these
sources: editing any kernel file starts a fresh cache instead of loading a
stale one.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _cache_dir() -> str:
    h = hashlib.sha1()
    for p in sorted(Path(__file__).parent.glob("*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    base = os.environ.get("CAGE_ENV_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "cage-env")
    return os.path.join(base, "numba-" + h.hexdigest()[:16])


if "NUMBA_CACHE_DIR" not in os.environ:
    import numba.core.config as _nb_config

    _nb_config.CACHE_DIR = _cache_dir()

#: LLVM fast-math flags of the contact kernels: off. Reassociation and FMA contraction made
#: the kernels ≈ 20 % faster. They were turned off when a Dask worker's metrics differed from
#: the test process's in the last digits; the same difference later recurred without them
#: (RELIABILITY.md, determinism), so fast-math was not its cause. Off until its speed and
#: its effect on the verification ladder are measured again.
FASTMATH = False
