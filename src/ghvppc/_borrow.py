"""Views of numpy arrays without a reference count, for compiled hot loops.

numba counts references to every array with atomic increments and decrements
(``NRT_incref``/``NRT_decref``) each time an array is bound to a variable or an
argument; in a loop that hands a dozen arrays to an inlined step four times per
RK step, these atomics were the largest single cost of a run (perf: about a
quarter of the samples).  :func:`borrow` returns a view of the same memory whose
*meminfo* is null: numba still emits the reference-count calls, but each one is a
null-pointer test that returns at once.

The view does not keep its owner alive: use it only while the owner is alive in
the same compiled function (the arguments of the function, or arrays it
allocated), and never return it or store it.  Only C-contiguous arrays can be
borrowed (the view assumes C strides).
"""

from __future__ import annotations

from typing import Any

from numba import carray, types
from numba.extending import intrinsic

from ghvppc._jit import njit

__all__ = ["borrow", "keep_alive"]


@intrinsic
def _data_pointer(typingctx: Any, arr: Any) -> Any:  # noqa: ARG001 - numba's signature
    """The raw data pointer of a numba array (typed ``CPointer(dtype)``)."""
    if not isinstance(arr, types.Array):
        return None
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return ary.data

    return sig, codegen


@njit(cache=True, inline="always")
def borrow(a):
    """A view of the C-contiguous array ``a`` that costs no reference counting.

    Raises ``ValueError`` (in compiled code) if ``a`` is not C-contiguous.
    """
    if not a.flags.c_contiguous:
        raise ValueError("borrow: array is not C-contiguous")
    return carray(_data_pointer(a), a.shape)  # type: ignore[call-arg]


@njit(cache=True, inline="always")
def keep_alive(owners):
    """A use of the tuple ``owners``: numba keeps a variable alive to its last use, so
    an owner passed here at the end of a function outlives every view borrowed from it."""
    return len(owners)
