"""glibc's ``pow`` and ``exp`` cores for ghvppc's kernels, bound under names of their own.

Why
---
numba lowers ``x ** y`` and ``math.exp`` to calls of the symbols ``pow`` and ``exp``,
which it binds (``llvmlite.binding.add_symbol``, for the whole process) to its helper
library's trampolines: ``numba_pow`` jumps through that library's PLT to
``pow@GLIBC_2.2.5``, the SVID-compatible wrapper, which calls the core through libm's
own PLT (the core is an ifunc: FMA or SSE2) and then tests the result for errno.
Linking the default version instead (``dlsym``: ``pow@@GLIBC_2.29``) saves nothing on
x86-64 glibc: it is the same kind of wrapper, the same instructions on the path taken
(measured: 29-30 ns per US76 evaluation either way).  The cores themselves are still
exported, as the compatibility symbols ``__pow_finite@GLIBC_2.15`` and
``__exp_finite@GLIBC_2.15`` (aliases of ``__ieee754_pow`` / ``__ieee754_exp``, the
functions both wrappers call; ``dlvsym`` resolves their ifunc), so this module binds
those: 2.5-3 ns less per call (US76 evaluation 29-30 -> 26-27 ns with ``pow``,
12.3 -> 9.8-10.2 ns with ``exp``).

What
----
:func:`libm_pow` and :func:`libm_exp`: in a compiled kernel, a call of the external
function ``ghvppc_pow`` / ``ghvppc_exp`` (a numba ``@intrinsic`` behind an
``@overload``); from Python, ``math.pow`` / ``math.exp``.  :func:`install` registers
the two symbols with llvmlite (idempotent).  It runs when this module is imported,
which every kernel module that calls them does at its top, so the symbols exist before
any kernel referring to them is compiled or loaded from the disk cache (the cached
machine code refers to them by name), in every process; ``import ghvppc`` imports
nothing of this.

Same numbers
------------
The wrappers return the core's result unchanged on every path ghvppc's kernels take
(finite nonzero results; ``tests/unit/test_libm.py`` also checks NaN, infinities,
signed zeros, subnormals, negative bases, overflow and underflow bit for bit against
numba's ``**`` / ``math.exp``).  ``errno``: glibc 2.36's cores set it themselves
(``ERANGE`` on overflow and underflow, ``EDOM`` for a negative base with a non-integer
exponent), as the wrappers do; the test checks the two agree on those cases.  The
declaration is ``readnone`` all the same, as numba's ``llvm.pow`` / ``llvm.exp`` are:
nothing in ghvppc reads ``errno`` (``math.pow`` called from Python raises as before).

Fallback
--------
Where ``libm.so.6`` or either symbol is missing (not glibc, a libm without the
compatibility symbols), or a core fails a two-value check against ``math``, the
symbol is bound to the address numba uses for ``pow`` / ``exp`` today: the same
functions, the same numbers.  :data:`BOUND` says which applies.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

__all__ = ["BOUND", "install", "libm_exp", "libm_pow", "resolve"]

_F64 = ir.DoubleType()

#: the glibc soname of libm (already loaded in the process: CPython links it)
LIBM = "libm.so.6"
#: symbol ghvppc's kernels call -> (core in libm, its version, numba's helper name)
_CORES: dict[str, tuple[str, str, str]] = {
    "ghvppc_pow": ("__pow_finite", "GLIBC_2.15", "pow"),
    "ghvppc_exp": ("__exp_finite", "GLIBC_2.15", "exp"),
}
#: symbol -> "libm" (the core) or "numba" (numba's own binding), set by :func:`install`
BOUND: dict[str, str] = {}


def _numba_address(name: str) -> int:
    """The address numba binds ``name`` to (its helper library's function)."""
    from numba import _helperlib

    return int(vars(_helperlib)["c_helpers"][name])


def _checked(address: int, arity: int, reference: Any) -> bool:
    """Whether the function at ``address`` returns ``reference``'s exact bits on two
    ordinary arguments (guards against a symbol of that name that is something else)."""
    proto = ctypes.CFUNCTYPE(ctypes.c_double, *([ctypes.c_double] * arity))
    fn = proto(address)
    cases = ((2.0, 0.75), (0.3125, -7.5)) if arity == 2 else ((1.0,), (-3.25,))
    return all(fn(*args).hex() == reference(*args).hex() for args in cases)


def resolve(library: str = LIBM) -> dict[str, tuple[int, str]]:
    """Where each of ghvppc's symbols should point: ``{symbol: (address, source)}``.

    ``source`` is ``"libm"`` (the core, found with ``dlvsym`` in ``library``) or
    ``"numba"`` (the address numba uses for the function, when the library, ``dlvsym``
    or the symbol is missing, or the core fails its check).
    """
    handle = None
    dlvsym = None
    try:
        handle = ctypes.CDLL(library)._handle
        dlvsym = ctypes.CDLL(None).dlvsym
        dlvsym.restype = ctypes.c_void_p
        dlvsym.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p]
    except (OSError, AttributeError):
        dlvsym = None
    out: dict[str, tuple[int, str]] = {}
    for symbol, (core, version, numba_name) in _CORES.items():
        address = dlvsym(handle, core.encode(), version.encode()) if dlvsym else None
        reference = math.pow if numba_name == "pow" else math.exp
        if address and _checked(address, 2 if numba_name == "pow" else 1, reference):
            out[symbol] = (int(address), "libm")
        else:
            out[symbol] = (_numba_address(numba_name), "numba")
    return out


def install() -> dict[str, str]:
    """Register ghvppc's symbols with llvmlite (idempotent); return :data:`BOUND`."""
    if BOUND:
        return BOUND
    import llvmlite.binding as ll

    for symbol, (address, source) in resolve().items():
        ll.add_symbol(symbol, address)
        BOUND[symbol] = source
    return BOUND


def libm_pow(x: float, y: float) -> float:
    """``x ** y`` for floats: glibc's ``pow`` core in a kernel, ``math.pow`` in Python.

    Parameters
    ----------
    x, y : float
        Base and exponent.

    Returns
    -------
    float
        The correctly handled IEEE result (NaN for a negative base and a non-integer
        exponent, +-inf on overflow) in a kernel; ``math.pow``'s (which raises there)
        from Python.
    """
    return math.pow(x, y)


def libm_exp(x: float) -> float:
    """``exp(x)``: glibc's ``exp`` core in a kernel, ``math.exp`` in Python.

    Parameters
    ----------
    x : float
        Argument.

    Returns
    -------
    float
        ``e**x`` (+inf on overflow in a kernel; ``math.exp`` raises there).
    """
    return math.exp(x)


def _external(builder: Any, name: str, arity: int) -> Any:
    """The declaration of the external function ``name`` (``arity`` doubles -> double)
    in the LLVM module being built."""
    module = builder.module
    fn = module.globals.get(name)
    if fn is None:
        fn = ir.Function(module, ir.FunctionType(_F64, [_F64] * arity), name=name)
        # as numba's llvm.pow / llvm.exp: no memory the kernel reads (errno aside)
        fn.attributes.add("nounwind")
        fn.attributes.add("readnone")
    return fn


@intrinsic
def _pow(typingctx: Any, x: Any, y: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.call(_external(builder, "ghvppc_pow", 2), list(args))

    return types.float64(types.float64, types.float64), codegen


@intrinsic
def _exp(typingctx: Any, x: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.call(_external(builder, "ghvppc_exp", 1), list(args))

    return types.float64(types.float64), codegen


#: (not ``inline="always"``: numba's IR-level inlining of an overload into the simulation
#: loop dropped stores of the loop's failing-step record when the US76 ``pow`` was inlined
#: into the loop body -- the sample point, session 7; the plain overload is a call that
#: LLVM may inline)
@overload(libm_pow)
def _ov_pow(x: Any, y: Any) -> Any:
    if isinstance(x, types.Float) and isinstance(y, types.Float):

        def impl(x: Any, y: Any) -> Any:  # pragma: no cover - compiled
            return _pow(x, y)  # type: ignore[call-arg]

        return impl
    return None


@overload(libm_exp)
def _ov_exp(x: Any) -> Any:
    if isinstance(x, types.Float):

        def impl(x: Any) -> Any:  # pragma: no cover - compiled
            return _exp(x)  # type: ignore[call-arg]

        return impl
    return None


install()
