"""``sin`` and ``cos`` of one angle together, inline, for ``|x| <= pi/4``.

Why
---
The plant's derivative takes ``sin`` and ``cos`` of alpha, beta, gamma, mu and the
heading chi: five ``sincos`` calls per derivative, four derivatives per RK4 step,
about 15 % of a 100 s NPPC run (perf, docs/speed.md).  glibc's ``sincos`` is a call
with argument reduction and table lookups (12.8 ns per pair in a loop here); the
angles of flight are mostly small, and on ``[-pi/4, pi/4]`` two short polynomials
need no reduction and inline (4.3 ns per pair, same loop).

What
----
:func:`sin_cos` is fdlibm's kernels ``__kernel_sin`` / ``__kernel_cos`` (Sun
Microsystems, 1993; as in FreeBSD's ``msun/src/k_sin.c``, ``k_cos.c`` and musl, whose
notice reads: "Developed at SunPro, a Sun Microsystems, Inc. business.  Permission to
use, copy, modify, and distribute this software is freely granted, provided that this
notice is preserved.") with a zero tail (``y = 0``): their minimax coefficients, their
order of operations, no FMA contraction (numba compiles without ``contract``, as
fdlibm assumes).  The kernels' polynomial errors are below ``2^-58`` relative on
``|x| <= pi/4``; measured against 40-digit values (``tests/unit/test_trig.py``) the
results are within 0.66 ulp (``sin``) and 0.72 ulp (``cos``), correctly rounded in
about 97.5 % of arguments (glibc's in about 99.9 %): a round-off-level change where
they replace glibc's (docs/speed.md's round-off ledger).  Outside ``[-pi/4, pi/4]``,
and for NaN and infinities, the result is ``(math.sin(x), math.cos(x))``, glibc's.
``|x| < 2^-27`` gives ``(x, 1.0)``, the correctly rounded values (signed zero kept), as
fdlibm's callers do.

Complex arguments (the complex-step linearisation of ``ghvppc.vehicle.linearize``,
which runs the Python body) take the same branches on ``abs(x)``; both are analytic
in ``x``, so the step's imaginary part is the derivative to rounding.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit

__all__ = ["QUARTER_PI", "sin_cos"]

#: the kernels' domain: ``|x| <= pi/4`` (the double nearest to pi/4)
QUARTER_PI = 0.7853981633974483
# fdlibm k_sin.c: sin(x) ~ x + S1 x^3 + ... + S6 x^13 on [-pi/4, pi/4]
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# fdlibm k_cos.c: cos(x) ~ 1 - x^2/2 + C1 x^4 + ... + C6 x^14 on [-pi/4, pi/4]
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
#: below this ``sin x`` rounds to ``x`` and ``cos x`` to 1 (fdlibm's threshold)
_TINY = 2.0**-27


@njit(cache=True, inline="always")
def sin_cos(x):
    """``(sin x, cos x)``: fdlibm's kernels for ``|x| <= pi/4``, glibc's elsewhere.

    Parameters
    ----------
    x : float
        Angle, rad.

    Returns
    -------
    tuple of float
        ``(sin x, cos x)``, each within one ulp (module docstring).
    """
    ax = abs(x)
    if ax <= QUARTER_PI:
        if ax < _TINY:
            return x, 1.0
        z = x * x
        w = z * z
        r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
        s = x + z * x * (_S1 + z * r)
        rc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
        hz = 0.5 * z
        wc = 1.0 - hz
        return s, wc + (((1.0 - wc) - hz) + z * rc)
    return math.sin(x), math.cos(x)
