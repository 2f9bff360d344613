"""numba's decorators for ghvppc's kernels, with the package's disk-cache placement installed.

Every module of the package that defines compiled kernels imports ``njit`` (and
``prange``) from here, so :func:`ghvppc._jitcache.install` has run before its
decorators do.  Nothing else differs from numba's own, except how fast numba inlines
an ``inline="always"`` function (:func:`share_scope_copies`, applied when the
process first compiles anything) and how a kernel compiled by ``njit`` from here
loads from the disk cache (:func:`cached_loads`: without numba's registry refresh).
"""

from __future__ import annotations

import inspect
import textwrap
import types
from typing import Any

from numba import njit as _numba_njit
from numba import prange
from numba.core import caching as _caching
from numba.core import event as _event

from ghvppc._jitcache import covers, install

__all__ = ["cached_loads", "njit", "nrt_switch", "prange", "rebound", "share_scope_copies"]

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


def nrt_switch() -> bool:
    """Whether this numba has the (private) ``_nrt`` target option (``_nrt=False``: a
    kernel compiled without the reference-counting runtime, no ``NRT_incref``/``NRT_decref``
    call for its array arguments); without it such kernels keep numba's reference counting
    (same results, a little slower) rather than fail."""
    try:
        from numba.core.options import DefaultOptions

        return hasattr(DefaultOptions, "_nrt")
    except ImportError:  # pragma: no cover - another numba layout
        return False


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


class _LoadWithoutRefresh(_caching.FunctionCache):  # type: ignore[misc]
    """numba's per-function disk cache, loading without the target context's refresh.

    numba's ``Cache.load_overload`` calls ``target_context.refresh()`` before every
    load: the first call imports and installs all of numba's typing and lowering
    registries (``numba.np.arraymath`` imports ``scipy.linalg`` to check for BLAS,
    ``npdatetime``, the typed containers, ...), ~0.5 s of a 1.1 s cached start, and
    none of it is used by loading machine code: the registries are for *compiling*,
    and numba's compiler refreshes them itself before it compiles anything
    (``CompilerBase.__init__``).  What running loaded code needs is numba's runtime
    (NRT: its C symbols and atomic helpers), initialised here with
    ``rtsys.initialize`` as the refresh would.  If the load raises or finds nothing,
    numba's own ``load_overload`` (refresh, then load) runs, so a miss compiles
    exactly as before.
    """

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            from numba.core.runtime import rtsys

            rtsys.initialize(target_context)
            with self._guard_against_spurious_io_errors():
                cres = self._load_overload(sig, target_context)
        except Exception:  # noqa: BLE001 (any failure: numba's own path decides)
            cres = None
        if cres is not None:
            return cres
        return super().load_overload(sig, target_context)


def cached_loads(dispatcher: Any) -> Any:
    """Make ``dispatcher`` (one of ghvppc's kernels) load from the disk cache without
    numba's registry refresh (:class:`_LoadWithoutRefresh`); return it.

    Applied by :func:`njit` to every kernel it compiles, and only when the
    dispatcher's cache is numba's ``FunctionCache`` with the methods this relies on
    (otherwise nothing changes).  Your own functions keep numba's cache as it is.
    """
    cache = getattr(dispatcher, "_cache", None)
    if type(cache) is _caching.FunctionCache and all(
        hasattr(cache, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")
    ):
        cache.__class__ = _LoadWithoutRefresh
    return dispatcher


def njit(*args: Any, **kws: Any) -> Any:
    """``numba.njit``, the kernel's disk-cache loads made cheap (:func:`cached_loads`).

    Same arguments and result as ``numba.njit`` (a dispatcher, or a decorator making one).
    """
    made = _numba_njit(*args, **kws)
    if hasattr(made, "py_func"):
        return cached_loads(made)

    def decorate(func: Any) -> Any:
        return cached_loads(made(func))

    return decorate


def rebound(
    template: Any, bindings: dict[str, Any], name: str, qualname: str, doc: str | None,
    **options: Any,
) -> Any:  # fmt: skip
    """Compile (with :func:`njit` and numba's ``options``) a copy of the Python function
    ``template`` whose globals ``bindings`` rebinds; return its dispatcher.

    The copy shares the template's code, file and defaults, so it stays in ghvppc's
    disk cache (keyed on the package sources); it is named ``name`` and ``qualname``,
    which numba's cache index uses, so each binding needs a ``qualname`` of its own.
    The callees are globals, not closure variables: numba keys a closure's cache on a
    pickle of its cells, and a dispatcher does not pickle the same way in two
    processes, so a closure would recompile in every process; a global is resolved at
    compile time like any other (and frozen then: rebinding it later changes nothing).
    Used for the RK step of a right-hand side (:func:`ghvppc.integrate.rk.make_rk_step`)
    and the loop of a controller (:func:`ghvppc.simulate.loop.specialise`).
    """
    scope = dict(template.__globals__)
    scope.update(bindings)
    fn = types.FunctionType(template.__code__, scope, name, template.__defaults__)
    fn.__qualname__ = qualname
    fn.__doc__ = doc
    return njit(**options)(fn)


class _ShareOnFirstCompile(_event.Listener):  # type: ignore[misc]
    """Applies :func:`share_scope_copies` when numba first compiles a function (any:
    its inlining is scoped to ghvppc's kernels), not at import: a process that only
    loads cached kernels never imports numba's inliner."""

    def on_start(self, event: Any) -> None:
        if _state["shared"] is None:
            share_scope_copies()

    def on_end(self, event: Any) -> None:
        pass


install()
_event.register("numba:compile", _ShareOnFirstCompile())
