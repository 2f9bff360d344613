"""numba's decorators for ghvppc's kernels, with the package's disk-cache placement installed.

Every module of the package that defines compiled kernels imports ``njit`` (and
``prange``) from here, so :func:`ghvppc._jitcache.install` has run before its
decorators do.  Nothing else differs from numba's own.
"""

from __future__ import annotations

from numba import njit, prange

from ghvppc._jitcache import install

install()

__all__ = ["njit", "prange"]
