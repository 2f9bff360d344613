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

from ghvppc._jitcache import covers, install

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


def _ours(caller_ir: Any) -> bool:
    """Whether the IR being compiled is a function defined in one of ghvppc's files."""
    func = getattr(getattr(caller_ir, "func_id", None), "func", None)
    return func is not None and covers(func)


def share_scope_copies() -> bool:
    """Make numba's inlining copy a callee's variable scope once per inlining, not once
    per block; returns whether numba's inliner now does (idempotent).

    numba's ``inline="always"`` copies the callee's IR twice per call site; with the
    scope copied per block, inlining was 7 of the 33 s of CPU of a first ``nppc`` run
    (5 s of it ``copy.deepcopy``).  The copied IR is the same (same statements, same
    variables, one scope instead of equal copies of it), so the compiled code is the
    same.  Applied only when numba's ``inline_ir`` has exactly the source this was
    written against (numba 0.68); otherwise nothing changes.

    Scoped to ghvppc's own kernels: numba has one inliner, so the method is replaced
    by one that takes the shared-scope copy only when the function being compiled (the
    caller) is defined in one of ghvppc's files (:func:`ghvppc._jitcache.covers`, the
    test the disk cache uses) and numba's original otherwise -- your own functions
    are inlined exactly as numba does without ghvppc.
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
        shared = scope["inline_ir"]
        original = method

        def inline_ir(self: Any, caller_ir: Any, *args: Any, **kwargs: Any) -> Any:
            fn = shared if _ours(caller_ir) else original
            return fn(self, caller_ir, *args, **kwargs)

        inline_ir.__qualname__ = method.__qualname__
        inline_ir.__doc__ = method.__doc__
        inline_ir.__wrapped__ = original  # type: ignore[attr-defined]
        setattr(ic.InlineWorker, "inline_ir", inline_ir)  # noqa: B010 (a method)
    except (ImportError, AttributeError, OSError, TypeError, SyntaxError, KeyError):
        return False
    _state["shared"] = True
    return True


install()
share_scope_copies()
