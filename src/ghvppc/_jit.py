"""numba's decorators for ghvppc's kernels, with the package's disk-cache placement installed.

Every module of the package that defines compiled kernels imports ``njit`` (and
``prange``) from here, so :func:`ghvppc._jitcache.install` has run before its
decorators do.  Nothing else differs from numba's own.

:func:`vectorizing` is the one compile setting the package changes, and only while
its own simulation loops are compiled: LLVM's SLP vectoriser (numba's default is
off) turns the folded aero matrix-vector product (16 independent column sums,
:mod:`ghvppc.aero.codegen`) into AVX2 vector operations.  It packs independent
scalar operations into vector lanes without reordering any sum, so it changes no
floating-point result's definition; numba's setting is restored on exit, so nothing
else in the process is compiled differently.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from numba import njit, prange

from ghvppc._jitcache import install

install()

__all__ = ["njit", "prange", "vectorizing"]

_LOCK = threading.RLock()


@contextmanager
def vectorizing() -> Iterator[None]:
    """Compile whatever numba compiles inside the block with the SLP vectoriser on.

    Wrap the *call* of a package loop (numba compiles on the first call; a cached or
    already compiled loop is not affected).  Re-entrant; the previous setting of
    ``numba.config.SLP_VECTORIZE`` is restored on exit.
    """
    from numba.core import config

    with _LOCK:
        old = getattr(config, "SLP_VECTORIZE", 0)
        setattr(config, "SLP_VECTORIZE", 1)  # noqa: B010 - numba sets it at import
        try:
            yield
        finally:
            setattr(config, "SLP_VECTORIZE", old)  # noqa: B010
