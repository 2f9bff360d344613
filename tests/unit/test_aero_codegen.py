"""The generated aero kernel is in sync with the database, and its gradients are right.

Gradient check: every piece is a polynomial of degree <= 7 in alpha_poly and in
its own deflection (``database.MAX_POWER``).  The 9-point central difference
(8th order) is *exact* for polynomials of degree <= 8 in exact arithmetic (its
error term is proportional to f^(9)), so for these pieces it has no truncation
error at any step ``h`` and only rounding remains:
``|err| <= sum_i |w_i| * delta_f / h`` with ``sum_i |w_i| = 2.0833`` and
``delta_f`` the evaluation error of one piece value, bounded by about
``40 eps sum|terms|`` (see tests/unit/test_aero.py).  With ``h = 0.25`` deg that
is ``2.0833 * 40 * 1.1e-16 / 0.25 = 3.7e-14`` times ``sum|terms|``; the test
allows ``1e-12 * sum|terms| / h``.  A large step keeps rounding small, which a
2-point difference could not afford (its h^2 f''' truncation error would
dominate at any h large enough to keep rounding below ~1e-8 relative).
"""

from __future__ import annotations

import numpy as np
import pytest

from ghvppc.aero import codegen, load_table
from ghvppc.aero._kernel_generated import N_TERMS, pieces, pieces_grad
from ghvppc.aero.database import MAX_POWER, PIECE_NAMES

#: 8th-order central difference weights for f'(x) at offsets -4h..4h.
W9 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
OFFS = np.arange(-4, 5)


def _eval(mach, a, de, da, dr):
    out = np.empty(28)
    pieces(mach, a, de, da, dr, out)
    return out


def _abs_sum(mach, a, de, da, dr):
    """sum |terms| of every piece (same arguments as the kernel)."""
    t = load_table()
    env = (de, da, dr)
    s = np.zeros(28)
    for i in range(28):
        sel = int(t.delta_sel[i])
        d = env[sel] if sel >= 0 else 1.0
        for k in range(int(t.offsets[i]), int(t.offsets[i + 1])):
            s[i] += abs(t.coef[k] * mach ** t.p_mach[k] * a ** t.p_alpha[k] * d ** t.p_delta[k])
    return s


def _shift(deltas, sel, dx):
    d = list(deltas)
    d[sel] += dx
    return d


def test_generated_module_is_byte_identical_to_generator_output():
    expected = codegen.generate_source(load_table()).encode("utf-8")
    committed = codegen.GENERATED_PATH.read_bytes()
    assert committed == expected, (
        "src/ghvppc/aero/_kernel_generated.py is stale: run `python -m ghvppc.aero.codegen`"
    )


def test_generated_constants():
    assert N_TERMS == load_table().n_terms == 298
    t = load_table()
    assert max(t.p_alpha.max(), t.p_delta.max(), t.p_mach.max()) <= MAX_POWER


def test_generator_is_deterministic_and_depends_on_data():
    t = load_table()
    assert codegen.generate_source(t) == codegen.generate_source(t)
    coef = t.coef.copy()
    coef[5] *= 1.0 + 2**-40
    from dataclasses import replace

    assert codegen.generate_source(replace(t, coef=coef)) != codegen.generate_source(t)


def _points(n, seed):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(4, 24, n),
        rng.uniform(0, 12, n),
        rng.uniform(-20, 20, n),
        rng.uniform(-20, 20, n),
        rng.uniform(-20, 20, n),
    )


def test_pieces_grad_values_equal_pieces():
    for m, a, de, da, dr in zip(*_points(50, 1), strict=True):
        val, dal, dde = np.empty(28), np.empty(28), np.empty(28)
        pieces_grad(m, a, de, da, dr, val, dal, dde)
        ref = _eval(m, a, de, da, dr)
        s = _abs_sum(m, a, de, da, dr)
        assert np.all(np.abs(val - ref) <= 1e-14 * s)


def test_pieces_grad_matches_exact_9_point_central_difference():
    h = 0.25  # deg (alpha_poly or deflection)
    t = load_table()
    for m, a, de, da, dr in zip(*_points(100, 2), strict=True):
        val, dal, dde = np.empty(28), np.empty(28), np.empty(28)
        pieces_grad(m, a, de, da, dr, val, dal, dde)
        # d / d alpha_poly
        fd_a = sum(w * _eval(m, a + o * h, de, da, dr) for w, o in zip(W9, OFFS, strict=True)) / h
        s_a = np.maximum(_abs_sum(m, a - 4 * h, de, da, dr), _abs_sum(m, a + 4 * h, de, da, dr))
        assert np.all(np.abs(fd_a - dal) <= 1e-12 * s_a / h), (m, a)
        # d / d own deflection
        for sel in (0, 1, 2):
            fd_d = (
                sum(
                    w * _eval(m, a, *_shift((de, da, dr), sel, o * h))
                    for w, o in zip(W9, OFFS, strict=True)
                )
                / h
            )
            s_d = np.maximum(
                _abs_sum(m, a, *_shift((de, da, dr), sel, -4 * h)),
                _abs_sum(m, a, *_shift((de, da, dr), sel, 4 * h)),
            )
            mask = t.delta_sel == sel
            assert np.all(np.abs(fd_d[mask] - dde[mask]) <= 1e-12 * s_d[mask] / h), (m, sel)
        # pieces without a deflection have a zero deflection derivative
        assert np.all(dde[t.delta_sel < 0] == 0.0)


@pytest.mark.parametrize("name", ["Cm_de", "CL_alpha", "Cn_dr"])
def test_named_piece_gradient_sign_sanity(name):
    """Elevon up (positive) gives nose-up Cm and less lift; positive rudder gives Cn < 0."""
    val, dal, dde = np.empty(28), np.empty(28), np.empty(28)
    pieces_grad(15.0, 2.0, 0.0, 0.0, 0.0, val, dal, dde)
    i = PIECE_NAMES.index(name)
    if name == "Cm_de":
        assert dde[i] > 0 and dde[PIECE_NAMES.index("CL_de")] < 0
    elif name == "CL_alpha":
        assert dal[i] > 0
    else:
        assert dde[i] < 0


def test_aero_work_layout_matches_the_generated_fold() -> None:
    """The declared work-array layout and the generated fold kernels agree on offsets."""
    from ghvppc.aero import _kernel_generated as g
    from ghvppc.aero import kernels as k

    assert k.AW_MATRIX == g.FOLD_HEAD
    assert k.N_AERO_WORK_LAYOUT == g.N_AERO_WORK == g.FOLD_HEAD + g.N_MONO * g.N_FOLD_COLUMNS


def _direct_and_folded(n: int = 300, seed: int = 7):
    """Totals at random points of the fit range: 28 pieces + assemble vs the folded kernels."""
    from numba import njit

    from ghvppc.aero import kernels as k
    from ghvppc.aero._kernel_generated import pieces_tuple

    @njit
    def both(pts, w, out):
        for i in range(pts.shape[0]):
            m, a, de, da, dr, beta, ph, qh, rh = pts[i]
            d = k.assemble_totals(pieces_tuple(m, a, de, da, dr), beta, ph, qh, rh)
            k.ensure_fold(w, de, da, dr)
            f = k.folded_totals(w, m, a, beta, ph, qh, rh)
            for j in range(6):
                out[i, 0, j] = d[j]
                out[i, 1, j] = f[j]

    rng = np.random.default_rng(seed)
    pts = np.column_stack([
        rng.uniform(4.0, 24.0, n), rng.uniform(0.0, 12.0, n),
        rng.uniform(-20.0, 20.0, n), rng.uniform(-20.0, 20.0, n), rng.uniform(-20.0, 20.0, n),
        rng.uniform(-0.1, 0.1, n), rng.uniform(-0.01, 0.01, n), rng.uniform(-0.01, 0.01, n),
        rng.uniform(-0.01, 0.01, n),
    ])  # fmt: skip
    out = np.empty((n, 2, 6))
    both(pts, np.full(k.N_AERO_WORK, np.nan), out)
    return pts, out


def test_folded_totals_equal_the_28_pieces():
    """Folding the deflection pieces is exact algebra: both evaluations agree to round-off.

    Tolerance: each total is a sum of at most ~120 terms of size <= max|term|; two
    evaluation orders of such a sum differ by at most ~2 x 120 x eps x max|term|.  The
    largest term magnitude is bounded by |total| + the cancelling parts; 1e-12 absolute
    (coefficients are O(1e-1), totals O(1e-2..1)) is ~5000 eps and still fails any
    real error (a wrong or missing term changes a total by >= 1e-9 over the range).
    """
    _pts, out = _direct_and_folded()
    np.testing.assert_allclose(out[:, 1], out[:, 0], rtol=0, atol=1e-12)


def test_fold_cache_is_not_state():
    """Reusing a work array across deflections gives the same bits as a fresh array."""
    from numba import njit

    from ghvppc.aero import kernels as k

    @njit
    def totals(w, de):
        k.ensure_fold(w, de, -de, 0.5 * de)
        return k.folded_totals(w, 10.0, 5.0, 0.02, 0.001, 0.002, 0.003)

    w = np.full(k.N_AERO_WORK, np.nan)
    seq = [totals(w, d) for d in (1.0, -3.0, 1.0, 7.5, 7.5)]
    fresh = [totals(np.full(k.N_AERO_WORK, np.nan), d) for d in (1.0, -3.0, 1.0, 7.5, 7.5)]
    assert seq == fresh


def test_short_work_array_is_refused():
    from numba import njit

    from ghvppc.aero import kernels as k

    @njit
    def go(w):
        k.ensure_fold(w, 0.0, 0.0, 0.0)

    with pytest.raises(ValueError, match="too short"):
        go(np.zeros(28))
