"""``ghvppc.vehicle.moments.cg_moment_coefficients``: exact deflection Jacobian, and the
moments agree with those of ``ghvppc.vehicle.eom.forces_moments``.

Jacobian check: with alpha, beta, Mach and the rates fixed, each output
(Cl_cg, Cm_cg, Cn_cg) is a polynomial of degree <= 7 in each deflection (the
transfer terms add CL, CD, CY pieces times constants).  The 9-point central
difference is exact for degree <= 8, so only rounding remains (see
tests/unit/test_aero_codegen.py): ``2.08 * delta_f / h`` with ``delta_f`` about
``40 eps = 4.4e-15`` times ``size`` = (1 + x_cg/b) * sum over pieces of sum|terms|.
With ``h = 0.004 rad`` (0.23 deg) the tolerance ``1e-11 * size / h`` is ~100x
that bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.aero import B_SPAN_M, C_MAC_M, load_table
from ghvppc.vehicle.eom import forces_moments, new_work
from ghvppc.vehicle.moments import cg_moment_coefficients
from ghvppc.vehicle.params import PlantParams

W9 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
OFFS = np.arange(-4, 5)
XCG = 4.4668


def _cg(mach, alpha, beta, d, rates, scale, xcg=XCG):
    val, dal, dde = np.empty(28), np.empty(28), np.empty(28)
    jac = np.empty((3, 3))
    out = cg_moment_coefficients(
        mach, alpha, beta, d[0], d[1], d[2], rates[0], rates[1], rates[2], scale,
        B_SPAN_M, C_MAC_M, xcg, val, dal, dde, jac,
    )  # fmt: skip
    return np.array(out), jac, val


def _points(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (
            rng.uniform(4, 24),
            math.radians(rng.uniform(0, 12)),
            math.radians(rng.uniform(-4, 4)),
            np.radians(rng.uniform(-20, 20, 3)),
            rng.uniform(-1e-3, 1e-3, 3),
        )


@pytest.mark.parametrize("variant,scale", [("faithful", 180 / math.pi), ("paper", 5.0)])
def test_jacobian_matches_exact_finite_difference(variant, scale):
    h = 0.004
    for mach, alpha, beta, d, rates in _points(60, 5 if variant == "paper" else 6):
        out, jac, val = _cg(mach, alpha, beta, d, rates, scale)
        # sum|terms| over all pieces (widest deflections of the stencil), times the
        # largest transfer factor 1 + x_cg / b
        size = (1 + XCG / B_SPAN_M) * max(
            _abs_terms_total(mach, alpha * scale, np.degrees(d + sgn * 4 * h)) for sgn in (-1, 1)
        )
        for j in range(3):
            fd = np.zeros(3)
            for w, o in zip(W9, OFFS, strict=True):
                dd = d.copy()
                dd[j] += o * h
                fd += w * _cg(mach, alpha, beta, dd, rates, scale)[0][:3]
            fd /= h
            np.testing.assert_allclose(jac[:, j], fd, rtol=0, atol=1e-11 * size / h)
        # every deflection enters every moment
        assert np.all(jac != 0.0)


@pytest.mark.parametrize("variant", ["faithful", "paper"])
def test_moments_match_forces_moments(variant):
    plant = PlantParams(aero_variant=variant)
    P = plant.pack()
    v = plant.vehicle
    rng = np.random.default_rng(9)
    pc = new_work()
    for _ in range(30):
        x = np.zeros(18)
        x[0] = rng.uniform(2000, 6500)
        x[3] = rng.uniform(25e3, 45e3)
        x[6] = math.radians(rng.uniform(0, 12))
        x[7] = math.radians(rng.uniform(-4, 4))
        x[9:12] = rng.uniform(-0.2, 0.2, 3)
        x[12:15] = np.radians(rng.uniform(-20, 20, 3))
        lift, drag, side, l_roll, m_pitch, n_yaw, mach, qbar = forces_moments(0.0, x, P, pc)
        v2 = 2 * x[0]
        rates = (x[9] * v.b / v2, x[10] * v.c / v2, x[11] * v.b / v2)
        out, _jac, val = _cg(mach, x[6], x[7], x[12:15], rates, plant.alpha_factor, v.x_cg)
        cl_cg, cm_cg, cn_cg, cl, cd, cy = out
        qs = qbar * v.S
        # Both paths evaluate the same generated polynomials (pieces vs pieces_grad, which
        # round differently by up to ~40 eps sum|terms|) and assemble in a different order,
        # so the scale is the sum over all pieces of sum|terms| (|beta|, rate hats < 1).
        s_all = _abs_terms_total(mach, x[6] * plant.alpha_factor, np.degrees(x[12:15]))
        tol = 1e-13 * qs * s_all
        assert abs(lift - qs * cl) <= tol
        assert abs(drag - qs * cd) <= tol
        assert abs(side - qs * cy) <= tol
        assert abs(l_roll - qs * v.b * cl_cg) <= tol * v.b
        assert abs(m_pitch - qs * v.c * cm_cg) <= tol * (v.c + v.x_cg)
        assert abs(n_yaw - qs * v.b * cn_cg) <= tol * (v.b + v.x_cg)


def _abs_terms_total(mach, alpha_poly, d_deg):
    t = load_table()
    total = 0.0
    for i in range(28):
        sel = int(t.delta_sel[i])
        d = d_deg[sel] if sel >= 0 else 1.0
        for k in range(int(t.offsets[i]), int(t.offsets[i + 1])):
            total += abs(
                t.coef[k] * mach ** t.p_mach[k] * alpha_poly ** t.p_alpha[k] * d ** t.p_delta[k]
            )
    return total


def test_transfer_terms_use_plus_xcg():
    """Cm_cg = Cm + (x_cg/c)(CD sin a + CL cos a), Cn_cg = Cn + (x_cg/b) CY (K2005, TM-102610)."""
    args = (15.0, math.radians(3.0), math.radians(2.0), np.radians([4.0, -3.0, 5.0]), (0, 0, 0))
    with_x, _, _ = _cg(*args, 180 / math.pi, xcg=XCG)
    no_x, _, _ = _cg(*args, 180 / math.pi, xcg=0.0)
    _, _, _, cl, cd, cy = with_x
    a = math.radians(3.0)
    assert with_x[0] == no_x[0]
    assert with_x[1] - no_x[1] == pytest.approx(
        XCG / C_MAC_M * (cd * math.sin(a) + cl * math.cos(a))
    )
    assert with_x[2] - no_x[2] == pytest.approx(XCG / B_SPAN_M * cy, rel=1e-12)
    assert cy != 0.0
