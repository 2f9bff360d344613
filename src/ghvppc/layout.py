"""Declare a packed float64 layout once (public face of :mod:`ghvppc._layout`).

For controller plugins and other code that shares flat arrays with compiled kernels::

    from ghvppc.layout import Layout, entry

    PARAMS = Layout("my gains", [
        entry("KP", "kp", "1", "proportional gains", size=3, labels=("alpha", "beta", "mu")),
        entry("KD", "kd", "s", "rate gains", size=3, labels=("alpha", "beta", "mu")),
    ])
    KP = PARAMS.index("kp")   # plain module-level ints: numba freezes them as constants
    KD = PARAMS.index("kd")
    CP = PARAMS.pack({"kp": (40.0, 35.0, 13.5), "kd": (8.0, 7.4, 2.5)})

See ``docs/extending.md`` and ``docs/architecture.md`` ("Packed layouts").
"""

from __future__ import annotations

from ghvppc._layout import Entry, Layout, LayoutError, entry

__all__ = ["Entry", "Layout", "LayoutError", "entry"]
