"""The one numba decorator of sim/ (first version: numba's own per-file cache key)."""

from __future__ import annotations

import numba as nb


def njit(fn=None, *, parallel=False, fastmath=False):
    dec = nb.njit(cache=True, parallel=parallel, fastmath=fastmath)
    return dec(fn) if fn is not None else dec
