"""Small vector helpers shared by the contact kernels (inlined into them by numba)."""
from __future__ import annotations

import numba as nb

from . import FASTMATH


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@nb.njit(cache=True, inline="always", fastmath=FASTMATH)
def tangential(vx, vy, vz, nx, ny, nz):
    """v without its component along the unit normal n (a slip velocity in the contact plane)."""
    d = vx * nx + vy * ny + vz * nz
    return vx - d * nx, vy - d * ny, vz - d * nz
