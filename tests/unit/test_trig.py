"""``ghvppc._trig.sin_cos``: fdlibm's kernels on [-pi/4, pi/4], glibc's ``sin``/``cos`` beyond.

References are 60-digit Taylor sums in ``decimal`` (exact float inputs; for ``|x| <=
pi/4`` the series' terms fall below 1e-60 long before 40 terms), independent of any
libm.
"""

from __future__ import annotations

import decimal
import math

import numpy as np
import pytest
from numba import njit

from ghvppc._trig import QUARTER_PI, sin_cos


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


@pytest.mark.parametrize(
    "x",
    [math.nextafter(QUARTER_PI, 1.0), -math.nextafter(QUARTER_PI, 1.0), 1.0, -2.5, 3.2, 1e6,
     math.inf, -math.inf, math.nan],
)  # fmt: skip
def test_outside_the_domain_it_is_libm(x):
    s, c = _compiled(x)
    if math.isnan(x) or math.isinf(x):
        assert math.isnan(s) and math.isnan(c)
        return
    # numba's math.sin/cos: the same libm calls as Python's math (bit for bit)
    assert (s, c) == (math.sin(x), math.cos(x))
