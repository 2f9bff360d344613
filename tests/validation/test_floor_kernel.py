"""ghvppc's plant against an independently written one (``benchmarks/floor_kernel.py``).

The floor kernel is the speed reference of issue #9 (``docs/speed.md``), but it is
also a second implementation of the same plant written from ``docs/model.md``: its
own equations of motion (tuples, folded aero polynomials, hoisted reciprocals), its
own US76 and its own reading of the packaged aero JSON.  These tests hold the two
together:

* a 1 s closed-loop run from a perturbed trim (both elevons saturate, all three
  axes move) gives the same trajectory to round-off;
* the same comparison against ghvppc's *spherical*-Earth plant fails by orders of
  magnitude (so the tolerance separates round-off from any modelling difference);
* the floor's compiled derivative equals a term-by-term NumPy evaluation (28
  pieces, 298 terms, the wind-angle rates from a 3x3 linear solve of the body-rate
  relation) at random states;
* its US76 equals :func:`ghvppc.atmosphere.atmosphere`;
* its folded deflection Jacobian (17 pieces, coefficients folded once, one 22 x 20
  product) equals ghvppc's generated ``pieces_grad``.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "floor_kernel.py"


@pytest.fixture(scope="module")
def fk():
    """The floor-kernel module (compiled once for this file, about 2-3 s)."""
    sys.path.insert(0, str(_PATH.parent))
    spec = importlib.util.spec_from_file_location("floor_kernel", _PATH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["floor_kernel"] = mod
    spec.loader.exec_module(mod)
    return mod


def _perturbation() -> np.ndarray:
    dx = np.zeros(15)
    dx[6] = math.radians(0.5)  # alpha
    dx[7] = math.radians(0.2)  # beta
    dx[8] = math.radians(0.5)  # mu
    dx[9], dx[10], dx[11] = 0.05, 0.02, -0.02  # p, q, r
    return dx


#: Round-off bound on max_t |floor - ghvppc| / max_t |ghvppc| per component over 1 s.
#: The two kernels differ only in operation order (folded vs per-piece polynomial sums,
#: reciprocals, RK4 combination), i.e. ~1e-16 relative per derivative; 200 steps of a
#: closed loop whose fastest open-loop root is 4.9 1/s (docs/model.md section 12)
#: amplify that to at most 200 * 1e-16 * e^4.9 ~ 3e-12.  Measured: 2.4e-13.  1e-10 keeps
#: a 400x margin and stays 5 decades below the smallest modelling difference tested below.
TRAJ_TOL = 1e-10


def test_one_second_closed_loop_matches_ghvppc(fk):
    dx = _perturbation()
    mine, term_mine = fk.floor_trajectory(1.0, dx0=dx)
    ref, term_ref = fk.ghvppc_trajectory(1.0, dx0=dx)
    assert term_mine == term_ref == "completed"
    assert mine.shape == ref.shape == (201, 15)
    # the perturbation reaches both elevon limits, so the clip is compared too
    assert np.abs(ref[:, 12:14]).max() == pytest.approx(math.radians(20.0), rel=1e-15)
    diff = fk.compare(mine, ref)["scaled"]
    assert diff.max() <= TRAJ_TOL, dict(zip(fk.NAMES, diff, strict=True))


def test_tolerance_separates_a_different_plant(fk):
    """ghvppc's spherical Earth (transport terms V cos(gamma)/r) is far outside TRAJ_TOL."""
    dx = _perturbation()
    mine, _ = fk.floor_trajectory(1.0, dx0=dx)
    other, term = fk.ghvppc_trajectory(1.0, dx0=dx, earth="spherical")
    assert term == "completed"
    diff = fk.compare(mine, other)["scaled"]
    assert diff.max() > 1e4 * TRAJ_TOL


#: Derivative vs NumPy, relative per rate.  Both evaluate the same real-number formula;
#: the NumPy one term by term, the floor from folded coefficients.  Several high-Mach
#: polynomials are small remainders of large cancelling terms (Mach^7 ~ 1e8), and the
#: pitch moment near trim is a small difference of Cm and the x_cg transfer, so the
#: relative round-off is eps times the sums' condition number, not eps: measured worst
#: 1.7e-11 (q_dot) over 200 states.  1e-9 keeps a 60x margin; a wrong sign, factor or
#: term moves a rate by > 1e-4 relative.
DERIV_TOL = 1e-9


def test_derivative_matches_numpy_evaluation(fk):
    rng = np.random.default_rng(20261215)
    x0, _u0, _G = fk.setup()
    worst = np.zeros(12)
    for _ in range(25):
        x = x0.copy()
        x[0] = rng.uniform(1500.0, 7000.0)  # Mach about 5-23 at 25-45 km
        x[1] = rng.uniform(-0.1, 0.1)
        x[2] = rng.uniform(-math.pi, math.pi)
        x[3] = rng.uniform(25000.0, 45000.0)
        x[6] = rng.uniform(0.0, math.radians(12.0))
        x[7:9] = rng.uniform(-0.05, 0.05, 2)
        x[9:12] = rng.uniform(-0.2, 0.2, 3)
        x[12:15] = rng.uniform(-math.radians(20.0), math.radians(20.0), 3)
        ref = fk.numpy_derivative(x)
        got = fk.compiled_derivative(x)
        worst = np.maximum(worst, np.abs(got - ref) / np.abs(ref))
    assert worst.max() <= DERIV_TOL, dict(zip(fk.NAMES, worst, strict=False))


def test_us76_matches_ghvppc_atmosphere(fk):
    from ghvppc.atmosphere import atmosphere

    hs = np.linspace(-5000.0, 120000.0, 2001)
    mine = np.array([fk.us76(h) for h in hs])
    ref = atmosphere(hs)
    # same closed-form layer formulas, base pressures from the same recursion: equal to
    # a few ulp (measured: bit-identical)
    np.testing.assert_allclose(mine[:, 0], ref.density, rtol=4e-16, atol=0.0)
    np.testing.assert_allclose(mine[:, 1], ref.speed_of_sound, rtol=4e-16, atol=0.0)


#: Folded deflection Jacobian vs ghvppc's generated ``pieces_grad``: same real numbers,
#: different operation order (folded coefficients c*l*delta^(l-1) times monomials vs
#: term by term); relative round-off is eps times the cancellation of the high-Mach
#: terms, measured worst 3.2e-13 over 200 points.  1e-10 keeps a 300x margin; a wrong
#: power or factor l is an O(1) difference.
JAC_TOL = 1e-10


def test_folded_deflection_jacobian_matches_pieces_grad(fk):
    from ghvppc.aero._kernel_generated import pieces_grad
    from ghvppc.aero.database import PIECE_NAMES

    rng = np.random.default_rng(3)
    lim = math.radians(20.0)
    worst = 0.0
    for _ in range(50):
        mach = rng.uniform(4.0, 24.0)
        alpha = rng.uniform(0.0, math.radians(12.0))
        d = rng.uniform(-lim, lim, 3)
        got = fk.deflection_jacobian(mach, alpha, *d)
        val, d_alpha, d_delta = np.empty(28), np.empty(28), np.empty(28)
        deg = fk.RAD2DEG
        pieces_grad(mach, alpha * deg, d[0] * deg, d[1] * deg, d[2] * deg, val, d_alpha, d_delta)
        ref = np.array([d_delta[PIECE_NAMES.index(n)] for n in fk.JAC_PIECES])
        worst = max(worst, float(np.max(np.abs(got - ref) / np.abs(ref))))
    assert len(fk.JAC_PIECES) == 17
    assert worst <= JAC_TOL
