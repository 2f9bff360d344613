"""One run's metrics in compiled code, bit for bit those of ``compute_metrics``.

A campaign evaluates every run's metrics at full resolution (20,001 samples for
a 100 s run).  :func:`ghvppc.metrics.compute_metrics` does it with ~700 NumPy
calls on an :mod:`xarray` Dataset built for the purpose (4-20 ms a run, as much
as the simulation itself); :func:`run_metrics` computes the same dictionary from
the result's arrays in compiled code: when every sample is finite (the usual run)
in a single pass over the recorded arrays (:func:`_one_pass`), else through general
blocks per channel and surface (for 20,001 samples, thread CPU in one process on a
loaded VM: 1.0 ms single pass, 1.5 ms gathered rows + fused pass :func:`_fast`,
2.2 ms general blocks).

**Same numbers, not close numbers.**  Every elementwise operation is the one
NumPy evaluates, in the same order (IEEE arithmetic, no ``fastmath``), and every
sum is NumPy's own summation: ``np.sum`` of a float64 vector is ``0.0 +``
:func:`_pairwise` (blocks of 128 with eight accumulators, halves rounded to a
multiple of 8; ``numpy/_core/src/umath/loops_utils.h.src``), reproduced here.
``tests/unit/test_campaign_fastpath.py`` compares the two implementations for
equality (``==`` on every value, ``None`` where undefined) on completed, diverged
and non-finite runs of every built-in controller, step and reentry scenarios, and
the summation against ``np.sum`` on random vectors of many lengths, and the fused
pass against the general blocks on random runs (bound crossings, flags, uneven times).

What is not compiled is delegated to the very functions ``compute_metrics``
uses: the step-response metrics of a step channel
(:func:`~ghvppc.metrics.step_metrics`, :func:`~ghvppc.metrics.error_step_metrics`)
and the ``tracked`` rule.  ``t_window=`` and ``bounds=`` are not offered: the
campaign never uses them (call :func:`~ghvppc.metrics.compute_metrics`).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ghvppc._jit import njit
from ghvppc.atmosphere.us76 import atmosphere_scalar
from ghvppc.metrics import (
    AMPLITUDE_LIMIT_FRACTION,
    CHANNELS,
    DEFAULT_AMPLITUDE_LIMIT,
    DEFAULT_RATE_LIMIT,
    RATE_LIMIT_FRACTION,
    SS_FRACTION,
    SURFACES,
    TRACK_BAND,
    StepSpec,
    error_step_metrics,
    step_metrics,
)
from ghvppc.metrics.core import _attr_float, _num, _tracked
from ghvppc.simulate.loop import diag_offsets
from ghvppc.vehicle.layout import S_ALPHA, S_DE, S_H, S_V

__all__ = ["ever_outside", "in_database_range", "np_sum", "run_metrics"]

#: NumPy's pairwise-summation block (``PW_BLOCKSIZE``)
_PW_BLOCK = 128
#: frames of the explicit tree walk: 3 per level, log2(n / 128) levels (40 for 2**62)
_STACK = 128


@njit(cache=True)
def _block(a, lo, n):  # pragma: no cover - compiled
    """A leaf of NumPy's ``pairwise_sum``: ``n <= 128`` values from ``a[lo]``."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise(a, lo, n):  # pragma: no cover - compiled
    """NumPy's ``pairwise_sum`` of ``a[lo:lo + n]`` (same blocks, same order).

    NumPy recurses: ``n <= 128`` is a leaf (:func:`_block`), else the halves
    ``n2 = n // 2 - (n // 2) % 8`` and ``n - n2`` are summed and added.  The same
    tree is walked here with an explicit stack (numba's disk cache does not hold
    recursive functions); a frame with ``n < 0`` means "add the two values on top".
    """
    if n <= _PW_BLOCK:
        return _block(a, lo, n)
    f_lo = np.empty(_STACK, dtype=np.int64)
    f_n = np.empty(_STACK, dtype=np.int64)
    vals = np.empty(_STACK)
    fp = 0
    vp = 0
    f_lo[0] = lo
    f_n[0] = n
    fp = 1
    while fp > 0:
        fp -= 1
        flo, fn = f_lo[fp], f_n[fp]
        if fn < 0:  # combine: left was pushed first
            vp -= 1
            right = vals[vp]
            vals[vp - 1] = vals[vp - 1] + right
        elif fn <= _PW_BLOCK:
            vals[vp] = _block(a, flo, fn)
            vp += 1
        else:
            n2 = fn // 2
            n2 -= n2 % 8
            f_lo[fp], f_n[fp] = 0, -1  # combine after both halves
            f_lo[fp + 1], f_n[fp + 1] = flo + n2, fn - n2  # right, evaluated second
            f_lo[fp + 2], f_n[fp + 2] = flo, n2  # left, evaluated first
            fp += 3
    return vals[0]


@njit(cache=True)
def np_sum(a):  # pragma: no cover - compiled
    """``np.sum(a)`` of a contiguous float64 vector, bit for bit."""
    return 0.0 + _pairwise(a, 0, a.shape[0])


@njit(cache=True)
def _trapezoid(y, t, n, w):  # pragma: no cover - compiled
    """:func:`ghvppc.metrics.trapezoid` of ``y[:n]``, ``t[:n]``; ``w`` is scratch."""
    if n < 2:
        return 0.0
    for i in range(n - 1):
        w[i] = 0.5 * (y[i + 1] + y[i]) * (t[i + 1] - t[i])
    return 0.0 + _pairwise(w, 0, n - 1)


@njit(cache=True)
def _zoh(ind, t, n, w):  # pragma: no cover - compiled
    """:func:`ghvppc.metrics.zoh_duration` of ``ind[:n]``, ``t[:n]``; ``w`` is scratch."""
    if n < 2:
        return 0.0
    k = 0
    for i in range(n - 1):
        if ind[i]:
            w[k] = t[i + 1] - t[i]
            k += 1
    return 0.0 + _pairwise(w, 0, k)


@njit(cache=True)
def _count_intervals(ind, n):  # pragma: no cover - compiled
    """:func:`ghvppc.metrics.count_intervals` of ``ind[:n]``."""
    if n == 0:
        return 0
    c = 1 if ind[0] else 0
    for i in range(1, n):
        if ind[i] and not ind[i - 1]:
            c += 1
    return c


#: slots of :func:`_channel` output
_CHANNEL_SLOTS = ("n", "iae", "ise", "itae", "rms", "max_abs", "ss_error", "final_max_abs",
                  "time_off_band", "time_outside", "n_outside", "pcr_resets")  # fmt: skip
N_CHANNEL = len(_CHANNEL_SLOTS)
(C_N, C_IAE, C_ISE, C_ITAE, C_RMS, C_MAX, C_SS, C_FINAL, C_OFF, C_OUT_T, C_OUT_N,
 C_RESETS) = range(N_CHANNEL)  # fmt: skip
#: scratch rows: the extracted series (e, d, lo, up, reset: 3 each), then the work rows
_E, _D, _LO, _UP, _RS = 0, 3, 6, 9, 12
_TC, _VC, _AV, _Y, _W, _TT, _ET = 15, 16, 17, 18, 19, 20, 21
#: rows of the fused pass (:func:`_fast`, used instead of the work rows above): the
#: steps dt, then per channel the terms of ISE, IAE, ITAE, the tail, the off-band and
#: out-of-bounds durations, per surface effort, total variation, amplitude- and
#: rate-limit durations, and the three aero-range durations
_FDT = 15
_FCH = _FDT + 1  # + 6 k + (0 ise, 1 iae, 2 itae, 3 tail, 4 off band, 5 outside)
_FSF = _FCH + 18  # + 4 k + (0 effort, 1 total variation, 2 amplitude, 3 rate)
_FAE = _FSF + 12  # + bit
N_SCRATCH = _FAE + 3
#: boolean scratch rows: window, mask, indicator
_WIN, _M, _IND = 0, 1, 2
N_BSCRATCH = 3


@njit(cache=True)
def _channel(t, e, lo, up, reset, ppc, t_ref, band, ss_fraction, F, B, out):  # pragma: no cover
    """One channel's error metrics, bound excursions and PCR resets (as compute_metrics)."""
    win, m, ind = B[_WIN], B[_M], B[_IND]
    tc, ec, ae, y, w, tt, et = F[_TC], F[_VC], F[_AV], F[_Y], F[_W], F[_TT], F[_ET]
    for j in range(N_CHANNEL):
        out[j] = np.nan
    n_all = t.shape[0]
    n = 0
    for i in range(n_all):
        ok = win[i] and math.isfinite(e[i])
        m[i] = ok
        if ok:
            tc[n] = t[i]
            ec[n] = e[i]
            ae[n] = abs(e[i])
            n += 1
    out[C_N] = n
    if n > 0:
        for i in range(n):
            y[i] = ec[i] * ec[i]
        ise = _trapezoid(y, tc, n, w)
        span = tc[n - 1] - tc[0]
        out[C_ISE] = ise
        out[C_RMS] = math.sqrt(ise / span) if span > 0.0 else ae[0]
        thr = tc[n - 1] - ss_fraction * span
        nt = 0
        fin = 0.0
        for i in range(n):
            if tc[i] >= thr:
                tt[nt] = tc[i]
                et[nt] = ec[i]
                a = abs(ec[i])
                if nt == 0 or a > fin:
                    fin = a
                nt += 1
        tail_span = tt[nt - 1] - tt[0]
        out[C_SS] = _trapezoid(et, tt, nt, w) / tail_span if tail_span > 0.0 else et[nt - 1]
        out[C_FINAL] = fin
        out[C_IAE] = _trapezoid(ae, tc, n, w)
        mx = ae[0]
        for i in range(n):
            d = tc[i] - t_ref
            y[i] = (d if d > 0.0 else 0.0) * ae[i]
            ind[i] = ae[i] > band
            if ae[i] > mx:
                mx = ae[i]
        out[C_ITAE] = _trapezoid(y, tc, n, w)
        out[C_MAX] = mx
        out[C_OFF] = _zoh(ind, tc, n, w)
    if ppc:
        nb = 0
        c = 0
        for i in range(n_all):
            if m[i] and math.isfinite(lo[i]) and math.isfinite(up[i]):
                tt[nb] = t[i]
                ind[nb] = (e[i] <= lo[i]) or (e[i] >= up[i])
                nb += 1
            if win[i] and math.isfinite(reset[i]) and reset[i] > 0.5:
                c += 1
        out[C_OUT_T] = _zoh(ind, tt, nb, w)
        out[C_OUT_N] = _count_intervals(ind, nb)
        out[C_RESETS] = c


#: slots of :func:`_surface` output
_SURFACE_SLOTS_ALL = ("n", "effort", "total_variation", "max_abs", "frac_amp_limit",
                      "frac_rate_limit")  # fmt: skip
N_SURFACE = len(_SURFACE_SLOTS_ALL)
S_N, S_EFFORT, S_TV, S_MAX, S_AMP, S_RATE = range(N_SURFACE)


@njit(cache=True)
def _surface(t, d_all, amp_thr, rate_thr, F, B, out):  # pragma: no cover - compiled
    """``_surface_metrics`` of compute_metrics on ``win & isfinite(d)``."""
    win, ind = B[_WIN], B[_IND]
    tc, d, y, w, dt, adiff = F[_TC], F[_VC], F[_Y], F[_W], F[_TT], F[_ET]
    for j in range(N_SURFACE):
        out[j] = np.nan
    n = 0
    mx = 0.0
    for i in range(t.shape[0]):
        if win[i] and math.isfinite(d_all[i]):
            tc[n] = t[i]
            d[n] = d_all[i]
            y[n] = d_all[i] * d_all[i]
            a = abs(d_all[i])
            ind[n] = a >= amp_thr
            if n == 0 or a > mx:
                mx = a
            n += 1
    out[S_N] = n
    if n == 0:
        return
    for i in range(n - 1):
        dt[i] = tc[i + 1] - tc[i]
        adiff[i] = abs(d[i + 1] - d[i])
    span = 0.0 + _pairwise(dt, 0, n - 1)
    out[S_EFFORT] = _trapezoid(y, tc, n, w)
    out[S_TV] = 0.0 + _pairwise(adiff, 0, n - 1)
    out[S_MAX] = mx
    if span > 0.0:
        out[S_AMP] = _zoh(ind, tc, n, w) / span
        k = 0
        for i in range(n - 1):
            if dt[i] > 0.0 and adiff[i] / dt[i] >= rate_thr:
                w[k] = dt[i]
                k += 1
        out[S_RATE] = (0.0 + _pairwise(w, 0, k)) / span


#: slots of :func:`_all` output after the channel and surface blocks
_RUN_SLOTS = ("n_samples", "n_nonfinite", "time_mach_out", "time_alpha_out", "time_any_out")
N_RUN = len(_RUN_SLOTS)
A_N, A_NONFINITE, A_MACH, A_ALPHA, A_ANY = range(N_RUN)
_SURF0 = 3 * N_CHANNEL
_AERO0 = _SURF0 + 3 * N_SURFACE
N_OUT = _AERO0 + N_RUN


@njit(cache=True)
def _fast_channel(t, e, lo, up, reset, ppc, i0, t_ref, band, F, row, out):  # pragma: no cover
    """:func:`_channel` of a window where every sample (and bound) is finite, in one pass.

    ``t`` is strictly increasing and ``F[_FDT]`` holds its steps, so the compaction of
    :func:`_channel` is the identity and its tail is the suffix from ``i0``: each
    trapezoid and duration term is the very expression :func:`_channel` evaluates on
    the same operands, written to its own row and summed by the same :func:`_pairwise`.
    """
    n = t.shape[0]
    dt = F[_FDT]
    w_ise, w_iae, w_itae = F[row], F[row + 1], F[row + 2]
    w_tail, w_off, w_out = F[row + 3], F[row + 4], F[row + 5]
    for j in range(N_CHANNEL):
        out[j] = np.nan
    out[C_N] = n
    e0 = e[0]
    a0 = abs(e0)
    d = t[0] - t_ref
    y0 = (d if d > 0.0 else 0.0) * a0
    mx = a0
    fin = 0.0
    nt = 0
    k_off = 0
    k_out = 0
    n_out = 0
    resets = 0
    prev_out = False
    for i in range(n):
        if i >= i0:
            if nt == 0 or a0 > fin:
                fin = a0
            nt += 1
        if a0 > mx:
            mx = a0
        if ppc:
            o = (e0 <= lo[i]) or (e0 >= up[i])
            if o and not prev_out:
                n_out += 1
            prev_out = o
            if math.isfinite(reset[i]) and reset[i] > 0.5:
                resets += 1
        if i == n - 1:
            break
        e1 = e[i + 1]
        a1 = abs(e1)
        d = t[i + 1] - t_ref
        y1 = (d if d > 0.0 else 0.0) * a1
        h = dt[i]
        w_ise[i] = 0.5 * (e1 * e1 + e0 * e0) * h
        w_iae[i] = 0.5 * (a1 + a0) * h
        w_itae[i] = 0.5 * (y1 + y0) * h
        w_tail[i] = 0.5 * (e1 + e0) * h
        if a0 > band:
            w_off[k_off] = h
            k_off += 1
        if ppc and prev_out:
            w_out[k_out] = h
            k_out += 1
        e0, a0, y0 = e1, a1, y1
    ise = 0.0 + _pairwise(w_ise, 0, n - 1)
    span = t[n - 1] - t[0]
    out[C_ISE] = ise
    out[C_RMS] = math.sqrt(ise / span) if span > 0.0 else abs(e[0])
    tail_span = t[n - 1] - t[i0]
    tail = 0.0 + _pairwise(w_tail, i0, n - 1 - i0) if nt >= 2 else 0.0
    out[C_SS] = tail / tail_span if tail_span > 0.0 else e[n - 1]
    out[C_FINAL] = fin
    out[C_IAE] = 0.0 + _pairwise(w_iae, 0, n - 1)
    out[C_ITAE] = 0.0 + _pairwise(w_itae, 0, n - 1)
    out[C_MAX] = mx
    out[C_OFF] = 0.0 + _pairwise(w_off, 0, k_off)
    if ppc:
        out[C_OUT_T] = 0.0 + _pairwise(w_out, 0, k_out)
        out[C_OUT_N] = n_out
        out[C_RESETS] = resets


@njit(cache=True)
def _fast_surface(t, d, span, amp_thr, rate_thr, F, row, out):  # pragma: no cover - compiled
    """:func:`_surface` of a window where every sample is finite, in one pass (as above)."""
    n = t.shape[0]
    dt = F[_FDT]
    w_eff, w_tv, w_amp, w_rate = F[row], F[row + 1], F[row + 2], F[row + 3]
    for j in range(N_SURFACE):
        out[j] = np.nan
    out[S_N] = n
    d0 = d[0]
    y0 = d0 * d0
    mx = abs(d0)
    k_amp = 0
    k_rate = 0
    for i in range(n - 1):
        d1 = d[i + 1]
        y1 = d1 * d1
        a1 = abs(d1)
        if a1 > mx:
            mx = a1
        h = dt[i]
        w_eff[i] = 0.5 * (y1 + y0) * h
        ad = abs(d1 - d0)
        w_tv[i] = ad
        if abs(d0) >= amp_thr:
            w_amp[k_amp] = h
            k_amp += 1
        if h > 0.0 and ad / h >= rate_thr:
            w_rate[k_rate] = h
            k_rate += 1
        d0, y0 = d1, y1
    out[S_EFFORT] = 0.0 + _pairwise(w_eff, 0, n - 1)
    out[S_TV] = 0.0 + _pairwise(w_tv, 0, n - 1)
    out[S_MAX] = mx
    if span > 0.0:
        out[S_AMP] = (0.0 + _pairwise(w_amp, 0, k_amp)) / span
        out[S_RATE] = (0.0 + _pairwise(w_rate, 0, k_rate)) / span


@njit(cache=True)
def _fast(t, flags, ppc, t_ref, band, ss_fraction, amp_thr, rate_thr, F, out):  # pragma: no cover
    """Every block of :func:`_all` when the window is the whole run and all of it finite.

    Preconditions (checked by :func:`_all`): at least two samples, ``t`` finite and
    strictly increasing, every tracking error and deflection (and, for PPC, every
    bound) finite.  A handful of passes instead of ~85 (memory traffic, loop overhead).
    """
    n = t.shape[0]
    dt = F[_FDT]
    for i in range(n - 1):
        dt[i] = t[i + 1] - t[i]
    span = t[n - 1] - t[0]
    thr = t[n - 1] - ss_fraction * span
    i0 = n - 1
    while i0 > 0 and t[i0 - 1] >= thr:
        i0 -= 1
    for k in range(3):
        _fast_channel(t, F[_E + k, :n], F[_LO + k, :n], F[_UP + k, :n], F[_RS + k, :n], ppc,
                      i0, t_ref, band, F, _FCH + 6 * k,
                      out[k * N_CHANNEL : (k + 1) * N_CHANNEL])  # fmt: skip
    span_s = 0.0 + _pairwise(dt, 0, n - 1)
    for k in range(3):
        _fast_surface(t, F[_D + k, :n], span_s, amp_thr, rate_thr, F, _FSF + 4 * k,
                      out[_SURF0 + k * N_SURFACE : _SURF0 + (k + 1) * N_SURFACE])  # fmt: skip
    w0, w1, w2 = F[_FAE], F[_FAE + 1], F[_FAE + 2]
    k0 = k1 = k2 = 0
    for i in range(n - 1):
        f = np.int64(np.int8(flags[i]))
        if (f & 1) != 0:
            w0[k0] = dt[i]
            k0 += 1
        if (f & 2) != 0:
            w1[k1] = dt[i]
            k1 += 1
        if f != 0:
            w2[k2] = dt[i]
            k2 += 1
    out[_AERO0 + A_MACH] = 0.0 + _pairwise(w0, 0, k0)
    out[_AERO0 + A_ALPHA] = 0.0 + _pairwise(w1, 0, k1)
    out[_AERO0 + A_ANY] = 0.0 + _pairwise(w2, 0, k2)
    out[_AERO0 + A_N] = n
    out[_AERO0 + A_NONFINITE] = 0


#: streams of :func:`_one_pass` summed leaf by leaf: per channel ISE, IAE, ITAE, per surface
#: effort and total variation, then the steps
_N_STREAM = 16
#: values per leaf-size unit of NumPy's pairwise sum (a leaf holds more than this many)
_LEAF_UNIT = 64
#: partial sums of NumPy's unrolled leaf loop
_N_PARTIAL = 8
_ST_ISE, _ST_IAE, _ST_ITAE, _ST_EFF, _ST_TV, _ST_DT = 0, 3, 6, 9, 12, 15
#: most leaves of NumPy's pairwise tree for a length below 2**62 (leaves hold > 64 values)
_LEAVES_MAX = 1 << 20


@njit(cache=True)
def _leaves(n, lo_out, n_out):  # pragma: no cover - compiled
    """The leaves ``(start, length)`` of :func:`_pairwise`'s tree for ``n`` values, in order."""
    if n <= _PW_BLOCK:
        lo_out[0], n_out[0] = 0, n
        return 1
    f_lo = np.empty(_STACK, dtype=np.int64)
    f_n = np.empty(_STACK, dtype=np.int64)
    f_lo[0], f_n[0] = 0, n
    fp, k = 1, 0
    while fp > 0:
        fp -= 1
        flo, fn = f_lo[fp], f_n[fp]
        if fn <= _PW_BLOCK:
            lo_out[k], n_out[k] = flo, fn
            k += 1
        else:
            n2 = fn // 2
            n2 -= n2 % 8
            f_lo[fp], f_n[fp] = flo + n2, fn - n2  # right, evaluated second
            f_lo[fp + 1], f_n[fp + 1] = flo, n2  # left, evaluated first
            fp += 2
    return k


@njit(cache=True)
def _combine(vals, n):  # pragma: no cover - compiled
    """:func:`_pairwise` of ``n`` values whose leaf sums (in order) are ``vals``."""
    if n <= _PW_BLOCK:
        return vals[0]
    f_n = np.empty(_STACK, dtype=np.int64)
    stack = np.empty(_STACK)
    fp, vp, leaf = 1, 0, 0
    f_n[0] = n
    while fp > 0:
        fp -= 1
        fn = f_n[fp]
        if fn < 0:
            vp -= 1
            right = stack[vp]
            stack[vp - 1] = stack[vp - 1] + right
        elif fn <= _PW_BLOCK:
            stack[vp] = vals[leaf]
            leaf += 1
            vp += 1
        else:
            n2 = fn // 2
            n2 -= n2 % 8
            f_n[fp] = -1
            f_n[fp + 1] = fn - n2
            f_n[fp + 2] = n2
            fp += 3
    return stack[0]


@njit(cache=True)
def _one_pass(t, x, cmd, diag, dcol, flags, ppc, t_ref, band, ss_fraction, amp_thr, rate_thr, F,
              out):  # fmt: skip
    """:func:`_fast` straight from the recorded arrays: one pass, no full-length rows.

    Returns ``False`` (``out`` then unspecified) when the run is not regular (a
    non-finite or non-increasing time, a non-finite error, deflection or PPC bound):
    :func:`_all` then takes its general blocks.  Every term is the expression of
    :func:`_fast_channel` / :func:`_fast_surface`; the full-length sums are NumPy's
    pairwise sums evaluated leaf by leaf as the terms are produced (a leaf of ``m``
    values: eight interleaved accumulators over its first ``m - m % 8``, combined
    ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``, then the rest added in
    order; fewer than eight: added in order from 0.0), the leaves combined by the
    same tree (:func:`_combine`).  The tail and the durations (compacted, usually
    short) are stored and summed as in :func:`_fast`.  ``dcol``: the columns
    ``(rho_lower, rho_upper, pcr_reset)`` of ``diag`` (:func:`_diag_columns`).
    """
    n = t.shape[0]
    if n < 2:
        return False
    c_lo, c_up, c_rs = dcol[0], dcol[1], dcol[2]
    for i in range(n):
        if not math.isfinite(t[i]) or (i > 0 and not t[i] > t[i - 1]):
            return False
    span = t[n - 1] - t[0]
    thr = t[n - 1] - ss_fraction * span
    i0 = n - 1
    while i0 > 0 and t[i0 - 1] >= thr:
        i0 -= 1
    m = n - 1
    leaf_lo = np.empty(m // _LEAF_UNIT + 2, dtype=np.int64)
    leaf_n = np.empty(m // _LEAF_UNIT + 2, dtype=np.int64)
    n_leaves = _leaves(m, leaf_lo, leaf_n)
    sums = np.empty((_N_STREAM, n_leaves))
    acc = np.empty((_N_STREAM, _N_PARTIAL))
    term = np.empty(_N_STREAM)
    e0 = np.empty(3)
    a0 = np.empty(3)
    y0 = np.empty(3)
    d0 = np.empty(3)
    q0 = np.empty(3)
    mx = np.empty(3)
    fin = np.empty(3)
    dmx = np.empty(3)
    k_off = np.zeros(3, dtype=np.int64)
    k_out = np.zeros(3, dtype=np.int64)
    n_out = np.zeros(3, dtype=np.int64)
    resets = np.zeros(3, dtype=np.int64)
    prev_out = np.zeros(3, dtype=np.bool_)
    k_amp = np.zeros(3, dtype=np.int64)
    k_rate = np.zeros(3, dtype=np.int64)
    k_ae = np.zeros(3, dtype=np.int64)
    nt = 0
    # sample 0
    for k in range(3):
        e = x[0, S_ALPHA + k] - cmd[0, k]
        dk = x[0, S_DE + k]
        if not (math.isfinite(e) and math.isfinite(dk)):
            return False
        e0[k], a0[k], d0[k], q0[k] = e, abs(e), dk, dk * dk
        dd = t[0] - t_ref
        y0[k] = (dd if dd > 0.0 else 0.0) * a0[k]
        mx[k] = a0[k]
        dmx[k] = abs(dk)
        fin[k] = 0.0
    for j in range(n_leaves):
        lo, ln = leaf_lo[j], leaf_n[j]
        stop = ln - ln % 8 if ln >= 8 else 0
        for s_ in range(_N_STREAM):
            acc[s_, 0] = 0.0  # the running sum of a leaf below 8 values
        for jj in range(ln):
            i = lo + jj
            # sample i: the quantities read at sample i (maxima, tail, bounds, flags)
            if i >= i0:
                for k in range(3):
                    if nt == 0 or a0[k] > fin[k]:
                        fin[k] = a0[k]
                nt += 1
            h = t[i + 1] - t[i]
            for k in range(3):
                if ppc:
                    lo_b, up_b = diag[i, c_lo + k], diag[i, c_up + k]
                    if not (math.isfinite(lo_b) and math.isfinite(up_b)):
                        return False
                    o = (e0[k] <= lo_b) or (e0[k] >= up_b)
                    if o and not prev_out[k]:
                        n_out[k] += 1
                    prev_out[k] = o
                    rs = diag[i, c_rs + k]
                    if math.isfinite(rs) and rs > 0.5:
                        resets[k] += 1
                    if o:
                        F[_FCH + 6 * k + 5, k_out[k]] = h
                        k_out[k] += 1
                if a0[k] > band:
                    F[_FCH + 6 * k + 4, k_off[k]] = h
                    k_off[k] += 1
                if abs(d0[k]) >= amp_thr:
                    F[_FSF + 4 * k + 2, k_amp[k]] = h
                    k_amp[k] += 1
            f = np.int64(np.int8(flags[i]))
            for bit in range(3):
                if (f != 0) if bit == 2 else ((f & (bit + 1)) != 0):
                    F[_FAE + bit, k_ae[bit]] = h
                    k_ae[bit] += 1
            # sample i + 1 and the terms of the step from i to i + 1
            for k in range(3):
                e1 = x[i + 1, S_ALPHA + k] - cmd[i + 1, k]
                d1 = x[i + 1, S_DE + k]
                if not (math.isfinite(e1) and math.isfinite(d1)):
                    return False
                a1 = abs(e1)
                dd = t[i + 1] - t_ref
                y1 = (dd if dd > 0.0 else 0.0) * a1
                q1 = d1 * d1
                term[_ST_ISE + k] = 0.5 * (e1 * e1 + e0[k] * e0[k]) * h
                term[_ST_IAE + k] = 0.5 * (a1 + a0[k]) * h
                term[_ST_ITAE + k] = 0.5 * (y1 + y0[k]) * h
                term[_ST_EFF + k] = 0.5 * (q1 + q0[k]) * h
                ad = abs(d1 - d0[k])
                term[_ST_TV + k] = ad
                F[_FCH + 6 * k + 3, i] = 0.5 * (e1 + e0[k]) * h  # the tail's terms
                if h > 0.0 and ad / h >= rate_thr:
                    F[_FSF + 4 * k + 3, k_rate[k]] = h
                    k_rate[k] += 1
                if a1 > mx[k]:
                    mx[k] = a1
                if abs(d1) > dmx[k]:
                    dmx[k] = abs(d1)
                e0[k], a0[k], y0[k], d0[k], q0[k] = e1, a1, y1, d1, q1
            term[_ST_DT] = h
            # into the leaf's accumulators, NumPy's order
            if stop == 0:
                for s_ in range(_N_STREAM):
                    acc[s_, 0] += term[s_]
            elif jj < 8:
                for s_ in range(_N_STREAM):
                    acc[s_, jj] = term[s_]
            elif jj < stop:
                for s_ in range(_N_STREAM):
                    acc[s_, jj % 8] += term[s_]
            else:
                for s_ in range(_N_STREAM):
                    sums[s_, j] += term[s_]
            if stop > 0 and jj == stop - 1:
                for s_ in range(_N_STREAM):
                    r = acc[s_]
                    sums[s_, j] = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        if stop == 0:
            for s_ in range(_N_STREAM):
                sums[s_, j] = acc[s_, 0]
    # the last sample (n - 1): tail maximum, bound crossing count, resets
    if n - 1 >= i0:
        for k in range(3):
            if nt == 0 or a0[k] > fin[k]:
                fin[k] = a0[k]
        nt += 1
    if ppc:
        for k in range(3):
            lo_b, up_b = diag[n - 1, c_lo + k], diag[n - 1, c_up + k]
            if not (math.isfinite(lo_b) and math.isfinite(up_b)):
                return False
            o = (e0[k] <= lo_b) or (e0[k] >= up_b)
            if o and not prev_out[k]:
                n_out[k] += 1
            rs = diag[n - 1, c_rs + k]
            if math.isfinite(rs) and rs > 0.5:
                resets[k] += 1
    span_s = 0.0 + _combine(sums[_ST_DT], m)
    tail_span = t[n - 1] - t[i0]
    for k in range(3):
        c = out[k * N_CHANNEL : (k + 1) * N_CHANNEL]
        for jx in range(N_CHANNEL):
            c[jx] = np.nan
        c[C_N] = n
        ise = 0.0 + _combine(sums[_ST_ISE + k], m)
        c[C_ISE] = ise
        c[C_RMS] = math.sqrt(ise / span) if span > 0.0 else abs(x[0, S_ALPHA + k] - cmd[0, k])
        tail = 0.0 + _pairwise(F[_FCH + 6 * k + 3], i0, n - 1 - i0) if nt >= 2 else 0.0
        c[C_SS] = tail / tail_span if tail_span > 0.0 else e0[k]
        c[C_FINAL] = fin[k]
        c[C_IAE] = 0.0 + _combine(sums[_ST_IAE + k], m)
        c[C_ITAE] = 0.0 + _combine(sums[_ST_ITAE + k], m)
        c[C_MAX] = mx[k]
        c[C_OFF] = 0.0 + _pairwise(F[_FCH + 6 * k + 4], 0, k_off[k])
        if ppc:
            c[C_OUT_T] = 0.0 + _pairwise(F[_FCH + 6 * k + 5], 0, k_out[k])
            c[C_OUT_N] = n_out[k]
            c[C_RESETS] = resets[k]
        sv = out[_SURF0 + k * N_SURFACE : _SURF0 + (k + 1) * N_SURFACE]
        for jx in range(N_SURFACE):
            sv[jx] = np.nan
        sv[S_N] = n
        sv[S_EFFORT] = 0.0 + _combine(sums[_ST_EFF + k], m)
        sv[S_TV] = 0.0 + _combine(sums[_ST_TV + k], m)
        sv[S_MAX] = dmx[k]
        if span_s > 0.0:
            sv[S_AMP] = (0.0 + _pairwise(F[_FSF + 4 * k + 2], 0, k_amp[k])) / span_s
            sv[S_RATE] = (0.0 + _pairwise(F[_FSF + 4 * k + 3], 0, k_rate[k])) / span_s
    for bit in range(3):
        out[_AERO0 + A_MACH + bit] = 0.0 + _pairwise(F[_FAE + bit], 0, k_ae[bit])
    out[_AERO0 + A_N] = n
    out[_AERO0 + A_NONFINITE] = 0
    return True


@njit(cache=True, nogil=True)
def _all(t, x, cmd, diag, dcol, flags, ppc, t_ref, band, ss_fraction, amp_thr, rate_thr, F, B,
         fast=2):  # fmt: skip
    """Every compiled metric of one run; the arrays are read row by row once; no allocation.

    The entry points called from Python (this one, the range and bound checks) release
    the GIL: in the prange executor the calling thread computes the metrics while the
    simulation thread needs the GIL to hand the next chunk to the kernel threads.

    A run whose every sample is finite (the usual case) takes, with ``fast=2`` (the
    default), the single pass :func:`_one_pass` over the recorded arrays, with
    ``fast=1`` the columns gathered into rows and then the fused pass :func:`_fast`;
    any other run (or ``fast=0``) the blocks :func:`_channel`, :func:`_surface` and
    the aero loop.  The three give the same numbers (tested).  ``dcol``: the columns
    ``(rho_lower, rho_upper, pcr_reset)`` of ``diag`` (:func:`_diag_columns`: the full
    record's diagnostics or a summary record's).
    """
    n = t.shape[0]
    out = np.empty(N_OUT)
    if fast == 2 and _one_pass(t, x, cmd, diag, dcol, flags, ppc, t_ref, band, ss_fraction,
                               amp_thr, rate_thr, F, out):  # fmt: skip
        return out
    c_lo, c_up, c_rs = dcol[0], dcol[1], dcol[2]
    win = B[_WIN]
    n_win = 0
    n_bad = 0
    regular = True  # every t finite and increasing, every value the metrics read finite
    for i in range(n):
        win[i] = math.isfinite(t[i])
        fin = win[i]
        for k in range(3):
            ek = x[i, S_ALPHA + k] - cmd[i, k]
            F[_E + k, i] = ek
            dk = x[i, S_DE + k]
            F[_D + k, i] = dk
            fin = fin and math.isfinite(ek)
            regular = regular and math.isfinite(dk)
        if ppc:
            for k in range(3):
                lo, up = diag[i, c_lo + k], diag[i, c_up + k]
                F[_LO + k, i] = lo
                F[_UP + k, i] = up
                F[_RS + k, i] = diag[i, c_rs + k]
                regular = regular and math.isfinite(lo) and math.isfinite(up)
        regular = regular and fin and (i == 0 or t[i] > t[i - 1])
        if win[i]:
            n_win += 1
            if not fin:
                n_bad += 1
    if fast >= 1 and regular and n >= 2:
        _fast(t, flags, ppc, t_ref, band, ss_fraction, amp_thr, rate_thr, F, out)
        return out
    for k in range(3):
        c_out = out[k * N_CHANNEL : (k + 1) * N_CHANNEL]
        _channel(t[:n], F[_E + k, :n], F[_LO + k, :n], F[_UP + k, :n], F[_RS + k, :n], ppc,
                 t_ref, band, ss_fraction, F, B, c_out)  # fmt: skip
        _surface(t[:n], F[_D + k, :n], amp_thr, rate_thr, F, B,
                 out[_SURF0 + k * N_SURFACE : _SURF0 + (k + 1) * N_SURFACE])  # fmt: skip
    # aero validity (flags stored as int8 by to_xarray, read back as float64)
    tf, w, ind = F[_TC], F[_W], B[_IND]
    nf = 0
    for i in range(n):
        if win[i]:
            tf[nf] = t[i]
            nf += 1
    for bit in range(3):
        k = 0
        for i in range(n):
            if win[i]:
                f = np.int64(np.int8(flags[i]))
                ind[k] = (f != 0) if bit == 2 else ((f & (bit + 1)) != 0)
                k += 1
        out[_AERO0 + A_MACH + bit] = _zoh(ind, tf, nf, w)
    out[_AERO0 + A_N] = n_win
    out[_AERO0 + A_NONFINITE] = n_bad
    return out


def _diag_columns(diag: Any) -> Any:
    """The columns ``(rho_lower, rho_upper, pcr_reset)`` of a recorded diagnostics array.

    A full record's (``N_DIAG`` columns) or a summary record's
    (:func:`ghvppc.simulate.loop.diag_offsets`).
    """
    return np.array(diag_offsets(diag.shape[1])[:3], dtype=np.int64)


_SCRATCH = threading.local()


def _scratch(n: int) -> tuple[Any, Any]:
    """This thread's work arrays for ``n`` samples (grown when needed, never shrunk)."""
    have = getattr(_SCRATCH, "arrays", None)
    if have is None or have[0].shape[1] < n:
        have = (np.empty((N_SCRATCH, max(n, 1))), np.empty((N_BSCRATCH, max(n, 1)), np.bool_))
        _SCRATCH.arrays = have
    return have


_ERROR_SLOTS = (("iae", C_IAE), ("ise", C_ISE), ("itae", C_ITAE), ("rms", C_RMS),
                ("max_abs", C_MAX), ("ss_error", C_SS), ("final_max_abs", C_FINAL),
                ("time_off_band", C_OFF))  # fmt: skip
_SURFACE_SLOTS = (("effort", S_EFFORT), ("total_variation", S_TV), ("max_abs", S_MAX),
                  ("frac_amp_limit", S_AMP), ("frac_rate_limit", S_RATE))  # fmt: skip
#: the row keys of those slots per channel / surface (built once, not per run)
_ERROR_NAMES = tuple(tuple((f"{ch}.{key}", slot) for key, slot in _ERROR_SLOTS)
                     for ch in CHANNELS)  # fmt: skip
_SURFACE_NAMES = tuple(tuple((f"{s}.{key}", slot) for key, slot in _SURFACE_SLOTS)
                       for s in SURFACES)  # fmt: skip


def run_metrics(
    result: Any,
    *,
    step: StepSpec | Mapping[str, Any] | Sequence[Any] | None = None,
    amplitude_limit: float | None = None,
    rate_limit: float | None = None,
) -> dict[str, Any]:
    """:func:`ghvppc.metrics.compute_metrics` of a :class:`SimulationResult`, compiled.

    Parameters
    ----------
    result : SimulationResult
        The run (its arrays may be views of reused buffers: nothing is kept).
    step, amplitude_limit, rate_limit
        As for :func:`~ghvppc.metrics.compute_metrics`.

    Returns
    -------
    dict
        The same keys, in the same order, with the same values.
    """
    spec = StepSpec.coerce(step) if step is not None else None
    attrs: Mapping[str, Any] = result.attrs
    if amplitude_limit is not None:
        limit = float(amplitude_limit)
    else:
        limit = _attr_float(attrs, ("actuator_limit",), math.nan)
    if not math.isfinite(limit):
        limit = math.radians(
            _attr_float(attrs, ("actuator_limit_deg",), math.degrees(DEFAULT_AMPLITUDE_LIMIT))
        )
    if rate_limit is not None:
        rlim = float(rate_limit)
    else:
        rlim = _attr_float(attrs, ("actuator_rate_limit",), DEFAULT_RATE_LIMIT)

    t_all = np.ascontiguousarray(result.t, dtype=np.float64)
    x = np.asarray(result.x, dtype=np.float64)
    cmd = np.asarray(result.cmd, dtype=np.float64)
    win = np.isfinite(t_all)
    # the first and last finite times (t_all[win][0] and [-1], without the copies)
    finite = range(t_all.shape[0]) if win.all() else np.flatnonzero(win)  # no index array
    t_first = float(t_all[finite[0]]) if len(finite) else None
    t_last = float(t_all[finite[-1]]) if len(finite) else None
    t_run0 = t_first if t_first is not None else 0.0
    t_ref = spec.time if spec is not None else t_run0
    out: dict[str, Any] = {
        "termination": str(result.termination),
        "termination_time": _num(result.termination_time),
        "limits.amplitude": limit,
        "limits.rate": rlim,
    }
    if spec is not None:
        out.update(
            {"step.channel": spec.channel, "step.time": spec.time, "step.amplitude": spec.amplitude}
        )
    ppc = bool(result.is_ppc)
    amp_thr = AMPLITUDE_LIMIT_FRACTION * limit
    rate_thr = RATE_LIMIT_FRACTION * rlim
    F, B = _scratch(t_all.shape[0])
    diag = np.asarray(result.diag, dtype=np.float64)
    v = _all(t_all, x, cmd, diag, _diag_columns(diag), np.asarray(result.flags), ppc,
             float(t_ref), TRACK_BAND, SS_FRACTION, amp_thr, rate_thr, F, B)  # fmt: skip
    vals = v.tolist()  # Python floats (the same values as float(v[i])), read below
    out["t_start"] = _num(t_first) if t_first is not None else None
    out["t_end"] = _num(t_last) if t_last is not None else None
    out["n_samples"] = int(vals[_AERO0 + A_N])
    out["n_nonfinite"] = int(vals[_AERO0 + A_NONFINITE])
    for k, ch in enumerate(CHANNELS):
        c = vals[k * N_CHANNEL : (k + 1) * N_CHANNEL]
        defined = c[C_N] > 0
        for name, slot in _ERROR_NAMES[k]:
            out[name] = _num(c[slot]) if defined else None
        if spec is not None and spec.channel == ch:
            e = x[:, S_ALPHA + k] - cmd[:, k]
            y, yc = x[:, S_ALPHA + k], cmd[:, k]
            ms = win & np.isfinite(y) & np.isfinite(yc)
            sm = step_metrics(t_all[ms], y[ms], yc[ms], t_step=spec.time, amplitude=spec.amplitude)
            for key, val in sm.items():
                out[f"{ch}.{key}"] = _num(val)
            m = win & np.isfinite(e)
            em = error_step_metrics(t_all[m], e[m], t_step=spec.time, amplitude=spec.amplitude)
            for key, val in em.items():
                out[f"{ch}.{key}"] = _num(val)
        if ppc:
            out[f"{ch}.time_outside"] = c[C_OUT_T]
            out[f"{ch}.n_outside"] = int(c[C_OUT_N])
            out[f"{ch}.pcr_resets"] = int(c[C_RESETS])

    ok, why = _tracked(out, out["termination"] == "completed")
    out["tracked"], out["tracked_reason"] = int(ok), why

    for k in range(len(SURFACES)):
        sv = vals[_SURF0 + k * N_SURFACE : _SURF0 + (k + 1) * N_SURFACE]
        defined = sv[S_N] > 0
        for name, slot in _SURFACE_NAMES[k]:
            out[name] = _num(sv[slot]) if defined else None
    out["aero.time_mach_out"] = vals[_AERO0 + A_MACH]
    out["aero.time_alpha_out"] = vals[_AERO0 + A_ALPHA]
    out["aero.time_any_out"] = vals[_AERO0 + A_ANY]
    return out


@njit(cache=True, nogil=True)
def _in_range(x, mach_lo, mach_hi, scale, alpha_lo, alpha_hi):  # pragma: no cover - compiled
    """Every sample's Mach (nominal US76, as ``SimulationResult.mach``) and alpha in range."""
    for i in range(x.shape[0]):
        h = x[i, S_H]
        if not math.isfinite(h):
            h = 0.0
        a = atmosphere_scalar(h)[3]
        mach = x[i, S_V] / a
        if not (mach >= mach_lo and mach <= mach_hi):
            return False
        ap = x[i, S_ALPHA] * scale
        if not (ap >= alpha_lo and ap <= alpha_hi):
            return False
    return True


@njit(cache=True, nogil=True)
def _in_range_mach(x, mach, mach_lo, mach_hi, scale, alpha_lo, alpha_hi):  # pragma: no cover
    """:func:`_in_range` on the Mach numbers the loop recorded (the same values)."""
    for i in range(x.shape[0]):
        m = mach[i]
        if not (m >= mach_lo and m <= mach_hi):
            return False
        ap = x[i, S_ALPHA] * scale
        if not (ap >= alpha_lo and ap <= alpha_hi):
            return False
    return True


def in_database_range(
    x: Any, health: Any, alpha_scale: float, alpha_tol: float, mach: Any = None
) -> bool:
    """``all(Mach in [H_MACH_LO, H_MACH_HI] and alpha_poly in its range +- alpha_tol)``.

    The numbers of :func:`ghvppc.campaign.worker.in_database_range`: Mach of the
    nominal atmosphere at each recorded altitude (a non-finite altitude read as 0 m,
    a non-finite sample outside).  ``mach``, the result's recorded Mach numbers (the
    loop evaluates exactly that, :func:`ghvppc.simulate.loop.recorded_air_data`), is
    read when given for every sample; else Mach is computed here, without the dynamic
    pressure nobody reads.
    """
    from ghvppc.simulate.health import H_ALPHA_POLY_HI, H_ALPHA_POLY_LO, H_MACH_HI, H_MACH_LO

    xa = np.asarray(x, dtype=np.float64)
    if xa.shape[0] == 0:
        return False
    lo, hi = float(health[H_ALPHA_POLY_LO] - alpha_tol), float(health[H_ALPHA_POLY_HI] + alpha_tol)
    lims = (float(health[H_MACH_LO]), float(health[H_MACH_HI]), float(alpha_scale), lo, hi)
    if mach is not None and np.shape(mach) == (xa.shape[0],):
        return bool(_in_range_mach(xa, np.asarray(mach, dtype=np.float64), *lims))
    return bool(_in_range(xa, *lims))


@njit(cache=True, nogil=True)
def _outside(diag, c_out):  # pragma: no cover - compiled
    for i in range(diag.shape[0]):
        for k in range(3):
            if diag[i, c_out + k] > 0.5:  # NaN is not (nan_to_num(NaN) = 0)
                return True
    return False


def ever_outside(diag: Any) -> bool:
    """``np.any(np.nan_to_num(diag[:, G_OUTSIDE:G_OUTSIDE + 3], nan=0.0) > 0.5)``, compiled.

    ``diag``: a full record's diagnostics or a summary record's (its ``outside``
    columns, :func:`ghvppc.simulate.loop.diag_offsets`).
    """
    d = np.asarray(diag, dtype=np.float64)
    return bool(d.shape[0] > 0 and _outside(d, diag_offsets(d.shape[1])[3]))
