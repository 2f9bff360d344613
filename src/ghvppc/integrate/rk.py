"""One fixed step of an explicit Runge-Kutta method for a right-hand side it is given.

The integrator does not know the model (the SciPy habit): :func:`make_rk_step`
takes a compiled right-hand side and returns a compiled step for it.  The
right-hand side has the signature ::

    rhs(t, x, u, p, data, work, dxdt) -> None

with ``t`` the time, ``x`` the state (1-D float64), ``u`` the input held over the
step (zero-order hold), ``p`` and ``data`` the model's parameter blocks (any
arrays the model wants; passed through untouched), ``work`` a scratch array of
the model's choosing, and ``dxdt`` the output.  It must be a pure function of
``(t, x, u, p, data)``.  For the vehicle this is
:func:`ghvppc.vehicle.eom.derivative` (``p`` the packed plant parameters,
``data`` the disturbance table, ``work`` the aero pieces); it is bound to the
integrator in :mod:`ghvppc.simulate.loop`, the layer that composes plant and
controller.  This package imports no plant package.

The step calls the right-hand side's dispatcher as a global of its own; numba
compiles the call exactly as a direct call (an ``inline="always"`` right-hand
side is inlined), so the generated code is the same as a step written for one
model.  Steps are
cached per right-hand side (one compiled step, one on-disk cache entry per model).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ghvppc._jit import njit, nrt_switch, rebound

_STEPS: dict[Any, Any] = {}


def make_rk_step(
    rhs: Any,
    *,
    cache: bool = False,
    refcount: bool = True,
    ieee_division: bool = False,
    point: Any = None,
) -> Callable[..., None]:
    """Compiled explicit Runge-Kutta step for the right-hand side ``rhs``.

    Parameters
    ----------
    rhs : numba dispatcher
        ``rhs(t, x, u, p, data, work, dxdt)``, compiled with ``numba.njit``
        (``inline="always"`` lets numba inline it into the step).
    cache : bool, default False
        Keep the compiled step in numba's on-disk cache.  numba invalidates a
        cached function only when *its own* file changes, not when the
        right-hand side compiled into it does; ``True`` is therefore safe only for
        a right-hand side whose source is covered by a cache folder keyed on it
        (the package's own derivative: see :mod:`ghvppc._jitcache`).  Leave it
        ``False`` for a model you are editing.
    refcount : bool, default True
        ``False`` compiles the step without numba's reference counting (numba's
        ``_nrt=False``): no incref/decref call is emitted for the step's array
        arguments and stage views (with borrowed arrays each is still a call on a null
        pointer).  Only for a right-hand side that allocates no array (it will not
        compile otherwise); the vehicle's derivative allocates none.  Same results.
        A numba without that option gets the reference-counted step (a warning-free
        fallback: the option is numba's private API).
    ieee_division : bool, default False
        ``True`` compiles the step with numba's ``error_model="numpy"``: a float
        division by zero gives the IEEE result (inf or NaN) instead of raising
        ``ZeroDivisionError``, so no zero test and branch precedes every division.
        NaN and inf propagate as before (this is not a fastmath flag); results of
        steps that divide by no zero are the same bits.  For a caller that checks
        the state for non-finite values after each step (the simulation loop).
    point : numba dispatcher, optional
        ``point(x, work)``: the part of the right-hand side that depends on the state
        alone, written into ``work`` (a model's split of its own right-hand side:
        ``rhs`` then reads it there instead of evaluating it).  When given, the step
        calls ``point`` before each stage *but the first*: the first stage is evaluated
        at ``x`` itself, and the caller has already written ``point(x, work)`` (it
        evaluated it for its own use, e.g. a controller sampling the same state).  The
        step then costs one ``point`` fewer than ``point`` + ``rhs`` at every stage,
        with the same results if ``point(x, work)`` was written.  One call site of each.

    Returns
    -------
    rk_step : numba dispatcher
        ``rk_step(t, x, u, p, data, dt, A, b, c, K, xs, work, xout)`` advances
        ``x`` by ``dt`` with the tableau ``(A, b, c)`` and writes the result to
        ``xout``.  ``K`` (shape ``(stages, n)``) and ``xs`` (shape ``(n,)``) are
        scratch for the stage derivatives and the stage state; ``work`` is the
        right-hand side's own scratch.  The right-hand side writes stage ``i``'s
        derivative into the row view ``K[i]`` (with ``refcount=False`` a view costs
        nothing) and is evaluated at ``x`` itself for a stage with no nonzero ``A``
        coefficient (the first); ``xout`` must not share memory with ``x``, ``xs`` or
        ``K``.  The same object is returned for the same ``rhs`` and options (one
        compilation per model and process).
    """
    key = (rhs, bool(cache), bool(refcount), bool(ieee_division), point)
    step = _STEPS.get(key)
    if step is None:
        step = _build(rhs, bool(cache), bool(refcount), bool(ieee_division), point)
        _STEPS[key] = step
    return step


#: placeholders for the right-hand side and its point part; each step gets its own
#: globals binding them
_rhs: Any = None
_point: Any = None


@njit(cache=True, inline="always")
def _no_point(x, work):  # pragma: no cover - compiled
    """The point part of a right-hand side that has none (nothing to write)."""
    return None


def _rk_step(t, x, u, p, data, dt, A, b, c, K, xs, work, xout):  # pragma: no cover - compiled
    # Stage i: xs = x + sum_j (dt A[i, j]) K[j] over the nonzero coefficients, in the
    # order of j (the first term is added to x in the same pass as the copy; a stage
    # without a term evaluates the right-hand side at x itself); the right-hand side
    # writes its derivative straight into row i of K.  Final: xout = x + dt (((0 +
    # b0 K0) + b1 K1) + ...), the last term added in the same pass as x + dt (.).
    # Every element sees the operations of the one-pass-per-term form in the same
    # order (same bits); fewer passes over the state, and no copy of a freshly stored
    # derivative (its reload by vector loads stalled on store forwarding).
    n = x.shape[0]
    s = b.shape[0]
    for i in range(s):
        first = True
        for j in range(i):
            a = dt * A[i, j]
            if a != 0.0:
                if first:
                    for k in range(n):
                        xs[k] = x[k] + a * K[j, k]
                    first = False
                else:
                    for k in range(n):
                        xs[k] += a * K[j, k]
        # one call site: the right-hand side is inlined, and a second site would compile
        # the whole derivative twice (+6 s CPU of a cold compile)
        at = x if first else xs
        if i > 0:
            # (stage 1's point at x is the caller's; a no-op for a plain right-hand side)
            _point(at, work)
        _rhs(t + c[i] * dt, at, u, p, data, work, K[i])
    w = b[0]
    for k in range(n):
        xout[k] = 0.0 + w * K[0, k]
    for i in range(1, s - 1):
        w = b[i]
        for k in range(n):
            xout[k] += w * K[i, k]
    if s > 1:
        w = b[s - 1]
        for k in range(n):
            xout[k] = x[k] + dt * (xout[k] + w * K[s - 1, k])
    else:
        for k in range(n):
            xout[k] = x[k] + dt * xout[k]


def _nrt_switch() -> bool:
    """:func:`ghvppc._jit.nrt_switch` (a name of this module, so a test can switch it)."""
    return nrt_switch()


def _build(
    rhs: Any, cache: bool, refcount: bool = True, ieee_division: bool = False, point: Any = None
) -> Callable[..., None]:
    # The right-hand side is bound as a *global* of a copy of ``_rk_step``
    # (:func:`ghvppc._jit.rebound`: a closure would recompile in every process); the
    # copy's qualified name carries the right-hand side's, so each model gets its own
    # cache index.
    py = getattr(rhs, "py_func", rhs)
    tag = f"{py.__module__}.{py.__qualname__}".replace(".", "_").replace("<", "").replace(">", "")
    qualname = (
        f"rk_step__{tag}" + ("" if refcount else "__nonrt") + ("__ieee" if ieee_division else "")
    )
    if point is not None:
        pp = getattr(point, "py_func", point)
        qualname += "__point_" + f"{pp.__module__}.{pp.__qualname__}".replace(".", "_")
    doc = f"Explicit Runge-Kutta step for ``{py.__module__}.{py.__qualname__}``."
    options: dict[str, Any] = {"cache": cache}
    if ieee_division:
        options["error_model"] = "numpy"
    if not refcount and _nrt_switch():
        # ``_nrt`` is numba's (private) switch of the reference-counting runtime
        options["_nrt"] = False
    step: Callable[..., None] = rebound(
        _rk_step,
        {"_rhs": rhs, "_point": _no_point if point is None else point},
        "rk_step",
        qualname,
        doc,
        **options,
    )
    return step
