"""numba's decorators for ghvppc's kernels, with the package's disk-cache placement installed.

Every module of the package that defines compiled kernels imports ``njit`` (and
``prange``) from here, so :func:`ghvppc._jitcache.install` has run before its
decorators do.  Nothing else differs from numba's own, except how fast numba inlines
an ``inline="always"`` function (:func:`share_scope_copies`).
"""

from __future__ import annotations

import inspect
import textwrap
from typing import Any

from numba import njit, prange

from ghvppc._jitcache import install

__all__ = ["njit", "prange", "share_scope_copies"]

# numba 0.5x-0.6x, ``numba.core.inline_closurecall.InlineWorker.inline_ir``: each block
# of the callee's IR is deep-copied on its own, and every copy drags along a copy of the
# callee's whole variable scope (all its variables), so one inlining costs blocks x
# variables; the blocks of the copy share one scope copy after the change, as the
# blocks of the original share one scope (numba then asserts a single scope)
_COPY_IR = """\
def copy_ir(the_ir):
    kernel_copy = the_ir.copy()
    kernel_copy.blocks = {}
    for block_label, block in the_ir.blocks.items():
        new_block = copy.deepcopy(the_ir.blocks[block_label])
        kernel_copy.blocks[block_label] = new_block
    return kernel_copy
"""
_COPY_IR_SHARED = """\
def copy_ir(the_ir):
    kernel_copy = the_ir.copy()
    kernel_copy.blocks = {}
    memo = {}  # ghvppc: one scope copy for all blocks
    for block_label, block in the_ir.blocks.items():
        new_block = copy.deepcopy(the_ir.blocks[block_label], memo)
        kernel_copy.blocks[block_label] = new_block
    return kernel_copy
"""

_state: dict[str, Any] = {"shared": None}


def share_scope_copies() -> bool:
    """Make numba's inlining copy a callee's variable scope once per inlining, not once
    per block; returns whether numba's inliner now does (idempotent).

    numba's ``inline="always"`` copies the callee's IR twice per call site; with the
    scope copied per block, inlining was 7 of the 33 s of CPU of a first ``nppc`` run
    (5 s of it ``copy.deepcopy``).  The copied IR is the same (same statements, same
    variables, one scope instead of equal copies of it), so the compiled code is the
    same.  Applied only when numba's ``inline_ir`` has exactly the source this was
    written against (numba 0.68); otherwise nothing changes.  Process-wide (numba has
    one inliner), as :func:`ghvppc._jitcache.install`'s cache locator.
    """
    if _state["shared"] is not None:
        return bool(_state["shared"])
    _state["shared"] = False
    try:
        from numba.core import inline_closurecall as ic

        method = ic.InlineWorker.inline_ir
        src = textwrap.dedent(inspect.getsource(method))
        old = textwrap.indent(_COPY_IR, " " * 4)
        if src.count(old) != 1:
            return False
        src = src.replace(old, textwrap.indent(_COPY_IR_SHARED, " " * 4))
        scope: dict[str, Any] = {}
        exec(compile(src, inspect.getsourcefile(method) or "<numba>", "exec"), vars(ic), scope)
        patched = scope["inline_ir"]
        patched.__qualname__ = method.__qualname__
        patched.__doc__ = method.__doc__
        setattr(ic.InlineWorker, "inline_ir", patched)  # noqa: B010 (a method)
    except (ImportError, AttributeError, OSError, TypeError, SyntaxError, KeyError):
        return False
    _state["shared"] = True
    return True


install()
share_scope_copies()
