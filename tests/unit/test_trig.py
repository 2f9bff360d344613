"""``ghvppc._trig.sin_cos``: fdlibm's kernels and medium-range reduction, glibc beyond 2^20 pi/2.

References are 60-digit Taylor sums in ``decimal`` (exact float inputs; for ``|x| <=
pi/4`` the series' terms fall below 1e-60 long before 40 terms; larger arguments are
reduced by an 80-digit pi/2 first), independent of any libm.
"""

from __future__ import annotations

import decimal
import math

import numpy as np
import pytest
from numba import njit

from ghvppc._trig import MEDIUM_BELOW, QUARTER_PI, sin_cos


def _sin_cos_exact(x: float) -> tuple[decimal.Decimal, decimal.Decimal]:
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        d = decimal.Decimal(x)
        z = d * d
        s = term_s = d
        c = term_c = decimal.Decimal(1)
        for k in range(1, 40):
            term_s = -term_s * z / ((2 * k) * (2 * k + 1))
            term_c = -term_c * z / ((2 * k - 1) * (2 * k))
            s += term_s
            c += term_c
        return +s, +c


@njit
def _compiled(x):
    return sin_cos(x)


def _ulps(got: float, exact: decimal.Decimal) -> float:
    ulp = math.ulp(float(exact))
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        return abs(float((decimal.Decimal(got) - exact) / decimal.Decimal(ulp)))


def test_within_one_ulp_on_the_kernels_domain():
    # fdlibm's kernels: polynomial error < 2^-58 relative, so the result is within one
    # ulp (0.5 ulp final rounding, the rest below 0.25 ulp: measured 0.66 ulp for sin and
    # 0.72 ulp for cos).  Arguments: both ends, powers of two from 2^-27 to 2^-1 with their
    # neighbours, 4,000 seeded uniform and 1,000 log-uniform values; both signs.
    rng = np.random.default_rng(20261222)
    xs = [QUARTER_PI, math.nextafter(QUARTER_PI, 0.0), 2.0**-27]
    for e in range(-27, 0):
        p2 = 2.0**e
        xs += [p2, math.nextafter(p2, 0.0), math.nextafter(p2, 1.0)]
    xs += list(rng.uniform(0.0, QUARTER_PI, 4000))
    xs += list(2.0 ** rng.uniform(-27.0, math.log2(QUARTER_PI), 1000))
    worst_s = worst_c = 0.0
    for x in xs:
        for v in (x, -x):
            s, c = _compiled(v)
            es, ec = _sin_cos_exact(v)
            worst_s = max(worst_s, _ulps(s, es))
            worst_c = max(worst_c, _ulps(c, ec))
            assert (s, c) == sin_cos(v)  # the dispatcher called from Python: same bits
        assert _compiled(-x) == (-_compiled(x)[0], _compiled(x)[1])  # odd and even, exactly
    assert worst_s < 1.0
    assert worst_c < 1.0


@pytest.mark.parametrize("x", [0.0, -0.0, 1e-300, -5e-324, 2.0**-28, -(2.0**-27) * 0.999])
def test_tiny_arguments_are_the_correctly_rounded_values(x):
    s, c = _compiled(x)
    assert s == x and math.copysign(1.0, s) == math.copysign(1.0, x)  # signed zero kept
    assert c == 1.0


#: pi to 80 digits (the reduction of the references; |x| < 2^21 loses at most 7 of them)
_PI = decimal.Decimal(
    "3.1415926535897932384626433832795028841971693993751058209749445923078164062862090"
)


def _sin_cos_exact_any(x: float) -> tuple[decimal.Decimal, decimal.Decimal]:
    """60-digit sin and cos of any moderate float: reduced by pi/2 in 80 digits, then Taylor."""
    with decimal.localcontext() as ctx:
        ctx.prec = 80
        half_pi = _PI / 2
        d = decimal.Decimal(x)
        n = int((d / half_pi).to_integral_value(rounding=decimal.ROUND_HALF_EVEN))
        r = d - n * half_pi
        z = r * r
        s = term_s = r
        c = term_c = decimal.Decimal(1)
        for k in range(1, 45):
            term_s = -term_s * z / ((2 * k) * (2 * k + 1))
            term_c = -term_c * z / ((2 * k - 1) * (2 * k))
            s += term_s
            c += term_c
        s, c = [(s, c), (c, -s), (-s, -c), (-c, s)][n % 4]
        ctx.prec = 60
        return +s, +c


def test_within_one_ulp_on_the_medium_range():
    # fdlibm's reduction (pi/2 in 33-bit parts, more rounds where the first cancels) and
    # the kernels with the remainder's tail: within one ulp (measured 0.66 / 0.71 ulp).
    # Arguments: (pi/4, 60] (eq. (28)'s t/2 and headings), log-uniform up to 2^20 pi/2,
    # the doubles nearest to k pi/2 and their neighbours (where the reduction cancels),
    # both signs.
    rng = np.random.default_rng(20261222)
    xs = list(rng.uniform(QUARTER_PI, 60.0, 2000))
    xs += list(2.0 ** rng.uniform(math.log2(QUARTER_PI), math.log2(MEDIUM_BELOW), 1000))
    for k in [1, 2, 3, 4, 5, 7, 10, 31, 100, 355, 1000, 10**5, 10**6]:
        near = k * math.pi / 2
        if near < MEDIUM_BELOW:
            xs += [near, math.nextafter(near, 0.0), math.nextafter(near, math.inf)]
    worst = 0.0
    for x in xs:
        for v in (x, -x):
            s, c = _compiled(v)
            es, ec = _sin_cos_exact_any(v)
            worst = max(worst, _ulps(s, es), _ulps(c, ec))
    assert worst < 1.0


@pytest.mark.parametrize("x", [MEDIUM_BELOW, -MEDIUM_BELOW, 1e7, 1e300, math.inf, -math.inf,
                               math.nan])  # fmt: skip
def test_beyond_the_medium_range_it_is_libm(x):
    s, c = _compiled(x)
    if math.isnan(x) or math.isinf(x):
        assert math.isnan(s) and math.isnan(c)
        return
    # numba's math.sin/cos: the same libm calls as Python's math (bit for bit)
    assert (s, c) == (math.sin(x), math.cos(x))


@pytest.mark.parametrize("x", [0.0, 0.3, -0.7, 1.2, -2.9, 7.5, 48.0, 1.0e5])
def test_complex_step_gives_the_derivatives(x):
    # the Python body with a complex argument (ghvppc.vehicle.linearize's complex step):
    # both branches are analytic, so Im f(x + ih) / h is f'(x) to rounding
    from ghvppc.vehicle.linearize import _MATH  # noqa: PLC2701 - the step's math

    fn = sin_cos.py_func
    glb = dict(fn.__globals__, math=_MATH)
    import types

    stepped = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__)
    h = 1e-20
    s, c = stepped(complex(x, h))
    assert s.imag / h == pytest.approx(math.cos(x), rel=1e-14, abs=1e-15)
    assert c.imag / h == pytest.approx(-math.sin(x), rel=1e-14, abs=1e-15)
