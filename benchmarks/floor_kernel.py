"""The reference floor: a separately written kernel of exactly ghvppc's plant (issue #9).

Usage::

    python benchmarks/floor_kernel.py              # run, derivative, compile, prange figures
    python benchmarks/floor_kernel.py --quick      # run time only (wall and CPU)
    python benchmarks/floor_kernel.py --validate   # trajectory vs ghvppc, derivative vs NumPy
    python benchmarks/floor_kernel.py --techniques # each technique switched off, one process
    python benchmarks/floor_kernel.py --roundoff   # folded vs 28 pieces vs exact sums
    python benchmarks/floor_kernel.py --aero       # aero stages vs ghvppc's kernels
    python benchmarks/floor_kernel.py --source     # the generated polynomial/fold code
    perf record python benchmarks/floor_kernel.py --perf 400   # perf map names the JIT code

and, from another benchmark (same process, so ratios are fair)::

    from floor_kernel import floor_run_seconds
    floor_s = floor_run_seconds(repeat=7)

This rebuilds the kernel that ``../shared/notes/speed-limit.md`` describes (8.3-8.9 ms
per 100 s run on this VM).  It imports nothing from ghvppc for the physics: the
12 rigid-body equations (flat, non-rotating Earth, inverse-square gravity; the
derivation is ``docs/model.md``), a US76 atmosphere of its own, and the 28
polynomial pieces read here from the packaged JSON (``faithful`` variant: alpha
and deflections in degrees inside the polynomials).  RK4 at 0.005 s for 100 s,
ideal actuators (deflection moved toward the +-20 deg command by at most
10 rad/s x dt once per step, then held over the step), and a fixed
pitch/lateral state feedback ``u = u0 + G z``, ``z = (alpha - alpha0, beta, mu,
p, q, r)``, with the trim and the LQR gains of ``benchmarks/bench_plant.py`` (the
one input taken from ghvppc, so that the trajectories can be compared).
numba, no ``fastmath``; the state is checked for NaN/inf and divergence every
step.

What makes it fast (each switchable, see :data:`OPTIONS` and ``docs/speed.md``):

* **folding**: the control is held over the RK step, so the 17 deflection pieces
  are folded once per step into the coefficients of polynomials in (Mach, alpha):
  ``W[m, col] = W0[m, col] + sum_t c_t delta_t^l_t`` for every (Mach, alpha)
  monomial ``m`` of a deflection piece (exact algebra; the round-off class is
  unchanged, ``--roundoff``);
* **one matrix-vector product**: the 22 shared monomials (Mach^1..7, alpha^1..7
  by chained products, 7 mixed ones, and 1) times a zero-padded 22 x 16 matrix
  with one accumulator per column, summed in monomial order (no reassociation:
  LLVM's SLP vectoriser, switched on for these functions only, turns the 16
  columns into four AVX2 lanes);
* **no array traffic in the hot path**: states and stage derivatives are tuples;
  the matrix reaches the compiled helpers as a bare pointer (no reference count);
* **algebra done once**: 1/V, 1/(m V), 1/cos(beta) once per derivative, tan as
  sin/cos, reciprocals of the constants; RK4 as a running stage sum (fewer values
  live across the derivative calls).

The polynomial, fold and derivative functions are generated as Python source from
the packaged JSON and compiled with ``exec`` + ``njit`` (``--source`` prints them);
nothing else is ever executed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import types as pytypes
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from types import SimpleNamespace
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin otherwise

import numpy as np  # noqa: E402
from numba import njit, prange, types  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

# --------------------------------------------------------------------------------------
# The vehicle and the run (SI).  Vehicle data from the JSON's "vehicle" block.
# --------------------------------------------------------------------------------------
RAD2DEG = 180.0 / math.pi
DT = 0.005
T_FINAL = 100.0
N_STEPS = 20_000
LIMIT = math.radians(20.0)  # amplitude limit, rad
RATE = 10.0  # rate limit, rad/s
MAX_ALPHA = math.radians(60.0)  # divergence limits (those of ghvppc.simulate.loop)
MAX_BETA = math.radians(30.0)
GM = 3.986004418e14  # m^3/s^2
R_E = 6_371_000.0  # m, radius of the inverse-square gravity


def _database() -> dict:
    text = resources.files("ghvppc").joinpath("data/winged_cone_aero.json").read_text("utf-8")
    return json.loads(text)


_DB = _database()
_VEH = _DB["vehicle"]
MASS = float(_VEH["mass_empty"]["project_value"])
JX = float(_VEH["inertia_empty"]["project_value"]["Jx"])
JY = float(_VEH["inertia_empty"]["project_value"]["Jy"])
JZ = float(_VEH["inertia_empty"]["project_value"]["Jz"])
S_REF = float(_VEH["S_ref"]["project_value"])
B_SPAN = float(_VEH["b_span"]["project_value"])
C_MAC = float(_VEH["c_mac"]["project_value"])
X_CG = float(_VEH["x_cg"]["project_value"])

INV_M = 1.0 / MASS
INV_JX = 1.0 / JX
INV_JY = 1.0 / JY
INV_JZ = 1.0 / JZ
JYZ = JY - JZ
JZX = JZ - JX
JXY = JX - JY
HALF_B = 0.5 * B_SPAN
HALF_C = 0.5 * C_MAC
SB = S_REF * B_SPAN
SC = S_REF * C_MAC

# --------------------------------------------------------------------------------------
# U.S. Standard Atmosphere 1976, seven layers + isothermal continuation above 86 km.
# --------------------------------------------------------------------------------------
_RSTAR = 8.31432
_M0 = 0.0289644
_G0 = 9.80665
_R0 = 6_356_766.0
_R_AIR = _RSTAR / _M0
_GAMMA_R = 1.4 * _R_AIR
_INV_R_AIR = 1.0 / _R_AIR
_G0R = _G0 / _R_AIR
#: layer bases (geopotential m'), the last one the 86 km top, and gradients (K/m')
_LAYER_H = [0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0,
            _R0 * 86000.0 / (_R0 + 86000.0)]  # fmt: skip
_LAYER_L = [-0.0065, 0.0, 0.0010, 0.0028, 0.0, -0.0028, -0.0020, 0.0]


def _layers() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Base temperature, pressure and pressure exponent per layer (recursion in double)."""
    tb = [288.15]
    pb = [101325.0]
    ex = []
    for i in range(8):
        lapse = _LAYER_L[i]
        ex.append(_G0R / lapse if lapse != 0.0 else _G0R / tb[i])
        if i == 7:
            break
        dh = _LAYER_H[i + 1] - _LAYER_H[i]
        t_top = tb[i] + lapse * dh
        ratio = math.exp(-ex[i] * dh) if lapse == 0.0 else (tb[i] / t_top) ** ex[i]
        tb.append(t_top)
        pb.append(pb[i] * ratio)
    return (np.array(_LAYER_H), np.array(_LAYER_L), np.array(tb), np.array(pb), np.array(ex))


_HB, _LB, _TB, _PB, _EX = _layers()


@njit
def us76(h):
    """Density and speed of sound at geometric altitude ``h`` (m)."""
    hp = _R0 * (h / (_R0 + h))
    i = 7
    while i > 0 and hp < _HB[i]:
        i -= 1
    lapse = _LB[i]
    tb = _TB[i]
    dh = hp - _HB[i]
    t = tb + lapse * dh
    if lapse == 0.0:
        p = _PB[i] * math.exp(-_EX[i] * dh)
    else:
        p = _PB[i] * (tb / t) ** _EX[i]
    return p / (_R_AIR * t), math.sqrt(_GAMMA_R * t)


# --------------------------------------------------------------------------------------
# The aero database, read from the JSON and laid out as a 22 x 16 coefficient matrix.
# --------------------------------------------------------------------------------------
#: the 22 (Mach power, alpha power) monomials, in summation order
MONOMIALS: tuple[tuple[int, int], ...] = (
    ((0, 0),)
    + tuple((i, 0) for i in range(1, 8))
    + tuple((0, j) for j in range(1, 8))
    + ((1, 1), (2, 2), (2, 4), (3, 3), (4, 2), (4, 4), (5, 5))
)
N_MONO = len(MONOMIALS)
N_COL = 16  # 14 used, zero-padded to four AVX2 vectors
#: matrix columns (output of the polynomial stage); "0" = everything not multiplied
COLUMNS = ("CL", "CD", "CY0", "CY_beta", "Cl0", "Cl_beta", "Cl_p", "Cl_r",
           "Cm0", "Cm_q", "Cn0", "Cn_beta", "Cn_p", "Cn_r")  # fmt: skip
#: piece -> column it adds into
PIECE_COLUMN = {
    "CL_alpha": "CL", "CL_de": "CL", "CL_da": "CL",
    "CD_alpha": "CD", "CD_de": "CD", "CD_da": "CD", "CD_dr": "CD",
    "CY_beta": "CY_beta", "CY_de": "CY0", "CY_da": "CY0", "CY_dr": "CY0",
    "Cl_beta": "Cl_beta", "Cl_de": "Cl0", "Cl_da": "Cl0", "Cl_dr": "Cl0",
    "Cl_p": "Cl_p", "Cl_r": "Cl_r",
    "Cm_alpha": "Cm0", "Cm_de": "Cm0", "Cm_da": "Cm0", "Cm_dr": "Cm0", "Cm_q": "Cm_q",
    "Cn_beta": "Cn_beta", "Cn_de": "Cn0", "Cn_da": "Cn0", "Cn_dr": "Cn0",
    "Cn_p": "Cn_p", "Cn_r": "Cn_r",
}  # fmt: skip
_DELTA = {"delta_e": 0, "delta_a": 1, "delta_r": 2}


def _tables() -> tuple[np.ndarray, dict[int, list[tuple[int, int, float]]], list[tuple]]:
    """The aero database as the kernel uses it, straight from the JSON.

    Returns ``W0`` (22 x 16 flat: the pieces without a deflection, each coefficient at
    its monomial's row and its column), the deflection terms grouped by the flat
    matrix entry they fold into (``{index: [(deflection 0 e/1 a/2 r, power, c), ...]}``,
    JSON order), and the 28 pieces as ``(name, column, deflection or -1, [(i, j, l,
    c), ...])`` for the unfolded variant.
    """
    coefs = _DB["coefficients"]
    if sorted(coefs) != sorted(PIECE_COLUMN):
        raise ValueError("unexpected pieces in the aero database")
    mono = {m: k for k, m in enumerate(MONOMIALS)}
    w0 = np.zeros(N_MONO * N_COL)
    folds: dict[int, list[tuple[int, int, float]]] = {}
    pieces = []
    for name, piece in coefs.items():
        col = COLUMNS.index(PIECE_COLUMN[name])
        dvars = [v for v in piece["variables"] if v in _DELTA]
        sel = _DELTA[dvars[0]] if dvars else -1
        terms = []
        for term in piece["terms"]:
            p = term["powers"]
            if set(p) - {"Ma", "alpha", *dvars}:
                raise ValueError(f"{name}: unexpected variable in {p}")
            i, j = p.get("Ma", 0), p.get("alpha", 0)
            ell = p.get(dvars[0], 0) if dvars else 0
            c = float(term["c"])
            terms.append((i, j, ell, c))
            k = mono[(i, j)] * N_COL + col
            if dvars:
                folds.setdefault(k, []).append((sel, ell, c))
            else:
                if w0[k] != 0.0:
                    raise ValueError(f"{name}: two constant terms share a matrix entry")
                w0[k] = c
        pieces.append((name, col, sel, terms))
    return w0, folds, pieces


W0, FOLDS, PIECES = _tables()
_MONO_NAMES = ("1.0", "m1", "m2", "m3", "m4", "m5", "m6", "m7", "a1", "a2", "a3", "a4", "a5",
               "a6", "a7", "m1a1", "m2a2", "m2a4", "m3a3", "m4a2", "m4a4", "m5a5")  # fmt: skip
_POWERS = """\
    m2 = m1 * m1
    m3 = m2 * m1
    m4 = m2 * m2
    m5 = m4 * m1
    m6 = m3 * m3
    m7 = m4 * m3
    a2 = a1 * a1
    a3 = a2 * a1
    a4 = a2 * a2
    a5 = a4 * a1
    a6 = a3 * a3
    a7 = a4 * a3
"""
_MIXED = """\
    m1a1 = m1 * a1
    m2a2 = m2 * a2
    m2a4 = m2 * a4
    m3a3 = m3 * a3
    m4a2 = m4 * a2
    m4a4 = m4 * a4
    m5a5 = m5 * a5
"""
_DNAME = ("e", "a", "r")


def _powers_of(prefix: str, src: str) -> str:
    """Chained powers ``prefix1 .. prefix7`` of ``src`` (the same products as m and a)."""
    p = prefix
    return (f"    {p}1 = {src}\n    {p}2 = {p}1 * {p}1\n    {p}3 = {p}2 * {p}1\n"
            f"    {p}4 = {p}2 * {p}2\n    {p}5 = {p}4 * {p}1\n    {p}6 = {p}3 * {p}3\n"
            f"    {p}7 = {p}4 * {p}3\n")  # fmt: skip


def _dpow(sel: int, ell: int, prefix: tuple[str, ...] = _DNAME) -> str:
    return f"{prefix[sel]}{ell}"


def fold_source() -> str:
    """Source of ``fold(w, de, da, dr)``: the deflection-dependent matrix entries.

    ``w[k] = W0[k] + sum_t c_t delta_t^l_t`` for each entry ``k`` that a deflection
    piece reaches (48 of the 352), terms in the database's order; the other entries
    keep ``W0`` (written once per run by ``init_matrix``).
    """
    out = ["def fold(w, de, da, dr):"]
    for d, arg in zip(_DNAME, ("de", "da", "dr"), strict=True):
        out.append(_powers_of(d, f"{arg} * RAD2DEG").rstrip("\n"))
    for k, terms in sorted(FOLDS.items()):
        parts = [repr(float(W0[k]))]
        for sel, ell, c in terms:
            parts.append(repr(c) if ell == 0 else f"{c!r} * {_dpow(sel, ell)}")
        out.append(f"    w[{k}] = " + " + ".join(parts))
    return "\n".join(out) + "\n"


def poly_source(sparse: bool = False) -> str:
    """Source of ``poly(w, m1, a1, de, da, dr)``: the 14 column sums of ``W`` x monomials.

    One accumulator per column (16, zero-padded), monomials in :data:`MONOMIALS`
    order; with ``sparse`` only the entries a piece can reach are summed (same
    order, no zero padding).  The deflections are unused (the matrix is folded).
    """
    out = ["def poly(w, m1, a1, de, da, dr):", _POWERS + _MIXED.rstrip("\n")]
    reach = set(FOLDS) | {k for k in range(N_MONO * N_COL) if W0[k] != 0.0}
    for j in range(N_COL):
        if not sparse or any(k * N_COL + j in reach for k in range(N_MONO)):
            out.append(f"    s{j} = 0.0")
    for k, name in enumerate(_MONO_NAMES):
        for j in range(N_COL):
            idx = k * N_COL + j
            if sparse and idx not in reach:
                continue
            out.append(f"    s{j} = s{j} + w[{idx}] * {name}")
    out.append("    return (" + ", ".join(f"s{j}" for j in range(len(COLUMNS))) + ")")
    return "\n".join(out) + "\n"


#: the 17 deflection pieces, in the database's order: the columns of the Jacobian matrix
JAC_PIECES: tuple[str, ...] = tuple(name for name, _col, sel, _t in PIECES if sel >= 0)
N_JCOL = 20  # 17 used, zero-padded to five AVX2 vectors


def jacobian_fold_source() -> str:
    """Source of ``fold_jac(j, de, da, dr)``: d(piece)/d(own deflection, per deg), folded.

    ``J[m, p] = sum_t c_t l_t delta^(l_t - 1)`` over the terms of deflection piece ``p``
    with monomial ``m`` (22 x 20 flat; only the entries a term reaches are written, the
    buffer starts as zeros).  With the deflections held
    over the step this is, once per step, the exact deflection Jacobian of every piece
    as polynomials in (Mach, alpha): the ``g_f`` of the affine controller model.
    """
    mono = {m: k for k, m in enumerate(MONOMIALS)}
    out = ["def fold_jac(j, de, da, dr):"]
    for d, arg in zip(_DNAME, ("de", "da", "dr"), strict=True):
        out.append(_powers_of(d, f"{arg} * RAD2DEG").rstrip("\n"))
    entries: dict[int, list[str]] = {}
    for p, name in enumerate(JAC_PIECES):
        _n, _col, sel, terms = PIECES[[q[0] for q in PIECES].index(name)]
        for i, jj, ell, c in terms:
            if ell == 0:
                continue
            k = mono[(i, jj)] * N_JCOL + p
            coef = c * ell  # exact for ell <= 7 (a small integer times a double: one rounding)
            entries.setdefault(k, []).append(repr(coef) if ell == 1 else
                                             f"{coef!r} * {_dpow(sel, ell - 1)}")  # fmt: skip
    for k, parts in sorted(entries.items()):
        out.append(f"    j[{k}] = " + " + ".join(parts))
    return "\n".join(out) + "\n"


def jacobian_poly_source() -> str:
    """Source of ``poly_jac(j, m1, a1)``: the 17 piece derivatives, one 22 x 20 product."""
    out = ["def poly_jac(j, m1, a1):", _POWERS + _MIXED.rstrip("\n")]
    for c in range(N_JCOL):
        out.append(f"    s{c} = 0.0")
    for k, name in enumerate(_MONO_NAMES):
        for c in range(N_JCOL):
            out.append(f"    s{c} = s{c} + j[{k * N_JCOL + c}] * {name}")
    out.append("    return (" + ", ".join(f"s{c}" for c in range(len(JAC_PIECES))) + ")")
    return "\n".join(out) + "\n"


def pieces_source() -> str:
    """Source of the unfolded ``poly``: all 28 pieces, 298 terms, every derivative.

    Each term is ``c * Mach^i * alpha^j * delta^l`` (left to right), each piece the
    sum of its terms in the database's order, each column the sum of its pieces.
    """
    out = ["def poly(w, m1, a1, de, da, dr):", _POWERS.rstrip("\n")]
    pre = ("xe", "xa", "xr")
    for d, arg in zip(pre, ("de", "da", "dr"), strict=True):
        out.append(_powers_of(d, f"{arg} * RAD2DEG").rstrip("\n"))
    cols: dict[int, list[str]] = {}
    for name, col, sel, terms in PIECES:
        parts = []
        for i, j, ell, c in terms:
            f = [repr(c)]
            if i:
                f.append(f"m{i}")
            if j:
                f.append(f"a{j}")
            if ell:
                f.append(_dpow(sel, ell, pre))
            parts.append(" * ".join(f))
        out.append(f"    {name} = " + " + ".join(parts))
        cols.setdefault(col, []).append(name)
    for col, names in sorted(cols.items()):
        out.append(f"    s{col} = " + " + ".join(names))
    out.append("    return (" + ", ".join(f"s{j}" for j in range(len(COLUMNS))) + ")")
    return "\n".join(out) + "\n"


def derivative_source(hoist: bool = True) -> str:
    """Source of ``derivative(x, w, de, da, dr)``: the 12 rigid-body rates (a tuple).

    ``hoist`` computes 1/V, 1/(m V), 1/cos(beta) once and multiplies by the
    reciprocals of the constants; without it every quotient is divided where it
    appears and tan(beta) is ``math.tan``.
    """
    if hoist:
        body = """\
    inv_v = 1.0 / v
    c = poly(w, v / a, alpha * RAD2DEG, de, da, dr)
    half_inv_v = 0.5 * inv_v
    ph = p * B_SPAN * half_inv_v
    qh = q * C_MAC * half_inv_v
    rh = r * B_SPAN * half_inv_v
    DERIV_COMMON
    inv_mv = INV_M * inv_v
    inv_cb = 1.0 / cb
    g_v = g * inv_v
    qw = lift * inv_mv - g_v * cg * cmu
    rw = c_w * inv_mv + g_v * cg * smu
    chi_dot = (lift * smu + c_w * cmu) * inv_mv / cg
    pr = p * ca + r * sa
    vcg = v * cg
    return (
        -d_w * INV_M - g * sg,
        (lift * cmu - c_w * smu) * inv_mv - g_v * cg,
        chi_dot,
        v * sg,
        vcg * math.cos(chi),
        vcg * math.sin(chi),
        q - (pr * sb + qw) * inv_cb,
        p * sa - r * ca + rw,
        (pr + qw * sb) * inv_cb + chi_dot * sg,
        (JYZ * q * r + l_roll) * INV_JX,
        (JZX * p * r + m_pitch) * INV_JY,
        (JXY * p * q + n_yaw) * INV_JZ,
    )
"""
    else:
        body = """\
    c = poly(w, v / a, alpha * RAD2DEG, de, da, dr)
    ph = p * B_SPAN / (2.0 * v)
    qh = q * C_MAC / (2.0 * v)
    rh = r * B_SPAN / (2.0 * v)
    DERIV_COMMON
    qw = (lift - MASS * g * cg * cmu) / (MASS * v)
    rw = (c_w + MASS * g * cg * smu) / (MASS * v)
    chi_dot = (lift * smu + c_w * cmu) / (MASS * v * cg)
    pr = p * ca + r * sa
    tb = math.tan(beta)
    return (
        -d_w / MASS - g * sg,
        (lift * cmu - c_w * smu) / (MASS * v) - g * cg / v,
        chi_dot,
        v * sg,
        v * cg * math.cos(chi),
        v * cg * math.sin(chi),
        q - pr * tb - qw / cb,
        p * sa - r * ca + rw,
        pr / cb + qw * tb + chi_dot * sg,
        ((JY - JZ) * q * r + l_roll) / JX,
        ((JZ - JX) * p * r + m_pitch) / JY,
        ((JX - JY) * p * q + n_yaw) / JZ,
    )
"""
    common = """\
    cl_ = c[0]
    cd = c[1]
    cy = c[2] + c[3] * beta
    cll = c[4] + c[5] * beta + c[6] * ph + c[7] * rh
    cm = c[8] + c[9] * qh
    cn = c[10] + c[11] * beta + c[12] * ph + c[13] * rh
    qs = 0.5 * rho * v * v * S_REF
    lift = qs * cl_
    drag = qs * cd
    side = qs * cy
    sa = math.sin(alpha)
    ca = math.cos(alpha)
    sb = math.sin(beta)
    cb = math.cos(beta)
    smu = math.sin(mu)
    cmu = math.cos(mu)
    sg = math.sin(gam)
    cg = math.cos(gam)
    l_roll = qs * B_SPAN * cll
    m_pitch = qs * C_MAC * cm + X_CG * (drag * sa + lift * ca)
    n_yaw = qs * B_SPAN * cn + X_CG * side
    d_w = drag * cb - side * sb
    c_w = drag * sb + side * cb
    rad = R_E + h
    g = GM / (rad * rad)"""
    head = """\
def derivative(x, w, de, da, dr):
    v, gam, chi, h, _xn, _ye, alpha, beta, mu, p, q, r = x
    rho, a = us76(h)
"""
    return head + body.replace("    DERIV_COMMON", common)


@intrinsic
def _address(typingctx, arr):
    """The data pointer of a C-contiguous float64 array, as a ``float64*``.

    A pointer has no reference count: handing it to a compiled helper costs no
    atomic incref/decref (an array argument costs one pair per call).  The caller
    must keep the array alive while the pointer is used.
    """
    if not (isinstance(arr, types.Array) and arr.dtype == types.float64 and arr.layout == "C"):
        return None
    sig = types.CPointer(types.float64)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


@njit(inline="always")
def _same(arr):
    return arr


@contextmanager
def _slp_vectorize(on: bool) -> Iterator[None]:
    """Compile with LLVM's SLP vectoriser on (numba's default is off) for this block only.

    numba reads ``config.SLP_VECTORIZE`` when it optimises a library, so only the
    functions compiled inside the block are affected; nothing else in the process.
    """
    from numba.core import config

    old = config.SLP_VECTORIZE
    config.SLP_VECTORIZE = int(on)
    try:
        yield
    finally:
        config.SLP_VECTORIZE = old


@njit(inline="always")
def _clip(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@njit(inline="always")
def _axpy(x, a, k):
    return (x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3],
            x[4] + a * k[4], x[5] + a * k[5], x[6] + a * k[6], x[7] + a * k[7],
            x[8] + a * k[8], x[9] + a * k[9], x[10] + a * k[10], x[11] + a * k[11])  # fmt: skip


@njit(inline="always")
def _add(x, k):
    return (x[0] + k[0], x[1] + k[1], x[2] + k[2], x[3] + k[3], x[4] + k[4],
            x[5] + k[5], x[6] + k[6], x[7] + k[7], x[8] + k[8], x[9] + k[9],
            x[10] + k[10], x[11] + k[11])  # fmt: skip


TERMINATION = ("completed", "nonfinite_state", "diverged")

# Placeholders: :func:`build` compiles a copy of ``_run``/``_run_many`` whose globals bind
# these names to the variant's own compiled helpers.
_handle: Any = None
_fold: Any = None
_derivative: Any = None
_run_one: Any = None


def _run(x0, u0, G, alpha_cmd, n_steps, out):  # pragma: no cover - compiled per variant by build()
    """``n_steps`` RK4 steps from ``x0`` (15: 12 rigid-body states + 3 deflections).

    ``u0`` (3,) trim deflections and ``G`` (3, 6) gains of ``u = u0 + G z``, ``z =
    (alpha - alpha_cmd, beta, mu, p, q, r)``; ``out`` (n_steps + 1, 15) receives the
    state at every step.  Returns ``(last row written,
    termination code)`` (0 completed, 1 non-finite state, 2 diverged: |alpha| > 60
    deg, |beta| > 30 deg, a body rate > 5 rad/s, V < 500 m/s, h outside 0-86 km).
    """
    W = np.empty(N_MONO * N_COL)
    for k in range(N_MONO * N_COL):
        W[k] = W0[k]
    w = _handle(W)
    x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5],
         x0[6], x0[7], x0[8], x0[9], x0[10], x0[11])  # fmt: skip
    de, da, dr = x0[12], x0[13], x0[14]
    g00, g01, g02, g03, g04, g05 = G[0, 0], G[0, 1], G[0, 2], G[0, 3], G[0, 4], G[0, 5]
    g10, g11, g12, g13, g14, g15 = G[1, 0], G[1, 1], G[1, 2], G[1, 3], G[1, 4], G[1, 5]
    g20, g21, g22, g23, g24, g25 = G[2, 0], G[2, 1], G[2, 2], G[2, 3], G[2, 4], G[2, 5]
    u00, u01, u02 = u0[0], u0[1], u0[2]
    half = 0.5 * DT
    h6 = DT / 6.0
    step_max = RATE * DT
    code = 0
    done = 0
    for k in range(n_steps + 1):
        # controller (fixed state feedback), then the ideal actuator, held over the step
        z0 = x[6] - alpha_cmd
        z1, z2, z3, z4, z5 = x[7], x[8], x[9], x[10], x[11]
        ue = u00 + g00 * z0 + g01 * z1 + g02 * z2 + g03 * z3 + g04 * z4 + g05 * z5
        ua = u01 + g10 * z0 + g11 * z1 + g12 * z2 + g13 * z3 + g14 * z4 + g15 * z5
        ur = u02 + g20 * z0 + g21 * z1 + g22 * z2 + g23 * z3 + g24 * z4 + g25 * z5
        de = _clip(de + _clip(_clip(ue, -LIMIT, LIMIT) - de, -step_max, step_max), -LIMIT, LIMIT)
        da = _clip(da + _clip(_clip(ua, -LIMIT, LIMIT) - da, -step_max, step_max), -LIMIT, LIMIT)
        dr = _clip(dr + _clip(_clip(ur, -LIMIT, LIMIT) - dr, -step_max, step_max), -LIMIT, LIMIT)
        for j in range(12):
            out[k, j] = x[j]
        out[k, 12] = de
        out[k, 13] = da
        out[k, 14] = dr
        done = k
        if k == n_steps:
            break
        _fold(w, de, da, dr)
        # RK4 with a running sum k1 + 2 k2 + 2 k3 + k4: only x, the sum and the last
        # stage are live across a call (keeping k1..k4 costs 8 % in spills)
        kk = _derivative(x, w, de, da, dr)
        acc = kk
        kk = _derivative(_axpy(x, half, kk), w, de, da, dr)
        acc = _axpy(acc, 2.0, kk)
        kk = _derivative(_axpy(x, half, kk), w, de, da, dr)
        acc = _axpy(acc, 2.0, kk)
        kk = _derivative(_axpy(x, DT, kk), w, de, da, dr)
        acc = _add(acc, kk)
        x = _axpy(x, h6, acc)
        finite = True
        for j in range(12):
            if not math.isfinite(x[j]):
                finite = False
        if not finite:
            code = 1
        elif (abs(x[6]) > MAX_ALPHA or abs(x[7]) > MAX_BETA or abs(x[9]) > 5.0
              or abs(x[10]) > 5.0 or abs(x[11]) > 5.0 or x[0] < 500.0 or x[3] < 0.0
              or x[3] > 86000.0):  # fmt: skip
            code = 2
        if code != 0:
            for j in range(12):
                out[k + 1, j] = x[j]
            out[k + 1, 12] = de
            out[k + 1, 13] = da
            out[k + 1, 14] = dr
            done = k + 1
            break
    W[0] = W[0]  # keeps W alive until here (``w`` may be a bare pointer into it)
    return done, code


def _run_many(x0s, u0, G, alpha_cmd, n_steps, final):  # pragma: no cover - compiled by build()
    """``run`` for each row of ``x0s`` (prange over runs); final states to ``final``."""
    n = x0s.shape[0]
    for i in prange(n):
        out = np.empty((n_steps + 1, 15))
        done, _code = _run_one(x0s[i], u0, G, alpha_cmd, n_steps, out)
        for j in range(15):
            final[i, j] = out[done, j]


@njit
def _no_fold(w, de, da, dr):
    pass


def _compile(src: str, name: str, scope: dict, **jit) -> object:
    code = compile(src, f"<floor_kernel {name}>", "exec")
    ns: dict = {}
    exec(code, scope, ns)  # generated from the packaged JSON above, never from user input
    fn = njit(**jit)(ns[name])
    scope[name] = fn
    return fn


def _rebind(fn, scope: dict, name: str, **jit) -> object:
    f = pytypes.FunctionType(fn.__code__, scope, name)
    f.__doc__ = fn.__doc__
    out = njit(**jit)(f)
    scope[name] = out
    return out


#: the switches of :func:`build` and the floor's setting of each
OPTIONS = {"fold": True, "matvec": True, "slp": True, "pointer": True, "hoist": True,
           "fastmath": False, "inline": False}  # fmt: skip


def build(**options: bool) -> SimpleNamespace:
    """Compile one variant of the kernel; keyword switches as in :data:`OPTIONS`.

    * ``fold``: fold the deflection pieces once per step (else all 28 pieces per
      derivative);
    * ``matvec``: the zero-padded 22 x 16 product (else only the 170 reachable
      entries, summed in the same order);
    * ``slp``: LLVM's SLP vectoriser for these functions (turns the 16 column
      accumulators into AVX2 vectors);
    * ``pointer``: the matrix reaches the helpers as a bare pointer (else as a numpy
      array: one reference-count pair per call);
    * ``hoist``: 1/V, 1/(m V), 1/cos(beta) and the constants' reciprocals once;
    * ``fastmath`` (off in the floor): ``fastmath=True`` on every function (NaN/inf
      checks are then no longer guaranteed);
    * ``inline`` (off in the floor): numba-level ``inline="always"`` for the
      atmosphere, polynomial, fold and derivative (one big function).

    Returns a namespace with ``run``, ``run_many``, ``derivative``, ``fold``, ``poly``
    and the generated ``sources``.  Compiles eagerly (about 2 s).
    """
    unknown = set(options) - set(OPTIONS)
    if unknown:
        raise TypeError(f"unknown options {sorted(unknown)}; known: {sorted(OPTIONS)}")
    opt = {**OPTIONS, **options}
    scope = dict(globals())
    scope["_handle"] = _address if opt["pointer"] else _same
    if opt["fold"]:
        psrc = poly_source(sparse=not opt["matvec"])
        fsrc = fold_source()
    else:
        psrc = pieces_source()
        fsrc = ""
    dsrc = derivative_source(hoist=opt["hoist"])
    jit: dict[str, Any] = {"fastmath": True} if opt["fastmath"] else {}
    helper = {**jit, "inline": "always"} if opt["inline"] else jit
    with _slp_vectorize(opt["slp"]):
        if jit or helper:
            _rebind(us76.py_func, scope, "us76", **helper)
        poly = _compile(psrc, "poly", scope, **helper)
        fold = _compile(fsrc, "fold", scope, **helper) if fsrc else _no_fold
        scope["_fold"] = fold
        deriv = _compile(dsrc, "derivative", scope, **helper)
        scope["_derivative"] = deriv
        run = _rebind(_run, scope, "run", **jit)
        scope["_run_one"] = run
        out = np.zeros((2, 15))
        x0 = np.zeros(15)
        x0[0], x0[3] = 4590.0, 33000.0
        run(x0, np.zeros(3), np.zeros((3, 6)), 0.0, 1, out)
    ns = SimpleNamespace(run=run, derivative=deriv, fold=fold, poly=poly, options=opt,
                         sources={"poly": psrc, "fold": fsrc, "derivative": dsrc})  # fmt: skip
    scope["_fastmath"] = opt["fastmath"]
    ns.run_many = _lazy_many(scope, opt["slp"])
    return ns


def _lazy_many(scope: dict, slp: bool):
    holder: dict = {}

    def run_many(x0s, u0, G, alpha_cmd, n_steps, final):
        if "f" not in holder:
            with _slp_vectorize(slp):
                holder["f"] = _rebind(_run_many, scope, "run_many", parallel=True,
                                      fastmath=bool(scope["_fastmath"]))  # fmt: skip
                holder["f"](x0s[:1], u0, G, alpha_cmd, 1, final[:1])
        return holder["f"](x0s, u0, G, alpha_cmd, n_steps, final)

    return run_many


_JAC: dict[str, Any] = {}


def deflection_jacobian(mach: float, alpha: float, de: float, da: float, dr: float
                        ) -> np.ndarray:  # fmt: skip
    """d(piece)/d(own deflection) per degree of the 17 deflection pieces (:data:`JAC_PIECES`).

    Folded once (``fold_jac``) and evaluated by one 22 x 20 product (``poly_jac``), as a
    controller would at each sample; alpha and the deflections in rad.
    """
    if not _JAC:
        scope = dict(globals())
        with _slp_vectorize(True):
            fj = _compile(jacobian_fold_source(), "fold_jac", scope)
            pj = _compile(jacobian_poly_source(), "poly_jac", scope)

            @njit
            def jac(jbuf, m1, a1, de, da, dr):
                fj(jbuf, de, da, dr)
                return pj(jbuf, m1, a1)

            jac(np.zeros(N_MONO * N_JCOL), 10.0, 1.0, 0.0, 0.0, 0.0)
        _JAC["f"] = jac
        _JAC["buf"] = np.zeros(N_MONO * N_JCOL)
    vals = _JAC["f"](_JAC["buf"], mach, alpha * RAD2DEG, de, da, dr)
    return np.array(vals)


def floor_jacobian_seconds(n_calls: int = 200_000) -> float:
    """Seconds per fold_jac + poly_jac (one controller sample's deflection Jacobian)."""
    deflection_jacobian(15.0, 0.02, 0.0, 0.0, 0.0)
    jac = _JAC["f"]

    @njit
    def many(n, buf):
        s = 0.0
        m = 15.0
        for _ in range(n):
            v = jac(buf, m, 1.0, -0.14, -0.14, 0.0)
            s += v[0]
            m += 1e-30 * v[3]
        return s

    buf = np.zeros(N_MONO * N_JCOL)
    with _slp_vectorize(True):
        many(10, buf)
    return _best(lambda: many(n_calls, buf), 3, time.thread_time) / n_calls


_FLOOR: SimpleNamespace | None = None


def floor() -> SimpleNamespace:
    """The floor kernel (every technique on), compiled once per process."""
    global _FLOOR
    if _FLOOR is None:
        _FLOOR = build()
    return _FLOOR


# --------------------------------------------------------------------------------------
# The initial state and gains (bench_plant.py's), and the API for other benchmarks.
# --------------------------------------------------------------------------------------
_SETUP: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def setup() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x0 (15,), u0 (3,), G (3, 6))``: the trim at 4590 m/s, 33 km, alpha 1 deg and the
    LQR gains of ``benchmarks/bench_plant.py`` (unpacked from its ``pack_fixed(u0, G)``).

    The states are ghvppc's first 15 (V, gamma, chi, h, x, y, alpha, beta, mu, p, q, r,
    delta_e, delta_a, delta_r): checked against ghvppc's layout.
    """
    global _SETUP
    if _SETUP is None:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_plant import _setup

        from ghvppc.control.fixed import FIXED_PARAMS
        from ghvppc.vehicle.layout import STATE_NAMES

        if tuple(STATE_NAMES[:15]) != NAMES:
            raise RuntimeError(f"ghvppc's state layout changed: {STATE_NAMES[:15]}")
        _plant, x0, CP = _setup()
        fixed = FIXED_PARAMS.unpack(CP)
        u0 = np.array(fixed["u0"], dtype=np.float64).reshape(3)
        gains = np.array(fixed["gains"], dtype=np.float64).reshape(3, 6)
        _SETUP = (np.ascontiguousarray(x0[:15]), u0, gains)
    return _SETUP


def floor_trajectory(
    t_final: float = T_FINAL, kernel: SimpleNamespace | None = None, dx0: np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """States (n + 1, 15) of a floor run of ``t_final`` s, and the termination reason.

    ``dx0`` (15,) is added to the trim state; the command stays the trim alpha.
    """
    k = kernel or floor()
    x0, u0, G = setup()
    start = x0 + (0.0 if dx0 is None else dx0)
    n = int(round(t_final / DT))
    out = np.zeros((n + 1, 15))
    done, code = k.run(start, u0, G, x0[6], n, out)
    return out[: done + 1], TERMINATION[code]


def _best(fn, repeat: int, clock=time.perf_counter) -> float:
    ts: list[float] = []
    for _ in range(repeat):
        t = clock()
        fn()
        ts.append(clock() - t)
    return min(ts)


def floor_run_times(repeat: int = 7, kernel: SimpleNamespace | None = None,
                    clock=time.perf_counter) -> list[float]:  # fmt: skip
    """Seconds of each of ``repeat`` 100 s runs (after one warm-up run) on ``clock``.

    ``clock=time.thread_time`` gives CPU time, which a loaded machine's descheduling
    does not inflate.
    """
    k = kernel or floor()
    x0, u0, G = setup()
    out = np.zeros((N_STEPS + 1, 15))
    k.run(x0, u0, G, x0[6], N_STEPS, out)
    ts = []
    for _ in range(repeat):
        t = clock()
        k.run(x0, u0, G, x0[6], N_STEPS, out)
        ts.append(clock() - t)
    return ts


def floor_run_seconds(repeat: int = 7, clock=time.perf_counter) -> float:
    """Best of ``repeat`` 100 s (20,000-step RK4) floor runs, in seconds (this process)."""
    return min(floor_run_times(repeat, clock=clock))


def _derivative_loop(kernel: SimpleNamespace):
    deriv = kernel.derivative
    fold_ = kernel.fold
    handle = _address if kernel.options["pointer"] else _same

    @njit
    def many(n, x0):
        W = np.empty(N_MONO * N_COL)
        for k in range(N_MONO * N_COL):
            W[k] = W0[k]
        w = handle(W)
        de, da, dr = x0[12], x0[13], x0[14]
        fold_(w, de, da, dr)
        x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5],
             x0[6], x0[7], x0[8], x0[9], x0[10], x0[11])  # fmt: skip
        s = 0.0
        for _ in range(n):
            d = deriv(x, w, de, da, dr)
            s += d[10]
            # feed back a negligible change so no call can be hoisted out of the loop
            x = (x[0], x[1], x[2], x[3], x[4], x[5],
                 x[6] + 1e-30 * d[10], x[7], x[8], x[9], x[10], x[11])  # fmt: skip
        W[0] = W[0]
        return s

    return many


def floor_derivative_seconds(n_calls: int = 500_000, kernel: SimpleNamespace | None = None,
                             clock=time.perf_counter) -> float:  # fmt: skip
    """Best-of-3 seconds per derivative call at the initial state (folded once)."""
    k = kernel or floor()
    x0, _u0, _G = setup()
    with _slp_vectorize(k.options["slp"]):
        many = _derivative_loop(k)
        many(10, x0)
    return _best(lambda: many(n_calls, x0), 3, clock) / n_calls


def floor_prange_seconds(n_runs: int = 1000, threads: int = 2) -> float:
    """Wall seconds of ``n_runs`` 100 s runs under ``prange`` with ``threads`` threads.

    Run ``i`` starts at alpha0 + 1e-4 deg * i / n_runs (no two runs alike); every run
    stores its whole trajectory, as the serial run does.  Compilation is not counted.
    """
    import numba

    k = floor()
    x0, u0, G = setup()
    x0s = np.tile(x0, (n_runs, 1))
    x0s[:, 6] += np.radians(1e-4) * np.arange(n_runs) / n_runs
    final = np.zeros((n_runs, 15))
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        k.run_many(x0s[:2], u0, G, x0[6], 10, final[:2])  # compile
        t = time.perf_counter()
        k.run_many(x0s, u0, G, x0[6], N_STEPS, final)
        return time.perf_counter() - t
    finally:
        numba.set_num_threads(old)


def _child_compile() -> None:
    t = time.perf_counter()
    setup()
    t_setup = time.perf_counter() - t
    t = time.perf_counter()
    floor()
    print(json.dumps({"compile_s": time.perf_counter() - t, "setup_s": t_setup}))


def floor_compile_seconds() -> float:
    """Seconds to compile the loop, derivative, polynomials and atmosphere from nothing.

    Measured in a subprocess with an empty ``NUMBA_CACHE_DIR`` (the kernel is not
    disk-cached anyway); the setup (imports, trim, LQR design) is not counted.
    """
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        res = subprocess.run([sys.executable, __file__, "--child-compile"], env=env,
                             capture_output=True, text=True, check=True)  # fmt: skip
    return float(json.loads(res.stdout.strip().splitlines()[-1])["compile_s"])


# --------------------------------------------------------------------------------------
# Validation against ghvppc and against an independent NumPy derivative.
# --------------------------------------------------------------------------------------
def numpy_derivative(x: np.ndarray) -> np.ndarray:
    """The same 12 rates evaluated term by term in plain NumPy (no folding, no matrix).

    ``x`` has 15 entries (12 states + 3 deflections).  Every one of the 298 terms is
    ``c * Mach^i * alpha^j * delta^l``, summed per piece and assembled as docs/model.md
    section 3.2.
    """
    v, gam, chi, h, _xn, _ye, alpha, beta, mu, p, q, r, de, da, dr = (float(z) for z in x)
    hp = _R0 * h / (_R0 + h)
    i = int(np.searchsorted(_HB, hp, side="right") - 1)
    t = _TB[i] + _LB[i] * (hp - _HB[i])
    if _LB[i] == 0.0:
        pr_ = _PB[i] * np.exp(-_G0R / _TB[i] * (hp - _HB[i]))
    else:
        pr_ = _PB[i] * (_TB[i] / t) ** (_G0R / _LB[i])
    rho = pr_ / (_R_AIR * t)
    mach = v / np.sqrt(_GAMMA_R * t)
    var = {"Ma": mach, "alpha": np.degrees(alpha), "delta_e": np.degrees(de),
           "delta_a": np.degrees(da), "delta_r": np.degrees(dr)}  # fmt: skip
    piece = {}
    for name, pc in _DB["coefficients"].items():
        piece[name] = sum(
            tm["c"] * np.prod([var[k] ** e for k, e in tm["powers"].items()]) for tm in pc["terms"]
        )
    ph, qh, rh = p * B_SPAN / (2 * v), q * C_MAC / (2 * v), r * B_SPAN / (2 * v)
    P = piece
    CL = P["CL_alpha"] + P["CL_de"] + P["CL_da"]
    CD = P["CD_alpha"] + P["CD_de"] + P["CD_da"] + P["CD_dr"]
    CY = P["CY_beta"] * beta + P["CY_de"] + P["CY_da"] + P["CY_dr"]
    Cl = (P["Cl_beta"] * beta + P["Cl_de"] + P["Cl_da"] + P["Cl_dr"] + P["Cl_p"] * ph
          + P["Cl_r"] * rh)  # fmt: skip
    Cm = P["Cm_alpha"] + P["Cm_de"] + P["Cm_da"] + P["Cm_dr"] + P["Cm_q"] * qh
    Cn = (P["Cn_beta"] * beta + P["Cn_de"] + P["Cn_da"] + P["Cn_dr"] + P["Cn_p"] * ph
          + P["Cn_r"] * rh)  # fmt: skip
    qbar = 0.5 * rho * v * v
    L, D, Y = qbar * S_REF * CL, qbar * S_REF * CD, qbar * S_REF * CY
    Lr = qbar * S_REF * B_SPAN * Cl
    M = qbar * S_REF * C_MAC * Cm + X_CG * (D * np.sin(alpha) + L * np.cos(alpha))
    N = qbar * S_REF * B_SPAN * Cn + X_CG * Y
    # forces in wind axes: F_w = R3(beta) (-D, Y, -L)
    Fw = np.array([-D * np.cos(beta) + Y * np.sin(beta), D * np.sin(beta) + Y * np.cos(beta), -L])
    g = GM / (R_E + h) ** 2
    m = MASS
    # gravity in wind axes: C_wn (0, 0, m g), C_wn = R1(mu) R2(gamma) R3(chi)
    grav = m * g * np.array([-np.sin(gam), np.cos(gam) * np.sin(mu), np.cos(gam) * np.cos(mu)])
    F = Fw + grav
    v_dot = F[0] / m
    rw = F[1] / (m * v)
    qw = -F[2] / (m * v)
    gam_dot = qw * np.cos(mu) - rw * np.sin(mu)
    chi_dot = (qw * np.sin(mu) + rw * np.cos(mu)) / np.cos(gam)
    pw = 0.0  # p_w follows from the body rates below
    # body rates = C_bw omega_w + (beta_dot sin a, alpha_dot, -beta_dot cos a): solve for
    # alpha_dot, beta_dot, p_w as a 3x3 linear system (docs/model.md section 6)
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    C_bw = np.array([[ca, 0, -sa], [0, 1, 0], [sa, 0, ca]]) @ np.array(
        [[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]]
    )
    # unknowns (p_w, alpha_dot, beta_dot): C_bw[:,0] p_w + e_y alpha_dot + (sa,0,-ca) beta_dot
    Amat = np.column_stack([C_bw[:, 0], [0.0, 1.0, 0.0], [sa, 0.0, -ca]])
    rhs = np.array([p, q, r]) - C_bw[:, 1] * qw - C_bw[:, 2] * rw
    pw, alpha_dot, beta_dot = np.linalg.solve(Amat, rhs)
    mu_dot = pw + chi_dot * np.sin(gam)
    J = np.array([JX, JY, JZ])
    w = np.array([p, q, r])
    wdot = (np.array([Lr, M, N]) - np.cross(w, J * w)) / J
    return np.array([
        v_dot, gam_dot, chi_dot, v * np.sin(gam), v * np.cos(gam) * np.cos(chi),
        v * np.cos(gam) * np.sin(chi), alpha_dot, beta_dot, mu_dot, *wdot,
    ])  # fmt: skip


def compiled_derivative(x: np.ndarray, kernel: SimpleNamespace | None = None) -> np.ndarray:
    """The floor kernel's derivative at ``x`` (15 entries), folding at its deflections."""
    k = kernel or floor()
    if not hasattr(k, "fold_and_derive"):
        fold_ = k.fold
        deriv = k.derivative
        handle = _address if k.options["pointer"] else _same

        @njit
        def fold_and_derive(x, W, de, da, dr):
            w = handle(W)
            fold_(w, de, da, dr)
            d = deriv(x, w, de, da, dr)
            W[0] = W[0]
            return d

        with _slp_vectorize(k.options["slp"]):
            fold_and_derive((1.0,) * 12, W0.copy(), 0.0, 0.0, 0.0)
        k.fold_and_derive = fold_and_derive
    de, da, dr = (float(z) for z in x[12:15])
    return np.array(k.fold_and_derive(tuple(float(z) for z in x[:12]), W0.copy(), de, da, dr))


def ghvppc_trajectory(
    t_final: float = T_FINAL, dx0: np.ndarray | None = None, earth: str = "flat"
) -> tuple[np.ndarray, str]:
    """ghvppc's plant-only run of bench_plant.py: states (n + 1, 15) and termination.

    Same trim, gains, ideal actuators, RK4 at 0.005 s; ``dx0`` (15,) is added to the
    initial state (the command stays the trim alpha); ``earth`` selects ghvppc's
    Earth model (``"spherical"`` is a deliberately different plant, for tests).
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_plant import _setup

    from ghvppc.simulate.engine import RunSpec
    from ghvppc.simulate.engine import run as gh_run

    plant, x0, CP = _setup()
    if earth != "flat":
        plant = plant.model_copy(update={"earth": earth})
    start = x0.copy()
    if dx0 is not None:
        start[:15] += dx0
    cv = np.zeros((2, 3))
    cv[:, 0] = x0[6]
    spec = RunSpec(plant=plant, x0=start, t_final=t_final, cmd_times=np.array([0.0, 1.0]),
                   cmd_values=cv, controller_params=CP,
                   controller_state_size=1)  # fmt: skip
    res = gh_run(spec)
    return res.x[:, :15].copy(), res.termination


def compare(a: np.ndarray, b: np.ndarray) -> dict[str, np.ndarray]:
    """Per-component differences of trajectory ``a`` from reference ``b`` (same shape).

    ``abs_final`` = |a - b| at the last sample, ``rel_final`` = that over |b| there,
    ``abs_max`` = max over time of |a - b|, ``scaled`` = ``abs_max`` over max_t |b|.
    """
    scale = np.abs(b).max(axis=0)
    d = np.abs(a - b)
    return {
        "abs_final": d[-1],
        "rel_final": d[-1] / np.where(b[-1] != 0.0, np.abs(b[-1]), 1.0),
        "abs_max": d.max(axis=0),
        "scaled": d.max(axis=0) / np.where(scale > 0.0, scale, 1.0),
    }


NAMES = ("V", "gamma", "chi", "h", "x", "y", "alpha", "beta", "mu", "p", "q", "r",
         "delta_e", "delta_a", "delta_r")  # fmt: skip


def validate() -> None:
    """Print the floor-vs-ghvppc and floor-vs-NumPy comparisons."""
    from ghvppc.atmosphere import atmosphere

    hs = np.linspace(-5000.0, 120000.0, 25001)
    mine = np.array([us76(h) for h in hs])
    ref = atmosphere(hs)
    drho = np.max(np.abs(mine[:, 0] / ref.density - 1.0))
    da = np.max(np.abs(mine[:, 1] / ref.speed_of_sound - 1.0))
    print(f"US76 vs ghvppc.atmosphere, -5..120 km (25,001 points): rho {drho:.1e}, a {da:.1e} "
          "max relative difference")  # fmt: skip

    gh, gterm = ghvppc_trajectory()
    fl, fterm = floor_trajectory()
    print(f"100 s run: floor {fterm}, ghvppc {gterm}, {fl.shape[0]} vs {gh.shape[0]} samples")
    c = compare(fl, gh)
    print("component   final (ghvppc)    |diff| final  rel. final  max_t|diff|  "
          "max_t|diff|/max_t|ghvppc|")  # fmt: skip
    for i, n in enumerate(NAMES):
        print(f"  {n:8s} {gh[-1, i]:+.9e}  {c['abs_final'][i]:.2e}      {c['rel_final'][i]:.2e}"
              f"    {c['abs_max'][i]:.2e}     {c['scaled'][i]:.2e}")  # fmt: skip
    lon = [0, 1, 3, 4, 6, 10, 12, 13]
    print(f"longitudinal states and elevons (V gamma h x alpha q de da): max relative final "
          f"difference {c['rel_final'][lon].max():.1e}, along the run (scaled) "
          f"{c['scaled'][lon].max():.1e}")  # fmt: skip
    print("lateral states (chi y beta mu p r dr) are round-off-driven signals (the trim's "
          "rudder is 9e-17 rad): compare their absolute differences")  # fmt: skip

    rng = np.random.default_rng(0)
    worst = np.zeros(12)
    for _ in range(200):
        x = gh[rng.integers(gh.shape[0])].copy()
        x[7:12] += rng.normal(0.0, [0.01, 0.01, 0.1, 0.1, 0.1])
        x[12:15] = rng.uniform(-LIMIT, LIMIT, 3)
        x[6] = rng.uniform(0.0, math.radians(12.0))
        nd = numpy_derivative(x)
        cd = compiled_derivative(x)
        worst = np.maximum(worst, np.abs(cd - nd) / np.maximum(np.abs(nd), 1e-300))
    print("floor derivative vs NumPy (term by term, 3x3 solve for the wind angles), 200 "
          "random states (deflections +-20 deg, alpha 0-12 deg):")  # fmt: skip
    print("  max relative difference per rate:")
    print("  " + ", ".join(f"{n} {w:.1e}" for n, w in zip(NAMES, worst, strict=False)))


VARIANTS: tuple[tuple[str, dict[str, bool]], ...] = (
    ("floor (every technique on)", {}),
    ("no folding: 28 pieces, 298 terms per derivative", {"fold": False}),
    ("no zero-padded mat-vec: 170 sparse terms", {"matvec": False}),
    ("no SLP vectoriser (numba's default)", {"slp": False}),
    ("matrix passed as a numpy array (refcounts)", {"pointer": False}),
    ("no hoisting (divisions, math.tan)", {"hoist": False}),
    ("+ fastmath=True", {"fastmath": True}),
    ('+ inline="always" helpers', {"inline": True}),
)


def techniques(repeat: int = 9) -> None:
    """Switch each technique off (or fastmath / inlining on) and time it against the floor.

    Every variant is compiled in this process; the runs are interleaved (round ``i``
    times each variant once), best of ``repeat`` rounds, so a busy machine slows all
    alike.  Run time is the thread's CPU time (``time.thread_time``: a descheduled
    thread does not count; wall time is printed too).  Also prints each variant's
    isolated derivative cost and how far its 100 s trajectory is from the floor's.
    """
    x0, u0, G = setup()
    built = []
    for label, opt in VARIANTS:
        t = time.perf_counter()
        k = build(**opt)
        built.append((label, k, time.perf_counter() - t))
    out = np.zeros((N_STEPS + 1, 15))
    cpu: list[list[float]] = [[] for _ in built]
    wall: list[list[float]] = [[] for _ in built]
    for _ in range(repeat):
        for i, (_label, k, _c) in enumerate(built):
            t, c = time.perf_counter(), time.thread_time()
            k.run(x0, u0, G, x0[6], N_STEPS, out)
            cpu[i].append(time.thread_time() - c)
            wall[i].append(time.perf_counter() - t)
    ref, _ = floor_trajectory(kernel=built[0][1])
    base = min(cpu[0])
    print(f"{'variant':50s} {'cpu ms':>7s} {'x floor':>7s} {'wall ms':>7s} {'deriv ns':>8s} "
          f"{'compile s':>9s}  traj. diff")  # fmt: skip
    for i, (label, k, c) in enumerate(built):
        traj, term = floor_trajectory(kernel=k)
        d = floor_derivative_seconds(300_000, k, time.thread_time)
        if traj.shape == ref.shape:
            diff = compare(traj, ref)["scaled"][[0, 1, 3, 4, 6, 10, 12, 13]].max()
            dtxt = f"{diff:.1e}"
        else:
            dtxt = f"{term} after {traj.shape[0] - 1} steps"
        print(f"{label:50s} {min(cpu[i]) * 1e3:7.2f} {min(cpu[i]) / base:7.2f} "
              f"{min(wall[i]) * 1e3:7.2f} {d * 1e9:8.0f} {c:9.2f}  {dtxt}")  # fmt: skip
    print("(traj. diff: max over V, gamma, h, x, alpha, q, de, da of max_t |diff| / max_t |floor|)")


def _exact_columns(m1: float, a1: float, de: float, da: float, dr: float) -> list:
    """The 14 column sums in exact rational arithmetic (inputs and coefficients as doubles)."""
    from fractions import Fraction as F

    d = (F(de * RAD2DEG), F(da * RAD2DEG), F(dr * RAD2DEG))
    m, a = F(m1), F(a1)
    cols = [F(0)] * len(COLUMNS)
    absum = [F(0)] * len(COLUMNS)
    for _name, col, sel, terms in PIECES:
        for i, j, ell, c in terms:
            t = F(c) * m**i * a**j * (d[sel] ** ell if sel >= 0 else 1)
            cols[col] += t
            absum[col] += abs(t)
    return [cols, absum]


def roundoff(n_points: int = 300) -> None:
    """Folded vs unfolded polynomial stage against exact rational arithmetic.

    At random points of the fit range (Mach 4-24, alpha 0-12 deg, deflections +-20 deg)
    each of the 14 column sums is evaluated (a) folded (per-step coefficients, then the
    22 x 16 product) and (b) term by term (28 pieces, 298 terms), both in double, and
    compared with the exact sum of the same double inputs.  Errors are given in units
    of eps * sum |terms| (the sum's own round-off scale) and relative to |exact|.
    """
    folded = build(pointer=False)
    pieces = build(pointer=False, fold=False)
    rng = np.random.default_rng(1)
    eps = np.finfo(float).eps
    worst = {"folded": np.zeros(len(COLUMNS)), "pieces": np.zeros(len(COLUMNS))}
    worst_rel = {"folded": np.zeros(len(COLUMNS)), "pieces": np.zeros(len(COLUMNS))}
    mean = {"folded": np.zeros(len(COLUMNS)), "pieces": np.zeros(len(COLUMNS))}
    for _ in range(n_points):
        m1 = rng.uniform(4.0, 24.0)
        a1 = rng.uniform(0.0, 12.0)
        de, da, dr = rng.uniform(-LIMIT, LIMIT, 3)
        exact, absum = _exact_columns(m1, a1, de, da, dr)
        W = W0.copy()
        folded.fold(W, de, da, dr)
        got = {"folded": folded.poly(W, m1, a1, de, da, dr),
               "pieces": pieces.poly(W0, m1, a1, de, da, dr)}  # fmt: skip
        for key, vals in got.items():
            for c in range(len(COLUMNS)):
                err = abs(float(vals[c] - exact[c]))  # exact: Fraction minus float
                scale = float(absum[c]) * eps
                e_u = err / scale if scale else 0.0
                worst[key][c] = max(worst[key][c], e_u)
                mean[key][c] += e_u / n_points
                if exact[c] != 0:
                    worst_rel[key][c] = max(worst_rel[key][c], err / abs(float(exact[c])))
    print(f"polynomial stage vs exact rational arithmetic, {n_points} random points of the fit "
          "range; error in eps * sum|terms| (mean / max) and max relative error:")  # fmt: skip
    print(f"  {'column':8s} {'folded mean':>11s} {'max':>6s} {'max rel':>8s}   "
          f"{'28 pieces mean':>14s} {'max':>6s} {'max rel':>8s}")  # fmt: skip
    for c, name in enumerate(COLUMNS):
        print(f"  {name:8s} {mean['folded'][c]:11.2f} {worst['folded'][c]:6.2f} "
              f"{worst_rel['folded'][c]:8.1e}   {mean['pieces'][c]:14.2f} "
              f"{worst['pieces'][c]:6.2f} {worst_rel['pieces'][c]:8.1e}")  # fmt: skip


def write_perf_map(kernel: SimpleNamespace | None = None) -> Path:
    """Name the kernel's JIT code for ``perf``: write ``/tmp/perf-<pid>.map``.

    Every function of the compiled libraries (``run``, ``derivative``, ``poly``, ``fold``,
    ``us76``) with its address; each extends to the next known address.  ``perf
    report`` reads the file at report time, so profile with ``perf record python
    benchmarks/floor_kernel.py --perf 400`` and report while the map still exists.
    """
    k = kernel or floor()
    syms: dict[int, str] = {}
    for disp in (k.run, k.derivative, k.poly, k.fold, us76):
        for cres in disp.overloads.values():
            lib = cres.library
            for fn in lib._final_module.functions:
                if fn.is_declaration:
                    continue
                addr = lib.get_pointer_to_function(fn.name)
                if addr:
                    syms[addr] = fn.name
    starts = sorted(syms)
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    with path.open("w") as f:
        for i, a in enumerate(starts):
            size = min(starts[i + 1] - a if i + 1 < len(starts) else 65536, 65536)
            name = syms[a].split("floor_kernel")[-1][:60]
            f.write(f"{a:x} {size:x} {name}\n")
    return path


def aero_micro(n: int = 500_000) -> None:
    """ns per call (CPU time) of ghvppc's aero kernels and the floor's polynomial stages."""
    from ghvppc.aero._kernel_generated import pieces_grad, pieces_tuple

    k = floor()
    poly, fold_ = k.poly, k.fold

    @njit
    def gh_pieces(n):
        s, m = 0.0, 15.0
        for _ in range(n):
            v = pieces_tuple(m, 1.0, -8.0, -8.0, 0.0)
            s += v[0]
            m += 1e-30 * v[5]
        return s

    @njit
    def gh_grad(n, a, b, c):
        s, m = 0.0, 15.0
        for _ in range(n):
            pieces_grad(m, 1.0, -8.0, -8.0, 0.0, a, b, c)
            s += c[1]
            m += 1e-30 * c[5]
        return s

    @njit
    def fl_poly(n, W):
        w = _address(W)
        s, m = 0.0, 15.0
        for _ in range(n):
            v = poly(w, m, 1.0, 0.0, 0.0, 0.0)
            s += v[0]
            m += 1e-30 * v[5]
        W[0] = W[0]
        return s

    @njit
    def fl_fold(n, W):
        w = _address(W)
        s, d = 0.0, -0.14
        for _ in range(n):
            fold_(w, d, d, 0.0)
            s += W[0]
            d += 1e-30 * W[17]
        W[0] = W[0]
        return s

    W = W0.copy()
    a, b, c = np.empty(28), np.empty(28), np.empty(28)
    with _slp_vectorize(True):
        fl_poly(10, W)
        fl_fold(10, W)
    gh_pieces(10)
    gh_grad(10, a, b, c)
    rows = (
        ("ghvppc pieces_tuple (28 pieces, 298 terms, fastmath)", lambda: gh_pieces(n)),
        ("ghvppc pieces_grad (values, d/dalpha, d/ddelta; arrays)", lambda: gh_grad(n, a, b, c)),
        ("floor poly (22 x 16 folded product, SLP)", lambda: fl_poly(n, W)),
        ("floor fold (48 entries, once per step)", lambda: fl_fold(n, W)),
    )
    for label, fn in rows:
        print(f"{label:58s} {_best(fn, 5, time.thread_time) / n * 1e9:6.1f} ns")
    j = floor_jacobian_seconds(n)
    print(f"{'floor fold_jac + poly_jac (17 d/ddelta, one 22 x 20 product)':58s} {j * 1e9:6.1f} ns")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--validate", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--techniques", action="store_true", help="each technique switched off")
    ap.add_argument("--roundoff", action="store_true", help="folded vs 28 pieces vs exact")
    ap.add_argument("--source", action="store_true", help="print the generated kernels")
    ap.add_argument("--aero", action="store_true", help="ns of the aero stages vs ghvppc's")
    ap.add_argument("--perf", type=int, default=0, metavar="N",
                    help="write a perf map, then N runs (for perf record)")  # fmt: skip
    ap.add_argument("--child-compile", action="store_true")
    args = ap.parse_args()
    if args.child_compile:
        _child_compile()
        return
    if args.validate:
        validate()
        return
    if args.techniques:
        techniques(args.repeat)
        return
    if args.roundoff:
        roundoff()
        return
    if args.aero:
        aero_micro()
        return
    if args.perf:
        x0, u0, G = setup()
        k = floor()
        out = np.zeros((N_STEPS + 1, 15))
        print(f"perf map: {write_perf_map(k)}", flush=True)
        t = time.perf_counter()
        for _ in range(args.perf):
            k.run(x0, u0, G, x0[6], N_STEPS, out)
        print(f"{(time.perf_counter() - t) / args.perf * 1e3:.2f} ms per run")
        return
    if args.source:
        for name, src in floor().sources.items():
            print(f"# ---- {name} ----\n{src}")
        return
    ts = floor_run_times(args.repeat)
    cs = floor_run_times(args.repeat, clock=time.thread_time)
    print(f"floor 100 s run (20,000 RK4 steps): best {min(ts) * 1e3:.2f} ms wall, "
          f"{min(cs) * 1e3:.2f} ms CPU; median {np.median(ts) * 1e3:.2f} ms wall of "
          f"{args.repeat}  (note: 8.3-8.9 ms; load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    if args.quick:
        return
    d = floor_derivative_seconds()
    print(f"floor derivative: {d * 1e9:.0f} ns/call (note: about 111 ns); 80,000 calls = "
          f"{80_000 * d / min(ts):.0%} of the run")  # fmt: skip
    print(f"floor compile from nothing: {floor_compile_seconds():.2f} s  (note: 2.0-2.5 s)")
    n = 1000
    s = floor_prange_seconds(n)
    print(f"floor {n} runs, prange, 2 threads: {s:.2f} s = {n * min(ts) / s:.2f} x the serial "
          f"rate (note: 4.6 s, 1.93x)")  # fmt: skip


if __name__ == "__main__":
    main()
