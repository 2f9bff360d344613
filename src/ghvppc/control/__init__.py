"""Attitude controllers of the GHV: NPPC, conventional PPC, DSMC, PID (paper §3, §4).

* :mod:`~ghvppc.control.registry` -- the single list of built-in controllers and the one
  loader of every controller, built-in or third-party (``load_controller(ref)``,
  ``get_controller(name)``, ``names()``, ``describe()``);
* :mod:`~ghvppc.control.builtin` -- the built-in controllers, one module each
  (``nppc``, ``ppc``, ``dsmc``, ``pid``, and ``fixed`` for ``lqr``);
* :mod:`~ghvppc.control.protocol` -- what a controller provides (compiled or Python);
* :mod:`~ghvppc.control.params` -- validated parameter sets with ``.pack()``;
* :mod:`~ghvppc.control.affine` -- the affine model of eq. (18);
* :mod:`~ghvppc.control.ismc` -- the dual-loop ISMC kernel shared by NPPC, PPC, DSMC;
* :mod:`~ghvppc.control.pid` -- the cascaded PID kernels.

See ``docs/controllers.md``.  Submodules are imported on first attribute access.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["Controller", "describe", "get_controller", "names"]

_LAZY = {
    "get_controller": "ghvppc.control.registry",
    "names": "ghvppc.control.registry",
    "describe": "ghvppc.control.registry",
    "Controller": "ghvppc.control.protocol",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'ghvppc.control' has no attribute {name!r}")
    return getattr(importlib.import_module(mod), name)
